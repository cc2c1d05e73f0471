"""Corrected axis commands: the commands at which the machine, with its errors, reaches the intended pose.

Intended positions are given as axis commands q₀ (file units); the intended pose is the nominal pose at
q₀. Two modes:

* **position** (default): only the linear axes move; the rotary axes keep their commands. Each step is
  first order, Δq = −J⁺·r with J = ∂p/∂q_linear (nominal) and r the position residual of the actual
  machine at the current commands; it repeats (fixed-point iteration) until the change is below
  ``tol_um`` (1e-6 µm). Orientation errors are left as they are.
* **orientation** (seed 000 eq. 33–35): position and orientation together over all axes,
  [Δq] = −J_e⁺·[e_pos; e_rot], with J_e the 6 × n pose Jacobian (``pose_jacobian``), rows scaled to µm and
  µrad and columns to µm and µrad of axis motion. With fewer than six axes the spin about the tool axis
  (tool frame z) cannot be corrected and is left out of the residual. The pseudo-inverse is damped
  (λ² = (1 − (σ_min/σ₀)²)·σ₀² when the smallest singular value σ_min < σ₀): near a singular pose (e.g. a
  swivel head at A = 0, where C no longer turns the tool) the correction is limited there, and the pose
  is reported as ``limited``. A final position-only pass follows (through the linear axes, or through all
  axes on a machine without linear axes): where the pose cannot be reached, the position still is.

The actual pose comes from the exact model (``model="exact"``, default) or the first-order model
(``model="first-order"``: nominal pose plus the linear error). Units: axis commands in the file's
units; residuals in µm and µrad.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.kinematics.context import Context, context_of
from machinedsl.kinematics.inputs import normalize_inputs
from machinedsl.kinematics.transforms import np_rotvec, np_rotvec_matrix
from machinedsl.model import Machine

MODES = ("position", "orientation")
MODELS = ("exact", "first-order")
#: singular-value threshold of the scaled pose Jacobian below which the solution is damped
SIGMA0 = 0.02


@dataclass(frozen=True)
class Correction:
    """Result of a correction, arrays of the number of points N.

    ``commands``: corrected axis commands (file units) by axis name; ``before_um`` / ``after_um``:
    position error norm at the intended and at the corrected commands (µm); ``before_urad`` /
    ``after_urad``: orientation error norm (µrad, without the tool spin in orientation mode);
    ``limited``: poses where the damped solution limited the correction; ``iterations`` used.
    """

    commands: dict[str, np.ndarray]
    before_um: np.ndarray
    after_um: np.ndarray
    before_urad: np.ndarray
    after_urad: np.ndarray
    limited: np.ndarray
    iterations: int
    mode: str


class PoseSolver:
    """Actual and nominal poses and the nominal pose Jacobian of one machine at given error values.

    ``source``: the machine's evaluation context (or the machine, for a context of its own)."""

    def __init__(self, source: Machine | Context, values: Mapping[str, float] | None = None, model: str = "exact"):
        if model not in MODELS:
            raise MachineDSLError(f"unknown model {model!r}: use one of {', '.join(MODELS)}")
        self.context = context_of(source)
        self.machine = machine = self.context.machine
        self.values = dict(values or {})
        self.model = model
        self.exact = self.context.exact
        self.to_um = float(machine.units.length_to_um)
        self.angle_to_rad = float(machine.units.angle_to_rad)

    def nominal(self, inputs: Mapping[str, np.ndarray]) -> np.ndarray:
        """T_wt (N, 4, 4) without errors (position in the file's length unit)."""
        return self.exact.poses(inputs, self.values, errors=False)

    def actual(self, inputs: Mapping[str, np.ndarray]) -> np.ndarray:
        """T_wt (N, 4, 4) with the errors, by the chosen model."""
        if self.model == "exact":
            return self.exact.poses(inputs, self.values, errors=True)
        pose = self.nominal(inputs).copy()
        e = self.context.first_order().error(inputs, self.values)
        pose[..., :3, 3] += e[..., :3] / self.to_um
        pose[..., :3, :3] = np_rotvec_matrix(e[..., 3:] * 1e-6)[..., :3, :3] @ pose[..., :3, :3]
        return pose

    def jacobian(self, inputs: Mapping[str, np.ndarray]) -> np.ndarray:
        """(N, 6, n_axes): ∂(position [length unit], orientation [rad]) / ∂(axis [file unit]), nominal."""
        return self.context.pose_jacobian_at(inputs)

    def column_scale(self) -> np.ndarray:
        """Per axis: µm (linear) or µrad (rotary) per file unit of command."""
        return np.array([self.to_um if j.is_linear else self.angle_to_rad * 1e6 for j in self.machine.axes])


