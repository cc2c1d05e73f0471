"""Fanuc tables: ``fanuc-pitch`` (pitch error compensation) and ``fanuc-grid`` (3-D error compensation).

``fanuc-pitch``: per axis, compensation points at a fixed interval anchored at the reference position
(axis position 0). The values are *incremental*: the value of point n is the change of the compensation
from point n−1 to point n, in units of the detection unit × magnification (parameter 3623), at most
±127. The compensation is the negative of the error along the axis's own motion (other axes at 0,
mean of both directions; the reversal goes to parameter 1851, backlash), relative to the reference
point, where it is zero. On a rotary axis that turns a full revolution the values of one turn add up to
zero. Written as ``fanuc_pitch.txt`` (the header and a readable table) and ``fanuc_pitch.prm``
(parameter tape: 3620 reference point, 3621/3622 first/last point, 3623 magnification, 3624 interval in
detection units, 1851 backlash, 10000+ data). Interval chosen for linear interpolation between points
(parameter 3605#0 = 1, interpolated pitch error compensation). Options: ``unit_um`` (``--unit-um``, linear
detection unit, default 0.1 µm), ``unit_deg`` (``--unit-deg``, rotary, default 0.00001°, IS-D: a coarser
unit rounds by more than 0.5 µrad).

``fanuc-grid``: a grid over the linear axes (all rotary axes at 0) of compensation vectors: the
change of the linear-axis commands that cancels the position error there (first order, the pose
Jacobian's pseudo-inverse), in mm, to be added to the commands; trilinear interpolation within a cell.
Spacing per axis grows until the interpolation error, checked at random points of every cell, is
under the tolerance.
"""

from __future__ import annotations

import itertools
import math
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

MAX_PITCH_POINTS = 1024


@dataclass(frozen=True)
class PitchOptions(TableOptions):
    """The detection units as well."""

    unit_um: float = option(0.1, "detection unit of the linear axes, um", metavar="UM")
    unit_deg: float = option(0.00001, "detection unit of the rotary axes, deg (IS-D; a coarser unit rounds by "
                                      "more than 0.5 urad)", metavar="DEG")

    def check(self) -> None:
        super().check()
        for flag, value in (("--unit-um", self.unit_um), ("--unit-deg", self.unit_deg)):
            if not value > 0:
                raise MachineDSLError(f"{flag} {value:g}: a detection unit must be positive")


def pitch_function(errors: AxisErrors, axis: str, lo: float, hi: float, turn: bool, detect: float):
    """The compensation along ``axis`` (deg or mm; mean of both directions, 0 at position 0) as a function of
    the position, and a note: on a full-turn axis that does not close, a linear trend is removed so that one
    turn adds up to zero, and positions wrap into one turn."""
    def comp(q):
        e = (errors.along_axis(axis, q, 1.0) + errors.along_axis(axis, q, -1.0)) / 2
        e0 = (errors.along_axis(axis, np.zeros(1), 1.0) + errors.along_axis(axis, np.zeros(1), -1.0)) / 2
        return -np.asarray(errors.to_output(axis, e - e0))

    if not turn:
        return comp, ""
    note = ""
    closed = comp
    jump = float(comp(np.array([hi]))[0] - comp(np.array([lo]))[0])
    if abs(jump) > detect:
        note = (f"; the model does not close over a turn ({fmt(jump, 7)} {errors.position_unit(axis)}): a linear trend "
                "was removed so that one turn adds up to zero")

        def closed(q):
            return comp(q) - jump * (np.asarray(q) - lo) / (hi - lo)

    def wrapped(q):
        return closed(lo + np.mod(np.asarray(q, dtype=float) - lo, hi - lo))

    return wrapped, note


def pitch_points(comp, lo: float, hi: float, ref: float, n: int, turn: bool, det_file: float, target: float,
                 axis: str) -> tuple[np.ndarray, float, float]:
    """Compensation points at a whole number of detection units apart, anchored at ``ref``, with the fewest
    points from ``n`` up whose interpolation error is at most ``target``: (positions, step, error)."""
    period = hi - lo
    while True:
        if turn:
            ticks_turn = round(period / det_file)
            n_turn = next(k for k in range(max(n - 1, 2), ticks_turn + 1) if ticks_turn % k == 0)
            step = period / n_turn
            k_lo = math.ceil((lo - ref) / step - 1e-9)
            pos = ref + step * np.arange(k_lo, k_lo + n_turn)
            ends = np.concatenate([pos, [pos[0] + period]])
        else:
            step = max(math.floor((hi - lo) / (n - 1) / det_file + 1e-9), 1) * det_file
            k_lo = math.floor((lo - ref) / step + 1e-9)
            k_hi = math.ceil((hi - ref) / step - 1e-9)
            pos = ends = ref + step * np.arange(k_lo, k_hi + 1)
        fine = np.linspace(ends[0], ends[-1], 16 * (len(ends) - 1) + 1)
        err = float(np.max(np.abs(np.interp(fine, ends, comp(ends)) - comp(fine))))
        if err <= target:
            return pos, step, err
        n = (n_turn + 2) if turn else n + 1
        if n > MAX_PITCH_POINTS * 4:
            raise MachineDSLError(f"fanuc-pitch {axis}: no interval meets the tolerance")


