"""The rewrite, block by block: read lines, find the corrected nodes of their moves, write them.

Lines flow one way — tokens (``tokens``) → the modal interpreter's moves (``interpret``) → pieces and paths
(``geometry``) → corrected nodes (``subdivide``) → text (``output``) — in blocks of a bounded number of moves, so a
program of any length is rewritten in bounded memory.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping

import numpy as np

from machinedsl.compensate.gcode.arcs import ArcRun, arc_runs
from machinedsl.compensate.gcode.geometry import Paths, pieces
from machinedsl.compensate.gcode.interpret import STOP_M, Interpreter, Line
from machinedsl.compensate.gcode.output import Writer, first_line, fixed
from machinedsl.compensate.gcode.subdivide import MoveError, NodeModel, Nodes, subdivide
from machinedsl.compensate.gcode.temperatures import held_temperatures, temperature_note
from machinedsl.compensate.gcode.tokens import gcode_error
from machinedsl.compensate.gcode.units import GCODE_AXES
from machinedsl.model import Machine

#: moves per block (bounded memory; large enough that the model is evaluated on arrays)
BLOCK_MOVES = 2000
#: lines per block at most (a long run of lines without moves)
BLOCK_LINES = 20000
#: the longest line LinuxCNC's interpreter reads ("Command too long" beyond)
LINE_LIMIT = 255
_NONE: frozenset[int] = frozenset()


class Rewriter:
    """Rewrites one program for one machine at given error values (see the package docstring)."""

    def __init__(self, machine: Machine, values: Mapping[str, float] | None = None, tol_um: float = 0.5,
                 model: str = "exact", mode: str = "position", start: Mapping[str, float] | None = None,
                 g28: Mapping[str, float] | None = None, keep_arcs: bool = True, tag: str = "line",
                 sensors: Mapping[str, float] | None = None):
        self.machine = machine
        self.tol_um = tol_um
        self.keep_arcs = keep_arcs  # arcs written as arcs where they stay within tol (``arcs``), or always as lines
        self.tag = tag  # each written move says ``(<tag> N)``, N its source line (Fanuc: upper case, ISO 840)
        held = held_temperatures(machine, sensors)
        self.model = NodeModel(machine, dict(values or {}), model, mode, held)
        given = {name: float(value) for name, value in (sensors or {}).items()}
        self.note = temperature_note(machine, given, upper=tag.isupper()) if given else None
        self.start = dict(start or {})
        self.g28 = dict(g28 or {})

    def rewrite(self, lines: Iterable[str], path: str, summary: dict | None = None) -> Iterator[list[str]]:
        """Rewrite ``lines`` (without newlines), read by the own reader: yields the output lines block by block;
        when done, ``summary`` holds moves, segments and the largest correction in µm."""
        run = _Run(self, path)
        read = (run.interpreter.read(number, raw) for number, raw in enumerate(lines, start=1))
        return self._blocks(run, read, summary)

    def rewrite_read(self, read: Iterable[Line], path: str, summary: dict | None = None) -> Iterator[list[str]]:
        """Rewrite lines already read (by LinuxCNC's interpreter in front, ``linuxcnc.Front``), as ``rewrite``."""
        return self._blocks(_Run(self, path), read, summary)

    def _blocks(self, run: _Run, read: Iterable[Line], summary: dict | None) -> Iterator[list[str]]:
        block: list[Line] = []
        n_moves = 0
        for line in read:
            if line.frame is not None and block:  # a block has one frame: a line that sets one starts a block
                yield run.flush(block)
                block, n_moves = [], 0
            block.append(line)
            n_moves += line.move is not None
            if n_moves >= BLOCK_MOVES or len(block) >= BLOCK_LINES:
                yield run.flush(block)
                block, n_moves = [], 0
        yield run.flush(block)
        if summary is not None:
            summary.update(moves=run.moves, segments=run.segments,
                           largest_correction_um=run.largest / run.interpreter.units.length_per_mm * 1000.0,
                           beyond_range=run.range_warnings(), beyond_range_count=sum(r[0] for r in run.beyond.values()))


class _Run:
    """The state of one rewrite that lasts from block to block."""

    def __init__(self, rewriter: Rewriter, path: str):
        self.rewriter = rewriter
        self.tag = rewriter.tag
        self.note = rewriter.note  # said once, before the first move (what the program is compensated for)
        self.path = path
        self.interpreter = Interpreter(rewriter.machine, path, rewriter.start, rewriter.g28)
        self.writer = Writer(self.interpreter.units, self.interpreter.position)
        n = len(self.interpreter.axes)
        self.directions = np.ones(n)
        self.previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.moves = 0
        self.segments = 0
        self.largest = 0.0
        self.ranges = [(k, joint.axis, joint.range) for k, joint in enumerate(rewriter.machine.axes)
                       if joint.range is not None]
        # (range index, side) -> [count, largest overshoot (file units), first line, last line]
        self.beyond: dict[tuple[int, str], list] = {}

    def flush(self, block: list[Line]) -> list[str]:
        """The output lines of one block."""
        moves = [line.move for line in block if line.move is not None]
        if not moves:
            for line in block:
                self.writer.follow(line)
            return [line.text for line in block]
        units = self.interpreter.units
        paths = Paths(moves, len(units.axes))
        pcs = pieces(paths, len(moves), self.directions)
        try:
            nodes = subdivide(paths, pcs, self.rewriter.model, self.rewriter.tol_um, units, self.previous)
        except MoveError as err:
            move = moves[err.move]
            column = next((t.column for t in move.tokens if t.kind == "word" and t.letter in GCODE_AXES), 1)
            raise gcode_error(self.path, move.line, column, err.message) from None
        self.directions = pcs.directions[-1]
        end = nodes.order[-1]
        self.previous = (paths.at(np.array([len(moves) - 1]), np.array([1.0]))[0], pcs.directions[-1], nodes.q[end])
        self.largest = max(self.largest, nodes.largest)
        self.moves += len(moves)
        self._check_ranges(moves, pcs.move, nodes)
        keep = paths.arcs and self.rewriter.keep_arcs
        arcs = arc_runs(paths, pcs, nodes, self.rewriter.model, self.rewriter.tol_um) if keep else {}
        covered = {q for p, run in arcs.items() for q in range(p + 1, run.last_piece + 1)}
        return self._write(block, pcs.move, nodes, arcs, covered)

    def _check_ranges(self, moves: list, piece_move: np.ndarray, nodes: Nodes) -> None:
        """Count the corrected commands that leave an axis range (the file's ``range``), per axis and end: the
        controller's soft limits would stop the program there. The program is not changed; the user decides. (A
        piece's first node is where the machine already is, so only the nodes a move goes to count.)"""
        if not self.ranges:
            return
        columns = [k for k, _, _ in self.ranges]
        lo = np.array([r[0] for _, _, r in self.ranges])
        hi = np.array([r[1] for _, _, r in self.ranges])
        q = nodes.q[:, columns]
        beyond = (q < lo - 1e-9) | (q > hi + 1e-9)
        if not beyond.any():
            return
        for p in range(len(nodes.offsets) - 1):
            targets = nodes.order[nodes.offsets[p] + 1:nodes.offsets[p + 1]]
            if not beyond[targets].any():
                continue
            line = moves[int(piece_move[p])].line
            for node in targets:
                for j in np.flatnonzero(beyond[node]).tolist():
                    value = float(q[node, j])
                    side = "above" if value > hi[j] else "below"
                    by = value - hi[j] if side == "above" else lo[j] - value
                    record = self.beyond.setdefault((j, side), [0, 0.0, line, line])
                    record[0] += 1
                    record[1] = max(record[1], by)
                    record[3] = line

    def range_warnings(self) -> tuple[str, ...]:
        """One line per axis and range end that corrected commands leave: how many, by how much at most (the
        axis's unit), the first and last source line."""
        machine = self.rewriter.machine
        out = []
        for (j, side), (count, by, first, last) in sorted(self.beyond.items()):
            k, name, (lo, hi) = self.ranges[j]
            unit = machine.units.length if machine.axes[k].is_linear else machine.units.angle
            end = f"{hi:g}" if side == "above" else f"{lo:g}"
            lines = f"line {first}" if first == last else f"lines {first} .. {last}"
            out.append(f"{self.path}:{first}: {count} corrected {name} command{'s' * (count > 1)} beyond the axis "
                       f"range {lo:g} .. {hi:g} ({side} {end} {unit} by up to {by:.4g} {unit}, {lines}): the "
                       "controller's soft limit may stop the program there")
        return tuple(out)

    def _write(self, block: list[Line], piece_move: np.ndarray, nodes: Nodes, arcs: dict[int, ArcRun],
               covered: set[int]) -> list[str]:
        out: list[str] = []
        emit = out.append
        self.writer.follow(block[0])  # its frame (the only one of the block) before the block's commands are rounded
        inches = {line.inch for line in block if line.move is not None}
        ticks = {inch: self.writer.ticks(nodes.q, np.full(len(nodes.q), inch)).tolist() for inch in inches}
        q = nodes.q.tolist()
        n_moves = sum(line.move is not None for line in block)
        bounds = np.searchsorted(piece_move, np.arange(n_moves + 1)).tolist()
        index = 0
        order, offsets = nodes.order, nodes.offsets
        axis_words = self.writer.axis_words
        for line in block:
            self.writer.follow(line)
            move = line.move
            if move is None:
                emit(line.text)
                continue
            if self.note is not None:
                emit(self.note)
                self.note = None
            if move.code is not None or move.silent:
                for text in self._single(move, nodes, bounds[index], bounds[index + 1] - 1, ticks[line.inch], q):
                    emit(text)
                index += 1
                continue
            code = "G0" if move.rapid else "G1"
            tokens = move.tokens
            stops = [tk for tk in tokens if tk.letter == "M" and tk.value in STOP_M] if tokens else None
            if stops:  # the controller stops after the line's motion: after the last segment
                tokens = [tk for tk in tokens if tk not in stops]
            t = ticks[line.inch]
            first = True
            programmed = move.programmed
            last = bounds[index + 1] - 1
            for p in range(bounds[index], last + 1):
                if p in covered and move.offsets_incremental:
                    continue  # written by the arcs of the run it belongs to
                piece_nodes = order[offsets[p]:offsets[p + 1]]
                if p in arcs and move.offsets_incremental:
                    piece_nodes = piece_nodes[:1]  # where it starts; then its arcs
                    run = arcs[p]
                final = len(piece_nodes) - 1 if p == last else -1
                for k, node in enumerate(piece_nodes):
                    # a piece's first node repeats where the machine is: it moves only if the approach directions
                    # changed (backlash take-up), or to the corrected start; a rapid from an unknown start has none
                    if k == 0 and not move.from_known:
                        continue
                    words = axis_words(t[node], q[node], programmed if k == final else _NONE)
                    if not words:
                        continue
                    if first:
                        emit(self._fits(first_line(tokens, code, words, move.line, self.tag), move))
                        first = False
                    else:
                        emit(f"{move.code_prefix}{code} {' '.join(words)} ({self.tag} {move.line})")
                    self.segments += 1
                if p in arcs and move.offsets_incremental:
                    for text in self._arcs(run, line.inch, programmed if run.last_piece == last else frozenset()):
                        # (the line's own plane word, if it has one, stays: a second one would be refused)
                        planed = any(tk.letter == "G" and round(tk.value, 1) in (17.0, 18.0, 19.0) for tk in tokens)
                        emit(self._fits(first_line(tokens, text[0].split()[-1] if planed else text[0], text[1],
                                                   move.line, self.tag), move) if first
                             else f"{text[0]} {' '.join(text[1])} ({self.tag} {move.line})")
                        first = False
                        self.segments += 1
            if first:  # nothing to move (corrected target equals the current output): keep the line's other words
                emit(self._fits(first_line(tokens, code, [], move.line, self.tag), move))
            if stops:
                emit(" ".join([*(tk.text for tk in stops), f"({self.tag} {move.line})"]))
            index += 1
        return out

    def _single(self, move, nodes: Nodes, first: int, last: int, ticks: list, q: list) -> list[str]:
        """The one line of a move that cannot be split (a probe, a synchronised move), its K kept where the
        corrected move's length is within tol of the programmed (else K scaled by their ratio: the lead of the
        thread stays the program's); nothing for a move the controller makes itself (it is followed, and every
        axis is written on the next line)."""
        order = [node for p in range(first, last + 1) for node in nodes.order[nodes.offsets[p]:nodes.offsets[p + 1]]]
        order = [node for k, node in enumerate(order) if k == 0 or node != order[k - 1]]
        what = ("the way back of a rigid tap (the controller's own move)" if move.silent
                else f"a {move.code} move (one move: it cannot be split)")
        if len(order) > 2:
            raise gcode_error(self.path, move.line, 1, f"{what} needs {len(order) - 1} straight pieces to stay within "
                                                       f"--tol {self.rewriter.tol_um:g} um of the compensated path: "
                                                       "a shorter move, or a larger --tol")
        end = order[-1]
        if move.silent:
            self.writer.axis_words(ticks[end], q[end])
            self.writer.forget()
            return []
        words = self.writer.axis_words(ticks[end], q[end], move.programmed)
        if move.pitch is not None:
            units = self.interpreter.units
            linear = [k for k in range(len(units.axes)) if units.linear[k]]
            nominal = float(np.linalg.norm(np.subtract(move.end, move.start)[linear]))
            corrected = float(np.linalg.norm(np.subtract(q[end], q[order[0]])[linear]))
            pitch = move.pitch
            if abs(corrected - nominal) / units.length_per_mm * 1000.0 > self.rewriter.tol_um and nominal > 0:
                pitch *= corrected / nominal
            words.append(f"K{pitch / units.length_per_mm:.9f}".rstrip("0").rstrip("."))
        self.segments += 1
        return [self._fits(first_line([], move.code, words, move.line, self.tag), move)]

    def _arcs(self, run: ArcRun, inch: bool, programmed: frozenset[int]):
        """(code, words) of each arc of a piece: its end's axis words and its centre offsets from where it starts."""
        writer = self.writer
        units = self.interpreter.units
        names = (units.axes[run.i1], units.axes[run.i2])
        plane = {("X", "Y"): "G17", ("Z", "X"): "G18", ("Y", "Z"): "G19"}[names]
        code = f"{plane} {'G2' if run.clockwise else 'G3'}"
        letters = {"X": "I", "Y": "J", "Z": "K"}
        ends = writer.ticks(run.ends, np.full(len(run.ends), inch)).tolist()
        centre_q = run.ends.copy()
        centre_q[:, run.i1], centre_q[:, run.i2] = run.centres[:, 0], run.centres[:, 1]
        centres = writer.ticks(centre_q, np.full(len(run.ends), inch)).tolist()
        decimals = writer.decimals[inch]
        for j in range(len(run.ends)):
            before = (writer.emitted[run.i1], writer.emitted[run.i2])
            words = writer.axis_words(ends[j], run.ends[j].tolist(), programmed if j == len(run.ends) - 1
                                      else frozenset())
            offsets = [f"{letters[names[0]]}{fixed(centres[j][run.i1] - before[0], decimals[run.i1])}",
                       f"{letters[names[1]]}{fixed(centres[j][run.i2] - before[1], decimals[run.i2])}"]
            yield code, words + offsets

    def _fits(self, text: str, move) -> str:
        """``text``, refused when longer than the controller reads."""
        if len(text) > LINE_LIMIT:
            raise gcode_error(self.path, move.line, 1, f"the rewritten line would be {len(text)} characters, over "
                                                       f"LinuxCNC's limit of {LINE_LIMIT}: split the line (its "
                                                       "comments or other words on a line of their own)")
        return text
