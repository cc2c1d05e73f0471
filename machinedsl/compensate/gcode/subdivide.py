"""Corrected nodes along the programmed path, halving each segment until the compensated path is within tol.

The rewritten program visits corrected commands q_c(s) = correct(q₀(s)) at nodes along each piece of a move,
joined by straight moves. Arcs start with chords of sagitta ≤ tol/4; a segment is halved until the exact model,
moved along the straight segment between corrected nodes, stays within ``0.6 · tol`` µm of the intended path at
the quarter points (the rest of ``tol`` is left for what lies between those samples and for the output
resolution). A block of moves is handled at once, as arrays.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from machinedsl.compensate.gcode.geometry import Paths, Pieces
from machinedsl.compensate.gcode.units import ProgramUnits
from machinedsl.compensate.points import PoseSolver, correct
from machinedsl.model import Machine

#: the most straight moves one programmed move may become
MAX_SEGMENTS_PER_MOVE = 200_000
_QUARTERS = (0.25, 0.5, 0.75)


class MoveError(Exception):
    """A move of the block (index ``move``) that cannot be compensated, and why."""

    def __init__(self, move: int, message: str):
        super().__init__(message)
        self.move = move
        self.message = message


@dataclass(frozen=True)
class Nodes:
    """Corrected nodes of a block: commands ``q`` (N, n_axes) in file units; the node indices of every piece in
    path order, one after the other (``order``), piece p's being ``order[offsets[p]:offsets[p + 1]]``; the largest
    correction of a linear axis (file length unit)."""

    q: np.ndarray
    order: list[int]
    offsets: list[int]
    largest: float


class NodeModel:
    """Corrected commands and path deviation of one machine at given error values (file units, µm)."""

    def __init__(self, machine: Machine, values: Mapping[str, float], model: str, mode: str,
                 held: Mapping[str, float] | None = None):
        self.machine = machine
        self.values = dict(values)
        self.mode = mode
        self.held = dict(held or {})  # inputs the program runs at (sensors' values), the same at every command
        self.solver = PoseSolver(machine, self.values, model)
        self.axes = list(machine.axis_names)
        self.direction = [(k, f"dir_{a}") for k, a in enumerate(self.axes) if a in machine.direction_axes]
        self.linear = [k for k, j in enumerate(machine.axes) if j.is_linear]

    def inputs(self, q: np.ndarray, directions: np.ndarray) -> dict[str, np.ndarray]:
        """Model inputs of commands ``q`` (N, n_axes) approached in ``directions`` (N, n_axes)."""
        inputs = {a: q[:, k] for k, a in enumerate(self.axes)}
        for k, name in self.direction:
            inputs[name] = directions[:, k]
        for name, value in self.held.items():
            inputs[name] = np.full(len(q), value)
        return inputs

    def correct(self, q0: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Corrected commands (N, n_axes) of intended commands ``q0``; rows that did not converge are non-finite."""
        result = correct(self.machine, self.inputs(q0, directions), self.values, mode=self.mode, solver=self.solver,
                         report=False)
        return np.stack([result.commands[a] for a in self.axes], axis=-1)

    def deviation_um(self, q: np.ndarray, intended: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Distance (µm) between the actual tool position at commands ``q`` and the nominal one at ``intended``."""
        actual = self.solver.actual(self.inputs(q, directions))[..., :3, 3]
        nominal = self.solver.nominal(self.inputs(intended, directions))[..., :3, 3]
        return np.linalg.norm(actual - nominal, axis=-1) * self.solver.to_um


def initial_counts(paths: Paths, pcs: Pieces, tol_um: float, units: ProgramUnits) -> np.ndarray:
    """Initial number of segments per piece: 1 for straight moves, chords of sagitta ≤ tol/4 on arcs."""
    n0 = np.ones(len(pcs.move), dtype=int)
    arc_rows = np.flatnonzero(paths.is_arc[pcs.move])
    for p in arc_rows.tolist():
        a = paths.arc[pcs.move[p]]
        r = max(a[4], a[5]) / units.length_per_mm * 1000.0  # µm
        angle = abs(a[7]) * (pcs.s1[p] - pcs.s0[p])
        step = 2.0 * math.sqrt(max(2.0 * 0.25 * tol_um / r, 1e-18))
        n0[p] = max(1, math.ceil(angle / step))
    return n0


@dataclass(frozen=True)
class _Segments:
    """Straight segments between nodes: piece ``p``, path parameters ``a``..``b``, node indices ``ia``..``ib``."""

    p: np.ndarray
    a: np.ndarray
    b: np.ndarray
    ia: np.ndarray
    ib: np.ndarray


def subdivide(paths: Paths, pcs: Pieces, model: NodeModel, tol_um: float, units: ProgramUnits,
              previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> Nodes:
    """The corrected nodes of every piece of a block (see module docstring).

    ``previous`` is (intended, directions, corrected) of the last node before the block: a piece that starts
    where the one before it ended, in the same directions, shares that node. Raises ``MoveError``."""
    n0 = initial_counts(paths, pcs, tol_um, units)
    q, segments, largest = _first_nodes(paths, pcs, model, n0, previous)
    return _halved(paths, pcs, model, tol_um, q, segments, largest, len(n0))


def _first_nodes(paths: Paths, pcs: Pieces, model: NodeModel, n0: np.ndarray,
                 previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> tuple[np.ndarray, _Segments, float]:
    """The corrected nodes at ``n0`` even steps of every piece (a piece's first node shared with the end of the
    one before where they meet in the same directions), their segments and the largest linear correction."""
    piece = np.repeat(np.arange(len(n0)), n0 + 1)
    first = np.concatenate([[0], np.cumsum(n0 + 1)[:-1]])
    k = np.arange(len(piece)) - first[piece]
    s = pcs.s0[piece] + k * ((pcs.s1 - pcs.s0) / n0)[piece]
    s[first + n0] = pcs.s1
    dirs = pcs.directions[piece]
    q0 = paths.at(pcs.move[piece], s)
    # nodes shared with the end of the piece before
    index = np.arange(len(piece))
    prev_end = first - 1
    shared = np.zeros(len(n0), dtype=bool)
    shared[1:] = (np.all(q0[first[1:]] == q0[prev_end[1:]], axis=1)
                  & np.all(pcs.directions[1:] == pcs.directions[:-1], axis=1))
    q = np.full_like(q0, np.nan)
    if previous is not None and len(n0):
        same = np.array_equal(q0[0], previous[0]) and np.array_equal(pcs.directions[0], previous[1])
        if same:
            q[0] = previous[2]
    index[first[shared]] = prev_end[shared]
    own = np.flatnonzero((index == np.arange(len(piece))) & np.isnan(q[:, 0]))
    q[own] = _corrected(model, q0[own], dirs[own], pcs.move[piece[own]])
    q[first[shared]] = q[prev_end[shared]]
    last = np.ones(len(piece), dtype=bool)
    last[first + n0] = False
    segments = _Segments(piece[last], s[last], s[np.flatnonzero(last) + 1], index[last],
                         index[np.flatnonzero(last) + 1])
    return q, segments, _largest(q[own], q0[own], model.linear)


def _halved(paths: Paths, pcs: Pieces, model: NodeModel, tol_um: float, nodes_q: np.ndarray, seg: _Segments,
            largest: float, n_pieces: int) -> Nodes:
    """Segments halved, with a corrected node in the middle, until each is within ``0.6 · tol_um`` of the path."""
    done: list[tuple[np.ndarray, ...]] = []
    done_count = np.zeros(len(paths.start), dtype=int)
    seg_p, seg_a, seg_b, seg_ia, seg_ib = seg.p, seg.a, seg.b, seg.ia, seg.ib
    while len(seg_p):
        moves = pcs.move[seg_p]
        counts = done_count + np.bincount(moves, minlength=len(done_count))
        if counts.max() > MAX_SEGMENTS_PER_MOVE:
            raise MoveError(int(np.argmax(counts)), f"this move would need more than {MAX_SEGMENTS_PER_MOVE} "
                                                    f"segments for --tol {tol_um:g} um")
        worst = _worst(paths, model, nodes_q[seg_ia], nodes_q[seg_ib], seg_a, seg_b, moves, pcs.directions[seg_p])
        bad = worst > 0.6 * tol_um
        too_short = (seg_b - seg_a) < 1e-9
        if np.any(bad & too_short):
            raise MoveError(int(moves[bad & too_short][0]), f"cannot meet --tol {tol_um:g} um along this move (the "
                                                             "model changes too fast, or jumps)")
        good = ~bad
        done.append((seg_p[good], seg_a[good], seg_ia[good], seg_ib[good]))
        done_count += np.bincount(moves[good], minlength=len(done_count))
        mid = (seg_a[bad] + seg_b[bad]) / 2
        mid_q0 = paths.at(moves[bad], mid)
        mid_q = _corrected(model, mid_q0, pcs.directions[seg_p[bad]], moves[bad])
        largest = max(largest, _largest(mid_q, mid_q0, model.linear))
        im = len(nodes_q) + np.arange(len(mid))
        nodes_q = np.concatenate([nodes_q, mid_q])
        seg_p = np.concatenate([seg_p[bad], seg_p[bad]])
        seg_a, seg_b = np.concatenate([seg_a[bad], mid]), np.concatenate([mid, seg_b[bad]])
        seg_ia, seg_ib = np.concatenate([seg_ia[bad], im]), np.concatenate([im, seg_ib[bad]])
    return Nodes(nodes_q, *_per_piece(done, n_pieces), largest)


def _corrected(model: NodeModel, q0: np.ndarray, dirs: np.ndarray, moves: np.ndarray) -> np.ndarray:
    if not len(q0):
        return q0.copy()
    q = model.correct(q0, dirs)
    finite = np.all(np.isfinite(q), axis=-1)
    if not finite.all():
        raise MoveError(int(moves[~finite][0]), "the correction did not converge here (the model gives non-finite "
                                                "values)")
    return q


def _largest(q: np.ndarray, q0: np.ndarray, linear: list[int]) -> float:
    if not linear or not len(q):
        return 0.0
    return float(np.max(np.abs(q - q0)[:, linear]))


def _worst(paths: Paths, model: NodeModel, qa: np.ndarray, qb: np.ndarray, a: np.ndarray, b: np.ndarray,
           moves: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Per segment: the largest deviation (µm) at the quarter points of the straight move between its nodes."""
    q_lin = np.concatenate([qa + u * (qb - qa) for u in _QUARTERS])
    s = np.concatenate([a + u * (b - a) for u in _QUARTERS])
    intended = paths.at(np.tile(moves, len(_QUARTERS)), s)
    deviation = model.deviation_um(q_lin, intended, np.tile(dirs, (len(_QUARTERS), 1)))
    return deviation.reshape(len(_QUARTERS), len(a)).max(axis=0)


def _per_piece(done: list[tuple[np.ndarray, ...]], n_pieces: int) -> tuple[list[int], list[int]]:
    """Node indices of every piece in path order, from its accepted segments, and where each piece starts."""
    p, a, ia, ib = (np.concatenate([d[i] for d in done]) for i in range(4))
    order = np.lexsort((a, p))
    p, ia, ib = p[order], ia[order], ib[order]
    ends = np.cumsum(np.bincount(p, minlength=n_pieces))
    # each piece: the start nodes of its segments, then the end node of its last segment
    flat = np.insert(ia, ends, ib[ends - 1])
    offsets = np.concatenate([[0], ends + np.arange(1, n_pieces + 1)])
    return flat.tolist(), offsets.tolist()
