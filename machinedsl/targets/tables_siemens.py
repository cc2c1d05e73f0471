"""``siemens``: a SINUMERIK program loading leadscrew (LEC, ``$AA_ENC_COMP``) and sag/cross-error (CEC,
``$AN_CEC``) compensation tables.

LEC, per axis: the model's error along the axis's own motion (other axes at 0), mean of both approach
directions, in mm (deg for rotary axes). Siemens convention: a positive LEC value moves the axis in the
negative direction, so the table holds the error itself (actual minus nominal). The direction-dependent
part (backlash) is given in the header for MD32450 $MA_BACKLASH. CEC, per pair of linear axes (input →
output): the correction added to the output axis (the negative of the error along the output axis
while the input axis moves), in mm; only pairs with an effect above tol/10 are written. The LEC of a
linear axis and the CEC tables into it share the tolerance (tol / number of linear axes each). Axes are named
``<AXIS>1`` (X1, Y1, ...), the usual machine-axis names; rename them to the machine's. At most
``max_points`` (``--max-points``, default 125, MD38000 / MD18342) points per table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.model import Machine
from machinedsl.targets.options import TableOptions, option
from machinedsl.targets.tables import (
    AxisErrors,
    TableTarget,
    axis_range,
    choose_spacing,
    fmt,
    is_full_turn,
    refuse_sensors,
    require_values,
)


@dataclass(frozen=True)
class SiemensOptions(TableOptions):
    """The controller's table size as well."""

    max_points: int = option(125, "points per table the controller takes (MD38000 / MD18342)")

    def check(self) -> None:
        super().check()
        if self.max_points < 2:
            raise MachineDSLError(f"--max-points {self.max_points}: a table needs at least 2 points")


class SiemensComp(TableTarget):
    name = "siemens"
    summary = "SINUMERIK $AA_ENC_COMP (LEC) and $AN_CEC (cross-error) compensation program"
    template_folder = "siemens"
    Options = SiemensOptions
    files = ("COMP_{NAME}.MPF",)

    def render(self, machine: Machine, options: SiemensOptions) -> dict[str, str]:
        refuse_sensors(machine, self.name)
        errors = AxisErrors(machine, require_values(machine, options))
        max_points = options.max_points
        lec, cec = [], []
        header = self.header(machine, options) + [
            "SINUMERIK compensation tables: LEC ($AA_ENC_COMP) per axis, CEC ($AN_CEC) per pair of linear axes",
            "units: mm (linear axes), deg (rotary axes); equidistant points, linear interpolation",
            "LEC values = error (actual minus nominal along the axis, other axes at 0): a positive value moves the "
            "axis negative",
            "CEC values = correction added to the output axis (the negative of its error while the input axis moves)",
        ]
        linear = [j.axis for j in machine.axes if j.is_linear]
        # a linear axis's command is corrected by its LEC and by the CEC of every other linear axis: each
        # table gets 1/len(linear) of the tolerance, so that their sum stays within it
        share = options.tol / max(len(linear), 1)
        for axis in machine.axis_names:
            lo, hi = axis_range(machine, axis)
            unit = errors.position_unit(axis)

            def mean(q, axis=axis):
                return (errors.along_axis(axis, q, 1.0) + errors.along_axis(axis, q, -1.0)) / 2

            tol = errors.tol_in_axis_units(axis, share if axis in linear else options.tol)
            spacing = choose_spacing(mean, lo, hi, tol, max_points, what=f"siemens LEC {axis}")
            q = spacing.points
            values = errors.to_output(axis, mean(q))
            reversal = float(np.max(np.abs(errors.along_axis(axis, q, 1.0) - errors.along_axis(axis, q, -1.0))))
            note = ""
            if reversal * (1000 if unit == "mm" else 1) > 1e-9:
                note = f"; reversal (backlash) {fmt(float(errors.to_output(axis, reversal)), 6)} {unit}: set MD32450"
            lec.append({"axis": axis, "name": f"{axis}1", "n": spacing.n, "unit": unit,
                        "step": fmt(float(errors.to_output(axis, spacing.step)), 6),
                        "lo": fmt(float(errors.to_output(axis, lo)), 6), "hi": fmt(float(errors.to_output(axis, hi)), 6),
                        "modulo": int(is_full_turn(machine, axis)),
                        "error": f"{float(errors.to_output(axis, spacing.error)):.3g} {unit}",
                        "note": note, "data": [fmt(v, 7) for v in values]})
        for source in linear:
            lo, hi = axis_range(machine, source)
            for target in linear:
                if target == source:
                    continue

                def corr(q, source=source, target=target):
                    return -(errors.across(source, target, q, 1.0) + errors.across(source, target, q, -1.0)) / 2

                q = np.linspace(lo, hi, 201)
                tol = errors.tol_in_axis_units(target, share)
                if np.max(np.abs(corr(q))) < tol / 10:
                    continue
                spacing = choose_spacing(corr, lo, hi, tol, max_points, what=f"siemens CEC {source}->{target}")
                q = spacing.points
                cec.append({"index": len(cec), "input": source, "output": target, "input_name": f"{source}1",
                            "output_name": f"{target}1", "n": spacing.n, "unit": "mm",
                            "step": fmt(float(errors.to_mm(spacing.step)), 6), "lo": fmt(float(errors.to_mm(lo)), 6),
                            "hi": fmt(float(errors.to_mm(hi)), 6), "error": f"{float(errors.to_mm(spacing.error)):.3g} mm",
                            "data": [fmt(v, 7) for v in errors.to_mm(corr(q))]})
        program = f"COMP_{machine.name.upper()}"
        text = self.environment().get_template("program.j2").render(header=header, program=program, lec=lec, cec=cec)
        return {f"{program}.MPF": text}