def _residual(solver: PoseSolver, target: np.ndarray, inputs: dict,
              orientation: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Position (µm) and orientation (µrad; None unless ``orientation``) residual of the actual pose against
    ``target`` poses."""
    pose = solver.actual(inputs)
    dp = (pose[..., :3, 3] - target[..., :3, 3]) * solver.to_um
    if not orientation:
        return dp, None
    dw = np_rotvec(pose[..., :3, :3] @ np.swapaxes(target[..., :3, :3], -1, -2)) * 1e6
    return dp, dw


def _damped_solve(a: np.ndarray, r: np.ndarray, sigma0: float, first: bool) -> tuple[np.ndarray, np.ndarray]:
    """Damped least squares z = argmin |a z − r|² + λ²|z|² per point, and whether λ > 0 (limited).

    Only the first step is damped; later steps (the fixed-point refinement) leave the directions with
    σ < σ₀ alone, so that repeating the step does not undo the damping."""
    u, s, vt = np.linalg.svd(a, full_matrices=False)
    smin = s[..., -1]
    lam2 = np.where(smin < sigma0, (1.0 - (smin / sigma0) ** 2) * sigma0**2, 0.0)
    if first:
        gain = s / (s**2 + lam2[..., None])
    else:
        gain = np.where(s < sigma0, 0.0, 1.0 / np.where(s < sigma0, 1.0, s))
    z = np.einsum("...ji,...j->...i", vt, gain * np.einsum("...ji,...j->...i", u, r))
    return z, smin < sigma0


def correct(machine: Machine | Context, intended: Mapping[str, np.ndarray], values: Mapping[str, float] | None = None,
            mode: str = "position", model: str = "exact", tol_um: float = 1e-6, max_iter: int = 50,
            solver: PoseSolver | None = None, single_step: bool = False, report: bool = True) -> Correction:
    """Corrected commands for the intended axis commands ``intended`` (by input name; see module docstring).

    ``single_step`` (orientation mode): one Jacobian pseudo-inverse step q' = q − J⁺ e, seed 000 eq. 35's
    compensation dosage, without the iteration and the final position refinement. ``report=False``: the commands
    only, the same numbers without the errors that are only reported (position mode: the orientation errors and the
    errors at the corrected commands are not evaluated, NaN)."""
    if mode not in MODES:
        raise MachineDSLError(f"unknown mode {mode!r}: use one of {', '.join(MODES)}")
    solver = solver or PoseSolver(machine, values, model)
    machine = solver.machine
    full, shape = normalize_inputs(machine, intended)
    inputs = {k: np.array(np.broadcast_to(np.asarray(v, dtype=float), shape)) for k, v in intended.items()}
    target = solver.nominal(inputs)
    axes = list(machine.axis_names)
    scale = solver.column_scale()
    linear = [k for k, j in enumerate(machine.axes) if j.is_linear]
    if mode == "position" and not linear:
        raise MachineDSLError(f"machine {machine.name} has no linear axes to correct the position with; "
                              "use --orientation (all axes)")
    spin_free = mode == "orientation" and len(axes) < 6
    orientation = report or mode == "orientation"
    dp, dw = _residual(solver, target, inputs, orientation)
    before_um = np.linalg.norm(dp, axis=-1)
    before_urad = _orientation_norm(dw, target, spin_free) if orientation else np.full(shape, np.nan)
    limited = np.zeros(shape, dtype=bool)
    iterations = 0
    if mode == "orientation":
        for step in range(1, (1 if single_step else max_iter) + 1):
            a = _scaled_jacobian(solver, inputs, scale)
            r = np.concatenate([dp, dw], axis=-1)
            if spin_free:
                proj = _spin_projector(target)
                a = np.concatenate([a[..., :3, :], proj @ a[..., 3:, :]], axis=-2)
                r = np.concatenate([dp, np.einsum("...ij,...j->...i", proj, dw)], axis=-1)
            z, lim = _damped_solve(a, -r, SIGMA0, step == 1)
            limited |= lim
            _move(inputs, axes, range(len(axes)), z, scale)
            dp, dw = _residual(solver, target, inputs)
            iterations += 1
            if np.max(np.abs(z), initial=0.0) < tol_um:
                break
    # position through the linear axes — also the last word in orientation mode, so that the position is met
    # where the pose could not be; a machine without linear axes (a robot) uses all axes, position first
    final = linear or list(range(len(axes)))
    # only the linear axes move from here on: where their Jacobian does not depend on them, one pseudo-inverse serves
    # every step (the same numbers as computing it again)
    fixed = bool(linear) and solver.context.linear_jacobian_is_fixed
    gain = None
    for _ in range(0 if single_step else max_iter if (linear or mode == "orientation") else 0):
        if linear:
            if gain is None or not fixed:
                gain = _pinv(_scaled_jacobian(solver, inputs, scale)[..., :3, final])
            z = -np.einsum("...ij,...j->...i", gain, dp)
        else:
            a = _scaled_jacobian(solver, inputs, scale)[..., :3, final]
            z, lim = _damped_solve(a, -dp, SIGMA0, False)
            limited |= lim
        _move(inputs, axes, final, z, scale)
        iterations += 1
        converged = np.max(np.abs(z), initial=0.0) < tol_um
        if converged and not report:
            break  # the errors there would only be reported
        dp, dw = _residual(solver, target, inputs, orientation)
        if converged:
            break
    commands = {a: inputs[a] for a in axes}
    if not report:
        nan = np.full(shape, np.nan)
        return Correction(commands, before_um, nan, before_urad, nan, limited, iterations, mode)
    return Correction(commands, before_um, np.linalg.norm(dp, axis=-1), before_urad,
                      _orientation_norm(dw, target, spin_free), limited, iterations, mode)


def _pinv(a: np.ndarray) -> np.ndarray:
    """Pseudo-inverses of the matrices ``a`` (..., m, n); one where they are all the same matrix (the linear axes of a
    machine whose rotary axes do not move, or that has none: the same numbers, computed once)."""
    flat = a.reshape(-1, *a.shape[-2:])
    if len(flat) > 1 and np.array_equal(flat, np.broadcast_to(flat[:1], flat.shape)):
        return np.broadcast_to(np.linalg.pinv(flat[:1]).reshape(a.shape[-2:][::-1]), a.shape[:-2] + a.shape[-2:][::-1])
    return np.linalg.pinv(a)


def _scaled_jacobian(solver: PoseSolver, inputs: dict, scale: np.ndarray) -> np.ndarray:
    """Pose Jacobian with rows in µm, µrad and columns per µm / µrad of axis motion."""
    rows = np.array([solver.to_um] * 3 + [1e6] * 3)
    return solver.jacobian(inputs) * (rows[:, None] / scale[None, :])


def _move(inputs: dict, axes: list[str], which, z: np.ndarray, scale: np.ndarray) -> None:
    for col, k in enumerate(which):
        inputs[axes[k]] = inputs[axes[k]] + z[..., col] / scale[k]


def _spin_projector(target: np.ndarray) -> np.ndarray:
    """I − a aᵀ with a the tool axis (tool frame z) in the workpiece frame: removes the tool spin."""
    a = target[..., :3, 2]
    return np.eye(3) - a[..., :, None] * a[..., None, :]


def _orientation_norm(dw: np.ndarray, target: np.ndarray, spin_free: bool) -> np.ndarray:
    if spin_free:
        dw = np.einsum("...ij,...j->...i", _spin_projector(target), dw)
    return np.linalg.norm(dw, axis=-1)


def refuse_non_finite(source, table, inputs: Mapping[str, np.ndarray], commands: Mapping[str, np.ndarray],
                      machine: Machine) -> None:
    """MachineDSLError at the first row (FILE:LINE) whose corrected command is not a finite number; nothing written."""
    bad = np.zeros(table.n_rows, dtype=bool)
    for column in commands.values():
        bad |= ~np.isfinite(column)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        line = int(table.file_lines[k])
        where = ", ".join(f"{a} = {inputs[a][k]:g}" for a in machine.axis_names)
        raise MachineDSLError(f"{source}:{line}: the model's error is not a finite number at {where} "
                              f"({int(bad.sum())} rows in all) — the position lies far outside what the model was "
                              "made for; nothing was written")


@dataclass(frozen=True)
class CompensatedPoints:
    """Corrected commands for a table of intended positions: the correction (arrays), the output CSV text (every
    input column and comment kept, axis columns holding the corrected commands; in orientation mode a column
    ``limited``) and the summary lines."""

    correction: Correction
    text: str
    summary: tuple[str, ...]


def compensate_points_table(machine: Machine, table, source: str, values: Mapping[str, float] | None = None,
                            mode: str = "position", model: str = "exact", single_step: bool = False) -> CompensatedPoints:
    """Corrected commands for the intended positions in ``table`` (a ``measure.table.Table``; ``source`` names it in
    messages)."""
    from machinedsl.measure.table import format_table

    allowed = set(machine.inputs) | {f"dir_{a}" for a in machine.axis_names} | {"t"}
    missing = [a for a in machine.axis_names if a not in table.columns]
    if missing:
        raise MachineDSLError(f"{source}: no column for axis {', '.join(missing)} (the header is {', '.join(table.header)})")
    unread = [s for s in machine.used_sensors if s not in table.columns]
    if unread:  # the machine's state is read, never guessed (docs/thermal.md)
        raise MachineDSLError(f"{source}: no column for sensor {', '.join(unread)} — the machine's terms depend on "
                              f"{'them' if len(unread) > 1 else 'it'}; give the reading of each point "
                              f"({', '.join(machine.sensor(s).unit for s in unread)}) in a column of that name "
                              f"(the header is {', '.join(table.header)})")
    if table.n_rows == 0:
        raise MachineDSLError(f"{source}: no rows")
    inputs = {k: v for k, v in table.columns.items() if k in allowed}
    with np.errstate(over="ignore", invalid="ignore"):
        result = correct(machine, inputs, values, mode=mode, model=model, single_step=single_step)
    refuse_non_finite(source, table, inputs, result.commands, machine)
    columns = dict(table.columns)
    columns.update(result.commands)
    header = list(table.header)
    if mode == "orientation":
        columns["limited"] = result.limited.astype(float)
        if "limited" not in header:
            header.append("limited")
    comments = list(table.comments) + [
        f"# machinedsl compensate: corrected commands for machine {machine.name} ({mode}, {model} model); "
        f"axis columns in {machine.units.length} / {machine.units.angle}",
    ]
    lines = [f"{table.n_rows} points, {mode} mode: position error max {result.before_um.max():.3f} um -> "
             f"{result.after_um.max():.2e} um ({result.iterations} iterations)"]
    if mode == "orientation":
        lines.append(f"orientation error max {result.before_urad.max():.3f} urad -> {result.after_urad.max():.3f} urad"
                     + (" (tool spin excluded)" if len(machine.axis_names) < 6 else ""))
        rows = [str(i + 1) for i in np.flatnonzero(result.limited)]
        if rows:
            lines.append(f"correction limited near a singular pose at {len(rows)} points (data rows "
                         f"{', '.join(rows[:20])}{', ...' if len(rows) > 20 else ''}); see column 'limited'")
    return CompensatedPoints(result, format_table(columns, header, comments), tuple(lines))


def compensate_points_file(machine: Machine, source, output, values: Mapping[str, float] | None = None,
                           mode: str = "position", model: str = "exact", force: bool = False,
                           single_step: bool = False) -> str:
    """Read intended positions from CSV ``source``, write corrected commands to ``output``; returns a summary
    (see :func:`compensate_points_table`)."""
    from machinedsl.io import atomic_write, check_writable
    from machinedsl.measure.table import read_table

    check_writable(output, force)
    done = compensate_points_table(machine, read_table(source), str(source), values, mode, model, single_step)
    atomic_write(output, done.text, force)
    return "\n".join(done.summary + (f"wrote {output}",))
