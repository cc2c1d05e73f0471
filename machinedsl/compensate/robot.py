"""Offline compensation by the inverse error matrices (seed 001, eq. 11), checked with the exact model.

For each target — given as the axis positions at which the *nominal* machine reaches it, so the target
pose is T(θ) of eq. 3 — the modified model of eq. 11,

    T_modified(θ) = A1 E1⁻¹ A2 E2⁻¹ ... A6 E6⁻¹ A7,

gives the pose to program offline. The controller, which knows only the nominal kinematics, turns it into
axis positions θ' = IK_nominal(T_modified(θ)) (solved here by Newton's method on the exact nominal model),
and the real machine then reaches T_we(θ') of eq. 7. To first order in the errors T_we(θ') = T(θ): the
remaining error is of second order (the product of the errors with the joint motion they cause).

Every error insertion of the machine is inverted (location and motion errors, both chains), with the
small transforms built as in ``ExactModel`` (rotation order x-y-z, seed 001 eq. 5). Units: axis positions
in the file's units; errors out in µm (position) and µrad (orientation), workpiece frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.kinematics.exact import ExactModel
from machinedsl.kinematics.transforms import np_rotvec
from machinedsl.model import Machine


@dataclass(frozen=True)
class InverseErrorCompensation:
    """Per target: the programmed pose, the axis positions the controller commands, and the errors."""

    target_pose: np.ndarray  # (N, 4, 4) T(θ), file length unit
    programmed_pose: np.ndarray  # (N, 4, 4) T_modified(θ) of eq. 11
    commanded: dict[str, np.ndarray]  # θ' by axis, file units
    error_before: np.ndarray  # (N, 6) T_we(θ) against the target, µm / µrad
    error_after: np.ndarray  # (N, 6) T_we(θ') against the target, µm / µrad
    iterations: int


def pose_difference(actual: np.ndarray, target: np.ndarray, length_to_um: float) -> np.ndarray:
    """(…, 6): position difference (µm) and rotation vector of R_actual·R_targetᵀ (µrad), workpiece frame."""
    position = (actual[..., :3, 3] - target[..., :3, 3]) * length_to_um
    rotation = np_rotvec(actual[..., :3, :3] @ np.swapaxes(target[..., :3, :3], -1, -2)) * 1e6
    return np.concatenate([position, rotation], axis=-1)


def modified_poses(model: ExactModel, inputs: Mapping[str, np.ndarray],
                   values: Mapping[str, float] | None = None) -> np.ndarray:
    """T_modified (…, 4, 4) of eq. 11: the chain with every error transform replaced by its inverse."""
    return model.poses(inputs, values, rotation="xyz", invert_errors=True)


def nominal_inverse(model: ExactModel, poses: np.ndarray, start: Mapping[str, np.ndarray],
                    length_scale: float = 1000.0, tol: float = 1e-12, max_iter: int = 30) -> tuple[dict, int]:
    """Axis positions at which the nominal machine reaches ``poses`` (…, 4, 4), by Newton from ``start``.

    The residual is (position / ``length_scale``, rotation vector in rad); the Jacobian by central differences.
    Raises MachineDSLError if some target does not converge (out of reach, singular pose).
    """
    machine = model.machine
    axes = list(machine.axis_names)
    q = np.stack([np.asarray(start[a], dtype=float) for a in axes], axis=-1)
    fixed = {k: v for k, v in start.items() if k not in axes}
    to_rad = float(machine.units.angle_to_rad)
    steps = np.array([1e-6 / to_rad if j.is_rotary else 1e-6 * length_scale for j in machine.axes])

    def residual(qq):
        inputs = dict(fixed, **{a: qq[..., i] for i, a in enumerate(axes)})
        d = pose_difference(model.poses(inputs, errors=False), poses, 1.0)
        return np.concatenate([d[..., :3] / length_scale, d[..., 3:] * 1e-6], axis=-1)

    for iteration in range(1, max_iter + 1):
        r = residual(q)
        if np.max(np.abs(r)) < tol:
            return {a: q[..., i] for i, a in enumerate(axes)}, iteration - 1
        jac = np.empty(r.shape + (len(axes),))
        for i in range(len(axes)):
            dq = np.zeros(len(axes))
            dq[i] = steps[i]
            jac[..., i] = (residual(q + dq) - residual(q - dq)) / (2 * steps[i])
        delta = (np.linalg.pinv(jac) @ r[..., None])[..., 0]  # least squares (square for a 6-axis robot)
        q = q - delta
    r = residual(q)
    if np.max(np.abs(r)) > 1e-9:
        raise MachineDSLError("the nominal inverse kinematics did not converge for some target (out of reach?)")
    return {a: q[..., i] for i, a in enumerate(axes)}, max_iter


def inverse_error_compensation(machine: Machine, targets: Mapping[str, np.ndarray],
                               values: Mapping[str, float] | None = None) -> InverseErrorCompensation:
    """Seed 001's offline compensation for targets given as nominal axis positions (see the module docstring).

    ``targets``: axis positions (file units) by axis name, arrays of one shape; other inputs (params) may
    be given too. ``values``: error-parameter overrides (by symbol, e.g. ``EX0A3_v``).
    """
    if not machine.terms:
        raise MachineDSLError(f"{machine.name} has no error terms: nothing to compensate")
    model = ExactModel(machine)
    target = model.poses(targets, errors=False)
    programmed = modified_poses(model, targets, values)
    commanded, iterations = nominal_inverse(model, programmed, targets)
    inputs_after = dict(targets, **commanded)
    to_um = float(machine.units.length_to_um)
    before = pose_difference(model.poses(targets, values, rotation="xyz"), target, to_um)
    after = pose_difference(model.poses(inputs_after, values, rotation="xyz"), target, to_um)
    return InverseErrorCompensation(target, programmed, commanded, before, after, iterations)


def inverse_error_points_table(machine: Machine, table, source: str, values: Mapping[str, float] | None = None):
    """``compensate --points IN --inverse-errors``: eq. 11's commands for the targets in ``table`` (a
    ``measure.table.Table``). Returns ``points.CompensatedPoints``-like (result, output CSV text, summary lines): the
    output keeps every input column and comment; the axis columns hold the commanded positions θ'."""
    from machinedsl.compensate.points import CompensatedPoints, refuse_non_finite
    from machinedsl.measure.table import format_table

    missing = [a for a in machine.axis_names if a not in table.columns]
    if missing:
        raise MachineDSLError(f"{source}: no column for axis {', '.join(missing)} (the header is {', '.join(table.header)})")
    if table.n_rows == 0:
        raise MachineDSLError(f"{source}: no rows")
    allowed = set(machine.axis_names) | {p.name for p in machine.params}
    inputs = {k: v for k, v in table.columns.items() if k in allowed}
    with np.errstate(over="ignore", invalid="ignore"):
        result = inverse_error_compensation(machine, inputs, values)
    refuse_non_finite(source, table, inputs, result.commanded, machine)
    columns = dict(table.columns)
    columns.update(result.commanded)
    comments = list(table.comments) + [
        f"# machinedsl compensate: commands by inverse error matrices (seed 001 eq. 11) for machine {machine.name}; "
        f"axis columns in {machine.units.length} / {machine.units.angle}"]
    before = np.linalg.norm(result.error_before[:, :3], axis=-1).max()
    after = np.linalg.norm(result.error_after[:, :3], axis=-1).max()
    summary = (f"{table.n_rows} targets, inverse error matrices (eq. 11): position error max {before:.3f} um -> "
               f"{after:.3f} um ({result.iterations} Newton iterations)",)
    return CompensatedPoints(result, format_table(columns, list(table.header), comments), summary)


def inverse_error_points_file(machine: Machine, source, output, values: Mapping[str, float] | None = None,
                              force: bool = False) -> str:
    """``compensate --points IN --inverse-errors`` from CSV ``source`` into ``output``; returns the summary."""
    from machinedsl.io import atomic_write, check_writable
    from machinedsl.measure.table import read_table

    check_writable(output, force)
    done = inverse_error_points_table(machine, read_table(source), str(source), values)
    atomic_write(output, done.text, force)
    return "\n".join(done.summary + (f"wrote {output}",))
