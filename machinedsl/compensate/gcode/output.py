"""Writing the rewritten lines: axis words of corrected nodes, the move's own line with its other words kept.

Positions are written rounded to 1e-6 mm / 1e-7 in / 1e-6 deg ("ticks"). The writer remembers the last written
position per axis (unknown until written, or given by --start or a G28 reference position), so an axis is
written where it changes or is unknown — and always where the input line programs it, on the line that reaches
the move's end. In G91 the increments are differences of the rounded absolute outputs (nothing accumulates).
A unit change (G20/G21) re-expresses the written position.
"""

from __future__ import annotations

import math

import numpy as np

from machinedsl.compensate.gcode.interpret import MOTION, Line
from machinedsl.compensate.gcode.tokens import Token
from machinedsl.compensate.gcode.units import GCODE_AXES, ProgramUnits


class Writer:
    """The output side of one rewrite: the last written position and the units and distance mode in force."""

    def __init__(self, units: ProgramUnits, start: list[float]):
        self.units = units
        n = len(units.axes)
        # last written position per axis in ticks of the current units (None: unknown), and in file units
        self.emitted: list[int | None] = [None] * n
        self.emitted_file = [math.nan] * n
        self.inch = False
        self.incremental = False
        self.order = sorted(range(n), key=lambda k: GCODE_AXES.index(units.axes[k]))
        self.decimals = {inch: [units.decimals(k, inch) for k in range(n)] for inch in (False, True)}
        self._per_tick = {inch: np.array([units.per_program_unit(k, inch) for k in range(n)]) for inch in (False, True)}
        self._scale = {inch: np.array([float(10 ** d) for d in self.decimals[inch]]) for inch in (False, True)}
        self.frame = np.zeros(n)  # the written coordinates' origin in the machine's (file units)
        self._frame = [0.0] * n
        self._reset(enumerate(start))

    def _tick(self, k: int, value: float) -> int | None:
        if math.isnan(value):
            return None
        return int(round(self.units.to_program(k, value - self._frame[k], self.inch) * 10 ** self.decimals[self.inch][k]))

    def _reset(self, positions) -> None:
        """The machine is at these (axis index, file value) positions, nan where unknown (--start, G28)."""
        for k, value in positions:
            self.emitted_file[k] = value
            self.emitted[k] = self._tick(k, value)

    def ticks(self, q: np.ndarray, inch: np.ndarray) -> np.ndarray:
        """Rounded program values (N, n_axes) of file-unit commands ``q``, per row in G20 where ``inch``."""
        inch = np.asarray(inch, dtype=bool)[:, None]
        per = np.where(inch, self._per_tick[True], self._per_tick[False])
        scale = np.where(inch, self._scale[True], self._scale[False])
        return np.rint(((q - self.frame) / per) * scale).astype(np.int64)

    def follow(self, line: Line) -> None:
        """Take the line's units and distance mode (a unit change re-expresses the written position)."""
        if line.frame is not None:
            self.frame = np.array(line.frame, dtype=float)
            self._frame = [float(v) for v in line.frame]
            self.emitted = [self._tick(k, v) for k, v in enumerate(self.emitted_file)]
        if line.inch != self.inch:
            self.inch = line.inch
            self.emitted = [self._tick(k, v) for k, v in enumerate(self.emitted_file)]
        self.incremental = line.incremental
        self._reset(line.homed)

    def forget(self) -> None:
        """The controller's position is not the last written one (it made a move of its own): every axis is
        written on the next line (absolute coordinates only)."""
        self.emitted = [None] * len(self.emitted)

    def axis_words(self, ticks: list[int], q: list[float], force: frozenset[int] = frozenset()) -> list[str]:
        """The words that take the machine from the written position to ``ticks`` (and remember it); the axes
        ``force`` are written even where they do not change."""
        words = []
        decimals = self.decimals[self.inch]
        emitted = self.emitted
        incremental = self.incremental
        axes = self.units.axes
        for k in self.order:
            t = ticks[k]
            before = emitted[k]
            if t == before and k not in force:
                continue
            if incremental:
                if before is None:
                    raise AssertionError("an increment from an unknown position")  # the interpreter refuses it first
                words.append(axes[k] + fixed(t - before, decimals[k]))
            else:
                words.append(axes[k] + fixed(t, decimals[k]))
            emitted[k] = t
            self.emitted_file[k] = q[k]
        return words


_AXIS_SET = frozenset(GCODE_AXES)


def first_line(tokens: list[Token], code: str, words: list[str], number: int, tag: str = "line") -> str:
    """The move's own line: its other words and comments verbatim, the motion code and the new axis words, and
    ``(<tag> <number>)``, the source line."""
    if all(t.letter in _AXIS_SET for t in tokens):  # axis words only (blanks are no tokens): the common line
        return " ".join([code, *words, f"({tag} {number})"])
    arc = any(t.kind == "word" and t.letter == "G" and round(t.value, 1) in (2.0, 3.0) for t in tokens)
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
    parts.append(f"({tag} {number})")
    if tail:
        parts.append(tail)
    return " ".join(parts)


_POWERS = [10**d for d in range(16)]
_WITH_FRACTION = ["%s%d." + f"%0{d}d" for d in range(16)]  # sign, whole units, the fraction's digits


def fixed(ticks: int, decimals: int) -> str:
    """An integer number of 10^-decimals units as a decimal string without float rounding (no trailing zeros)."""
    sign = ""
    if ticks < 0:
        ticks = -ticks
        sign = "-"
    whole, fraction = divmod(ticks, _POWERS[decimals])
    if fraction:
        return (_WITH_FRACTION[decimals] % (sign, whole, fraction)).rstrip("0")
    return f"{sign}{whole}"
