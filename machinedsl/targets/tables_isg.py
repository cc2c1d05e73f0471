"""``isg``: Beckhoff/ISG volumetric-compensation tables — the component errors of every axis.

One CSV per axis, ``ISG_<AXIS>.csv``: the argument column (the axis position, mm or deg) and one column
per motion-error term of that axis named by its ISO 230-1 symbol (EXX, EYX, ..., ECX), values in mm
(translational) and rad (angular), as measured: actual minus nominal, in the functional sign convention
(the effect on the tool relative to the workpiece). The controller interpolates linearly and computes
the volumetric compensation itself. Axes with direction-dependent terms (backlash) get a second file
``ISG_<AXIS>_neg.csv`` for the negative approach direction. Location errors (squareness, rotary-axis
offsets and tilts) are constants in ``ISG_location.csv``. Spacing per axis: the interpolation error of
its terms, each times its largest effect at the tool over the workspace, adds up to at most
tol / (number of axes) — so the volumetric error from all tables stays under tol.
"""

from __future__ import annotations

import numpy as np

from machinedsl.compensate.values import workspace_grid
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.model import Machine
from machinedsl.targets.options import TableOptions
from machinedsl.targets.tables import TableTarget, axis_range, choose_spacing, fmt, refuse_sensors, require_values
from machinedsl.terms.base import DIRECTION, TIME, Q


def _term_scale(machine: Machine, term_translational: bool) -> float:
    """File term unit -> mm (translational) or rad (angular)."""
    u = machine.units
    return float(u.error_to_um) * 1e-3 if term_translational else float(u.tilt_to_urad) * 1e-6


def tabulated_terms(machine: Machine) -> tuple[dict[str, list], list, list]:
    """Motion terms per axis that a per-axis table can hold, the location terms, and the rest (skipped)."""
    per_axis: dict[str, list] = {a: [] for a in machine.axis_names}
    location, skipped = [], []
    for term in machine.terms:
        if not machine.axis_side(term.axis).acts:
            continue
        if term.is_location:
            if all(not (use.basis.expression.free_symbols & {Q, TIME, DIRECTION}) for use in term.models):
                location.append(term)
            else:
                skipped.append(term)
        elif all(use.variable == term.axis and not use.basis.uses_time and not use.basis.axes for use in term.models):
            per_axis[term.axis].append(term)
        else:
            skipped.append(term)
    return per_axis, location, skipped


def _axis_inputs(machine: Machine, axis: str, q: np.ndarray, direction: float) -> dict[str, np.ndarray]:
    """``axis`` at the positions ``q``, every other axis at 0, every approach direction ``direction``."""
    inputs = {a: np.zeros_like(q) for a in machine.axis_names}
    inputs[axis] = q
    for a in machine.direction_axes:
        inputs[f"dir_{a}"] = np.full(q.shape, direction)
    return inputs


def _levers(machine: Machine, model: FirstOrderModel) -> np.ndarray:
    """Largest effect at the tool of one unit of each term over the workspace (µm or µrad per term unit)."""
    cols = model.columns(workspace_grid(machine, 4))
    return np.maximum(np.linalg.norm(cols[:, :3, :], axis=1), np.linalg.norm(cols[:, 3:, :], axis=1)).max(axis=0)


class ISGVolumetric(TableTarget):
    name = "isg"
    summary = "Beckhoff/ISG volumetric compensation: component-error tables per axis (ISO symbols, mm/rad)"
    template_folder = "isg"
    files = ("ISG_{axis}.csv", "ISG_{axis}_neg.csv", "ISG_location.csv")

    def render(self, machine: Machine, options: TableOptions) -> dict[str, str]:
        refuse_sensors(machine, self.name)
        values = require_values(machine, options)
        model = FirstOrderModel(machine)
        per_axis, location, skipped = tabulated_terms(machine)
        lever = _levers(machine, model)
        axes = [a for a in machine.axis_names if per_axis[a]]
        base = self.header(machine, options)
        if skipped:
            base.append("not in these tables (a function of another axis or of time): " + ", ".join(t.name for t in skipped))
        files: dict[str, str] = {}
        for axis in axes:
            files.update(self.axis_files(machine, model, values, axis, per_axis[axis], lever,
                                         options.tol / len(axes), base))
        if location:
            files["ISG_location.csv"] = self.location_file(machine, model, values, location, base)
        return files

    def axis_files(self, machine: Machine, model: FirstOrderModel, values: dict[str, float], axis: str, terms: list,
                   lever: np.ndarray, budget: float, base: list[str]) -> dict[str, str]:
        """``ISG_<AXIS>.csv`` (and ``_neg`` for direction-dependent terms): the terms of ``axis`` at a spacing
        whose volumetric interpolation error stays within ``budget`` µm."""
        names = [t.name for t in machine.terms]
        idx = [names.index(t.name) for t in terms]
        lo, hi = axis_range(machine, axis)
        directions = [1.0, -1.0] if any(u.basis.uses_direction for t in terms for u in t.models) else [1.0]

        def effect(q):
            return np.concatenate([model.term_values(_axis_inputs(machine, axis, q, d), values)[..., idx]
                                   * lever[idx] * len(idx) for d in directions], axis=-1)

        spacing = choose_spacing(effect, lo, hi, budget, what=f"isg {axis}")
        q = spacing.points
        joint = machine.axis(axis)
        arg_scale = float(machine.units.factor("length")) if joint.is_linear else \
            float(machine.units.angle_to_rad) * 180 / np.pi
        unit = "mm" if joint.is_linear else "deg"
        files = {}
        for d in directions:
            tv = model.term_values(_axis_inputs(machine, axis, q, d), values)[..., idx]
            rows = [[fmt(qq * arg_scale, 6)] + [f"{v * _term_scale(machine, t.translational):.9e}"
                                                for v, t in zip(row, terms)] for qq, row in zip(q, tv)]
            suffix = "" if d > 0 else "_neg"
            header = base + [
                f"ISG volumetric compensation, axis {axis}{' (negative approach direction)' if d < 0 else ''}: "
                f"component errors of {axis} over its position (ISO 230-1 symbols)",
                f"argument: {axis} in {unit}; values: translational errors in mm, angular errors in rad",
                "sign: error = actual minus nominal, the effect on the tool relative to the workpiece "
                "(functional convention); the controller applies the negative",
                f"spacing: {fmt(spacing.step * arg_scale, 6)} {unit}, {spacing.n} points, linear interpolation; "
                f"volumetric interpolation error of this axis at most {spacing.error:.3g} um (budget {budget:.3g} um)",
            ]
            files[f"ISG_{axis}{suffix}.csv"] = self.environment().get_template("table.j2").render(
                header=header, columns=[axis] + [t.name for t in terms], rows=rows)
        return files

    def location_file(self, machine: Machine, model: FirstOrderModel, values: dict[str, float], location: list,
                      base: list[str]) -> str:
        """``ISG_location.csv``: the constant location errors."""
        names = [t.name for t in machine.terms]
        tv = model.term_values({a: np.zeros(1) for a in machine.axis_names}, values)[0]
        rows = [[t.name, f"{tv[names.index(t.name)] * _term_scale(machine, t.translational):.9e}",
                 "mm" if t.translational else "rad"] for t in location]
        header = base + ["ISG volumetric compensation: location errors (squareness, rotary-axis offsets and tilts), "
                         "constants; same sign convention as the axis tables"]
        return self.environment().get_template("table.j2").render(header=header, columns=["term", "value", "unit"],
                                                                  rows=rows)
