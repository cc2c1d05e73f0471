"""Shared pieces of the controller-table targets (LinuxCNC, ISG, Siemens, Fanuc).

A table holds compensation values at equidistant points of an axis (or a grid of axes); the controller
interpolates between them. The spacing is chosen as the widest whose interpolation error, checked on a
fine grid, stays under the tolerance (``TableOptions.tol``, µm; µrad for angular values), and reported in
every table's header. Compensation values are the negative of errors (docs/conventions.md) unless a
controller's own convention says otherwise; every header states which.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.kinematics.context import Context, context_of
from machinedsl.model import Machine
from machinedsl.targets.base import Target, banner_lines
from machinedsl.targets.code import refuse_sensor_terms
from machinedsl.targets.options import Options, TableOptions


class TableWarning(UserWarning):
    """A table could not meet the tolerance within the controller's limits (points, value range)."""


@dataclass(frozen=True)
class Spacing:
    """Equidistant points lo..hi: ``n`` points, ``step`` apart; ``error`` the interpolation error reached."""

    lo: float
    hi: float
    n: int
    error: float

    @property
    def step(self) -> float:
        return (self.hi - self.lo) / (self.n - 1)

    @property
    def points(self) -> np.ndarray:
        return np.linspace(self.lo, self.hi, self.n)


def interpolation_error(f: Callable[[np.ndarray], np.ndarray], lo: float, hi: float, n: int,
                        fine: int = 16) -> float:
    """Largest deviation of the piecewise-linear interpolant through n equidistant points from f (values (M, ...))."""
    nodes = np.linspace(lo, hi, n)
    x = np.linspace(lo, hi, (n - 1) * fine + 1)
    fx = np.asarray(f(x), dtype=float).reshape(len(x), -1)
    fn = fx[::fine]
    lin = np.stack([np.interp(x, nodes, fn[:, k]) for k in range(fn.shape[1])], axis=-1)
    return float(np.max(np.abs(lin - fx))) if fx.size else 0.0


def choose_spacing(f: Callable[[np.ndarray], np.ndarray], lo: float, hi: float, tol: float,
                   max_points: int | None = None, what: str = "table", modulo: bool = False) -> Spacing:
    """The fewest equidistant points whose linear interpolation of f stays within 0.9 · tol (f's units; the
    rest of tol is kept for the output's rounding and what falls between the fine grid's samples).

    With ``max_points`` the table is capped there and a TableWarning says how many points the tolerance
    would need. ``modulo``: the last point repeats the first one a period later (a full turn)."""
    if not tol > 0:
        raise MachineDSLError(f"{what}: the tolerance must be positive")

    def err(n: int) -> float:
        return interpolation_error(f, lo, hi, n)

    target = 0.9 * tol
    n = 2
    while err(n) > target:
        n = 2 * n - 1
        if n > 1_000_001:
            raise MachineDSLError(f"{what}: no spacing meets {tol:g} within a million points")
    low = (n + 1) // 2 if n > 2 else 2
    while low < n:  # fewest points: bisect between the last failing and the first passing count
        mid = (low + n) // 2
        if err(mid) <= target:
            n = mid
        else:
            low = mid + 1
    if max_points is not None and n > max_points:
        warnings.warn(TableWarning(f"{what}: the model needs {n} points for {tol:g}, the controller takes "
                                   f"{max_points}; the table uses {max_points} (error {err(max_points):.3g})"),
                      stacklevel=3)
        n = max_points
    return Spacing(lo, hi, n, err(n))


#: why a table target refuses a term that depends on a sensor (docs/codegen.md, "Compensation from sensors")
TABLE_SENSOR_REASON = ("a table holds values computed once, at generation, for the axis positions only: it cannot "
                       "follow a temperature")


def refuse_sensors(machine: Machine, target: str) -> None:
    """Refuse a machine with a sensor-driven term, located at the term's model, naming the term and the sensor."""
    refuse_sensor_terms(machine, target, TABLE_SENSOR_REASON)


def require_values(machine: Machine, options: Options) -> dict[str, float]:
    """Error-parameter values for a table: the file's, overridden by ``options.values``; all must be known."""
    values = dict(options.values or {})
    missing = [p.symbol for p in machine.parameters if p.value is None and p.symbol not in values]
    if missing:
        raise MachineDSLError(f"a compensation table needs every error value; {len(missing)} parameters of "
                              f"{machine.name} have none (e.g. {missing[0]}): fit the machine first")
    return values


