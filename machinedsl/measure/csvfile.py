"""Reading and validating a measurement CSV (DESIGN.md §4) against a machine.

Every problem is a one-line :class:`MachineDSLError` naming the file, the data row (and its line in
the file) and the column; nothing is dropped silently. Positions outside an axis range are kept
and reported as warnings naming the rows.

Units: axis positions are converted to the machine file's length/angle units; ``ex..ez`` and ``e``
to µm and ``ea..ec`` to µrad, from the ``# units:`` line when there is one (defaults: the machine's
length and angle units, error µm, tilt µrad).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.io import read_bytes
from machinedsl.model import Machine
from machinedsl.model.units import FACTORS, Units

#: the measured-deviation columns, in the order of the 6-vector error (µm, µm, µm, µrad, µrad, µrad)
MEASURED = ("ex", "ey", "ez", "ea", "eb", "ec")
DIRECTIONAL = ("ux", "uy", "uz", "e")
#: cells larger than this (in magnitude) are refused: no machine moves a kilometre or errs by one
HUGE = 1e9


@dataclass(frozen=True)
class Measurements:
    """The rows of a measurement file, as arrays (one entry per data row).

    ``inputs``: axis positions (machine units), ``dir_<AXIS>`` (±1), ``t`` (s) and param columns.
    ``values``: (n, 6) measured ex..ec in µm / µrad, NaN where not measured.
    ``u``, ``e``: (n, 3) unit vectors and (n,) readings along them in µm (NaN where a row has none).
    ``line``, ``run``: ids as text ("" where the file has no such column).
    ``file_lines``: the line in the file of each row (for messages).
    """

    path: str
    inputs: dict[str, np.ndarray]
    values: np.ndarray
    u: np.ndarray
    e: np.ndarray
    line: np.ndarray
    run: np.ndarray
    file_lines: np.ndarray
    registered: bool = False
    units: Units = field(default_factory=Units)
    columns: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()

    @property
    def n_rows(self) -> int:
        return len(self.file_lines)

    @property
    def has_lines(self) -> bool:
        return "line" in self.columns

    @property
    def has_time(self) -> bool:
        return "t" in self.columns

    @property
    def n_values(self) -> int:
        """How many measured numbers the file holds (each ex..ec cell and each e cell)."""
        return int(np.isfinite(self.values).sum() + np.isfinite(self.e).sum())

    def machine_inputs(self) -> dict[str, np.ndarray]:
        return dict(self.inputs)


def read_measurements(path: str | Path, machine: Machine) -> Measurements:
    """Read and validate the measurement file at ``path`` for ``machine`` (MachineDSLError on bad input)."""
    return parse_measurements(read_bytes(path, "measurement file"), machine, str(path))


def _decode(data: bytes, name: str) -> str:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data[: err.start].count(b"\n") + 1
        column = err.start - (data.rfind(b"\n", 0, err.start) + 1) + 1
        raise MachineDSLError(f"{name}: line {line}, column {column}: the file is not UTF-8 text — save it as UTF-8 "
                              "(or plain ASCII) CSV") from None
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise MachineDSLError(f"{name}: line {line}: the file holds a NUL byte — a measurement file is text")
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _parse_units(text: str, name: str, line: int) -> Units:
    given: dict[str, str] = {}
    for part in text.split(","):
        words = part.split()
        if not words:
            continue
        if len(words) != 2 or words[0] not in FACTORS or words[1] not in FACTORS[words[0]]:
            allowed = "; ".join(f"{q} {'|'.join(u)}" for q, u in FACTORS.items())
            raise MachineDSLError(f"{name}: line {line}: cannot read units {part.strip()!r} — write e.g. "
                                  f"'# units: length mm, angle deg, error um, tilt urad' ({allowed})")
        given[words[0]] = words[1]
    return Units(**given)


@dataclass
class _Header:
    units: Units | None = None
    registered: bool = False


def _comment(line_text: str, header: _Header, name: str, number: int) -> None:
    body = line_text.lstrip()[1:].strip()
    key, _, rest = body.partition(":")
    key = key.strip().lower()
    if key == "units":
        header.units = _parse_units(rest, name, number)
    elif key == "registered":
        answer = rest.strip().lower()
        if answer not in ("yes", "no", "true", "false"):
            raise MachineDSLError(f"{name}: line {number}: '# registered:' takes yes or no, not {rest.strip()!r}")
        header.registered = answer in ("yes", "true")


def _allowed_columns(machine: Machine) -> list[str]:
    axes = list(machine.axis_names)
    return (axes + [f"dir_{a}" for a in axes] + ["t", "run", "line"] + [p.name for p in machine.params]
            + list(MEASURED) + list(DIRECTIONAL))


def _format_rows(rows: list[int]) -> str:
    """'3, 7-9, 12' from sorted row numbers (at most a few ranges, then '...')."""
    spans: list[list[int]] = []
    for r in rows:
        if spans and r == spans[-1][1] + 1:
            spans[-1][1] = r
        else:
            spans.append([r, r])
    parts = [f"{a}" if a == b else f"{a}-{b}" for a, b in spans]
    return ", ".join(parts[:8]) + (", ..." if len(parts) > 8 else "")


def parse_measurements(data: bytes | str, machine: Machine, name: str = "<data>") -> Measurements:
    """Parse measurement CSV text or bytes (see module docstring); raises MachineDSLError on bad input."""
    text = _decode(data, name) if isinstance(data, bytes) else data.lstrip("\ufeff").replace("\r\n", "\n")
    if not text.strip():
        raise MachineDSLError(f"{name}: the file is empty — a measurement file needs a header line "
                              f"({', '.join(machine.axis_names)}, ex, ey, ez, ...) and data rows")
    header = _Header()
    numbered: list[tuple[int, str]] = []
    for number, line_text in enumerate(text.split("\n"), start=1):
        stripped = line_text.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            _comment(line_text, header, name, number)
            continue
        numbered.append((number, line_text))
    if not numbered:
        raise MachineDSLError(f"{name}: no header line — the first line that is not a comment must name the columns")
    head_number, head_text = numbered[0]
    columns = [c.strip() for c in next(csv.reader(io.StringIO(head_text)))]
    allowed = _allowed_columns(machine)
    seen: dict[str, int] = {}
    for k, col in enumerate(columns, start=1):
        if not col:
            raise MachineDSLError(f"{name}: line {head_number}, column {k}: empty column name in the header")
        if col in seen:
            raise MachineDSLError(f"{name}: line {head_number}, column {k}: duplicate column {col!r} "
                                  f"(also column {seen[col]})")
        if col not in allowed:
            raise MachineDSLError(f"{name}: line {head_number}, column {k}: unknown column {col!r} — machine "
                                  f"{machine.name} takes {', '.join(allowed)}")
        seen[col] = k
    for axis in machine.axis_names:
        if axis not in seen:
            raise MachineDSLError(f"{name}: header (line {head_number}): column {axis!r} is missing — every axis "
                                  f"of {machine.name} needs a column ({', '.join(machine.axis_names)})")
    has_u = [c for c in DIRECTIONAL if c in seen]
    if has_u and len(has_u) != 4:
        missing = [c for c in DIRECTIONAL if c not in seen]
        raise MachineDSLError(f"{name}: header (line {head_number}): columns {', '.join(has_u)} need "
                              f"{', '.join(missing)} too (ux, uy, uz, e go together)")
    if not any(c in seen for c in MEASURED) and "e" not in seen:
        raise MachineDSLError(f"{name}: header (line {head_number}): no measured component — give ex, ey, ez "
                              "(ea, eb, ec) or ux, uy, uz, e")
    units = header.units or Units(length=machine.units.length, angle=machine.units.angle)
    rows = numbered[1:]
    if not rows:
        raise MachineDSLError(f"{name}: no data rows after the header (line {head_number})")
    n = len(rows)
    numeric: dict[str, np.ndarray] = {c: np.full(n, np.nan) for c in columns if c not in ("line", "run")}
    labels: dict[str, list[str]] = {"line": [""] * n, "run": [""] * n}
    optional = set(MEASURED) | {"e", "ux", "uy", "uz"}
    file_lines = np.array([num for num, _ in rows], dtype=int)
    for r, (number, row_text) in enumerate(rows):
        cells = next(csv.reader(io.StringIO(row_text)), [])
        where = f"{name}: row {r + 1} (line {number})"
        if len(cells) != len(columns):
            word = "short" if len(cells) < len(columns) else "long"
            raise MachineDSLError(f"{where}: {word} row: {len(cells)} cells, the header has {len(columns)} "
                                  f"({', '.join(columns)})")
        for col, cell in zip(columns, cells):
            cell = cell.strip()
            if col in ("line", "run"):
                labels[col][r] = cell
                continue
            if cell == "":
                if col in optional:
                    continue
                raise MachineDSLError(f"{where}, column {col}: empty cell — {col} must be given on every row")
            try:
                value = float(cell)
            except ValueError:
                raise MachineDSLError(f"{where}, column {col}: not a number: {cell!r}") from None
            if not math.isfinite(value):
                raise MachineDSLError(f"{where}, column {col}: {cell!r} is not a finite number (NaN and inf are "
                                      "refused; leave a measured cell empty if it was not measured)")
            if abs(value) > HUGE:
                raise MachineDSLError(f"{where}, column {col}: {cell!r} is implausibly large (|value| > {HUGE:g})")
            numeric[col][r] = value
    _check_rows(numeric, columns, file_lines, machine, name)
    inputs = _inputs(numeric, machine, units)
    values = np.full((n, 6), np.nan)
    for k, col in enumerate(MEASURED):
        if col in numeric:
            factor = float(units.error_to_um if k < 3 else units.tilt_to_urad)
            values[:, k] = numeric[col] * factor
    u = np.full((n, 3), np.nan)
    e = np.full(n, np.nan)
    if "e" in numeric:
        raw = np.stack([numeric["ux"], numeric["uy"], numeric["uz"]], axis=1)
        given = np.isfinite(numeric["e"])
        norms = np.linalg.norm(np.where(np.isfinite(raw), raw, 0.0), axis=1)
        u[given] = raw[given] / norms[given, None]
        e[given] = numeric["e"][given] * float(units.error_to_um)
    warnings = tuple(_range_warnings(inputs, machine, file_lines))
    return Measurements(name, inputs, values, u, e, np.array(labels["line"], dtype=object),
                        np.array(labels["run"], dtype=object), file_lines, header.registered, units,
                        tuple(columns), warnings)


def _check_rows(numeric: dict[str, np.ndarray], columns: list[str], file_lines: np.ndarray, machine: Machine,
                name: str) -> None:
    """Per-row rules: something measured; u complete, non-zero, with e; dir_ ±1; t ≥ 0."""
    n = len(file_lines)
    measured = np.zeros(n, dtype=bool)
    for col in MEASURED:
        if col in numeric:
            measured |= np.isfinite(numeric[col])
    if "e" in numeric:
        has_e = np.isfinite(numeric["e"])
        u_cells = np.stack([np.isfinite(numeric[c]) for c in ("ux", "uy", "uz")], axis=1)
        for r in np.flatnonzero(has_e & ~u_cells.all(axis=1)):
            col = ("ux", "uy", "uz")[int(np.argmin(u_cells[r]))]
            raise MachineDSLError(f"{name}: row {r + 1} (line {file_lines[r]}), column {col}: empty — a row with e "
                                  "needs the unit vector ux, uy, uz")
        norms = np.linalg.norm(np.stack([np.nan_to_num(numeric[c]) for c in ("ux", "uy", "uz")], axis=1), axis=1)
        for r in np.flatnonzero(has_e & (norms < 1e-9)):
            raise MachineDSLError(f"{name}: row {r + 1} (line {file_lines[r]}), column ux: the vector (ux, uy, uz) "
                                  "is zero — it must point along the measured direction")
        for r in np.flatnonzero(has_e & (np.abs(norms - 1) > 1e-3)):
            raise MachineDSLError(f"{name}: row {r + 1} (line {file_lines[r]}), column ux: (ux, uy, uz) has length "
                                  f"{norms[r]:.6g}, not 1 — give a unit vector")
        for r in np.flatnonzero(~has_e & u_cells.any(axis=1)):
            raise MachineDSLError(f"{name}: row {r + 1} (line {file_lines[r]}), column e: empty, but ux, uy, uz are "
                                  "given — give the reading e, or leave all four empty")
        measured |= has_e
    for r in np.flatnonzero(~measured):
        raise MachineDSLError(f"{name}: row {r + 1} (line {file_lines[r]}), column {columns[-1]}: nothing measured "
                              "on this row — give at least one of ex, ey, ez, ea, eb, ec or e")
    for col in columns:
        if col.startswith("dir_"):
            bad = np.flatnonzero(~np.isin(numeric[col], (1.0, -1.0)))
            for r in bad[:1]:
                raise MachineDSLError(f"{name}: row {r + 1} (line {file_lines[r]}), column {col}: approach direction "
                                      f"must be +1 or -1, not {numeric[col][r]:g}")
    if "t" in numeric:
        for r in np.flatnonzero(numeric["t"] < 0)[:1]:
            raise MachineDSLError(f"{name}: row {r + 1} (line {file_lines[r]}), column t: time must be ≥ 0 s "
                                  "(seconds since the start)")


def _inputs(numeric: dict[str, np.ndarray], machine: Machine, units: Units) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    length = float(FACTORS["length"][units.length] / FACTORS["length"][machine.units.length])
    angle = float(FACTORS["angle"][units.angle] / FACTORS["angle"][machine.units.angle])
    for joint in machine.axes:
        out[joint.axis] = numeric[joint.axis] * (length if joint.is_linear else angle)
    for col, values in numeric.items():
        if col.startswith("dir_") or col == "t" or col in machine.param_values:
            out[col] = values
    return out


def _range_warnings(inputs: dict[str, np.ndarray], machine: Machine, file_lines: np.ndarray) -> list[str]:
    out = []
    for joint in machine.axes:
        if joint.range is None:
            continue
        lo, hi = joint.range
        q = inputs[joint.axis]
        span = max(hi - lo, 1e-12)
        bad = np.flatnonzero((q < lo - 1e-9 * span) | (q > hi + 1e-9 * span))
        if len(bad):
            unit = machine.units.position_unit(joint.kind)
            out.append(f"{len(bad)} row{'s' if len(bad) > 1 else ''} with {joint.axis} outside its range "
                       f"{lo:g} .. {hi:g} {unit} (rows {_format_rows([int(b) + 1 for b in bad])}; kept, "
                       "the model is extrapolated there)")
    return out
