"""The programmed path of each move in axis space: straight lines, arcs (helical where the normal axis moves).

A move is a path q₀(s), s ∈ [0, 1], in the machine file's units. ``Arc`` holds the in-plane geometry of a G2/G3
move; ``Paths`` evaluates a block of moves at once; ``pieces`` splits moves where an axis reverses (arcs at their
quadrant points) and fixes each piece's approach directions (for backlash terms).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from machinedsl.compensate.gcode.tokens import Token

#: per plane: the two in-plane axes, the normal axis and the centre-offset letters of the in-plane axes
PLANES = {17.0: ("X", "Y", "Z", "I", "J"), 18.0: ("Z", "X", "Y", "K", "I"), 19.0: ("Y", "Z", "X", "J", "K")}


@dataclass(frozen=True)
class Arc:
    """In-plane geometry of an arc: axis indices ``i1``, ``i2`` of the plane, centre (``c1``, ``c2``), radius at the
    start ``r0`` and end ``r1`` (file length unit, interpolated linearly in between), start angle ``theta0`` and
    signed ``sweep`` (rad, negative clockwise)."""

    i1: int
    i2: int
    c1: float
    c2: float
    r0: float
    r1: float
    theta0: float
    sweep: float

    def quadrant_cuts(self) -> list[float]:
        """Parameters s ∈ (0, 1) where the arc crosses a quadrant point (an in-plane axis reverses)."""
        t0, sweep = self.theta0, self.sweep
        k0 = math.floor(min(t0, t0 + sweep) / (math.pi / 2)) - 1
        k1 = math.ceil(max(t0, t0 + sweep) / (math.pi / 2)) + 1
        cuts = []
        for k in range(k0, k1 + 1):
            s = (k * math.pi / 2 - t0) / sweep
            if 1e-9 < s < 1 - 1e-9:
                cuts.append(s)
        return cuts


@dataclass(frozen=True)
class ArcWords:
    """What an arc line says, in the file's length unit: centre offsets (``None`` where not given) or ``r``
    (``r_written``: R as written), ``turns`` (P), clockwise or not, offsets incremental (G91.1) or not."""

    offset1: float | None
    offset2: float | None
    r: float | None
    r_written: float
    turns: int
    clockwise: bool
    incremental: bool


def make_arc(words: ArcWords, i1: int, i2: int, start: list[float], end: list[float],
             fail: Callable[[str, str], Exception], length_per_mm: float) -> Arc:
    """The arc from ``start`` to ``end`` (file units) in the plane of axes ``i1``, ``i2``.

    An inconsistent arc raises ``fail(at, message)``, ``at`` naming the word to point at (``"R"`` or ``"axis"``)."""
    s1, s2, e1, e2 = start[i1], start[i2], end[i1], end[i2]
    if words.r is not None:
        r = words.r
        chord = math.hypot(e1 - s1, e2 - s2)
        if chord < 1e-12:
            raise fail("R", "an R-format arc needs an end point different from the start")
        if abs(r) < chord / 2 - 1e-9 * max(1.0, abs(r)):
            raise fail("R", f"radius {words.r_written:g} is too small for the chord")
        h = math.sqrt(max(r * r - chord * chord / 4, 0.0))
        m1, m2 = (s1 + e1) / 2, (s2 + e2) / 2
        u1, u2 = (e1 - s1) / chord, (e2 - s2) / chord
        # the centre on the right of the chord for a clockwise arc shorter than half a turn
        side = -1.0 if words.clockwise else 1.0
        if r < 0:
            side = -side
        c1, c2 = m1 - side * h * u2, m2 + side * h * u1
    else:
        off1 = words.offset1 if words.offset1 is not None else 0.0
        off2 = words.offset2 if words.offset2 is not None else 0.0
        if words.incremental:
            c1, c2 = s1 + off1, s2 + off2
        else:
            c1 = off1 if words.offset1 is not None else s1
            c2 = off2 if words.offset2 is not None else s2
    r0 = math.hypot(s1 - c1, s2 - c2)
    r1 = math.hypot(e1 - c1, e2 - c2)
    if r0 < 1e-9:
        raise fail("axis", "arc radius is zero")
    if abs(r0 - r1) > max(0.002 * length_per_mm, 0.001 * r0):
        raise fail("axis", f"radius to the end of the arc differs from the radius to the start "
                         f"by {abs(r0 - r1) / length_per_mm:g} mm")
    t0 = math.atan2(s2 - c2, s1 - c1)
    t1 = math.atan2(e2 - c2, e1 - c1)
    sweep = (t0 - t1) if words.clockwise else (t1 - t0)
    sweep = sweep % (2 * math.pi)
    if sweep < 1e-12:
        sweep = 2 * math.pi
    sweep += 2 * math.pi * (words.turns - 1)
    return Arc(i1, i2, c1, c2, r0, r1, t0, -sweep if words.clockwise else sweep)


@dataclass
class Move:
    """One programmed move: its source line and tokens, rapid or not, start and end (file units), arc or None.

    ``from_known``: False for a rapid from a start the program has not given (then ``start`` is ``end``: only the
    end is compensated, and every axis is written). ``code``: the motion word of a move written as one straight
    move or not at all (``G38.2``..``G38.5`` probing, ``G33`` and ``G33.1`` spindle-synchronised), ``pitch`` its K
    (file length unit per revolution); ``silent``: a move the controller makes by itself (a rigid tap's way back),
    followed, not written."""

    line: int
    tokens: list[Token]
    rapid: bool
    start: list[float]
    end: list[float]
    arc: Arc | None = None
    from_known: bool = True
    programmed: frozenset[int] = frozenset()  # indices of the axes the line programs
    offsets_incremental: bool = True  # arc centre offsets I J K incremental (G91.1) where the move is written
    code: str | None = None
    pitch: float | None = None
    silent: bool = False
    #: written before the motion code of each of the move's further lines (``G53 ``: a non-modal code that holds for
    #: one line, where the move is split)
    code_prefix: str = ""


class Paths:
    """The programmed paths of a block of moves, evaluated together."""

    def __init__(self, moves: list[Move], n_axes: int):
        self.start = np.array([m.start for m in moves], dtype=float).reshape(len(moves), n_axes)
        self.end = np.array([m.end for m in moves], dtype=float).reshape(len(moves), n_axes)
        self.arcs = [(k, m.arc) for k, m in enumerate(moves) if m.arc is not None]
        self.is_arc = np.zeros(len(moves), dtype=bool)
        # per move: i1, i2, c1, c2, r0, r1, theta0, sweep (zeros for straight moves)
        self.arc = np.zeros((len(moves), 8))
        for k, arc in self.arcs:
            self.is_arc[k] = True
            self.arc[k] = (arc.i1, arc.i2, arc.c1, arc.c2, arc.r0, arc.r1, arc.theta0, arc.sweep)

    def at(self, move: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Intended commands (N, n_axes) of moves ``move`` (indices into the block) at parameters ``s`` ∈ [0, 1]."""
        start = self.start[move]
        q = start + s[:, None] * (self.end[move] - start)
        rows = np.flatnonzero(self.is_arc[move])
        if len(rows):
            a = self.arc[move[rows]]
            sr = s[rows]
            th = a[:, 6] + a[:, 7] * sr
            r = a[:, 4] + (a[:, 5] - a[:, 4]) * sr
            q[rows, a[:, 0].astype(int)] = a[:, 2] + r * np.cos(th)
            q[rows, a[:, 1].astype(int)] = a[:, 3] + r * np.sin(th)
        return q


@dataclass(frozen=True)
class Pieces:
    """Parts of the moves of a block with constant approach directions: arrays over the pieces P.

    ``move`` (index into the block), parameters ``s0``..``s1`` of the move, ``directions`` (P, n_axes) ±1."""

    move: np.ndarray
    s0: np.ndarray
    s1: np.ndarray
    directions: np.ndarray


def pieces(paths: Paths, n_moves: int, directions: np.ndarray) -> Pieces:
    """Split every move of the block where an axis reverses; ``directions`` are those before the block.

    Each piece's approach direction per axis is the sign of its travel, or the previous piece's where it
    does not move."""
    cuts = {k: sorted({0.0, 1.0, *arc.quadrant_cuts()}) for k, arc in paths.arcs}
    move, s0, s1 = [], [], []
    for k in range(n_moves):
        c = cuts.get(k)
        if c is None:
            move.append(k)
            s0.append(0.0)
            s1.append(1.0)
        else:
            move.extend([k] * (len(c) - 1))
            s0.extend(c[:-1])
            s1.extend(c[1:])
    move_a, a, b = np.array(move, dtype=int), np.array(s0), np.array(s1)
    both = np.concatenate([move_a, move_a])
    q = paths.at(both, np.concatenate([a + 1e-4 * (b - a), b - 1e-4 * (b - a)]))
    delta = q[len(a):] - q[:len(a)]
    moving = np.abs(delta) > 1e-12
    # forward fill: each piece takes the sign of the last piece (itself included) where the axis moved
    rows = np.where(moving, np.arange(len(a))[:, None], -1)
    last = np.maximum.accumulate(rows, axis=0)
    signs = np.sign(delta)[np.maximum(last, 0), np.arange(delta.shape[1])[None, :]]
    dirs = np.where(last >= 0, signs, np.asarray(directions, dtype=float)[None, :])
    return Pieces(move_a, a, b, dirs)
