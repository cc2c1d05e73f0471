"""ISO 230-3:2020 thermal-test figures of a measurement file: the drift of each measured direction over the test and
its relation to each temperature (docs/thermal.md, "ISO 230-3 tests").

The file is a thermal test: the tool held at one or more fixed poses (the five-point test of a test mandrel, a
tracker at fixed poses, the target positions of a linear-axis duty cycle), read again and again with the time ``t``
(s) of each reading, and the temperature columns logged with it. For each pose and each measured direction
(``ex ey ez`` µm: the displacements X, Y, Z; ``ea eb ec`` µrad: the tilts A, B, C), with the readings in time order
e(t_0), e(t_1), …, e(t_end) and the drift d(t) = e(t) − e(t_0):

* ``range`` = max e − min e (ISO 230-3's thermal drift of that direction over the test);
* ``max_drift`` = the d of largest magnitude (signed), at time ``t_max_drift``; ``end_drift`` = d(t_end);
* the ETVE of a direction (environmental temperature variation error) = its largest range over the poses;
* per temperature column T: the least-squares slope of e on T (µm/K or µrad/K; e = a + slope·T over the readings
  where both are given), Pearson's correlation r, and the range of T over those readings (K). A temperature that
  does not change at a pose has no slope (None), and a direction that does not change no correlation.

Which columns are temperatures (one rule, never guessed): with a machine, the machine's sensors; else the file's
``# sensor: NAME ["label"] [unit degC|K]`` lines; else the columns whose name starts with ``T_``. The other
numeric columns that are not measurement-file columns (docs/identify.md) are the pose (axis positions, params).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.model.columns import DIRECTION_PREFIX, MEASURED, RESERVED

#: the prefix of the columns taken for temperatures when neither a machine nor ``# sensor:`` lines name them
TEMPERATURE_PREFIX = "T_"
#: the units a temperature column may be in (a difference of either is in K)
TEMPERATURE_UNITS = ("degC", "K")
#: the unit of each direction's deviation after reading (the file's ``# units:`` line converted)
UNIT = {"ex": "um", "ey": "um", "ez": "um", "ea": "urad", "eb": "urad", "ec": "urad"}
#: ISO 230-3's name of each direction (displacements X, Y, Z; tilts A, B, C of the test mandrel)
DIRECTION = {"ex": "X", "ey": "Y", "ez": "Z", "ea": "A", "eb": "B", "ec": "C"}
_SENSOR_LINE = re.compile(r'\s*(?P<name>[A-Za-z_][A-Za-z0-9_]*)\s*(?:"(?P<label>[^"]*)")?\s*'
                          r'(?:unit\s+(?P<unit>\S+))?\s*$')


@dataclass(frozen=True)
class Temperature:
    """One temperature column: its ``name``, ``label``, ``unit`` (degC or K) and its values over the test (in that
    unit): ``start`` and ``end`` (the first and last given, in time order), ``min``, ``max``; ``range`` in K."""

    name: str
    label: str
    unit: str
    start: float
    end: float
    min: float
    max: float

    @property
    def range(self) -> float:
        return self.max - self.min


@dataclass(frozen=True)
class Relation:
    """A direction against one temperature at one pose: ``slope`` (the direction's unit per K; None when the
    temperature does not change), Pearson's ``correlation`` (None when either does not change), the
    ``temperature_range`` (K) and the number ``n`` of readings where both are given."""

    sensor: str
    slope: float | None
    correlation: float | None
    temperature_range: float
    n: int


@dataclass(frozen=True)
class Drift:
    """One measured direction at one pose over the test, in its ``unit`` (µm or µrad): ``n`` readings, ``range`` =
    max − min, ``max_drift`` the drift from the first reading of largest magnitude (signed) at ``t_max_drift`` (s),
    ``end_drift`` the drift at the last reading; ``relations`` one per temperature."""

    component: str
    unit: str
    n: int
    range: float
    max_drift: float
    t_max_drift: float
    end_drift: float
    relations: tuple[Relation, ...]

    @property
    def direction(self) -> str:
        """ISO 230-3's name: X, Y, Z (displacements), A, B, C (tilts)."""
        return DIRECTION[self.component]


