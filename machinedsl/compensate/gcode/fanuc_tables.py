"""The controller's tables a Fanuc/Haas program refers to, as CSV files: work offsets and reference positions
(``--parameters``), tool lengths (``--tool-table``). Formats in docs/compensation.md, "Fanuc and Haas programs".

Work offsets (machine coordinates of each work system's origin), a header ``register,X_mm,Y_mm,Z_mm`` (each of
the machine's axes, ``_mm``/``_in`` for linear, ``_deg`` for rotary axes), one row per register: ``G54`` … ``G59``,
``G54.1 P1`` … (Haas also ``G154 P1`` …, the same registers), ``EXT`` (Fanuc's external offset, added to every work
system; zero where the row is absent), ``G28`` (the reference position, machine coordinates; an empty cell: not
known), ``M6`` (where a tool change leaves each axis; an empty cell: that axis does not move), ``G73`` and ``G83``
(the pecking cycles' retract distance d in the Z cell: Fanuc's parameters 5114 and 5115, Haas's setting 22).

Tool lengths: a header ``H,length_mm[,wear_mm]`` (or ``_in``), one row per offset number; G43 H uses length + wear.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field

from machinedsl.compensate.gcode.units import ProgramUnits
from machinedsl.errors import MachineDSLError

_REGISTER = re.compile(r"^(G5[4-9]|G54\.1\s*P(\d+)|G154\s*P(\d+)|EXT|G28|M6|G73|G83)$", re.IGNORECASE)
#: rows that give a position or a distance, not a work system: an empty cell is allowed
_PARTIAL = ("G28", "M6", "G73", "G83")
_UNIT = {"mm": 1.0, "in": 25.4}


def register_name(text: str) -> str:
    """A register's canonical name: ``G54``, ``G54.1 P3`` (``G154 P3`` is the same register), ``EXT``, ``G28``,
    ``M6``."""
    m = _REGISTER.match(text.strip())
    if m is None:
        raise ValueError(text)
    if m.group(2) is not None:
        return f"G54.1 P{int(m.group(2))}"
    if m.group(3) is not None:
        return f"G54.1 P{int(m.group(3))}"
    return m.group(1).upper()


def _rows(text: str, path: str):
    """(line number, cells) of the CSV rows, comment lines (#) and blank lines skipped."""
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        yield number, [c.strip() for c in next(csv.reader(io.StringIO(line)))]


def _number(cell: str, path: str, number: int, what: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise MachineDSLError(f"{path}:{number}: {what} {cell!r} is not a finite number")
    return value


@dataclass(frozen=True)
class Offsets:
    """Work offsets and positions by register (machine axis order, file units; nan where a cell is empty)."""

    path: str
    registers: dict[str, tuple[float, ...]] = field(default_factory=dict)
    written: dict[str, str] = field(default_factory=dict)  # each register as the file writes it, for the output

    def get(self, name: str) -> tuple[float, ...] | None:
        return self.registers.get(name)


def read_offsets(text: str, path: str, units: ProgramUnits) -> Offsets:
    """The work-offset file: FILE:LINE errors for an unknown register, a missing axis column, an empty cell of a
    work system."""
    rows = iter(_rows(text, path))
    try:
        number, header = next(rows)
    except StopIteration:
        raise MachineDSLError(f"{path}: empty offset file: write a header register,X_mm,Y_mm,Z_mm and one row per "
                              "work system (G54,...)") from None
    if header[0].lower() != "register":
        raise MachineDSLError(f"{path}:{number}: the header starts with 'register' (then X_mm, Y_mm, ...)")
    columns: dict[int, tuple[int, float]] = {}  # csv column -> (machine axis, file units per written unit)
    for c, name in enumerate(header[1:], start=1):
        axis, _, unit = name.partition("_")
        axis = axis.upper()
        if axis not in units.axes:
            raise MachineDSLError(f"{path}:{number}: column {name!r}: the machine has no axis {axis} (its axes: "
                                  f"{', '.join(units.axes)})")
        k = units.axes.index(axis)
        if units.linear[k] and unit.lower() in _UNIT:
            columns[c] = (k, _UNIT[unit.lower()] * units.length_per_mm)
        elif not units.linear[k] and unit.lower() == "deg":
            columns[c] = (k, units.angle_per_deg)
        else:
            want = "_mm or _in" if units.linear[k] else "_deg"
            raise MachineDSLError(f"{path}:{number}: column {name!r}: write the unit, {axis}{want}")
    missing = [a for k, a in enumerate(units.axes) if k not in {v[0] for v in columns.values()}]
    if missing:
        raise MachineDSLError(f"{path}:{number}: no column for axis {', '.join(missing)} (every axis of the machine "
                              "has one)")
    out: dict[str, tuple[float, ...]] = {}
    written: dict[str, str] = {}
    for number, cells in rows:
        try:
            name = register_name(cells[0])
        except ValueError:
            raise MachineDSLError(f"{path}:{number}: register {cells[0]!r}: one of G54..G59, G54.1 P<n>, G154 P<n>, "
                                  "EXT, G28, M6, G73, G83") from None
        if name in out:
            raise MachineDSLError(f"{path}:{number}: register {name} is given twice")
        if len(cells) != len(header):
            raise MachineDSLError(f"{path}:{number}: {len(cells)} cells, the header has {len(header)}")
        values = [math.nan] * len(units.axes)
        for c, (k, per) in columns.items():
            if cells[c] == "":
                if name not in _PARTIAL:
                    raise MachineDSLError(f"{path}:{number}: {name} has no {header[c]} (a work offset gives every "
                                          "axis)")
                continue
            values[k] = _number(cells[c], path, number, header[c]) * per
        out[name] = tuple(values)
        written[name] = " ".join(f"{header[c].partition('_')[0].upper()}{cells[c]}" for c in columns if cells[c])
    return Offsets(path, out, written)


@dataclass(frozen=True)
class ToolLengths:
    """Tool length offsets by H number (file length units: length + wear) and as the file writes them."""

    path: str
    lengths: dict[int, float] = field(default_factory=dict)
    written: dict[int, str] = field(default_factory=dict)


def read_tool_lengths(text: str, path: str, units: ProgramUnits) -> ToolLengths:
    """The tool-length file ``H,length_mm[,wear_mm]``: FILE:LINE errors for what is not a row of it."""
    rows = iter(_rows(text, path))
    try:
        number, header = next(rows)
    except StopIteration:
        raise MachineDSLError(f"{path}: empty tool-length file: write a header H,length_mm[,wear_mm] and one row "
                              "per H number") from None
    names = [h.lower() for h in header]
    if (len(names) not in (2, 3) or names[0] != "h" or not re.fullmatch(r"length_(mm|in)", names[1])
            or (len(names) == 3 and not re.fullmatch(r"wear_(mm|in)", names[2]))):
        raise MachineDSLError(f"{path}:{number}: the header is H,length_mm[,wear_mm] (or _in)")
    per = [_UNIT[n.rpartition("_")[2]] * units.length_per_mm for n in names[1:]]
    lengths: dict[int, float] = {}
    written: dict[int, str] = {}
    for number, cells in rows:
        if len(cells) != len(names):
            raise MachineDSLError(f"{path}:{number}: {len(cells)} cells, the header has {len(names)}")
        if not cells[0].isdigit():
            raise MachineDSLError(f"{path}:{number}: H {cells[0]!r} is not a whole number")
        h = int(cells[0])
        if h in lengths:
            raise MachineDSLError(f"{path}:{number}: H{h} is given twice")
        parts = [_number(c, path, number, n) for c, n in zip(cells[1:], header[1:])]
        lengths[h] = sum(v * f for v, f in zip(parts, per))
        written[h] = " + ".join(cells[1:]) + f" {names[1].rpartition('_')[2]}"
    return ToolLengths(path, lengths, written)
