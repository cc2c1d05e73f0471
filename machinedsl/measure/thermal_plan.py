"""The ISO 230-3:2020 thermal tests as planned measurement files (``plan --iso230-3 TEST``; docs/thermal.md).

Each test holds the tool at fixed poses and reads them again and again, one after the other (10 s apart) every
``interval`` seconds, every reading within ``duration`` seconds; the file has the time ``t`` of every reading, value
cells empty, and one empty column per sensor of the machine (``machinedsl simulate TRUTH --poses NEXT.csv
--temperatures PROFILE.csv`` fills both):

- **etve**: environmental temperature variation error: the machine at rest (no motion, spindle stopped), a
  five-point test of a test mandrel at the middle of the travel (ex ey ez, the tilts ea eb), 12 h by default;
- **spindle**: thermal distortion caused by a rotating spindle: the same five-point test while the spindle runs
  (the first half of the test) and after it stops (the second), 8 h by default;
- **linear-axes**: thermal distortion caused by moving linear axes: one axis (``axis``) runs a duty cycle between
  the ends of its targets, stopped at the targets (10 % inside each end of its range and the middle) at every
  reading, read along the axis (a laser interferometer), 4 h by default.

``tracker``: a laser tracker at fixed poses reading ex ey ez instead (etve and spindle: the centre and the corners of
the linear axes' box, 10 % inside; linear-axes: the same targets). ``at``: the fixed poses instead of the defaults
(axis -> value, the axes not named at the middle of their range). Each pose is a line of its own (its own zero: the
drift counts from the first reading); ``run`` numbers the cycles. Units: the machine's; σ µm (µrad for tilts).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.model import Machine
from machinedsl.model.columns import MEASURED

#: the typical standard uncertainty of each instrument's readings (µm; µrad for the five-point test's tilts)
NOISE = {"five-point": 0.2, "tracker": 5.0, "laser": 0.3}
#: seconds between the readings of two poses within one cycle (a tracker moving from pose to pose)
POSE_SPACING = 10.0
#: the five-point test's readings: the displacements X, Y, Z and the tilts A, B of the test mandrel
FIVE_POINT = ("ex", "ey", "ez", "ea", "eb")
TRACKER = ("ex", "ey", "ez")
#: where the fixed poses of a tracker and the targets of a linear axis sit: this fraction inside each end of a range
INSIDE = 0.1


@dataclass(frozen=True)
class ThermalTest:
    """One ISO 230-3 test: its ``name`` (``plan --iso230-3 NAME``), ``help`` and default ``duration`` (s)."""

    name: str
    help: str
    duration: float


TESTS: dict[str, ThermalTest] = {t.name: t for t in (
    ThermalTest("etve", "environmental temperature variation error: the machine at rest, a five-point test at the "
                        "middle of the travel (12 h)", 12 * 3600.0),
    ThermalTest("spindle", "thermal distortion by a rotating spindle: the five-point test while the spindle runs "
                           "(the first half) and after it stops (8 h)", 8 * 3600.0),
    ThermalTest("linear-axes", "thermal distortion by moving linear axes: a duty cycle of one axis, stopped at its "
                               "targets to be read along the axis (4 h)", 4 * 3600.0),
)}


@dataclass(frozen=True)
class ThermalPlan:
    """The rows of a planned thermal test: ``inputs`` (axes, ``dir_<AXIS>``, ``t`` s), the ``components`` read on every
    row, ``line`` (one per pose) and ``run`` (the cycle) ids, ``sigma`` (µm, µrad) and ``notes``: what the operator
    does between the readings (comment lines of the file)."""

    test: str
    inputs: dict[str, np.ndarray]
    components: tuple[str, ...]
    line: np.ndarray
    run: np.ndarray
    sigma: float
    notes: tuple[str, ...]

    @property
    def n_rows(self) -> int:
        return len(self.line)


def _middle(machine: Machine, axis: str) -> float:
    joint = machine.axis(axis)
    if joint.range is None:
        return 0.0
    lo, hi = joint.range
    if joint.is_rotary:
        return 0.0 if lo <= 0 <= hi else 0.5 * (lo + hi)
    return 0.5 * (lo + hi)


def _inside(machine: Machine, axis: str) -> tuple[float, float]:
    joint = machine.axis(axis)
    lo, hi = joint.range if joint.range is not None else (-100.0, 100.0)
    return lo + INSIDE * (hi - lo), hi - INSIDE * (hi - lo)


def _linear(machine: Machine) -> list[str]:
    return [j.axis for j in machine.axes if j.is_linear]


def parse_pose(text: str, machine: Machine) -> dict[str, float]:
    """``X=0,Y=100,Z=-50`` -> {axis: value}; an unknown axis, a bad number or a value outside the axis range is
    refused (the axes not named take the middle of their range)."""
    out: dict[str, float] = {}
    for part in (p.strip() for p in text.split(",") if p.strip()):
        axis, eq, value = part.partition("=")
        axis = axis.strip()
        if not eq or axis not in machine.axis_names:
            raise MachineDSLError(f"--at {text!r}: {part!r} — write AXIS=VALUE with an axis of {machine.name} "
                                  f"({', '.join(machine.axis_names)})")
        try:
            number = float(value)
        except ValueError:
            number = float("nan")
        if not np.isfinite(number):
            raise MachineDSLError(f"--at {text!r}: {axis}: {value.strip()!r} is not a number")
        joint = machine.axis(axis)
        if joint.range is not None and not joint.range[0] <= number <= joint.range[1]:
            raise MachineDSLError(f"--at {text!r}: {axis} = {number:g} is outside its range "
                                  f"{joint.range[0]:g} .. {joint.range[1]:g}")
        out[axis] = number
    if not out:
        raise MachineDSLError(f"--at {text!r}: give the pose as AXIS=VALUE,... (e.g. X=0,Y=0,Z=-100)")
    return out


def default_poses(machine: Machine, test: str, tracker: bool, axis: str | None) -> list[dict[str, float]]:
    """The test's fixed poses (module docstring): axis -> value for the axes not at the middle."""
    if test == "linear-axes":
        lo, hi = _inside(machine, axis)
        return [{axis: lo}, {axis: _middle(machine, axis)}, {axis: hi}]
    if not tracker:
        return [{}]
    linear = _linear(machine)[:3]
    corners = [{a: _inside(machine, a)[k] for a, k in zip(linear, ends)}
               for ends in itertools.product((0, 1), repeat=len(linear))]
    return [{}] + corners