@dataclass(frozen=True)
class Series:
    """The readings of one pose in time order: ``t`` (s), ``values`` (component -> µm or µrad, NaN where not read),
    ``temperatures`` (name -> the sensor's unit, NaN where not given)."""

    t: np.ndarray
    values: dict[str, np.ndarray]
    temperatures: dict[str, np.ndarray]


@dataclass(frozen=True)
class Pose:
    """One fixed pose of the test: its ``coordinates`` (column -> value, the file's units), the tool ``point`` ("" for
    none), the ``setup`` (the readings' ``line`` id: one instrument's zero; "" for none), the file ``line`` of its first
    reading, ``t_start`` and ``t_end`` (s), the ``drifts`` of its directions."""

    coordinates: tuple[tuple[str, float], ...]
    point: str
    line: int
    n: int
    t_start: float
    t_end: float
    drifts: tuple[Drift, ...]
    series: Series | None = field(repr=False, compare=False, default=None)
    setup: str = ""  # the ``line`` id of its readings ("" for none)

    def describe(self) -> str:
        where = ", ".join(f"{k} {v:g}" for k, v in self.coordinates) or "one pose"
        where = f"{where}, point {self.point}" if self.point else where
        return f"{where}, line {self.setup}" if self.setup else where


@dataclass(frozen=True)
class Iso2303Result:
    """The figures of one thermal test file: ``poses``, ``temperatures``, ``etve`` (direction -> (largest range over
    the poses, index of that pose)), ``duration`` (s), ``sensors_from`` (which rule named the temperatures)."""

    poses: tuple[Pose, ...]
    temperatures: tuple[Temperature, ...]
    etve: tuple[tuple[str, float, int], ...]
    duration: float
    n_rows: int
    sensors_from: str

    def as_dict(self) -> dict:
        return {
            "duration_s": self.duration, "n_rows": self.n_rows, "sensors_from": self.sensors_from,
            "temperatures": [{"name": t.name, "label": t.label, "unit": t.unit, "start": t.start, "end": t.end,
                              "min": t.min, "max": t.max, "range_K": t.range} for t in self.temperatures],
            "etve": {c: {"value": v, "unit": UNIT[c], "direction": DIRECTION[c], "pose": p} for c, v, p in self.etve},
            "poses": [{"coordinates": dict(p.coordinates), "point": p.point, "setup": p.setup, "line": p.line, "n": p.n,
                       "t_start_s": p.t_start, "t_end_s": p.t_end,
                       "directions": [{"component": d.component, "direction": d.direction, "unit": d.unit, "n": d.n,
                                       "range": d.range, "max_drift": d.max_drift, "t_max_drift_s": d.t_max_drift,
                                       "end_drift": d.end_drift,
                                       "relations": [{"sensor": r.sensor, "slope_per_K": r.slope,
                                                      "correlation": r.correlation,
                                                      "temperature_range_K": r.temperature_range, "n": r.n}
                                                     for r in d.relations]}
                                      for d in p.drifts]}
                      for p in self.poses],
        }


# --- the figures (arrays in, numbers out) -------------------------------------------------------------------------

def drift(t: np.ndarray, e: np.ndarray) -> tuple[float, float, float, float]:
    """(range, max drift, its time, end drift) of readings ``e`` at times ``t`` (s), already in time order and all
    given; the drift is e − e[0]."""
    d = e - e[0]
    k = int(np.argmax(np.abs(d)))
    return float(np.ptp(e)), float(d[k]), float(t[k]), float(d[-1])


