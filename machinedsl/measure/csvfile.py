"""Reading and validating a measurement CSV (docs/identify.md) against a machine.

Every problem is a one-line :class:`MachineDSLError` naming the file, the data row (and its line in
the file) and the column; nothing is dropped silently. Positions outside an axis range are kept
and reported as warnings naming the rows.

Units: axis positions are converted to the machine file's length/angle units; ``ex..ez`` and ``e``
to µm and ``ea..ec`` to µrad, from the ``# units:`` line when there is one (defaults: the machine's
length and angle units, error µm, tilt µrad). A sensor's column (one per declared sensor, named as declared, on every
row; docs/thermal.md) is in the sensor's own unit.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.io import read_bytes
from machinedsl.kinematics.points import POINT as POINT_INPUT
from machinedsl.measure.readings import Cells, ReadingKind, available_readings, kinds_of, not_given, reading, reading_columns
from machinedsl.measure.spec import KEYS as SPEC_KEYS
from machinedsl.measure.spec import KIND_DEFAULTS, InstrumentSpec, read_spec
from machinedsl.measure.table import (
    RawTable,
    check_header,
    column_length,
    column_numbers,
    decode,
    label_cells,
    read_columns,
    split_table,
)
from machinedsl.model import Machine
from machinedsl.model.columns import LABELS
from machinedsl.model.units import FACTORS, Units

__all__ = ["Measurements", "measurements_from_columns", "parse_measurements", "read_measurement_files",
           "read_measurements"]

@dataclass(frozen=True)
class Measurements:
    """The rows of one measurement file, as arrays (one entry per data row); one file is one instrument.

    ``inputs``: axis positions (machine units), ``dir_<AXIS>`` (±1), ``t`` (s), param columns and one column per
    declared sensor (its declared unit, degC or K; docs/thermal.md).
    ``readings``: each reading kind the file holds (:mod:`machinedsl.measure.readings`) -> its arrays, unit-converted
    by the kind; an array is also an attribute (``values``: (n, 6) ex..ec in µm / µrad; ``u``, ``e``: unit vectors
    and readings along them in µm; ``points``: (n, 3) tool points x, y, z in the machine's length unit in the
    instrument's frame; ``quaternions``: (n, 4) unit quaternions qw, qx, qy, qz of the tool frame in the instrument's
    frame, Hamilton, w first), NaN where a row has none. An array the file leaves out is a read-only view of one NaN
    broadcast to its shape, which costs no memory per row.
    ``sigma``: (n,) standard uncertainty of each row's readings in µm (NaN where the file gives none).
    ``line``, ``run``, ``station``: ids as text ("" where the file has no such column: one station), object arrays
    whose rows share one str per distinct id (8 bytes a row).
    ``file_lines``: the line in the file of each row (for messages).
    ``instrument``: the body the instrument is fixed to (``# instrument: on BODY``; default the workpiece body);
    ``instrument_line``: the file line of that comment (0 if the file has none). ``registered``: the
    instrument's placement is known (``# registered: yes``): no offsets and no placement are fitted.
    """

    path: str
    inputs: dict[str, np.ndarray]
    readings: Mapping[str, Mapping[str, np.ndarray]]
    line: np.ndarray
    run: np.ndarray
    file_lines: np.ndarray
    registered: bool = False
    units: Units = field(default_factory=Units)
    columns: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    sigma: np.ndarray | None = None
    station: np.ndarray | None = None
    instrument: str = ""
    instrument_line: int = 0
    #: what the file says of its instrument and the machine's temperature (``# instrument: laser, uncertainty …``);
    #: None: nothing said (the uncertainty budget then takes the defaults for what the file reads)
    spec: InstrumentSpec | None = None

    def __post_init__(self) -> None:
        n = len(self.file_lines)
        if self.sigma is None:
            object.__setattr__(self, "sigma", not_given((n,)))
        if self.station is None:
            object.__setattr__(self, "station", no_ids(n))

    def __getattr__(self, name: str) -> np.ndarray:
        """A reading kind's array by its name (``values``, ``points``, ...): NaN where the file has none."""
        readings = self.__dict__.get("readings")
        if readings is None or name.startswith("_"):
            raise AttributeError(name)
        for kind in available_readings().values():
            if name in kind.fields:
                return self.array(kind.name, name)
        raise AttributeError(f"{type(self).__name__!r} has no attribute {name!r}")

    def array(self, kind: str, name: str) -> np.ndarray:
        """Reading kind ``kind``'s array ``name`` (a view of one NaN where the file gives none)."""
        data = self.readings.get(kind, {})
        if name in data:
            return data[name]
        return not_given((self.n_rows, *reading(kind).fields[name]))

    @property
    def kinds(self) -> tuple[ReadingKind, ...]:
        """The reading kinds of the file, in order."""
        return tuple(k for k in available_readings().values() if k.name in self.readings)

    def has(self, kind: str) -> bool:
        """Whether the file holds readings of ``kind``."""
        return kind in self.readings

    @property
    def placed_kind(self) -> ReadingKind | None:
        """The file's kind read in an instrument frame placed per station (``ReadingKind.placed``), if any."""
        return next((k for k in self.kinds if k.placed), None)

    @property
    def fits_placements(self) -> bool:
        """The fit moves this file's instrument placements (a placed kind, not ``# registered: yes``)."""
        return self.placed_kind is not None and not self.registered

    @property
    def n_rows(self) -> int:
        return len(self.file_lines)

    @property
    def has_lines(self) -> bool:
        return "line" in self.columns

    @property
    def has_sigma(self) -> bool:
        return "sigma" in self.columns

    @property
    def stations(self) -> tuple[str, ...]:
        """The station ids in file order (one, "", for a file without a station column)."""
        return tuple(dict.fromkeys(self.station.tolist()))

    @property
    def n_values(self) -> int:
        """How many measured numbers the file holds (each kind counts its own: each ex..ec cell, each e cell, three
        per measured point and three per measured orientation)."""
        return sum(kind.n_values(self.readings[kind.name]) for kind in self.kinds)


def no_ids(n: int) -> np.ndarray:
    """``n`` empty ids: a read-only view of one "" (no memory per row)."""
    return np.broadcast_to(np.array("", dtype=object), (n,))


def read_measurements(path: str | Path, machine: Machine) -> Measurements:
    """Read and validate the measurement file at ``path`` for ``machine`` (MachineDSLError on bad input)."""
    return parse_measurements(read_bytes(path, "measurement file"), machine, str(path))


def read_measurement_files(paths: list[str | Path] | tuple[str | Path, ...], machine: Machine) -> list[Measurements]:
    """Read several measurement files for ``machine``: one :class:`Measurements` (one instrument) per file, in order."""
    if not paths:
        raise MachineDSLError("no measurement file given")
    return [read_measurements(p, machine) for p in paths]


def _parse_units(text: str, name: str, line: int) -> Units:
    given: dict[str, str] = {}
    for part in text.split(","):
        words = part.split()
        if not words:
            continue
        if len(words) != 2 or words[0] not in FACTORS or words[1] not in FACTORS[words[0]]:
            allowed = "; ".join(f"{q} {'|'.join(u)}" for q, u in FACTORS.items())
            raise MachineDSLError(f"{name}:{line}: cannot read units {part.strip()!r} — write e.g. "
                                  f"'# units: length mm, angle deg, error um, tilt urad' ({allowed})")
        given[words[0]] = words[1]
    return Units(**given)


@dataclass(frozen=True)
class _Header:
    """What the ``#`` lines say: units, registered, the instrument's body and the line that names it."""

    units: Units | None = None
    registered: bool = False
    instrument: str = ""
    instrument_line: int = 0
    spec: InstrumentSpec | None = None


def _read_comments(table: RawTable, machine: Machine) -> _Header:
    header = _Header()
    for line, line_text in table.comments:
        body = line_text.lstrip()[1:]
        key, colon, rest = body.partition(":")
        key = key.strip().lower()
        if not colon:
            continue
        if key == "units":
            header = replace(header, units=_parse_units(rest, table.name, line))
        elif key == "registered":
            answer = rest.strip().lower()
            if answer not in ("yes", "no", "true", "false"):
                raise MachineDSLError(f"{table.name}:{line}: '# registered:' takes yes or no, not {rest.strip()!r}")
            header = replace(header, registered=answer in ("yes", "true"))
        elif key == "instrument":
            body = _instrument(line_text, rest, header, machine, table.name, line)
            header = replace(header, instrument=body or header.instrument, instrument_line=line)
    if any(_spec_line(text) for _, text in table.comments):
        kinds = kinds_of(table.columns)  # the last kind's name says what the file reads (errors, projected, points)
        header = replace(header, spec=read_spec(table.comments, table.name, kinds[-1].name if kinds else "errors"))
    return header


def _spec_line(text: str) -> bool:
    key, colon, rest = text.lstrip()[1:].partition(":")
    key = key.strip().lower()
    return bool(colon) and key in SPEC_KEYS and (key != "instrument" or any(
        not c.strip().startswith("on ") for c in rest.split(",") if c.strip()))


def _instrument(line_text: str, rest: str, header: _Header, machine: Machine, name: str, number: int) -> str:
    """The body of ``# instrument: on BODY``, checked against the machine's bodies."""
    if header.instrument_line:
        raise MachineDSLError(f"{name}:{number}: a second '# instrument:' line (the first is line "
                              f"{header.instrument_line}) — one file is one instrument")
    on = [c for c in rest.split(",") if c.split()[:1] == ["on"]]
    if not on and "," not in rest and rest.split()[:1] != ["on"] and rest.strip() not in KIND_DEFAULTS:
        column = len(line_text) - len(rest.lstrip()) + 1
        raise MachineDSLError(f"{name}:{number}:{column}: write '# instrument: on BODY' (BODY: the body the "
                              f"instrument is fixed to, e.g. {machine.workpiece}) and/or the instrument's kind and "
                              f"calibration ('laser, uncertainty 0.5 um + 0.7 ppm, k=2'), not {rest.strip()!r}")
    if not on:
        return ""  # kind and calibration only: read by the uncertainty budget's specification
    words = on[0].split()
    column = line_text.index(on[0]) + len(on[0]) - len(on[0].lstrip()) + 1
    if len(words) != 2:
        raise MachineDSLError(f"{name}:{number}:{column}: write '# instrument: on BODY' (BODY: the body the "
                              f"instrument is fixed to, e.g. {machine.workpiece}), not {on[0].strip()!r}")
    bodies = [j.body for j in machine.joints]
    if words[1] not in bodies:
        column = line_text.index(words[1], column - 1 + 2) + 1
        raise MachineDSLError(f"{name}:{number}:{column}: no body {words[1]!r} in machine {machine.name} — the "
                              f"instrument is fixed to one of {', '.join(bodies)}")
    return words[1]


def _allowed_columns(machine: Machine) -> list[str]:
    axes = list(machine.axis_names)
    return (axes + [f"dir_{a}" for a in axes] + ["t", *LABELS, "sigma"] + list(machine.sensor_names)
            + [p.name for p in machine.params] + list(reading_columns()))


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


def _check_columns(table: RawTable, machine: Machine) -> None:
    """The header: known columns, every axis, complete groups (u and e, x y z, q with x y z), something measured."""
    check_header(table)
    _check_names(table.columns, machine, table.name, table.header[0].line,
                 lambda k: table.at(table.header[k]))


def _check_names(columns: tuple[str, ...], machine: Machine, name: str, line: int | None, at) -> None:
    """The column names (``at(k)``: where column k's name is, for a message; ``line``: the header's line, None for
    in-memory columns): known names, every axis, complete groups, something measured."""
    where = f"{name}:{line}" if line is not None else name
    allowed = _allowed_columns(machine)
    for k, text in enumerate(columns):
        if text not in allowed:
            raise MachineDSLError(f"{at(k)}: unknown column {text!r} — machine {machine.name} takes "
                                  f"{', '.join(allowed)}")
    seen = set(columns)
    for axis in machine.axis_names:
        if axis not in seen:
            raise MachineDSLError(f"{where}: column {axis!r} is missing — every axis of {machine.name} needs "
                                  f"a column ({', '.join(machine.axis_names)})")
    for sensor in machine.sensors:  # a temperature is never guessed (docs/thermal.md)
        if sensor.name not in seen:
            raise MachineDSLError(f"{where}{':1' if line is not None else ''}: column {sensor.name!r} is missing — "
                                  f"machine {machine.name} declares sensor {sensor.name} ({sensor.unit}): give its "
                                  "reading on every row, in a column of that name")
    kinds = kinds_of(seen)
    own = set(machine.axis_names) | {p.name for p in machine.params} | set(machine.sensor_names)
    for kind in kinds:  # an outside kind's column the language could not reserve
        for c in kind.columns:
            if c in seen and c in own:
                what = "a sensor" if c in machine.sensor_names else "an axis or param"
                raise MachineDSLError(f"{where}: column {c!r} is both a column of {kind.what} and {what} of "
                                      f"machine {machine.name} — rename the machine's {c}")
    for kind in available_readings().values():
        kind.check_header(seen, where)
    for kind in kinds:
        others = [k for k in kinds if k is not kind]
        if kind.alone and others:
            raise MachineDSLError(f"{where}: the file gives {' and '.join(k.what for k in others)} and {kind.what} "
                                  "— one file is one instrument: put each kind in a file of its own")
    if not kinds:
        hints = [k.hint for k in available_readings().values() if k.hint]
        raise MachineDSLError(f"{where}: no measured component — give {', '.join(hints[:-1])} or {hints[-1]}")


def parse_measurements(data: bytes | str, machine: Machine, name: str = "<data>") -> Measurements:
    """Parse measurement CSV text or bytes (see module docstring); raises MachineDSLError on bad input."""
    table = split_table(decode(data, name, "measurement file"), name)
    del data  # the text lives on in the table while its cells are read and checked, and no longer
    if not table.header and not table.comments:
        raise MachineDSLError(f"{name}: the file is empty — a measurement file needs a header line "
                              f"({', '.join(machine.axis_names)}, ex, ey, ez, ...) and data rows")
    header = _read_comments(table, machine)
    _check_columns(table, machine)
    if not table.n_rows:
        raise MachineDSLError(f"{name}:{table.header[0].line}: no data rows after the header")
    cells = _Cells.read(table)
    del table
    _check_rows(cells, machine)
    cells = cells.placeless()  # the text (held by the cells' places) is let go before the arrays are built
    return _measurements(cells, header, machine)


def measurements_from_columns(columns, machine: Machine, name: str = "<columns>", units: str | None = None,
                              registered: bool = False, instrument: str | None = None) -> Measurements:
    """Measurements from in-memory columns (``{name: sequence}``, one entry per row, the names and meanings of a
    file's columns), checked as a file is. An empty cell is NaN (where a file may leave it empty); ``line``,
    ``run``, ``station`` hold ids of any kind (None or NaN: no id). ``units`` says what a ``# units:`` line would
    (``"length m, error mm"``), ``registered`` and ``instrument`` (a body) what ``# registered: yes`` and
    ``# instrument: on BODY`` would. A message names ``name``, the row (1-based) and the column."""
    names = tuple(str(c) for c in columns)
    for k, text in enumerate(names):
        if text in names[:k]:
            raise MachineDSLError(f"{name}: duplicate column {text!r}")
    _check_names(names, machine, name, None, lambda k: f"{name}: column {names[k]!r}")
    try:
        parsed = _parse_units(units, name, 0) if units else None
    except MachineDSLError:
        raise MachineDSLError(f"{name}: cannot read units {units!r} — write e.g. 'length mm, angle deg, error um, "
                              "tilt urad'") from None
    bodies = [j.body for j in machine.joints]
    if instrument is not None and instrument not in bodies:
        raise MachineDSLError(f"{name}: no body {instrument!r} in machine {machine.name} — the instrument is fixed to "
                              f"one of {', '.join(bodies)}")
    header = _Header(parsed, bool(registered), instrument or "")
    cells = _Cells.of_columns({n: columns[c] for n, c in zip(names, columns)}, name)
    if not len(cells.file_lines):
        raise MachineDSLError(f"{name}: no rows")
    _check_rows(cells, machine)
    return _measurements(cells, header, machine)


def _measurements(cells: _Cells, header: _Header, machine: Machine) -> Measurements:
    """The unit-converted rows of one file (or in-memory table), once checked (:func:`_check_rows`)."""
    name = cells.name
    units = header.units or Units(length=machine.units.length, angle=machine.units.angle)
    numeric, n = cells.numeric, len(cells.file_lines)
    inputs = _inputs(numeric, machine, units)
    if "point" in cells.columns:
        if header.instrument in machine.tools:
            raise MachineDSLError(f"{name}:{header.instrument_line}: an instrument on the tool ({header.instrument}) "
                                  "is on one tool point — leave out the point column")
        inputs[POINT_INPUT] = point_index(cells.labels["point"], machine)
    elif header.instrument in machine.tools[1:]:  # an instrument on another tool point: its chain
        inputs[POINT_INPUT] = np.full(n, float(machine.tools.index(header.instrument)))
    length, error, tilt = _length_factor(units, machine), float(units.error_to_um), float(units.tilt_to_urad)
    readings = {kind.name: kind.read(numeric, length, error, tilt, n) for kind in kinds_of(cells.columns)}
    sigma = numeric["sigma"] * float(units.error_to_um) if "sigma" in numeric else None
    warnings = tuple(_range_warnings(inputs, machine, cells.file_lines)
                     + unit_warnings(inputs, readings, machine, name))
    return Measurements(name, inputs, readings, cells.labels["line"], cells.labels["run"], cells.file_lines,
                        header.registered, units, cells.columns, warnings, sigma,
                        cells.labels["station"], header.instrument or machine.workpiece, header.instrument_line,
                        header.spec)


@dataclass(frozen=True)
class _Cells:
    """The data cells: numbers by column (NaN for an empty optional cell), labels, and each row's file line (the row
    number for in-memory columns); ``at(r, column)`` says where a cell is, for a message."""

    name: str
    columns: tuple[str, ...]
    numeric: dict[str, np.ndarray]
    labels: dict[str, np.ndarray]
    file_lines: np.ndarray
    locate: Callable[[int, str], str]

    @staticmethod
    def read(table: RawTable) -> _Cells:
        columns = table.columns
        optional = _optional()
        numbers, words = read_columns(table, {k: c in optional for k, c in enumerate(columns) if c not in LABELS},
                                      tuple(k for k, c in enumerate(columns) if c in LABELS))
        labels = {c: no_ids(table.n_rows) for c in LABELS}
        labels.update({columns[k]: v for k, v in words.items()})
        return _Cells(table.name, columns, {columns[k]: v for k, v in numbers.items()}, labels,
                      np.asarray(table.row_lines, dtype=int), lambda r, c: table.where(r, columns.index(c)))

    @staticmethod
    def of_columns(columns: dict, name: str) -> _Cells:
        """In-memory columns: numbers checked as a file's cells are (finite, at most ``HUGE``; NaN only where a
        cell may be empty), ids as text."""
        n = column_length(columns, name)
        labels = {c: no_ids(n) for c in LABELS}
        numeric: dict[str, np.ndarray] = {}
        optional = _optional()
        for column, data in columns.items():
            if column in LABELS:
                labels[column] = label_cells(data)
            else:
                numeric[column] = np.array(column_numbers(data, n, name, column, column in optional,
                                                          f" — {column} must be given on every row as a finite "
                                                          "number"))  # a copy: the caller's array stays theirs
        return _Cells(name, tuple(columns), numeric, labels, np.arange(1, n + 1),
                      lambda r, c: f"{name}: row {r + 1}, column {c}")

    def at(self, r: int, column: str) -> str:
        """``FILE:LINE:COL`` of row ``r``'s cell in ``column``."""
        return self.locate(r, column)

    def placeless(self) -> _Cells:
        """The same cells, which no longer say where they are in the file (a message names the file and the row):
        once checked, they need not keep the file's text."""
        name, lines = self.name, self.file_lines
        return replace(self, locate=lambda r, c: f"{name}:{lines[r]}")


def _optional() -> frozenset[str]:
    """The columns whose cells may be empty (a reading not made on that row): every reading kind's."""
    return frozenset(reading_columns())


def _check_rows(cells: _Cells, machine: Machine) -> None:
    """Per-row rules: each reading kind's (groups complete, unit vectors and quaternions, ...); something measured;
    dir_ ±1; t ≥ 0; a sensor's value above absolute zero; σ > 0."""
    numeric, n = cells.numeric, len(cells.file_lines)
    measured = np.zeros(n, dtype=bool)
    view = Cells(cells.name, cells.columns, numeric, cells.file_lines, cells.at)
    for kind in kinds_of(cells.columns):
        measured |= kind.check_rows(view)
    for r in np.flatnonzero(~measured)[:1]:
        hints = [k.hint for k in available_readings().values() if k.hint]
        raise MachineDSLError(f"{cells.name}:{cells.file_lines[r]}: nothing measured on this row — give at "
                              f"least one of {', '.join(hints[:-1])} or {hints[-1]}")
    for col in cells.columns:
        if col.startswith("dir_"):
            for r in np.flatnonzero(~np.isin(numeric[col], (1.0, -1.0)))[:1]:
                raise MachineDSLError(f"{cells.at(r, col)}: column {col}: approach direction must be +1 or -1, "
                                      f"not {numeric[col][r]:g}")
    if "point" in cells.columns:
        _check_points(cells, machine)
    if "t" in numeric:
        for r in np.flatnonzero(numeric["t"] < 0)[:1]:
            raise MachineDSLError(f"{cells.at(r, 't')}: column t: time must be ≥ 0 s (seconds since the start)")
    for sensor in machine.sensors:  # a temperature is above absolute zero (docs/thermal.md)
        if sensor.name in numeric:
            for r in np.flatnonzero(numeric[sensor.name] < ABSOLUTE_ZERO[sensor.unit])[:1]:
                raise MachineDSLError(f"{cells.at(r, sensor.name)}: column {sensor.name}: "
                                      f"{numeric[sensor.name][r]:g} {sensor.unit} is below absolute zero — is the "
                                      f"sensor's unit right? (sensor {sensor.name} is in {sensor.unit})")
    if "sigma" in numeric:
        for r in np.flatnonzero(~(numeric["sigma"] > 0))[:1]:
            raise MachineDSLError(f"{cells.at(r, 'sigma')}: column sigma: the standard uncertainty must be > 0 "
                                  f"(um), not {numeric['sigma'][r]:g}")


def _check_points(cells: _Cells, machine: Machine) -> None:
    """Every ``point`` cell names a tool body of the machine (docs/identify.md, "Several tool points")."""
    names = cells.labels["point"]
    for r in np.flatnonzero(~np.isin(names.astype(str), machine.tools))[:1]:
        given = str(names[r])
        what = "empty" if not given else f"no tool point {given!r} in machine {machine.name}"
        raise MachineDSLError(f"{cells.at(r, 'point')}: column point: {what} — name one of its tool bodies "
                              f"({', '.join(machine.tools)}) on every row")


def point_index(labels: np.ndarray, machine: Machine) -> np.ndarray:
    """(n,) each row's tool point as an index into ``machine.tools`` (float: an input of the models)."""
    index = {name: float(k) for k, name in enumerate(machine.tools)}
    return np.array([index[str(v)] for v in labels.tolist()], dtype=float)


def _length_factor(units: Units, machine: Machine) -> float:
    """File length unit -> machine length unit."""
    return float(FACTORS["length"][units.length] / FACTORS["length"][machine.units.length])


def _inputs(numeric: dict[str, np.ndarray], machine: Machine, units: Units) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    length = _length_factor(units, machine)
    angle = float(FACTORS["angle"][units.angle] / FACTORS["angle"][machine.units.angle])
    for joint in machine.axes:
        factor = length if joint.is_linear else angle
        out[joint.axis] = numeric[joint.axis] if factor == 1 else numeric[joint.axis] * factor
    for col, values in numeric.items():
        if col.startswith("dir_") or col == "t" or col in machine.param_values or col in machine.sensor_names:
            out[col] = values  # a sensor's values in its declared unit (degC or K)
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
    for sensor in machine.sensors:
        if sensor.range is None or sensor.name not in inputs:
            continue
        lo, hi = sensor.range
        value = inputs[sensor.name]
        bad = np.flatnonzero((value < lo) | (value > hi))
        if len(bad):
            out.append(f"{len(bad)} row{'s' if len(bad) > 1 else ''} with {sensor.name} outside its range "
                       f"{lo:g} .. {hi:g} {sensor.unit} (rows {_format_rows([int(b) + 1 for b in bad])}; kept, "
                       "the model is extrapolated there)")
    return out


#: the lowest value of a temperature in each sensor unit
ABSOLUTE_ZERO = {"degC": -273.15, "K": 0.0}
#: a degC sensor whose every reading is above this reads kelvin, most likely (no machine runs at 200 °C)
KELVIN_LOOKING = 200.0
#: a K sensor whose every reading is below this reads Celsius, most likely (no machine runs at -123 °C)
CELSIUS_LOOKING = 150.0
#: deviations whose rms lies outside these bounds (µm, or µrad for tilts) are in the wrong unit, most likely
PLAUSIBLE_RMS = (1e-3, 1e5)
#: the moving linear axes spanning under this fraction of their ranges: positions in the wrong length unit
SMALL_SPAN = 0.01


def _rms(columns: list[np.ndarray]) -> float | None:
    """The rms of the finite entries of ``columns`` (None if there is none), a column at a time (no copy of all)."""
    squares, count = 0.0, 0
    for column in columns:
        finite = np.isfinite(column)
        given = column if finite.all() else column[finite]
        squares += float(np.dot(given, given))
        count += len(given)
    return float(np.sqrt(squares / count)) if count else None


def unit_warnings(inputs: dict[str, np.ndarray], readings: Mapping[str, Mapping[str, np.ndarray]], machine: Machine,
                  name: str) -> list[str]:
    """Warnings (``FILE: ...``) for data in an implausible unit, said before any result: deviations whose rms is
    below 1e-3 or above 1e5 um (urad); linear axes that all span under 1 % of their ranges; rotary axes that all
    stay within ±2π on a machine whose angles are degrees; a degC sensor whose every reading is above 200 (kelvin?),
    a K sensor whose every reading is below 150 (Celsius?); then each reading kind's own (measured points spanning
    under 1 % of the linear axes' motion). Each rule looks at every moving axis together: one axis moving a little
    is normal, all of them is not."""
    out = []
    kinds = [k for k in available_readings().values() if k.name in readings]
    deviations: dict[str, list[np.ndarray]] = {"position": [], "tilt": []}
    for kind in kinds:
        for quantity, columns in kind.deviations(readings[kind.name]).items():
            deviations.setdefault(quantity, []).extend(columns)
    for kind, unit in (("position", "um"), ("tilt", "urad")):
        rms = _rms(deviations[kind])
        if rms is None:
            continue
        if not PLAUSIBLE_RMS[0] <= rms <= PLAUSIBLE_RMS[1]:
            size = "small" if rms < PLAUSIBLE_RMS[0] else "large"
            out.append(f"{name}: the measured {kind} deviations have rms {rms:.3g} {unit}, implausibly {size} — "
                       f"is the error unit right? (a '# units:' line says it, e.g. '# units: error mm')")
    spans = {j.axis: (float(np.ptp(inputs[j.axis])), j) for j in machine.axes if j.range is not None}
    linear = {a: (s, j) for a, (s, j) in spans.items() if j.is_linear and s > 0}
    if linear and all(s < SMALL_SPAN * (j.range[1] - j.range[0]) for s, j in linear.values()):
        parts = ", ".join(f"{a} {s:.3g} of {j.range[1] - j.range[0]:g}" for a, (s, j) in linear.items())
        out.append(f"{name}: the linear axes move under 1 % of their ranges ({parts} {machine.units.length}) — are "
                   f"the positions in {machine.units.length}? (a '# units: length ...' line says the file's unit)")
    if machine.units.angle == "deg":
        wide = {a: (s, j) for a, (s, j) in spans.items() if j.is_rotary and s > 0
                and max(abs(j.range[0]), abs(j.range[1])) > 2 * np.pi}
        if wide and all(np.all(np.abs(inputs[a]) <= 2 * np.pi) for a in wide):
            out.append(f"{name}: every rotary position of {', '.join(wide)} lies within ±2π, though the ranges are "
                       "in degrees — are the angles in radians? (then say '# units: angle rad')")
    for sensor in machine.sensors:  # a temperature in the other unit: every value 273 off what a shop sees
        value = inputs.get(sensor.name)
        if value is None or not len(value):
            continue
        if sensor.unit == "degC" and np.all(value > KELVIN_LOOKING):
            out.append(f"{name}: every value of {sensor.name} is above {KELVIN_LOOKING:g} degC — are they in K? (the "
                       f"sensor is declared `unit degC`; declare it `unit K` if the readings are kelvin)")
        elif sensor.unit == "K" and np.all(value < CELSIUS_LOOKING):
            out.append(f"{name}: every value of {sensor.name} is below {CELSIUS_LOOKING:g} K — are they in degC? (the "
                       f"sensor is declared `unit K`; declare it `unit degC` if the readings are Celsius)")
    motion = max((s for s, _ in linear.values()), default=0.0)
    for kind in kinds:
        out += kind.warnings(readings[kind.name], motion, machine.units.length, name)
    return out
