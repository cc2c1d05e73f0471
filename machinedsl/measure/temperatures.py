"""A temperature profile: the sensors' values over time, read from a CSV (``simulate --temperatures PROFILE.csv``;
docs/thermal.md) and interpolated onto the times of a plan's readings.

The file has a column ``t`` (s, strictly increasing) and one column per sensor of the machine, named as declared, in
the sensor's unit (degC or K), every cell given. Between two rows a temperature is interpolated linearly; a reading
before the profile's first row or after its last is refused (a machine's state is never guessed).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.measure.table import read_table
from machinedsl.model import Machine


@dataclass(frozen=True)
class Profile:
    """The temperatures of a profile file: ``t`` (s, increasing), ``values`` (sensor -> its unit), the file ``lines``
    of the rows and the ``path``."""

    path: str
    t: np.ndarray
    values: dict[str, np.ndarray]
    lines: np.ndarray

    def at(self, t: np.ndarray, where: tuple[str, ...]) -> dict[str, np.ndarray]:
        """Every sensor's value at the times ``t`` (s), linearly between the profile's rows; ``where``: the place
        (``FILE:LINE``) of each time, for the refusal of one the profile does not cover."""
        t = np.asarray(t, dtype=float)
        outside = np.flatnonzero((t < self.t[0]) | (t > self.t[-1]))
        if len(outside):
            i = int(outside[0])
            side = "before its first row" if t[i] < self.t[0] else "after its last row"
            first, last = int(self.lines[0]), int(self.lines[-1])
            raise MachineDSLError(f"{where[i]}: t = {t[i]:g} s is {side} in the temperature profile {self.path} "
                                  f"({self.t[0]:g} s at line {first} .. {self.t[-1]:g} s at line {last}) — the "
                                  "profile must cover every reading of the plan")
        return {name: np.interp(t, self.t, v) for name, v in self.values.items()}


def read_profile(path: str | Path, machine: Machine) -> Profile:
    """Read a temperature profile for ``machine`` (module docstring); every problem refused at its line."""
    table = read_table(path)
    at = f"{path}:{table.header_line}"
    if "t" not in table.columns:
        raise MachineDSLError(f"{at}: no column t — a temperature profile gives the time (s) of each row and one "
                              "column per sensor")
    if not machine.sensors:
        raise MachineDSLError(f"{path}: {machine.name} declares no sensor — a temperature profile is for a machine "
                              "with 'sensor' statements (docs/thermal.md)")
    names = machine.sensor_names
    for column in table.header:
        if column != "t" and column not in names:
            raise MachineDSLError(f"{at}: column {column!r} is not a sensor of {machine.name} (its sensors: "
                                  f"{', '.join(names)})")
    missing = [s for s in names if s not in table.columns]
    if missing:
        raise MachineDSLError(f"{at}: no column for sensor {missing[0]} of {machine.name} — the profile gives every "
                              "sensor's temperature")
    t = table.columns["t"]
    if len(t) < 2:
        raise MachineDSLError(f"{path}: {len(t)} row — a profile needs at least two times to interpolate between")
    back = np.flatnonzero(np.diff(t) <= 0)
    if len(back):
        k = int(back[0]) + 1
        raise MachineDSLError(f"{path}:{table.file_lines[k]}: column t: {t[k]:g} s after {t[k - 1]:g} s — the "
                              "profile's times must increase")
    for name in names:
        unit = machine.sensor(name).unit
        low = -273.15 if unit == "degC" else 0.0
        bad = np.flatnonzero(table.columns[name] < low)
        if len(bad):
            raise MachineDSLError(f"{path}:{table.file_lines[bad[0]]}: column {name}: {table.columns[name][bad[0]]:g} "
                                  f"{unit} is below absolute zero")
    return Profile(str(path), t, {name: table.columns[name] for name in names}, np.asarray(table.file_lines))