def relation(e: np.ndarray, temperature: np.ndarray) -> tuple[float | None, float | None, float, int]:
    """(slope per K, correlation, temperature range K, n) of ``e`` against ``temperature`` over the readings where
    both are given: the least-squares line e = a + slope·T. None where the temperature (slope, correlation) or the
    direction (correlation) does not change."""
    both = np.isfinite(e) & np.isfinite(temperature)
    x, y = temperature[both], e[both]
    n = int(both.sum())
    if n < 2:
        return None, None, 0.0, n
    dx, dy = x - x.mean(), y - y.mean()
    sxx, syy, sxy = float(dx @ dx), float(dy @ dy), float(dx @ dy)
    spread = float(np.ptp(x))
    if spread <= 1e-12 * max(1.0, float(np.abs(x).max())):
        return None, None, spread, n
    slope = sxy / sxx
    correlation = None if syy <= 1e-24 * max(1.0, float(np.abs(y).max())) ** 2 else float(
        np.clip(sxy / np.sqrt(sxx * syy), -1.0, 1.0))
    return float(slope), correlation, spread, n


def figures(t: np.ndarray, values: dict[str, np.ndarray], temperatures: dict[str, np.ndarray],
            ) -> tuple[Drift, ...]:
    """The drift of each direction (``values``: component -> readings, NaN where not read) at one pose against each
    temperature (name -> values), the rows in time order ``t`` (s). A direction read fewer than twice has no drift:
    the caller refuses it."""
    out = []
    for component, e in values.items():
        given = np.isfinite(e)
        rng, largest, when, end = drift(t[given], e[given])
        relations = tuple(Relation(name, *relation(e, T)) for name, T in temperatures.items())
        out.append(Drift(component, UNIT[component], int(given.sum()), rng, largest, when, end, relations))
    return tuple(out)


def etve(poses: tuple[Pose, ...]) -> tuple[tuple[str, float, int], ...]:
    """Per direction, its largest range over the poses and the index of that pose, in the order of MEASURED."""
    best: dict[str, tuple[float, int]] = {}
    for i, pose in enumerate(poses):
        for d in pose.drifts:
            if d.component not in best or d.range > best[d.component][0]:
                best[d.component] = (d.range, i)
    return tuple((c, *best[c]) for c in MEASURED if c in best)


# --- which columns are what ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Columns:
    """What the columns of a thermal test file are: the ``temperatures`` (Temperature-like ``(name, label, unit)``),
    the ``pose`` columns, the measured ``components``, and the rule that named the temperatures."""

    temperatures: tuple[tuple[str, str, str], ...]
    pose: tuple[str, ...]
    components: tuple[str, ...]
    sensors_from: str


def sensor_lines(comments: tuple[tuple[int, str], ...], name: str) -> tuple[tuple[str, str, str, int], ...]:
    """The ``# sensor: NAME ["label"] [unit degC|K]`` lines of a file: (name, label, unit, line); unit degC when not
    given. A line that does not read so, or names a sensor twice, is refused with its line."""
    out: dict[str, tuple[str, str, str, int]] = {}
    for line, text in comments:
        key, colon, rest = text.lstrip()[1:].partition(":")
        if not colon or key.strip().lower() != "sensor":
            continue
        m = _SENSOR_LINE.fullmatch(rest)
        if m is None:
            raise MachineDSLError(f"{name}:{line}: cannot read the sensor line {rest.strip()!r} — write e.g. "
                                  "'# sensor: T_spindle \"spindle housing\" unit degC' (docs/thermal.md)")
        unit = m["unit"] or "degC"
        if unit not in TEMPERATURE_UNITS:
            raise MachineDSLError(f"{name}:{line}: sensor {m['name']}: unit {unit!r} — a temperature is in degC or K")
        if m["name"] in out:
            raise MachineDSLError(f"{name}:{line}: sensor {m['name']} is named twice (also at line "
                                  f"{out[m['name']][3]})")
        out[m["name"]] = (m["name"], m["label"] or "", unit, line)
    return tuple(out.values())


