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
from machinedsl.targets.tables import TableTarget, axis_range, choose_spacing, fmt, require_values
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
        if machine.axis_side(term.axis) not in ("tool", "workpiece"):
            continue
        if term.is_location:
            if all(not (use.basis.expression.free_symbols & {Q, TIME, DIRECTION}) for use in term.models):
                location.append(term)
            else:
                skipped.append(term)
        elif all(use.variable == term.axis and not use.basis.uses_time for use in term.models):
            per_axis[term.axis].append(term)
        else:
            skipped.append(term)
    return per_axis, location, skipped


class ISGVolumetric(TableTarget):
    name = "isg"
    summary = "Beckhoff/ISG volumetric compensation: component-error tables per axis (ISO symbols, mm/rad)"
    template_folder = "isg"
    files = ("ISG_{axis}.csv", "ISG_{axis}_neg.csv", "ISG_location.csv")

    def render(self, machine: Machine, options: TableOptions) -> dict[str, str]:
        values = require_values(machine, options)
        model = FirstOrderModel(machine)
        names = [t.name for t in machine.terms]
        per_axis, location, skipped = tabulated_terms(machine)
        # largest effect at the tool of one unit of each term over the workspace (µm or µrad per term unit)
        grid = workspace_grid(machine, 4)
        cols = model.columns(grid)
        lever = np.maximum(np.linalg.norm(cols[:, :3, :], axis=1), np.linalg.norm(cols[:, 3:, :], axis=1)).max(axis=0)
        axes = [a for a in machine.axis_names if per_axis[a]]
        env = self.environment()
        files: dict[str, str] = {}
        base = self.header(machine, options)
        if skipped:
            base.append("not in these tables (a function of another axis or of time): " + ", ".join(t.name for t in skipped))
        for axis in axes:
            terms = per_axis[axis]
            idx = [names.index(t.name) for t in terms]
            lo, hi = axis_range(machine, axis)
            directions = [1.0, -1.0] if any(u.basis.uses_direction for t in terms for u in t.models) else [1.0]
            budget = options.tol / len(axes)

            def f(q, axis=axis, idx=idx, directions=directions):
                out = []
                for d in directions:
                    inputs = {a: np.zeros_like(q) for a in machine.axis_names}
                    inputs[axis] = q
                    for a in machine.direction_axes:
                        inputs[f"dir_{a}"] = np.full(q.shape, d)
                    out.append(model.term_values(inputs, values)[..., idx] * lever[idx] * len(idx))
                return np.concatenate(out, axis=-1)

            spacing = choose_spacing(f, lo, hi, budget, what=f"isg {axis}")
            q = spacing.points
            joint = machine.axis(axis)
            arg_scale = float(machine.units.factor("length")) if joint.kind == "linear" else \
                float(machine.units.angle_to_rad) * 180 / np.pi
            unit = "mm" if joint.kind == "linear" else "deg"
            for d in directions:
                inputs = {a: np.zeros_like(q) for a in machine.axis_names}
                inputs[axis] = q
                for a in machine.direction_axes:
                    inputs[f"dir_{a}"] = np.full(q.shape, d)
                tv = model.term_values(inputs, values)[..., idx]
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
                files[f"ISG_{axis}{suffix}.csv"] = env.get_template("table.j2").render(
                    header=header, columns=[axis] + [t.name for t in terms], rows=rows)
        if location:
            zero = {a: np.zeros(1) for a in machine.axis_names}
            tv = model.term_values(zero, values)[0]
            rows = [[t.name, f"{tv[names.index(t.name)] * _term_scale(machine, t.translational):.9e}",
                     "mm" if t.translational else "rad"] for t in location]
            header = base + ["ISG volumetric compensation: location errors (squareness, rotary-axis offsets and tilts), "
                             "constants; same sign convention as the axis tables"]
            files["ISG_location.csv"] = env.get_template("table.j2").render(header=header, columns=["term", "value", "unit"],
                                                                            rows=rows)
        return files
