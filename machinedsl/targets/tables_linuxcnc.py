"""``linuxcnc-comp``: LinuxCNC joint compensation files (COMP_FILE, types 0 and 1) and the INI lines.

One file per axis, ``<AXIS>.comp``: lines ``nominal forward reverse`` (ascending nominal, at most 256
lines, no comments: LinuxCNC stops reading at the first line that is not three numbers). Type 0 holds
the actual positions (nominal + error), type 1 the trims (nominal − actual, the correction LinuxCNC adds);
forward/reverse are the two approach directions (backlash). The error is the model's error along the
joint's own motion with the other joints at 0. ``comp.ini`` carries the header (units, sign convention,
spacing, interpolation error) and the ``[JOINT_n]`` entries. Option ``comp_type`` (``--comp-type``): 0 or 1.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.model import Machine
from machinedsl.targets.options import TableOptions, option
from machinedsl.targets.tables import AxisErrors, TableTarget, axis_range, choose_spacing, fmt, refuse_sensors, require_values

MAX_POINTS = 256


@dataclass(frozen=True)
class CompOptions(TableOptions):
    """The compensation file type as well."""

    comp_type: int = option(0, "COMP_FILE_TYPE: 0 holds actual positions (nominal + error), 1 the trims "
                               "(nominal - actual)", choices=(0, 1))

    def check(self) -> None:
        super().check()
        if self.comp_type not in (0, 1):
            raise MachineDSLError(f"--comp-type {self.comp_type}: LinuxCNC's compensation file type is 0 or 1")


class LinuxCNCComp(TableTarget):
    name = "linuxcnc-comp"
    summary = "LinuxCNC joint compensation files (COMP_FILE, types 0/1) with INI entries"
    template_folder = "linuxcnc-comp"
    Options = CompOptions
    files = ("{axis}.comp", "comp.ini")

    def render(self, machine: Machine, options: CompOptions) -> dict[str, str]:
        refuse_sensors(machine, self.name)
        comp_type = options.comp_type
        errors = AxisErrors(machine, require_values(machine, options))
        env = self.environment()
        files: dict[str, str] = {}
        joints = []
        for index, axis in enumerate(machine.axis_names):
            lo, hi = axis_range(machine, axis)

            def f(q, axis=axis):
                return np.stack([errors.along_axis(axis, q, 1.0), errors.along_axis(axis, q, -1.0)], axis=-1)

            tol = errors.tol_in_axis_units(axis, options.tol)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                spacing = choose_spacing(f, lo, hi, tol, MAX_POINTS, what=f"linuxcnc-comp {axis}")
            for w in caught:
                warnings.warn(w.message, stacklevel=2)
            q = spacing.points
            fwd, rev = f(q).T
            out = errors.to_output(axis, np.stack([q, fwd, rev]))
            nominal, e_fwd, e_rev = out
            decimals = 6 if machine.axis(axis).is_linear else 7
            second, third = (nominal + e_fwd, nominal + e_rev) if comp_type == 0 else (-e_fwd, -e_rev)
            rows = [f"{fmt(a, decimals)} {fmt(b, decimals)} {fmt(c, decimals)}" for a, b, c in zip(nominal, second, third)]
            name = f"{axis}.comp"
            files[name] = env.get_template("comp.j2").render(rows=rows)
            unit = errors.position_unit(axis)
            lo_o, hi_o = errors.to_output(axis, np.array([lo, hi]))
            joints.append({
                "axis": axis, "index": index, "file": name, "n": spacing.n, "lo": fmt(lo_o, 4), "hi": fmt(hi_o, 4),
                "step": fmt(float(errors.to_output(axis, spacing.step)), 6), "unit": unit,
                "error": f"{float(errors.to_output(axis, spacing.error)):.3g}",
                "error_um": f"{spacing.error / tol * options.tol:.3g} {'um' if unit == 'mm' else 'urad'}",
                "warning": str(caught[0].message) if caught else "",
            })
        files["comp.ini"] = env.get_template("ini.j2").render(header=self.header(machine, options), joints=joints,
                                                              comp_type=comp_type)
        return files