def thermal_plan(machine: Machine, test: str, duration: float | None = None, interval: float = 300.0,
                 at: tuple[Mapping[str, float], ...] = (), tracker: bool = False, axis: str | None = None,
                 noise: Mapping[str, float] | None = None) -> ThermalPlan:
    """The rows of ISO 230-3 test ``test`` (module docstring): ``duration`` and ``interval`` in s."""
    if test not in TESTS:
        raise MachineDSLError(f"--iso230-3 {test!r}: one of {', '.join(TESTS)}")
    duration = TESTS[test].duration if duration is None else float(duration)
    if not np.isfinite(duration) or duration <= 0 or not np.isfinite(interval) or interval <= 0:
        raise MachineDSLError("--duration and --interval are seconds, > 0")
    if interval > duration:
        raise MachineDSLError(f"--interval {interval:g} s is longer than the test ({duration:g} s): the poses would be "
                              "read once — a thermal test reads them again and again")
    if test == "linear-axes":
        linear = _linear(machine)
        if not linear:
            raise MachineDSLError(f"--iso230-3 linear-axes: {machine.name} has no linear axis")
        axis = axis or linear[0]
        if axis not in linear:
            raise MachineDSLError(f"--axis {axis}: not a linear axis of {machine.name} ({', '.join(linear)})")
    elif axis is not None:
        raise MachineDSLError(f"--axis is the moving axis of --iso230-3 linear-axes, not of {test}")
    poses = [dict(p) for p in at] or default_poses(machine, test, tracker, axis)
    instrument = "tracker" if tracker else ("laser" if test == "linear-axes" else "five-point")
    if test == "linear-axes" and not tracker:
        from machinedsl.measure.simulate import measured_component

        components: tuple[str, ...] = (measured_component(machine, axis),)
    else:
        components = TRACKER if tracker else FIVE_POINT
    spacing = min(POSE_SPACING, interval / len(poses))
    cycles = np.arange(0.0, duration - (len(poses) - 1) * spacing + 1e-9, interval)  # every reading within the test
    n = len(cycles) * len(poses)
    inputs = {a: np.full(n, _middle(machine, a)) for a in machine.axis_names}
    for a in machine.axis_names:
        inputs[f"dir_{a}"] = np.ones(n)
    t = np.empty(n)
    line = np.empty(n, dtype=object)
    run = np.empty(n, dtype=object)
    for k, pose in enumerate(poses):
        rows = slice(k, n, len(poses))
        for a, value in pose.items():
            inputs[a][rows] = value
        t[rows] = cycles + k * spacing
        line[rows] = f"iso230-3 {test}: pose {k + 1}"
        run[rows] = [str(c + 1) for c in range(len(cycles))]
    inputs["t"] = t
    sigma = float((noise or {}).get(instrument, NOISE[instrument]))
    if not np.isfinite(sigma) or sigma <= 0:
        raise MachineDSLError(f"--noise {instrument}={sigma:g}: a standard deviation > 0 (um; urad for tilts)")
    return ThermalPlan(test, inputs, tuple(c for c in MEASURED if c in components), line, run, sigma,
                       _notes(machine, test, duration, interval, poses, instrument, axis))


