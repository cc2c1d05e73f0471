"""G-code rewriting: every G0/G1/G2/G3 move replaced by straight moves to corrected absolute targets.

The program's axis words are machine-axis commands (no work offsets are applied: G54..G59 and tool
length offsets pass through, and the program is taken as written in machine coordinates). Each move is
a path q₀(s) in axis space — a straight line for G0/G1, an arc (helical where the normal axis moves) for
G2/G3 in the G17/G18/G19 plane. The rewritten program visits corrected commands q_c(s) =
correct(q₀(s)) at nodes along the path, joined by straight moves; a segment is halved until the exact
model, moved along the straight segment between corrected nodes, stays within ``0.6 · tol`` µm of the
intended path at the quarter points (the rest of ``tol`` is left for what lies between those samples
and for the output resolution of 1e-6 mm / 1e-7 in / 1e-6 deg). Corrections are computed on absolute
targets; in G91 the increments are differences of the rounded absolute outputs, so nothing accumulates.

Approach directions (``dir_<AXIS>``, for backlash) follow each axis's direction of travel; moves are
split where an axis reverses (arcs at quadrant points), and a reversal emits the short move that takes
up the change of correction. Time ``t`` is 0; params keep the file's values.

Passed through untouched: comments, unrecognised words (M, S, T, F on its own line, G54, G64 P.., ...),
and every line without axis words. Rejected with FILE:LINE:COL: G-codes that move the machine or change
coordinates in ways the rewriter cannot follow (G28, G30, G53, G92, G10, canned cycles, G93 inverse time,
splines, lathe diameter mode), o-word control flow, and expressions or parameters in a move.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from machinedsl.compensate.gcode_parse import Token, gcode_error, is_flow_control, tokenize
from machinedsl.compensate.points import PoseSolver, correct
from machinedsl.errors import MachineDSLError
from machinedsl.model import Machine

REJECTED = {5.0: "G5 splines", 5.1: "G5.1 splines", 5.2: "G5.2 NURBS", 5.3: "G5.3 NURBS", 7.0: "G7 diameter mode",
            10.0: "G10 data setting", 28.0: "G28 return home", 28.1: "G28.1", 30.0: "G30 return", 30.1: "G30.1",
            33.0: "G33 spindle sync", 33.1: "G33.1 tapping", 38.2: "G38.2 probing", 38.3: "G38.3 probing",
            38.4: "G38.4 probing", 38.5: "G38.5 probing", 52.0: "G52 local offset", 53.0: "G53 machine coordinates",
            73.0: "G73 canned cycle", 74.0: "G74 canned cycle", 76.0: "G76 threading", 92.0: "G92 offset",
            92.1: "G92.1", 92.2: "G92.2", 92.3: "G92.3", 93.0: "G93 inverse-time feed"}
REJECTED.update({float(g): f"G{g} canned cycle" for g in range(81, 90)})
MOTION = (0.0, 1.0, 2.0, 3.0)
PLANES = {17.0: ("X", "Y", "Z", "I", "J"), 18.0: ("Z", "X", "Y", "K", "I"), 19.0: ("Y", "Z", "X", "J", "K")}
OFFSET_OF = {"X": "I", "Y": "J", "Z": "K"}
GCODE_AXES = ("X", "Y", "Z", "A", "B", "C", "U", "V", "W")
MAX_SEGMENTS = 200_000


@dataclass
class State:
    """Modal state of the interpreter (positions in the machine file's units)."""

    position: np.ndarray
    directions: np.ndarray
    emitted: list[int]  # last emitted position per axis, in output ticks of the current units
    inch: bool = False
    incremental: bool = False
    arc_incremental: bool = True
    plane: float = 17.0
    motion: float | None = None


@dataclass(frozen=True)
class Piece:
    """Part of one move with constant approach directions: parameters s0..s1 of the move."""

    move: int
    s0: float
    s1: float
    directions: tuple[float, ...]


@dataclass
class Move:
    """One programmed move: its source line, tokens, start/end (file units) and arc geometry."""

    line: int
    tokens: list[Token]
    rapid: bool
    start: np.ndarray
    end: np.ndarray
    arc: tuple | None = None  # (i1, i2, c1, c2, r0, r1, theta0, sweep)
    pieces: list[Piece] = field(default_factory=list)


class Rewriter:
    """Rewrites one program for one machine at given error values (see module docstring)."""

    def __init__(self, machine: Machine, values: Mapping[str, float] | None = None, tol_um: float = 0.5,
                 model: str = "exact", mode: str = "position"):
        self.machine = machine
        self.values = dict(values or {})
        self.tol_um = tol_um
        self.mode = mode
        self.solver = PoseSolver(machine, self.values, model)
        axes = machine.axis_names
        self.axes = list(axes)
        self.letters = [a for a in axes if a in GCODE_AXES]
        self.kind = {j.axis: j.kind for j in machine.axes}
        self.range = {j.axis: j.range for j in machine.axes}
        self.length_per_mm = 1.0 / float(machine.units.factor("length"))
        self.angle_per_deg = float(np.pi / 180) / float(machine.units.angle_to_rad)
        self._emitted_file = np.zeros(len(self.axes))
        self._largest = 0.0
        self._path = "<program>"

    # ---- program units <-> file units -----------------------------------------------------------------
    def _to_file(self, axis: str, value: float, inch: bool) -> float:
        if self.kind[axis] == "linear":
            return value * (25.4 if inch else 1.0) * self.length_per_mm
        return value * self.angle_per_deg

    def _to_program(self, axis: str, value: float, inch: bool) -> float:
        if self.kind[axis] == "linear":
            return value / ((25.4 if inch else 1.0) * self.length_per_mm)
        return value / self.angle_per_deg

    @staticmethod
    def _decimals(kind: str, inch: bool) -> int:
        return 7 if (kind == "linear" and inch) else 6

    # ---- reading --------------------------------------------------------------------------------------
    def parse(self, text: str, path: str) -> tuple[list[str], list[Move | None]]:
        """The lines and the move of each line (or None)."""
        lines = text.splitlines()
        n = len(self.axes)
        state = State(np.zeros(n), np.ones(n), [0] * n)
        moves: list[Move | None] = []
        for number, raw in enumerate(lines, start=1):
            moves.append(self._line(raw, path, number, state))
        return lines, moves

    def _line(self, raw: str, path: str, number: int, state: State) -> Move | None:
        if is_flow_control(raw):
            raise gcode_error(path, number, 1, "o-word control flow (sub, call, while, if, ...) is not supported: "
                                               "expand the program first")
        tokens = tokenize(raw, path, number)
        words = [t for t in tokens if t.kind == "word"]
        gs = [t for t in words if t.letter == "G"]
        motion_words = [t for t in words if t.letter in GCODE_AXES or t.letter in "IJKR"]
        stray = [t for t in tokens if t.kind == "other" and t.text.strip()]
        if stray and stray[0].text.startswith("/") and stray[0] is next(t for t in tokens if t.text.strip()):
            stray = stray[1:] if stray[0].text.strip() == "/" else stray
        expression = stray[0] if stray else None
        if raw.lstrip().startswith("/") and motion_words:
            raise gcode_error(path, number, raw.index("/") + 1, "block delete ('/') on a move is not supported")
        for g in gs:
            code = round(g.value, 1)
            if code in REJECTED:
                raise gcode_error(path, number, g.column, f"{REJECTED[code]} is not supported by compensate "
                                                          "(it moves or offsets the machine in ways the rewriter cannot follow)")
        for g in gs:
            code = round(g.value, 1)
            if code in (20.0, 21.0):
                state.inch = code == 20.0
            elif code in PLANES:
                state.plane = code
            elif code in (90.0, 91.0):
                state.incremental = code == 91.0
            elif code in (90.1, 91.1):
                state.arc_incremental = code == 91.1
            elif code == 80.0:
                state.motion = None
        motions = [g for g in gs if round(g.value, 1) in MOTION]
        if len(motions) > 1:
            raise gcode_error(path, number, motions[1].column, "two motion G-codes on one line")
        if motions:
            state.motion = round(motions[0].value, 1)
        axis_words = [t for t in words if t.letter in GCODE_AXES]
        if expression is not None and (axis_words or motions or expression.text[0].upper() in GCODE_AXES):
            raise gcode_error(path, number, expression.column,
                              f"{expression.text.strip()!r}: not a word (expressions and parameters are not "
                              "supported in a move)")
        if not axis_words:
            arc_words = [t for t in words if t.letter in "IJKR"]
            if arc_words and state.motion in (2.0, 3.0):
                raise gcode_error(path, number, arc_words[0].column, "an arc needs at least one axis word")
            return None
        seen: set[str] = set()
        for t in motion_words:
            if t.letter in seen:
                raise gcode_error(path, number, t.column, f"{t.letter} appears twice on this line")
            seen.add(t.letter)
        for t in axis_words:
            if t.letter not in self.letters:
                raise gcode_error(path, number, t.column, f"axis {t.letter}: machine {self.machine.name} has no such axis "
                                                          f"(its axes: {', '.join(self.axes)})")
        if state.motion is None:
            raise gcode_error(path, number, axis_words[0].column, "axis words without a motion mode (G0, G1, G2, G3)")
        start = state.position.copy()
        end = start.copy()
        for t in axis_words:
            k = self.axes.index(t.letter)
            v = self._to_file(t.letter, t.value, state.inch)
            end[k] = start[k] + v if state.incremental else v
        arc = None
        if state.motion in (2.0, 3.0):
            arc = self._arc(words, path, number, state, start, end, axis_words[0].column)
        else:
            stray = [t for t in words if t.letter in "IJKR"]
            if stray:
                raise gcode_error(path, number, stray[0].column, f"{stray[0].letter} is an arc word, and the motion "
                                                                 f"mode is G{state.motion:g}")
        for k, a in enumerate(self.axes):
            lo_hi = self.range[a]
            if lo_hi is not None and not (lo_hi[0] - 1e-9 <= end[k] <= lo_hi[1] + 1e-9):
                col = next((t.column for t in axis_words if t.letter == a), axis_words[0].column)
                raise gcode_error(path, number, col, f"{a} target {self._to_program(a, end[k], state.inch):g} is "
                                                     f"outside the axis range {lo_hi[0]:g} .. {lo_hi[1]:g} "
                                                     f"({self.machine.units.position_unit(self.kind[a])})")
        move = Move(number, tokens, state.motion == 0.0, start, end, arc)
        state.position = end
        return move

    def _arc(self, words, path, number, state: State, start, end, column) -> tuple:
        a1, a2, _, o1, o2 = PLANES[state.plane]
        for a in (a1, a2):
            if a not in self.axes or self.kind[a] != "linear":
                raise gcode_error(path, number, column, f"an arc in G{state.plane:g} needs linear axes {a1} and {a2}; "
                                                        f"machine {self.machine.name} has no linear axis {a}")
        i1, i2 = self.axes.index(a1), self.axes.index(a2)
        by = {t.letter: t for t in words}
        unit = lambda v: v * (25.4 if state.inch else 1.0) * self.length_per_mm  # noqa: E731
        s1, s2, e1, e2 = start[i1], start[i2], end[i1], end[i2]
        turns = 1
        if "P" in by:
            p = by["P"].value
            if p != int(p) or p < 1:
                raise gcode_error(path, number, by["P"].column, "P (number of turns) must be a whole number >= 1")
            turns = int(p)
        clockwise = state.motion == 2.0
        if "R" in by:
            if o1 in by or o2 in by:
                raise gcode_error(path, number, by["R"].column, "an arc takes R or the centre offsets, not both")
            r = unit(by["R"].value)
            chord = math.hypot(e1 - s1, e2 - s2)
            if chord < 1e-12:
                raise gcode_error(path, number, by["R"].column, "an R-format arc needs an end point different from the start")
            if abs(r) < chord / 2 - 1e-9 * max(1.0, abs(r)):
                raise gcode_error(path, number, by["R"].column, f"radius {by['R'].value:g} is too small for the chord")
            h = math.sqrt(max(r * r - chord * chord / 4, 0.0))
            m1, m2 = (s1 + e1) / 2, (s2 + e2) / 2
            u1, u2 = (e1 - s1) / chord, (e2 - s2) / chord
            # the centre on the right of the chord for a clockwise arc shorter than half a turn
            side = -1.0 if clockwise else 1.0
            if r < 0:
                side = -side
            c1, c2 = m1 - side * h * u2, m2 + side * h * u1
        else:
            if o1 not in by and o2 not in by:
                raise gcode_error(path, number, column, f"an arc in G{state.plane:g} needs {o1}/{o2} centre offsets or R")
            off1 = unit(by[o1].value) if o1 in by else 0.0
            off2 = unit(by[o2].value) if o2 in by else 0.0
            if state.arc_incremental:
                c1, c2 = s1 + off1, s2 + off2
            else:
                c1 = off1 if o1 in by else s1
                c2 = off2 if o2 in by else s2
        r0 = math.hypot(s1 - c1, s2 - c2)
        r1 = math.hypot(e1 - c1, e2 - c2)
        if r0 < 1e-9:
            raise gcode_error(path, number, column, "arc radius is zero")
        if abs(r0 - r1) > max(0.002 * self.length_per_mm, 0.001 * r0):
            raise gcode_error(path, number, column, f"radius to the end of the arc differs from the radius to the start "
                                                    f"by {abs(r0 - r1) / self.length_per_mm:g} mm")
        t0 = math.atan2(s2 - c2, s1 - c1)
        t1 = math.atan2(e2 - c2, e1 - c1)
        sweep = (t0 - t1) if clockwise else (t1 - t0)
        sweep = sweep % (2 * math.pi)
        if sweep < 1e-12:
            sweep = 2 * math.pi
        sweep += 2 * math.pi * (turns - 1)
        return (i1, i2, c1, c2, r0, r1, t0, -sweep if clockwise else sweep)

    # ---- geometry ---------------------------------------------------------------------------------------
    def path(self, moves: list[Move], move_index: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Intended commands (N, n_axes) at move parameters s ∈ [0, 1]."""
        start = np.array([moves[m].start for m in move_index]).reshape(len(s), -1)
        end = np.array([moves[m].end for m in move_index]).reshape(len(s), -1)
        q = start + s[:, None] * (end - start)
        for row, m in enumerate(move_index):
            arc = moves[m].arc
            if arc is not None:
                i1, i2, c1, c2, r0, r1, t0, sweep = arc
                th = t0 + sweep * s[row]
                r = r0 + (r1 - r0) * s[row]
                q[row, i1] = c1 + r * math.cos(th)
                q[row, i2] = c2 + r * math.sin(th)
        return q

    def _pieces(self, moves: list[Move | None]) -> None:
        """Split every move where an axis reverses; fix each piece's approach directions."""
        directions = np.ones(len(self.axes))
        for index, move in enumerate(moves):
            if move is None:
                continue
            cuts = [0.0, 1.0]
            if move.arc is not None:
                i1, i2, c1, c2, r0, r1, t0, sweep = move.arc
                k0 = math.floor(min(t0, t0 + sweep) / (math.pi / 2)) - 1
                k1 = math.ceil(max(t0, t0 + sweep) / (math.pi / 2)) + 1
                for k in range(k0, k1 + 1):
                    s = (k * math.pi / 2 - t0) / sweep
                    if 1e-9 < s < 1 - 1e-9:
                        cuts.append(s)
            cuts = sorted(set(cuts))
            for a, b in zip(cuts[:-1], cuts[1:]):
                q = self.path(moves, np.array([index, index]), np.array([a + 1e-4 * (b - a), b - 1e-4 * (b - a)]))
                delta = q[1] - q[0]
                directions = np.where(np.abs(delta) > 1e-12, np.sign(delta), directions)
                move.pieces.append(Piece(index, a, b, tuple(directions)))

    # ---- compensation ------------------------------------------------------------------------------------
    def _inputs(self, q: np.ndarray, directions: np.ndarray) -> dict[str, np.ndarray]:
        inputs = {a: q[:, k] for k, a in enumerate(self.axes)}
        for k, a in enumerate(self.axes):
            if a in self.machine.direction_axes:
                inputs[f"dir_{a}"] = directions[:, k]
        return inputs

    def nodes(self, moves: list[Move | None]) -> dict[int, list[tuple[np.ndarray, np.ndarray]]]:
        """Per piece (by position in the flat list of pieces): parameters and corrected commands of its nodes."""
        pieces = [p for m in moves if m is not None for p in m.pieces]
        if not pieces:
            return {}
        arcs = {}
        for pid, p in enumerate(pieces):
            move = moves[p.move]
            n0 = 1
            if move.arc is not None:
                r = max(move.arc[4], move.arc[5]) / self.length_per_mm * 1000.0  # µm
                angle = abs(move.arc[7]) * (p.s1 - p.s0)
                step = 2.0 * math.sqrt(max(2.0 * 0.25 * self.tol_um / r, 1e-18))
                n0 = max(1, math.ceil(angle / step))
            arcs[pid] = np.linspace(p.s0, p.s1, n0 + 1)
        # segments as arrays: piece id, start and end parameter
        seg_p = np.concatenate([np.full(len(v) - 1, k) for k, v in arcs.items()])
        seg_a = np.concatenate([v[:-1] for v in arcs.values()])
        seg_b = np.concatenate([v[1:] for v in arcs.values()])
        move_of = np.array([p.move for p in pieces])
        dirs_of = np.array([p.directions for p in pieces], dtype=float).reshape(len(pieces), len(self.axes))
        cache: dict[tuple[int, float], np.ndarray] = {}
        done_p, done_a, done_b = [], [], []
        while len(seg_p):
            if sum(len(x) for x in done_p) + len(seg_p) > MAX_SEGMENTS:
                worst_move = moves[int(np.bincount(move_of[seg_p]).argmax())]
                raise self._move_error(worst_move, f"this move would need more than {MAX_SEGMENTS} segments for "
                                                   f"--tol {self.tol_um:g} um")
            self._fill(cache, moves, move_of, dirs_of, seg_p, seg_a, seg_b)
            qa = np.array([cache[(p, a)] for p, a in zip(seg_p.tolist(), seg_a.tolist())])
            qb = np.array([cache[(p, b)] for p, b in zip(seg_p.tolist(), seg_b.tolist())])
            worst = np.zeros(len(seg_p))
            for u in (0.25, 0.5, 0.75):
                q_lin = qa + u * (qb - qa)
                s = seg_a + u * (seg_b - seg_a)
                intended = self.path(moves, move_of[seg_p], s)
                actual = self.solver.actual(self._inputs(q_lin, dirs_of[seg_p]))[..., :3, 3]
                nominal = self.solver.nominal(self._inputs(intended, dirs_of[seg_p]))[..., :3, 3]
                worst = np.maximum(worst, np.linalg.norm(actual - nominal, axis=-1) * self.solver.to_um)
            bad = worst > 0.6 * self.tol_um
            too_short = (seg_b - seg_a) < 1e-9
            if np.any(bad & too_short):
                move = moves[int(move_of[seg_p[bad & too_short][0]])]
                raise self._move_error(move, f"cannot meet --tol {self.tol_um:g} um along this move (the model "
                                             "changes too fast, or jumps)")
            done_p.append(seg_p[~bad])
            done_a.append(seg_a[~bad])
            done_b.append(seg_b[~bad])
            mid = (seg_a[bad] + seg_b[bad]) / 2
            seg_p = np.concatenate([seg_p[bad], seg_p[bad]])
            seg_a, seg_b = np.concatenate([seg_a[bad], mid]), np.concatenate([mid, seg_b[bad]])
        out: dict[int, list] = {}
        all_p, all_a = np.concatenate(done_p), np.concatenate(done_a)
        for pid in range(len(pieces)):
            starts = np.sort(all_a[all_p == pid])
            s = np.concatenate([starts, [pieces[pid].s1]])
            out[pid] = [(si, cache[(pid, si)]) for si in s.tolist()]
        return out

    def _move_error(self, move: Move, message: str) -> MachineDSLError:
        column = next((t.column for t in move.tokens if t.kind == "word" and t.letter in GCODE_AXES), 1)
        return gcode_error(self._path, move.line, column, message)

    def _fill(self, cache, moves, move_of, dirs_of, seg_p, seg_a, seg_b) -> None:
        want = []
        for p, a, b in zip(seg_p.tolist(), seg_a.tolist(), seg_b.tolist()):
            for s in (a, b):
                if (p, s) not in cache:
                    want.append((p, s))
                    cache[(p, s)] = None
        if not want:
            return
        pid = np.array([w[0] for w in want])
        s = np.array([w[1] for w in want])
        q0 = self.path(moves, move_of[pid], s)
        result = correct(self.machine, self._inputs(q0, dirs_of[pid]), self.values, mode=self.mode,
                         solver=self.solver)
        q = np.stack([result.commands[a] for a in self.axes], axis=-1)
        finite = np.all(np.isfinite(q), axis=-1)
        if not finite.all():
            move = moves[int(move_of[pid[~finite][0]])]
            raise self._move_error(move, "the correction did not converge here (the model gives non-finite values)")
        for k, w in enumerate(want):
            cache[w] = q[k]
        linear = [k for k, a in enumerate(self.axes) if self.kind[a] == "linear"]
        if linear:
            self._largest = max(self._largest, float(np.max(np.abs(q - q0)[:, linear])))

    # ---- writing ------------------------------------------------------------------------------------------
    def rewrite(self, text: str, path: str = "<program>") -> tuple[str, dict]:
        """The rewritten program and a summary (moves, segments, largest correction in µm)."""
        self._path = path
        lines, moves = self.parse(text, path)
        self._emitted_file = np.zeros(len(self.axes))
        self._pieces(moves)
        nodes = self.nodes(moves)
        out: list[str] = []
        n = len(self.axes)
        state = State(np.zeros(n), np.ones(n), [0] * n)
        pid = 0
        segments = 0
        started = False
        for number, raw in enumerate(lines, start=1):
            move = moves[number - 1]
            tokens = tokenize(raw, path, number)
            self._track(tokens, state)
            if move is None:
                out.append(raw)
                continue
            first = True
            for _ in move.pieces:
                pts = nodes[pid]
                pid += 1
                for k, (_, q) in enumerate(pts):
                    # a piece's first node repeats where the machine is: it moves only if the approach directions
                    # changed (backlash take-up); before the program's first move the position is unknown
                    if k == 0 and not started:
                        continue
                    words = self._axis_words(q, state)
                    if not words:
                        continue
                    code = "G0" if move.rapid else "G1"
                    if first:
                        out.append(self._first_line(tokens, code, words, number))
                        first = False
                    else:
                        out.append(f"{code} {' '.join(words)} (line {number})")
                    segments += 1
                started = True
            if first:  # nothing to move (corrected target equals the current output): keep the line's other words
                out.append(self._first_line(tokens, "G0" if move.rapid else "G1", [], number))
        summary = {"moves": sum(1 for m in moves if m is not None), "segments": segments,
                   "largest_correction_um": self._largest / self.length_per_mm * 1000.0}
        return "\n".join(out) + ("\n" if text.endswith("\n") or not text else ""), summary

    def _track(self, tokens: list[Token], state: State) -> None:
        """Follow units and distance mode in the output (a unit change re-expresses the emitted position)."""
        for t in tokens:
            if t.kind == "word" and t.letter == "G":
                code = round(t.value, 1)
                if code in (20.0, 21.0) and (code == 20.0) != state.inch:
                    state.inch = code == 20.0
                    state.emitted = [self._ticks(a, self._emitted_file[k], state.inch) for k, a in enumerate(self.axes)]
                elif code in (90.0, 91.0):
                    state.incremental = code == 91.0

    def _ticks(self, axis: str, value_file: float, inch: bool) -> int:
        d = self._decimals(self.kind[axis], inch)
        return int(round(self._to_program(axis, value_file, inch) * 10**d))

    def _axis_words(self, q: np.ndarray, state: State) -> list[str]:
        words = []
        for k, a in sorted(enumerate(self.axes), key=lambda ka: GCODE_AXES.index(ka[1])):
            ticks = self._ticks(a, q[k], state.inch)
            if ticks == state.emitted[k]:
                continue
            d = self._decimals(self.kind[a], state.inch)
            value = ticks - state.emitted[k] if state.incremental else ticks
            words.append(f"{a}{_fixed(value, d)}")
            state.emitted[k] = ticks
            self._emitted_file[k] = q[k]
        return words

    def _first_line(self, tokens: list[Token], code: str, words: list[str], number: int) -> str:
        """The move's own line: its other words and comments verbatim, the motion code and the new axis words."""
        arc = self._arc_p(tokens)
        parts: list[str] = []
        tail = ""
        at = None
        has_code = False
        for t in tokens:
            if t.kind == "comment" and t.text.startswith(";"):
                tail = t.text
            elif t.kind == "word" and t.letter == "G" and round(t.value, 1) in MOTION:
                parts.append(code)
                has_code = True
            elif t.kind == "word" and (t.letter in GCODE_AXES or t.letter in "IJKR" or (t.letter == "P" and arc)):
                if at is None:
                    at = len(parts)
            elif t.text.strip():
                parts.append(t.text)
        at = len(parts) if at is None else at
        parts[at:at] = ([] if has_code else [code]) + words
        parts.append(f"(line {number})")
        if tail:
            parts.append(tail)
        return " ".join(parts)

    @staticmethod
    def _arc_p(tokens: list[Token]) -> bool:
        return any(t.kind == "word" and t.letter == "G" and round(t.value, 1) in (2.0, 3.0) for t in tokens)


def _tidy_spaces(parts: list[str]) -> str:
    """Join tokens, collapsing the whitespace left where words were removed (comments stay verbatim)."""
    out: list[str] = []
    for p in parts:
        if not p:
            continue
        if p.strip() == "":
            if out and out[-1] != " ":
                out.append(" ")
            continue
        if out and out[-1] != " ":
            out.append(" ")
        out.append(p.strip() if not p.startswith("(") else p)
    return "".join(out).strip()


def _fixed(ticks: int, decimals: int) -> str:
    """An integer number of 10^-decimals units as a decimal string without float rounding."""
    sign = "-" if ticks < 0 else ""
    digits = str(abs(ticks)).rjust(decimals + 1, "0")
    whole, frac = digits[:-decimals], digits[-decimals:].rstrip("0")
    return f"{sign}{whole}.{frac}" if frac else f"{sign}{whole}"


def compensate_program(machine: Machine, text: str, values: Mapping[str, float] | None = None, tol_um: float = 0.5,
                       model: str = "exact", path: str = "<program>", mode: str = "position") -> tuple[str, dict]:
    """Rewrite a G-code program (text) for ``machine``; returns (text, summary)."""
    if not tol_um > 0:
        raise MachineDSLError("the tolerance must be positive (um)")
    return Rewriter(machine, values, tol_um, model, mode).rewrite(text, path)


def compensate_gcode_file(machine: Machine, source, output, values: Mapping[str, float] | None = None,
                          tol_um: float = 0.5, model: str = "exact", force: bool = False, mode: str = "position") -> str:
    """Rewrite the program in ``source`` into ``output``; returns a one-paragraph summary."""

    from machinedsl.io import atomic_write, check_writable, read_text

    check_writable(output, force)
    text = read_text(source, "G-code program")
    new, summary = compensate_program(machine, text, values, tol_um, model, str(source), mode)
    atomic_write(output, new, force)
    return (f"{summary['moves']} moves -> {summary['segments']} straight moves within {tol_um:g} um "
            f"(largest correction {summary['largest_correction_um']:.2f} um)\nwrote {output}")