def pitch_increments(c: np.ndarray, detect: float, turn: bool, axis: str) -> tuple[np.ndarray, np.ndarray, int]:
    """Cumulative values, increments (at most ±127) and the smallest magnification that allows them."""
    mag = 1
    while True:
        cum = np.round(c / (detect * mag)).astype(int)
        inc = np.diff(np.concatenate([[cum[-1]] if turn else [cum[0]], cum]))
        if np.max(np.abs(inc), initial=0) <= 127 or mag >= 100:
            break
        mag += 1
    if np.max(np.abs(inc), initial=0) > 127:
        raise MachineDSLError(f"fanuc-pitch {axis}: increments beyond 127 even at magnification 100")
    return cum, inc, mag


def pitch_axis(errors: AxisErrors, machine: Machine, axis: str, number: int, first: int,
               options: PitchOptions) -> dict:
    """One axis's table: compensation points numbered from ``first``, their values and parameters."""
    lo, hi = axis_range(machine, axis)
    turn = is_full_turn(machine, axis)
    unit = errors.position_unit(axis)
    detect = options.unit_deg if machine.axis(axis).is_rotary else options.unit_um * 1e-3  # deg or mm
    comp, note = pitch_function(errors, axis, lo, hi, turn, detect)
    tol = float(errors.to_output(axis, errors.tol_in_axis_units(axis, options.tol)))
    if tol - detect / 2 <= 0:
        raise MachineDSLError(f"fanuc-pitch {axis}: the value unit {detect:g} {unit} is too coarse for "
                              f"--tol {options.tol:g} (rounding alone exceeds it)")
    spacing = choose_spacing(comp, lo, hi, tol - detect / 2, what=f"fanuc-pitch {axis}")
    ref = min(max(0.0, lo), hi)  # the reference position: 0, or the range end nearest to it
    det_file = detect / float(errors.to_output(axis, 1.0))  # one detection unit in file units
    pos, step, err = pitch_points(comp, lo, hi, ref, spacing.n, turn, det_file, 0.9 * tol - detect / 2, axis)
    cum, inc, mag = pitch_increments(comp(pos), detect, turn, axis)
    reference = first + int(np.argmin(np.abs(pos - ref)))
    last = first + len(pos) - 1
    if not turn:
        inc[0] = 0  # the first point's value covers the section before the table: unused
    rows = [(first + i, fmt(float(errors.to_output(axis, p)), 6), int(cum[i] - cum[reference - first]), int(v))
            for i, (p, v) in enumerate(zip(pos, inc))]
    reversal = (errors.along_axis(axis, np.zeros(1), 1.0) - errors.along_axis(axis, np.zeros(1), -1.0))[0]
    backlash = int(round(abs(float(errors.to_output(axis, reversal))) / detect))
    return {"axis": axis, "number": number, "count": len(pos), "first": first, "last": last,
            "reference": reference, "ref_pos": fmt(float(errors.to_output(axis, ref)), 6), "unit": unit,
            "step": fmt(float(errors.to_output(axis, step)), 6), "mag": mag,
            "interval_ticks": int(round(float(errors.to_output(axis, step)) / detect)),
            "value_unit": f"{detect * mag:g} {unit}", "note": note,
            "error": f"{err:.3g} {unit} + rounding {detect * mag / 2:g} {unit}",
            "backlash": backlash if backlash else None, "rows": rows, "data": [(first + i, int(v)) for i, v in enumerate(inc)]}


class FanucPitch(TableTarget):
    name = "fanuc-pitch"
    summary = "Fanuc pitch error compensation (incremental values, reference point, parameter tape)"
    template_folder = "fanuc-pitch"
    Options = PitchOptions
    files = ("fanuc_pitch.txt", "fanuc_pitch.prm")

    def render(self, machine: Machine, options: PitchOptions) -> dict[str, str]:
        refuse_sensors(machine, self.name)
        errors = AxisErrors(machine, require_values(machine, options))
        axes: list[dict] = []
        for number, axis in enumerate(machine.axis_names, start=1):
            axes.append(pitch_axis(errors, machine, axis, number, axes[-1]["last"] + 1 if axes else 0, options))
        count = axes[-1]["last"] + 1 if axes else 0
        if count > MAX_PITCH_POINTS:
            self.warn(f"fanuc-pitch: {count} points in all, more than the {MAX_PITCH_POINTS} Fanuc provides")
        header = self.header(machine, options) + [
            "Fanuc pitch error compensation: incremental values (change of the compensation from the previous point)",
            "compensation = -(error along the axis, other axes at 0, mean of both directions), 0 at the reference "
            "point; added to the command",
            "cumulative column: the compensation at the point, in value units; rotary full-turn axes sum to 0",
            "interval chosen for interpolated pitch error compensation (parameter 3605#0 = 1)",
        ]
        env = self.environment()
        data = [d for a in axes for d in a["data"]]
        return {"fanuc_pitch.txt": env.get_template("table.j2").render(header=header, axes=axes),
                "fanuc_pitch.prm": env.get_template("tape.j2").render(axes=axes, data=data)}