def classify(header: tuple[str, ...], comments: tuple[tuple[int, str], ...], name: str, header_line: int,
             machine=None) -> Columns:
    """Which columns of a thermal test file are temperatures, pose and measured directions (module docstring's rule),
    every disagreement refused at its line: a sensor of the machine or of a ``# sensor:`` line that is no column; a
    ``# sensor:`` line naming what the machine does not declare; a ``T_`` column no rule names; with a machine, a
    column that is neither one of its axes, params or sensors nor a measurement-file column."""
    at = f"{name}:{header_line}" if header_line else name
    lines = sensor_lines(comments, name)
    if machine is not None:
        sensors = {s.name: s for s in machine.sensors}
        for sensor, _, _, line in lines:
            if sensor not in sensors:
                known = ", ".join(sensors) or "none"
                raise MachineDSLError(f"{name}:{line}: sensor {sensor}: {machine.name} declares no such sensor "
                                      f"(its sensors: {known}) — the file and the machine must agree")
        temperatures = tuple((s.name, s.label, s.unit) for s in sensors.values())
        missing = [s for s in sensors if s not in header]
        if missing:
            raise MachineDSLError(f"{at}: no column for sensor {missing[0]} of {machine.name} — a thermal test file "
                                  "has one column per sensor, named as declared")
        known = set(machine.axis_names) | {p.name for p in machine.params} | set(sensors)
        for column in header:
            if column not in known and column not in RESERVED and not column.startswith(DIRECTION_PREFIX):
                raise MachineDSLError(f"{at}: column {column!r} is neither an axis, a param nor a sensor of "
                                      f"{machine.name}, nor a measurement-file column (docs/identify.md)")
        source = f"the sensors of {machine.name}"
    elif lines:
        for sensor, _, _, line in lines:
            if sensor not in header:
                raise MachineDSLError(f"{name}:{line}: sensor {sensor}: the file has no column {sensor} — "
                                      "a thermal test file has one column per sensor, named as declared")
            if sensor in RESERVED or sensor.startswith(DIRECTION_PREFIX):
                raise MachineDSLError(f"{name}:{line}: sensor {sensor}: {sensor!r} is a measurement-file column, "
                                      "not a temperature")
        named = {s for s, _, _, _ in lines}
        for column in header:
            if column.startswith(TEMPERATURE_PREFIX) and column not in named:
                raise MachineDSLError(f"{at}: column {column!r} looks like a temperature but no '# sensor:' line "
                                      "names it — add '# sensor: " + column + "' or rename the column")
        temperatures = tuple((s, label, unit) for s, label, unit, _ in lines)
        source = "the file's '# sensor:' lines"
    else:
        temperatures = tuple((c, "", "degC") for c in header if c.startswith(TEMPERATURE_PREFIX))
        source = f"the columns named {TEMPERATURE_PREFIX}*" if temperatures else "none"
    names = {t[0] for t in temperatures}
    pose = tuple(c for c in header if c not in names and c not in RESERVED and not c.startswith(DIRECTION_PREFIX))
    components = tuple(c for c in MEASURED if c in header)
    if not components:
        raise MachineDSLError(f"{at}: no measured direction — a thermal test file has one or more of the columns "
                              f"{', '.join(MEASURED)} (the header is {', '.join(header)})")
    return Columns(temperatures, pose, components, source)


# --- a table in, the result out -----------------------------------------------------------------------------------

