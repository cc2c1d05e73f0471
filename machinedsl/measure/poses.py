"""Planned measurements as a file: the poses of chosen standard tests, their value cells empty (``plan -o NEXT.csv``),
read back to be filled (``simulate TRUTH --poses NEXT.csv``) or measured.

The file has the columns of a measurement file (docs/identify.md): every axis, ``dir_<AXIS>`` of every axis, ``run``,
``line`` (the test's name, then its own line: each keeps its own offsets), ``sigma`` (the planned instrument's σ, µm)
and ``ex, ey, ez, ux, uy, uz, e``. A row with ``ux, uy, uz`` is a reading ``e`` along u (a laser line, a ballbar, a
diagonal); a row without reads ``ex, ey, ez``. Once the value cells are filled it is an ordinary measurement file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.measure.catalogue import StandardTest
from machinedsl.measure.table import read_raw, table_of
from machinedsl.model import Machine
from machinedsl.model.columns import MEASURED

VALUES = ("ex", "ey", "ez", "e")
DIRECTION = ("ux", "uy", "uz")


def _num(value: float) -> str:
    value = float(value)
    return "0" if value == 0 else f"{value:.12g}"


def header(machine: Machine) -> list[str]:
    """The columns of a planned file: axes, ``dir_<AXIS>``, the sensors (their cells empty: to be read on the
    machine, docs/thermal.md), run, line, sigma and the value columns."""
    axes = list(machine.axis_names)
    return (axes + [f"dir_{a}" for a in axes] + list(machine.sensor_names)
            + ["run", "line", "sigma", "ex", "ey", "ez", "ux", "uy", "uz", "e"])


#: the file line of a planned file's first row (two comment lines and the header come first)
FIRST_ROW_LINE = 4


def poses_csv(machine: Machine, tests: tuple[StandardTest, ...] | list[StandardTest], note: str = "") -> str:
    """The text of a planned measurement file for ``tests`` (module docstring)."""
    out = [f"# units: length {machine.units.length}, angle {machine.units.angle}, error um, tilt urad",
           f"# planned by machinedsl plan for {machine.name}{': ' + note if note else ''}; value cells empty: "
           "measure them (or machinedsl simulate TRUTH --poses THIS.csv) and keep the rest",
           ",".join(header(machine))]
    for test in tests:
        rows = test.rows
        for i in range(test.n_rows):
            cells = [_num(rows.inputs[a][i]) for a in machine.axis_names]
            cells += [_num(rows.inputs.get(f"dir_{a}", np.ones(test.n_rows))[i]) for a in machine.axis_names]
            cells += [_num(rows.inputs[n][i]) if n in rows.inputs else "" for n in machine.sensor_names]
            line = f"{test.name}: {rows.line[i]}".replace(",", ";")
            cells += [str(rows.run[i]), line, _num(test.sigma), "", "", ""]
            u = rows.u[i] if rows.u is not None else None
            cells += ([_num(u[0]), _num(u[1]), _num(u[2])] if u is not None and np.isfinite(u[0]) else ["", "", ""])
            cells.append("")
            out.append(",".join(cells))
    return "\n".join(out) + "\n"


@dataclass(frozen=True)
class Poses:
    """A planned measurement file read back: ``inputs`` (axes, ``dir_``, ``t`` when the file has it, the sensors when
    their cells are given), the unit vector of each row (NaN for rows reading ex, ey, ez), line and run ids, σ per
    row (NaN where none is given), the header and comments to write the filled file with, and where each row is
    (``path``, its 1-based ``file_lines``)."""

    inputs: dict[str, np.ndarray]
    u: np.ndarray
    line: np.ndarray
    run: np.ndarray
    sigma: np.ndarray
    header: tuple[str, ...]
    comments: tuple[str, ...]
    path: str = ""
    file_lines: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def n_rows(self) -> int:
        return len(self.line)

    @property
    def where(self) -> tuple[str, ...]:
        """``FILE:LINE`` of each row (``row N`` where the lines are not known)."""
        if len(self.file_lines) != self.n_rows:
            return tuple(f"{self.path or 'poses'}: row {i + 1}" for i in range(self.n_rows))
        return tuple(f"{self.path}:{int(k)}" for k in self.file_lines)


def read_poses(path: str | Path, machine: Machine, sensors: bool = False) -> Poses:
    """Read a planned measurement file (the value cells may be empty or filled: they are not read). A sensor's column
    filled on every row is an input (its declared unit; docs/thermal.md); with ``sensors`` every sensor of the machine
    needs one (no temperature profile gives them): a missing column or an empty cell is refused, located."""
    source = read_raw(path)
    table = table_of(source, ("line", "run", "station"), empty=True)
    missing = [a for a in machine.axis_names if a not in table.columns]
    if missing:
        raise MachineDSLError(f"{path}:{table.header_line}: column {missing[0]!r} is missing — every axis of "
                              f"{machine.name} needs a column ({', '.join(machine.axis_names)})")
    n = table.n_rows
    inputs = {}
    for a in machine.axis_names:
        q = table.columns[a]
        bad = np.flatnonzero(~np.isfinite(q))
        if len(bad):
            raise MachineDSLError(f"{path}:{table.file_lines[bad[0]]}: column {a}: empty — a pose needs every axis")
        inputs[a] = q
        d = table.columns.get(f"dir_{a}")
        inputs[f"dir_{a}"] = np.where(np.isfinite(d), d, 1.0) if d is not None else np.ones(n)
    if "t" in table.columns:  # a timed plan (plan --iso230-3): the time of every reading, s
        t = table.columns["t"]
        bad = np.flatnonzero(~np.isfinite(t) | (t < 0))
        if len(bad):
            raise MachineDSLError(f"{path}:{table.file_lines[bad[0]]}: column t: empty or negative — a timed plan "
                                  "gives the time of every reading (s since the start, ≥ 0)")
        inputs["t"] = t
    for sensor in machine.sensors:  # a temperature is read, never guessed
        if sensor.name not in table.columns:
            if sensors:
                raise MachineDSLError(f"{source.at(source.header[0])}: column {sensor.name!r} is missing — machine "
                                      f"{machine.name} declares sensor {sensor.name} ({sensor.unit}): give its "
                                      "reading on every row, in a column of that name, or a temperature profile "
                                      "(simulate --temperatures)")
            continue
        values = table.columns[sensor.name]
        bad = np.flatnonzero(~np.isfinite(values))
        if len(bad) and sensors:
            where = source.where(int(bad[0]), table.header.index(sensor.name))
            raise MachineDSLError(f"{where}: column {sensor.name}: empty — every pose needs the reading of sensor "
                                  f"{sensor.name} ({sensor.unit}), or give a temperature profile (simulate "
                                  "--temperatures)")
        if not len(bad):
            inputs[sensor.name] = values
    u = np.full((n, 3), np.nan)
    if all(c in table.columns for c in DIRECTION):
        raw = np.stack([table.columns[c] for c in DIRECTION], axis=1)
        given = np.isfinite(raw).all(axis=1)
        u[given] = raw[given] / np.linalg.norm(raw[given], axis=1)[:, None]
    if np.any(~np.isfinite(u[:, 0])) and not any(c in table.columns for c in MEASURED):
        raise MachineDSLError(f"{path}:{table.header_line}: rows without ux, uy, uz read ex, ey, ez (ea, eb, ec), but "
                              "the file has none of those columns")
    sigma = table.columns.get("sigma", np.full(n, np.nan))
    line = table.labels.get("line", np.full(n, "", dtype=object))
    run = table.labels.get("run", np.full(n, "", dtype=object))
    return Poses(inputs, u, line, run, sigma, table.header, table.comments, str(path),
                 np.asarray(table.file_lines, dtype=int))