class FanucGrid(TableTarget):
    name = "fanuc-grid"
    summary = "Fanuc 3-D error compensation: grid of compensation vectors over the linear axes (trilinear)"
    template_folder = "fanuc-grid"
    files = ("fanuc_grid.csv",)

    def render(self, machine: Machine, options: TableOptions) -> dict[str, str]:
        refuse_sensors(machine, self.name)
        errors = AxisErrors(machine, require_values(machine, options))
        linear = [j.axis for j in machine.axes if j.is_linear]
        if not linear:
            raise MachineDSLError(f"fanuc-grid: machine {machine.name} has no linear axes")
        k_lin = [machine.axis_names.index(a) for a in linear]
        ranges = [axis_range(machine, a) for a in linear]

        def vectors(points: np.ndarray) -> np.ndarray:
            """Compensation vectors (N, d) in file length units at points (N, d) of the linear axes."""
            inputs = {a: np.zeros(len(points)) for a in machine.axis_names}
            for c, a in enumerate(linear):
                inputs[a] = points[:, c]
            e = errors.model.error(inputs, errors.values)[:, :3] / errors.to_um
            jac = errors.jacobian()[:3][:, k_lin]
            return -(np.linalg.pinv(jac) @ e.T).T

        tol_file = options.tol / errors.to_um
        # start: per axis the 1-D spacing along the axis (others at 0), each with tol / d
        counts = []
        for c, (lo, hi) in enumerate(ranges):
            def along(q, c=c):
                p = np.zeros((len(q), len(linear)))
                p[:, c] = q
                return vectors(p)

            counts.append(choose_spacing(along, lo, hi, tol_file / len(linear), what=f"fanuc-grid {linear[c]}").n)
        from scipy.interpolate import RegularGridInterpolator  # here: importing it costs every command start-up

        rng = np.random.default_rng(0)
        while True:
            grid = [np.linspace(lo, hi, n) for (lo, hi), n in zip(ranges, counts)]
            mesh = np.stack(np.meshgrid(*grid, indexing="ij"), axis=-1)
            values = vectors(mesh.reshape(-1, len(linear))).reshape(mesh.shape)
            test = np.stack([rng.uniform(lo, hi, 4000) for lo, hi in ranges], axis=-1)
            err = np.max(np.linalg.norm(RegularGridInterpolator(grid, values)(test) - vectors(test), axis=-1))
            if err <= 0.8 * tol_file:
                break
            counts = [n + max(1, n // 4) for n in counts]
            if math.prod(counts) > 2_000_000:
                raise MachineDSLError("fanuc-grid: more than 2 million grid points would be needed")
        mm = errors.mm_per_unit
        rows = []
        for index in itertools.product(*(range(n) for n in counts)):
            pos = [fmt(grid[c][i] * mm, 6) for c, i in enumerate(index)]
            vec = [fmt(v * mm, 7) for v in values[index]]
            rows.append([str(i) for i in index] + pos + vec)
        header = self.header(machine, options) + [
            f"Fanuc 3-D error compensation grid over {', '.join(linear)} (rotary axes at 0)",
            "values: compensation vectors d" + ", d".join(linear) + " in mm, to be ADDED to the commanded "
            "positions (the negative of the error, through the first-order pose Jacobian)",
            "interpolation: " + {1: "linear", 2: "bilinear", 3: "trilinear"}.get(len(linear), "multilinear")
            + " within each cell",
        ] + [f"{a}: {n} points from {fmt(lo * mm, 6)} to {fmt(hi * mm, 6)} mm, spacing {fmt((hi - lo) / (n - 1) * mm, 6)} mm"
             for a, n, (lo, hi) in zip(linear, counts, ranges)] + [
            f"largest interpolation error at 4000 random points: {err * errors.to_um:.3g} um"]
        columns = [f"i{a}" for a in linear] + linear + [f"d{a}" for a in linear]
        text = self.environment().get_template("grid.j2").render(header=header, columns=columns, rows=rows)
        return {"fanuc_grid.csv": text}
