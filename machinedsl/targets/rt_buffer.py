"""Target ``rt-buffer``: seed 003's compensation buffer — a static C table on a grid over the three linear axes
and a trilinear lookup for a real-time controller.

The buffer holds 4 × (Nx+1)(Ny+1)(Nz+1) values (seed 003 §4.1). At each grid node, the four values are:

  0..2  Δx, Δy, Δz: the compensation (the negative of the first-order position error of the tool relative to
        the workpiece, workpiece frame), µm — add them to the commanded position (seed 003: Pos + Δ_comp);
  3     |ω|: the magnitude of the orientation error at the node, µrad — what X, Y, Z cannot compensate,
        for the controller to monitor or limit (the paper does not say what its fourth value is).

The table is evaluated with the rotary axes held at fixed positions (default 0; option ``at``, ``--at A=90,C=0``),
at t = 0, and with every approach direction dir_<AXIS> = 0: the mean of the two directions, so backlash
(b/2·dir) stays out of the table and is left to the controller's reversal compensation.

The grid: option ``grid`` = (Nx, Ny, Nz) intervals (``--grid 24,20,16``), or chosen per axis so that the interpolation
error of Δx, Δy, Δz stays below option ``tol`` (µm, default 0.5; the 4th value does not drive the grid). The
stated tolerances (``RtBuffer.tolerance`` in µm for Δx, Δy, Δz and ``orientation_tolerance`` in µrad for |ω|,
also in the generated header) are 1.25 × the largest difference between the trilinear lookup and the
first-order model at the check points (cell centres and edge midpoints, up to 20 000 of them, and 4 000
random points).

The lookup: no dynamic memory, no mutable state, a fixed number of operations (clamp, 8 corners, 4 values);
it returns 1 when a position was outside the table and was clamped to its edge, else 0.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.model import Machine
from machinedsl.targets.base import Target, banner_lines
from machinedsl.targets.options import TableOptions, option
from machinedsl.targets.tables import refuse_sensors

MAX_INTERVALS = 128


@dataclass(frozen=True)
class RtBufferOptions(TableOptions):
    """The buffer: scalar type, grid, the positions of the axes it does not span."""

    float32: bool = option(False, "single precision table and lookup (float, F literals)", flag="--float")
    grid: tuple[int, ...] | None = option(None, "intervals along the three grid axes, e.g. 24,20,16 (default: chosen "
                                                "for --tol)")
    at: Mapping[str, float] | None = option(None, "positions of the other axes (and values of params) the table "
                                                  "is evaluated at, e.g. A=90,C=0 (default: 0)")

    def check(self) -> None:
        super().check()
        if self.grid is not None and (len(self.grid) != 3 or min(self.grid) < 1 or max(self.grid) > 4096):
            raise MachineDSLError("rt-buffer: --grid takes three interval counts between 1 and 4096")


@dataclass(frozen=True)
class RtBuffer:
    """The table and its grid: ``values`` (Nx+1, Ny+1, Nz+1, 4) as described in the module docstring."""

    axes: tuple[str, str, str]
    lo: np.ndarray  # (3,) file length unit
    hi: np.ndarray
    intervals: tuple[int, int, int]
    values: np.ndarray
    fixed: dict[str, float]  # the other inputs held constant
    tolerance: float  # µm, stated interpolation tolerance of Δx, Δy, Δz (see the module docstring)
    orientation_tolerance: float  # µrad, the same for the 4th value |ω|

    @property
    def step(self) -> np.ndarray:
        return (self.hi - self.lo) / np.array(self.intervals)

    @property
    def size(self) -> int:
        return int(self.values.size)


def grid_axes(machine: Machine) -> tuple[str, str, str]:
    """The three linear axes the table spans: X, Y, Z if the machine has them, else its linear axes in order."""
    linear = [j.axis for j in machine.axes if j.is_linear]
    if {"X", "Y", "Z"} <= set(linear):
        return ("X", "Y", "Z")
    if len(linear) != 3:
        raise MachineDSLError(f"rt-buffer needs three linear axes; {machine.name} has {len(linear)}")
    return tuple(linear)  # type: ignore[return-value]


class _Field:
    """Compensation and orientation-error magnitude at arrays of grid-axis positions."""

    def __init__(self, machine: Machine, options: RtBufferOptions, model: FirstOrderModel | None = None):
        self.machine = machine
        self.model = model or FirstOrderModel(machine)
        self.axes = grid_axes(machine)
        at = dict(options.at or {})
        unknown = set(at) - set(machine.axis_names) - {p.name for p in machine.params}
        if unknown:
            raise MachineDSLError(f"rt-buffer: 'at' names unknown inputs: {', '.join(sorted(unknown))}")
        self.fixed = {a: float(at.get(a, 0.0)) for a in machine.axis_names if a not in self.axes}
        self.fixed.update({f"dir_{a}": 0.0 for a in machine.direction_axes})
        self.fixed.update({k: float(v) for k, v in at.items() if k not in machine.axis_names})
        self.values = dict(options.values or {})
        missing = [p.symbol for p in machine.parameters if p.value is None and p.symbol not in self.values]
        if missing:
            shown = ", ".join(missing[:4]) + (", ..." if len(missing) > 4 else "")
            raise MachineDSLError(f"rt-buffer needs a value for every error parameter; {len(missing)} of {machine.name} "
                                  f"are still to be fitted ({shown}): fit first (machinedsl fit FILE DATA -o FITTED)")

    def __call__(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        inputs = dict(self.fixed)
        inputs.update(dict(zip(self.axes, np.broadcast_arrays(x, y, z))))
        e = self.model.error(inputs, self.values)
        return np.concatenate([-e[..., :3], np.linalg.norm(e[..., 3:], axis=-1, keepdims=True)], axis=-1)


def trilinear(buffer: RtBuffer, points: np.ndarray) -> np.ndarray:
    """The lookup in numpy (the generated C does the same): points (N, 3) -> (N, 4), clamped to the grid."""
    n = np.array(buffer.intervals)
    s = np.clip((np.asarray(points, dtype=float) - buffer.lo) / buffer.step, 0, n)
    i = np.minimum(s.astype(int), n - 1)
    f = s - i
    out = np.zeros((len(s), 4))
    for corner in range(8):
        d = np.array([(corner >> 2) & 1, (corner >> 1) & 1, corner & 1])
        w = np.prod(np.where(d == 1, f, 1 - f), axis=1)
        idx = i + d
        out += w[:, None] * buffer.values[idx[:, 0], idx[:, 1], idx[:, 2]]
    return out


def _nodes(lo, hi, n):
    return np.linspace(lo, hi, n + 1)


def _axis_intervals(field: _Field, lo, hi, axis: int, budget: float) -> int:
    """Fewest intervals along ``axis`` whose midpoint interpolation error is below ``budget`` (µm)."""
    probes = [np.linspace(lo[k], hi[k], 7) for k in range(3)]
    n = 4
    while True:
        nodes = _nodes(lo[axis], hi[axis], n)
        mids = 0.5 * (nodes[:-1] + nodes[1:])
        grids = list(probes)
        grids[axis] = np.concatenate([nodes, mids])
        mesh = np.meshgrid(*grids, indexing="ij")
        f = field(*mesh)
        f = np.moveaxis(f, axis, 0)
        interpolated = 0.5 * (f[: n] + f[1: n + 1])
        miss = np.abs(f[n + 1:, ..., :3] - interpolated[..., :3]).max()  # the compensation, µm
        if miss <= budget or n >= MAX_INTERVALS:
            return n
        n = min(2 * n, MAX_INTERVALS)


def build_buffer(machine: Machine, options: RtBufferOptions, model: FirstOrderModel | None = None) -> RtBuffer:
    """The table for ``machine`` (see the module docstring for its content, grid and stated tolerance).

    ``model``: the machine's FirstOrderModel, if one is at hand (compiling it is the slow part).
    """
    field = _Field(machine, options, model)
    joints = [machine.axis(a) for a in field.axes]
    if any(j.range is None for j in joints):
        raise MachineDSLError("rt-buffer needs a range on each of " + ", ".join(field.axes))
    lo = np.array([float(j.range[0]) for j in joints])
    hi = np.array([float(j.range[1]) for j in joints])
    if options.grid is not None:
        intervals = tuple(int(v) for v in options.grid)
    else:
        intervals = tuple(_axis_intervals(field, lo, hi, k, options.tol / 3) for k in range(3))
    mesh = np.meshgrid(*[_nodes(lo[k], hi[k], intervals[k]) for k in range(3)], indexing="ij")
    values = field(*mesh)
    buffer = RtBuffer(field.axes, lo, hi, intervals, values, field.fixed, 0.0, 0.0)
    points = check_points(buffer)
    miss = np.abs(trilinear(buffer, points) - field(*points.T)).max(axis=0)
    return RtBuffer(field.axes, lo, hi, intervals, values, field.fixed, 1.25 * float(miss[:3].max()) + 1e-9,
                    1.25 * float(miss[3]) + 1e-9)


def check_points(buffer: RtBuffer, n_random: int = 4000, limit: int = 20000) -> np.ndarray:
    """Cell centres and edge midpoints (up to ``limit``) and random points inside the table."""
    halves = [np.linspace(buffer.lo[k], buffer.hi[k], 2 * buffer.intervals[k] + 1) for k in range(3)]
    mesh = np.stack(np.meshgrid(*halves, indexing="ij"), axis=-1).reshape(-1, 3)
    if len(mesh) > limit:
        mesh = mesh[np.random.default_rng(0).choice(len(mesh), limit, replace=False)]
    rng = np.random.default_rng(1)
    random = buffer.lo + (buffer.hi - buffer.lo) * rng.random((n_random, 3))
    return np.vstack([mesh, random])


def c_literal(value: float, float32: bool) -> str:
    """A C floating constant that reads back to ``value`` (``F`` suffix in single precision)."""
    text = f"{value:.9g}" if float32 else f"{value:.17g}"
    if not any(ch in text for ch in ".e"):
        text += ".0"
    return text + ("F" if float32 else "")


def c_identifier(name: str) -> str:
    ident = re.sub(r"\W", "_", name)
    return ident if re.match(r"[A-Za-z_]", ident) else f"m_{ident}"


class RtBufferTarget(Target):
    name = "rt-buffer"
    summary = "seed 003's compensation buffer: static C table 4 x (Nx+1)(Ny+1)(Nz+1) and a trilinear lookup"
    template_folder = "rt-buffer"
    Options = RtBufferOptions
    files = ("{name}_rt_buffer.h", "{name}_rt_buffer.c")

    def render(self, machine: Machine, options: RtBufferOptions) -> dict[str, str]:
        refuse_sensors(machine, self.name)
        return self.render_buffer(machine, build_buffer(machine, options), options)

    def render_buffer(self, machine: Machine, buffer: RtBuffer, options: RtBufferOptions) -> dict[str, str]:
        """The header and C file of an already built ``buffer``."""
        prefix = f"{c_identifier(machine.name)}_rt"
        fmt = (lambda v: c_literal(v, True)) if options.float32 else (lambda v: c_literal(v, False))
        rows = [", ".join(fmt(float(v) + 0.0) for v in node) for node in buffer.values.reshape(-1, 4)]  # no -0
        context = {
            "banner": banner_lines(machine),
            "prefix": prefix,
            "macro": prefix.upper(),
            "real": "float" if options.float32 else "double",
            "axes": buffer.axes,
            "length_unit": machine.units.length,
            "n": buffer.intervals,
            "lo": [fmt(v) for v in buffer.lo],
            "inv_step": [fmt(1.0 / s) for s in buffer.step],
            "one": fmt(1.0),
            "zero": fmt(0.0),
            "rows": rows,
            "size": buffer.size,
            "tolerance": f"{buffer.tolerance:.3g}",
            "orientation_tolerance": f"{buffer.orientation_tolerance:.3g}",
            "fixed": ", ".join(f"{k} = {v:g}" for k, v in buffer.fixed.items()) or "none",
        }
        env = self.environment()
        header = f"{prefix}_buffer.h"
        return {
            header: env.get_template("rt_buffer.h.j2").render(**context, header=header),
            f"{prefix}_buffer.c": env.get_template("rt_buffer.c.j2").render(**context, header=header),
        }