class AxisErrors:
    """The errors of one machine at given values, seen one axis at a time (the other axes at 0).

    ``source``: the machine's evaluation context (or the machine, for a context of its own)."""

    def __init__(self, source: Machine | Context, values: Mapping[str, float]):
        self.context = context_of(source)
        self.machine = machine = self.context.machine
        self.values = dict(values)
        self.model = self.context.first_order()
        self.to_um = float(machine.units.length_to_um)
        self.mm_per_unit = float(machine.units.factor("length"))
        self.deg_per_unit = float(machine.units.angle_to_rad) * 180.0 / math.pi

    def inputs(self, axis: str, q: np.ndarray, direction: float = 1.0, others: Mapping[str, float] | None = None) -> dict:
        q = np.asarray(q, dtype=float)
        out = {a: np.full(q.shape, float((others or {}).get(a, 0.0))) for a in self.machine.axis_names}
        out[axis] = q
        for a in self.machine.direction_axes:
            out[f"dir_{a}"] = np.full(q.shape, direction)
        return out

    def jacobian(self, point: Mapping[str, float] | None = None) -> np.ndarray:
        """6 × n pose Jacobian at a pose (default: all axes 0): position (file length unit), orientation (rad)."""
        point = point or {}
        return self.context.pose_jacobian_at({a: float(point.get(a, 0.0)) for a in self.machine.axis_names})

    def along_axis(self, axis: str, q: np.ndarray, direction: float = 1.0) -> np.ndarray:
        """Error of ``axis``'s own motion at q, in the axis's command unit (file length or angle unit):
        the projection of the volumetric error (other axes at 0) on the axis's motion, divided by its rate.
        The command correction is its negative."""
        k = self.machine.axis_names.index(axis)
        col = self.jacobian()[:, k]
        e = self.model.error(self.inputs(axis, q, direction), self.values)
        if self.machine.axis(axis).is_linear:
            c = col[:3]
            return (e[..., :3] @ c) / (c @ c) / self.to_um
        w = col[3:]
        return (e[..., 3:] @ w) * 1e-6 / (w @ w)

    def across(self, axis: str, other: str, q: np.ndarray, direction: float = 1.0) -> np.ndarray:
        """Error seen along linear axis ``other``'s motion while ``axis`` moves (others at 0), in ``other``'s
        command unit: straightness and squareness of ``axis`` as the cross-axis table of a controller."""
        k = self.machine.axis_names.index(other)
        c = self.jacobian()[:3, k]
        e = self.model.error(self.inputs(axis, q, direction), self.values)
        return (e[..., :3] @ c) / (c @ c) / self.to_um

    def to_mm(self, value: np.ndarray | float) -> np.ndarray:
        return np.asarray(value) * self.mm_per_unit

    def to_deg(self, value: np.ndarray | float) -> np.ndarray:
        return np.asarray(value) * self.deg_per_unit

    def position_unit(self, axis: str) -> str:
        return "mm" if self.machine.axis(axis).is_linear else "deg"

    def to_output(self, axis: str, value):
        """Axis values (file units) in the controller's unit: mm for linear axes, deg for rotary ones."""
        return self.to_mm(value) if self.machine.axis(axis).is_linear else self.to_deg(value)

    def tol_in_axis_units(self, axis: str, tol_um: float) -> float:
        """The tolerance (µm at the tool; µrad for a rotary axis) in the axis's own command unit."""
        k = self.machine.axis_names.index(axis)
        col = self.jacobian()[:, k]
        if self.machine.axis(axis).is_linear:
            return tol_um / self.to_um / float(np.linalg.norm(col[:3]))
        return tol_um * 1e-6 / float(np.linalg.norm(col[3:]))


def axis_range(machine: Machine, axis: str) -> tuple[float, float]:
    joint = machine.axis(axis)
    if joint.range is None:
        raise MachineDSLError(f"axis {axis} has no range: a table needs one (`range LO .. HI`)")
    return float(joint.range[0]), float(joint.range[1])


def is_full_turn(machine: Machine, axis: str) -> bool:
    """A rotary axis whose range is a whole turn (360°): its tables wrap around."""
    joint = machine.axis(axis)
    if not joint.is_rotary or joint.range is None:
        return False
    span_deg = (joint.range[1] - joint.range[0]) * float(machine.units.angle_to_rad) * 180 / math.pi
    return abs(span_deg - 360.0) < 1e-9


def fmt(value: float, decimals: int = 6) -> str:
    """A fixed-point number without a negative zero; a non-finite value is refused, never written."""
    if not math.isfinite(value):
        raise MachineDSLError(f"a table value is not a finite number ({value}): the model overflows inside the "
                              "axis ranges; check the known values and their units")
    text = f"{value:.{decimals}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


class TableTarget(Target):
    """Base of the table targets: templates under ``templates/<name>/``; header lines shared."""

    Options = TableOptions

    def header(self, machine: Machine, options: TableOptions) -> list[str]:
        return banner_lines(machine) + [f"tolerance: {options.tol:g} um (interpolation error of every table below it)"]

    def warn(self, message: str) -> None:
        warnings.warn(TableWarning(message), stacklevel=3)