def _notes(machine: Machine, test: str, duration: float, interval: float, poses: list, instrument: str,
           axis: str | None) -> tuple[str, ...]:
    hours = duration / 3600
    out = [f"test: ISO 230-3 {test} — {TESTS[test].help.split(':')[0]}; {len(poses)} fixed pose"
           f"{'s' if len(poses) > 1 else ''} read every {interval:g} s over {hours:.2f} h ({instrument})"]
    if test == "etve":
        out.append("between readings: the machine at rest — no axis motion, the spindle stopped, the shop as it is")
    elif test == "spindle":
        out.append(f"between readings: the spindle runs from t = 0 to {duration / 2:g} s ({hours / 2:.2f} h), then "
                   "stands still; no axis motion")
    else:
        lo, hi = _inside(machine, axis)
        out.append(f"between readings: {axis} runs its duty cycle between {lo:g} and {hi:g}, stopped at each target "
                   "to be read")
    if machine.sensors:
        out += [f'sensor: {s.name} "{s.label}" unit {s.unit}' if s.label else f"sensor: {s.name} unit {s.unit}"
                for s in machine.sensors]
    else:
        out.append(f"{machine.name} declares no sensor: log the temperatures in columns named T_* (machinedsl "
                   "iso230-3 reads them) or declare them in the machine (docs/thermal.md)")
    return tuple(out)


def _num(value: float) -> str:
    value = float(value)
    return "0" if value == 0 else f"{value:.12g}"


def planned_csv(machine: Machine, plan: ThermalPlan) -> str:
    """The planned file's text: units, the plan's notes, the header (axes, ``dir_``, ``t``, run, line, sigma, the
    components read, one column per sensor), the rows with the value and temperature cells empty."""
    sensors = list(machine.sensor_names)
    header = (list(machine.axis_names) + [f"dir_{a}" for a in machine.axis_names] + ["t", "run", "line", "sigma"]
              + list(plan.components) + sensors)
    out = [f"# units: length {machine.units.length}, angle {machine.units.angle}, error um, tilt urad",
           f"# planned by machinedsl plan --iso230-3 {plan.test} for {machine.name}; value and temperature cells "
           "empty: measure them (or machinedsl simulate TRUTH --poses THIS.csv --temperatures PROFILE.csv)"]
    out += [f"# {note}" for note in plan.notes]
    out.append(",".join(header))
    blank = [""] * (len(plan.components) + len(sensors))
    for i in range(plan.n_rows):
        cells = [_num(plan.inputs[a][i]) for a in machine.axis_names]
        cells += [_num(plan.inputs[f"dir_{a}"][i]) for a in machine.axis_names]
        cells += [_num(plan.inputs["t"][i]), str(plan.run[i]), str(plan.line[i]), _num(plan.sigma)]
        out.append(",".join(cells + blank))
    return "\n".join(out) + "\n"