def from_table(table, name: str, machine=None, units=None) -> Iso2303Result:
    """The figures of a thermal test file (``measure.table.Table`` read with empty cells as NaN and LABELS as text).
    ``units``: the file's ``Units`` (its ``# units:`` line; µm and µrad when None): deviations are converted to µm
    and µrad. ``name`` names the file in messages."""
    cols = classify(table.header, table.numbered_comments(), name, table.header_line, machine)
    if "t" not in table.columns:
        raise MachineDSLError(f"{name}:{table.header_line}: no column t — a thermal test needs the time of each "
                              "reading (s since the start of the test)")
    if table.n_rows == 0:
        raise MachineDSLError(f"{name}: no data rows")
    lines = table.file_lines
    t = table.columns["t"]
    _every_cell(t, "t", lines, name, "the time of each reading (s)")
    negative = np.flatnonzero(t < 0)
    if len(negative):
        raise MachineDSLError(f"{name}:{lines[negative[0]]}: column t: {t[negative[0]]:g} — the time is s since the "
                              "start of the test, ≥ 0")
    for column in cols.pose:
        _every_cell(table.columns[column], column, lines, name, "the pose of each reading")
    factor = {c: _factor(units, c) for c in cols.components}
    values = {c: table.columns[c] * factor[c] for c in cols.components}
    temps = {n: table.columns[n] for n, _, _ in cols.temperatures}
    for n, T in temps.items():
        if not np.isfinite(T).any():
            raise MachineDSLError(f"{name}: column {n}: no temperature given on any row")
    read = np.any([np.isfinite(v) for v in values.values()], axis=0)
    points = table.labels.get("point")
    setups = table.labels.get("line")  # an instrument's setup (its own zero): the drift counts within one
    keys = [tuple(np.round(table.columns[c][i], 9) for c in cols.pose) + ((points[i],) if points is not None else ())
            + ((setups[i],) if setups is not None else ()) for i in range(table.n_rows)]
    groups: dict[tuple, list[int]] = {}
    for i in np.flatnonzero(read):
        groups.setdefault(keys[i], []).append(int(i))
    poses = []
    for rows in map(np.array, groups.values()):
        rows = rows[np.argsort(t[rows], kind="stable")]
        at_pose = {c: v[rows] for c, v in values.items() if np.isfinite(v[rows]).any()}
        for c, v in at_pose.items():
            if np.isfinite(v).sum() < 2:
                first = rows[np.flatnonzero(np.isfinite(v))[0]]
                raise MachineDSLError(f"{name}:{lines[first]}: {c} is read once at this pose — a thermal test reads "
                                      "each direction again and again over the test (at least twice)")
        coordinates = tuple((c, float(table.columns[c][rows[0]])) for c in cols.pose)
        series = Series(t[rows], at_pose, {n: T[rows] for n, T in temps.items()})
        poses.append(Pose(coordinates, str(points[rows[0]]) if points is not None else "", int(lines[rows.min()]),
                          len(rows), float(t[rows[0]]), float(t[rows[-1]]),
                          figures(series.t, series.values, series.temperatures), series,
                          str(setups[rows[0]]) if setups is not None else ""))
    order = np.argsort(t, kind="stable")
    temperatures = []
    for n, label, unit in cols.temperatures:
        T = temps[n][order]
        given = T[np.isfinite(T)]
        temperatures.append(Temperature(n, label, unit, float(given[0]), float(given[-1]), float(given.min()),
                                        float(given.max())))
    found = tuple(poses)
    return Iso2303Result(found, tuple(temperatures), etve(found), float(np.ptp(t)), int(read.sum()), cols.sensors_from)


def units_of(comments: tuple[tuple[int, str], ...], name: str):
    """The ``Units`` of a file's ``# units:`` line (the measurement files' rule, docs/identify.md), or None."""
    from machinedsl.measure.csvfile import _parse_units

    found = None
    for line, text in comments:
        key, colon, rest = text.lstrip()[1:].partition(":")
        if colon and key.strip().lower() == "units":
            found = _parse_units(rest, name, line)
    return found


def _every_cell(values: np.ndarray, column: str, lines: np.ndarray, name: str, what: str) -> None:
    empty = np.flatnonzero(~np.isfinite(values))
    if len(empty):
        raise MachineDSLError(f"{name}:{lines[empty[0]]}: column {column}: empty cell — every row needs {what}")


def _factor(units, component: str) -> float:
    """The factor from the file's unit of ``component`` to µm (ex..ez) or µrad (ea..ec)."""
    if units is None:
        return 1.0
    return float(units.error_to_um if UNIT[component] == "um" else units.tilt_to_urad)

