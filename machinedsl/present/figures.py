"""The figures a metrologist reads (matplotlib, Agg; PNG bytes, at least 1000 px wide at 100 dpi).

- ``term_curves``: each fitted motion error over its axis range (EXX(X) in µm, EBX(X) in µrad) with a ±2σ band from
  the parameters' covariance and the measured positions marked;
- ``volumetric_map``: the predicted position error of the tool relative to the workpiece over slices of the
  linear-axis box (rotary axes at 0), before compensation, beside the 2σ uncertainty of what compensation leaves,
  each on its own colour scale;
- ``circle_deviations`` / ``polar_plot``: ballbar circles (ISO 230-4) as radial deviation against angle, measured and
  predicted by the model, both directions, with the circular deviation G and the centre offset;
- ``iso230_2_lines`` / ``iso230_2_chart``: every bidirectional ISO 230-2 run in the data as the standard chart
  (mean ± 2s per target, both directions, with A, B, E, M, R);
- ``history_chart``: the loop's rms per model (per file when there are several), with each file's noise line.

Computation lives here; the report only lays the results out.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from machinedsl.compensate.iso230_2 import Iso2302Result, statistics  # noqa: E402
from machinedsl.identify.uncertainty import position_uncertainty  # noqa: E402
from machinedsl.present.plots import measured_rows  # noqa: E402

WIDTH_IN = 10.0  # figure width in inches at DPI: 1000 px
DPI = 100
COMPONENT_OF_AXIS = {"X": "ex", "Y": "ey", "Z": "ez"}


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    return buf.getvalue()


def _fitted_covariance(fit) -> tuple[list[int], np.ndarray]:
    """(indices in machine.parameters of the free parameters, their covariance in the parameters' own units)."""
    free = fit.problem.free
    cov = fit.covariance if fit.covariance is not None else np.zeros((len(free), len(free)))
    return free, np.nan_to_num(np.asarray(cov, dtype=float))  # no degrees of freedom: NaN variances, no band


# --- error curves ------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class TermCurve:
    """One fitted term over its axis: positions q (axis unit), value and σ (term unit), measured positions."""

    term: str
    axis: str
    q: np.ndarray
    value: np.ndarray
    sigma: np.ndarray
    measured: np.ndarray
    q_unit: str
    unit: str


def term_curves_data(fit, n: int = 201) -> list[TermCurve]:
    """The curves of every motion error (not location) with at least one fitted parameter."""
    machine, model = fit.machine, fit.problem.first_order
    free, cov = _fitted_covariance(fit)
    params = machine.parameters
    values = fit.values()
    out = []
    for k, term in enumerate(machine.terms):
        if term.is_location:
            continue
        mine = [j for j, i in enumerate(free) if params[i].term == term.name]
        if not mine:
            continue
        axis = term.models[0].variable
        # a term's variable is an axis or a sensor (docs/thermal.md); the other axes stand at 0 and the other sensors
        # at their reference temperature (where every model of them vanishes)
        joint = machine.axis(axis) if axis in machine.axis_names else machine.sensor(axis)
        meas_q = fit.problem.meas.inputs[axis]
        lo, hi = joint.range if joint.range is not None else (float(np.min(meas_q)), float(np.max(meas_q)))
        rest = {s.name: s.reference for s in machine.sensors}

        def at(q, k=k, axis=axis, rest=rest):
            return {**{a: np.zeros(len(q)) for a in machine.axis_names},
                    **{s: np.full(len(q), v) for s, v in rest.items()}, axis: q}

        q = resolved_grid(lambda q, k=k: model.term_values(at(q), values)[..., k], lo, hi, n)
        inputs = at(q)
        value = model.term_values(inputs, values)[..., k]
        basis = model.basis(inputs, values)[..., [free[j] for j in mine]]  # ∂value/∂p, (n, m)
        c = cov[np.ix_(mine, mine)]
        sigma = np.sqrt(np.maximum(np.einsum("ni,ij,nj->n", basis, c, basis), 0.0))
        out.append(TermCurve(term.name, axis, q, np.asarray(value, dtype=float), sigma, np.unique(meas_q),
                             joint.unit if axis in machine.sensor_names else machine.units.position_unit(joint.kind),
                             machine.units.term_unit(term.translational)))
    return out


#: a curve is drawn finely enough when straight segments between its points stray from it by at most this
#: fraction of its span (a sine sampled 20 times a period strays 1.2 % of its amplitude, 0.6 % of its span)
CURVE_TOLERANCE = 0.01
MAX_POINTS = 40_001
#: at most this many positions per axis of a volumetric map (its image is about 350 px a panel)
MAP_POINTS = 481


def resolved_grid(f, lo: float, hi: float, n: int = 201, most: int = MAX_POINTS) -> np.ndarray:
    """Evenly spaced positions over [lo, hi], at least ``n``, doubled until the curve ``f`` (a function of the
    positions) is resolved: the midpoints of every segment lie within ``CURVE_TOLERANCE`` of its span from the
    straight line between its ends — a pitch cycle of 25 mm over 2 m gets 20 points a period, not a moiré
    (at most about ``most`` points)."""
    q = np.linspace(lo, hi, n)
    value = np.asarray(f(q), dtype=float)
    while 2 * len(q) - 1 <= most:
        fine = np.linspace(lo, hi, 2 * len(q) - 1)
        middle = np.asarray(f(fine[1::2]), dtype=float)
        stray = np.abs(middle - 0.5 * (value[:-1] + value[1:]))
        span = float(np.ptp(np.concatenate([value, middle])))
        if not span > 0 or float(np.max(stray)) <= CURVE_TOLERANCE * span:
            return q
        q, value = fine, np.empty(len(fine))
        value[0::2], value[1::2] = np.asarray(f(q[0::2]), dtype=float), middle
    return q


def term_curves(fit) -> bytes | None:
    curves = term_curves_data(fit)
    if not curves:
        return None
    cols = 3 if len(curves) > 4 else min(len(curves), 2)
    rows = -(-len(curves) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(WIDTH_IN * max(1, cols / 2.5), 3.0 * rows), squeeze=False)
    for ax in axes.ravel()[len(curves):]:
        ax.set_visible(False)
    for ax, c in zip(axes.ravel(), curves):
        ax.fill_between(c.q, c.value - 2 * c.sigma, c.value + 2 * c.sigma, color="tab:blue", alpha=0.2, label="±2σ")
        ax.plot(c.q, c.value, color="tab:blue", lw=1.5, label=f"{c.term}({c.axis})")
        ymin = ax.get_ylim()[0]
        ax.plot(c.measured, np.full(len(c.measured), ymin), "|", color="k", ms=8, label="measured at")
        ax.axhline(0, color="0.6", lw=0.6)
        ax.set_xlabel(f"{c.axis} ({c.q_unit})")
        ax.set_ylabel(f"{c.term} ({c.unit})")
        ax.set_title(f"{c.term}({c.axis})", fontsize=10)
        ax.grid(alpha=0.3)
    axes.ravel()[0].legend(fontsize=8, loc="best")
    fig.tight_layout()
    return _png(fig)


def location_rows(fit) -> list[dict]:
    """Location errors as rows {term, value, std, unit, status} (value ± σ in the term's unit)."""
    out = []
    for r in fit.parameters:
        term = fit.machine.term(r.parameter.term)
        if term.is_location:
            out.append({"term": term.name, "name": r.parameter.symbol, "value": r.value, "std": r.std,
                        "unit": r.parameter.unit, "status": r.status})
    return out


# --- volumetric map ----------------------------------------------------------------------------------------------

def _slices(machine) -> list[tuple[str, str, dict[str, float]]]:
    """Planes of two linear axes through the middle of the others' ranges: [(a, b, fixed positions)]."""
    linear = [j for j in machine.axes if j.is_linear and j.range is not None]
    mid = {j.axis: 0.5 * (j.range[0] + j.range[1]) for j in linear}
    out = []
    for i in range(len(linear)):
        for k in range(i + 1, len(linear)):
            a, b = linear[i].axis, linear[k].axis
            out.append((a, b, {x: v for x, v in mid.items() if x not in (a, b)}))
    return out[:3]


def sensor_state(fit) -> dict[str, float]:
    """The temperatures a map of the fitted machine is drawn at: each sensor's mean over the data (its unit), the
    reference temperature for a sensor the data do not give (docs/thermal.md)."""
    inputs = fit.problem.meas.inputs
    return {s.name: float(np.mean(inputs[s.name])) if s.name in inputs and len(inputs[s.name]) else s.reference
            for s in fit.machine.sensors}


def volumetric_map(fit, n: int = 31) -> bytes | None:
    """Predicted |position error| (µm) before compensation and the 2σ uncertainty after, each on its own colour scale;
    each axis sampled finely enough for the error along it (a pitch cycle: up to MAP_POINTS positions)."""
    machine, model = fit.machine, fit.problem.first_order
    planes = _slices(machine)
    if not planes:
        return None
    free, cov = _fitted_covariance(fit)
    values = fit.values()
    fields = []
    mid = {j.axis: 0.5 * (j.range[0] + j.range[1]) for j in machine.axes if j.is_linear and j.range is not None}
    state = sensor_state(fit)

    def along(axis):  # |error| along one axis through the middle of the others: how finely the map must sample it
        def size(q):
            inputs = {x: np.full(len(q), v) for x, v in (mid | state).items()} | {axis: q}
            return np.linalg.norm(model.error(inputs, values)[..., :3], axis=-1)
        return resolved_grid(size, *machine.axis(axis).range, n, MAP_POINTS)

    for a, b, fixed in planes:
        qa, qb = along(a), along(b)
        ga, gb = np.meshgrid(qa, qb)
        inputs = {a: ga, b: gb, **{x: np.full_like(ga, v) for x, v in (fixed | state).items()}}
        before = np.linalg.norm(model.error(inputs, values)[..., :3], axis=-1)
        flat = {k: v.ravel() for k, v in inputs.items()}
        after = 2 * position_uncertainty(model, free, cov, flat, values).reshape(ga.shape)
        fields.append((a, b, fixed, qa, qb, before, after))
    top_before = max(float(np.max(f[5])) for f in fields) or 1.0
    top_after = max(float(np.max(f[6])) for f in fields) or 1.0  # its own scale: far below the error it removes
    fig, axes = plt.subplots(len(fields), 2, figsize=(WIDTH_IN, 4.0 * len(fields)), squeeze=False,
                             layout="constrained")
    unit = machine.units.length
    for row, (a, b, fixed, qa, qb, before, after) in zip(axes, fields):
        where = ", ".join(f"{x} = {v:g}" for x, v in fixed.items()) or "all linear axes shown"
        where += "".join(f", {x} = {v:.3g} {machine.sensor(x).unit}" for x, v in state.items())
        for ax, data, top, title, label in (
                (row[0], before, top_before, "predicted error, before compensation", "|position error| (µm)"),
                (row[1], after, top_after, "after: 2σ uncertainty of the compensated position", "2σ (µm)")):
            image = ax.pcolormesh(qa, qb, data, vmin=0, vmax=top, cmap="viridis", shading="auto")
            ax.set_xlabel(f"{a} ({unit})")
            ax.set_ylabel(f"{b} ({unit})")
            ax.set_title(f"{title}\n({where}; rotary axes at 0)", fontsize=9)
            ax.set_aspect("auto")
            fig.colorbar(image, ax=ax, label=label)
    return _png(fig)


# --- ballbar circles (ISO 230-4) ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class CircleDeviation:
    """One circle in one direction: angles (rad), radial deviations (µm) after removing the least-squares centre
    and radius offsets, measured and predicted by the model; G = max − min of the measured deviation (ISO 230-4
    circular deviation); the centre offset (µm, in the plane's two axes) and the radius offset (µm)."""

    line: str
    run: str
    theta: np.ndarray
    measured: np.ndarray
    predicted: np.ndarray
    G: float
    centre: tuple[float, float]
    radius_offset: float
    plane: tuple[int, int]


def _plane(u: np.ndarray) -> tuple[int, int]:
    spread = np.ptp(u, axis=0)
    i, k = np.argsort(spread)[::-1][:2]
    return (int(min(i, k)), int(max(i, k)))


def centred_radial(u2: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares e ≈ c·u + r0 over a circle; (deviation e − c·u − r0, c, r0)."""
    a = np.column_stack([u2, np.ones(len(e))])
    coef, *_ = np.linalg.lstsq(a, e, rcond=None)
    return e - a @ coef, coef[:2], float(coef[2])


def circle_deviations(fit) -> list[CircleDeviation]:
    """Every circle of ``ux uy uz e`` rows (ballbar data), split by its ``run`` (direction), with the model's
    prediction (measured minus the fit's residual)."""
    meas, obs = fit.problem.meas, fit.problem.obs
    is_e = obs.label == "e"
    if not np.any(is_e):
        return []
    rows = obs.row[is_e]
    predicted_all = meas.e[rows] - fit.residual[is_e]
    out = []
    for line in dict.fromkeys(meas.line[rows]):
        on_line = meas.line[rows] == line
        plane = _plane(meas.u[rows[on_line]])
        for run in dict.fromkeys(meas.run[rows[on_line]]):
            sel = on_line & (meas.run[rows] == run)
            u2 = meas.u[rows[sel]][:, plane]
            e = meas.e[rows[sel]]
            if len(e) < 4:
                continue
            measured, centre, r0 = centred_radial(u2, e)
            predicted, *_ = centred_radial(u2, predicted_all[sel])
            theta = np.arctan2(u2[:, 1], u2[:, 0])
            order = np.argsort(theta)
            out.append(CircleDeviation(str(line), str(run), theta[order], measured[order], predicted[order],
                                       float(np.ptp(measured)), (float(centre[0]), float(centre[1])), r0, plane))
    return out


def polar_plot(circles: list[CircleDeviation]) -> bytes | None:
    if not circles:
        return None
    lines = list(dict.fromkeys(c.line for c in circles))
    fig, axes = plt.subplots(1, len(lines), figsize=(WIDTH_IN * max(1, len(lines) / 2), 6.5),
                             subplot_kw={"projection": "polar"}, squeeze=False, layout="constrained")
    names = "xyz"
    for ax, line in zip(axes.ravel(), lines):
        mine = [c for c in circles if c.line == line]
        span = max(max(np.max(np.abs(c.measured)), np.max(np.abs(c.predicted))) for c in mine) or 1.0
        base = 3 * span  # the zero line sits at 3 × the largest deviation: deviations magnified around it
        theta = np.linspace(0, 2 * np.pi, 361)
        ax.plot(theta, np.full_like(theta, base), color="0.6", lw=0.8)
        for c, colour in zip(mine, ("tab:red", "tab:blue", "tab:green", "tab:purple")):
            closed = np.append(c.theta, c.theta[0])
            ax.plot(closed, base + np.append(c.measured, c.measured[0]), color=colour, lw=1.2,
                    label=f"{c.run}: measured, G = {c.G:.2f} µm")
            ax.plot(closed, base + np.append(c.predicted, c.predicted[0]), "--", color=colour, lw=1.0,
                    label=f"{c.run}: model")
        c0 = mine[0]
        a, b = names[c0.plane[0]], names[c0.plane[1]]
        ax.set_rticks([base - span, base, base + span])
        ax.set_yticklabels([f"{-span:.1f} µm", "0", f"+{span:.1f} µm"], fontsize=11)
        ax.set_rlabel_position(100)
        for label in ax.get_yticklabels():  # readable over the curves
            label.set_bbox({"facecolor": "white", "alpha": 0.8, "edgecolor": "none", "pad": 1})
        ax.tick_params(axis="x", labelsize=10)
        ax.set_ylim(0, base + 1.3 * span)
        centres = "; ".join(f"{c.run}: ({c.centre[0]:.2f}, {c.centre[1]:.2f}) µm" for c in mine)
        ax.set_title(f"{line} (angle from +{a} towards +{b})\ncentre offset ({a}, {b}) {centres}", fontsize=9)
        ax.legend(fontsize=10, loc="upper center", bbox_to_anchor=(0.5, -0.06), ncol=2)
    return _png(fig)


# --- ISO 230-2 lines ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class IsoLine:
    """One bidirectional ISO 230-2 run of a linear axis found in the data: the axis, where it was read (the file
    and its line id, for the chart's title), and the statistics of ``iso230-2 --axis AXIS`` on those rows (µm)."""

    axis: str
    where: str
    result: Iso2302Result


def iso230_2_lines(fit) -> list[IsoLine]:
    """Every bidirectional ISO 230-2 run in the data, whatever the file's layout and however many files: per file
    and line id (a file without a ``line`` column is one line), per linear axis whose own component (ex for X …)
    is measured while that axis alone moves, approached in both directions with repeated runs; its statistics are
    those of ``iso230-2`` on the same rows (the raw readings, µm)."""
    problem, machine = fit.problem, fit.machine
    meas = problem.meas
    linear = [a for a in machine.axis_names if machine.axis(a).is_linear]
    files = [p.path for p in problem.parts]
    out = []
    for axis in linear:
        component = COMPONENT_OF_AXIS.get(axis.upper())
        if component is None or f"dir_{axis}" not in meas.inputs:
            continue
        values = meas.values[:, "ex ey ez".split().index(component)]
        read = np.isfinite(values) & measured_rows(problem, f"dir_{axis}")
        for line in dict.fromkeys(meas.line[read].tolist()):
            rows = np.flatnonzero(read & (meas.line == line))
            others = [a for a in linear if a != axis]
            if len(rows) < 8 or any(np.ptp(meas.inputs[a][rows]) > 0 for a in others):
                continue
            try:
                result = statistics(meas.inputs[axis][rows], values[rows], meas.inputs[f"dir_{axis}"][rows])
            except Exception:  # noqa: BLE001 - not a bidirectional ISO 230-2 test: no chart for these rows
                continue
            out.append(IsoLine(axis, _where(str(line), files), result))
    return out


def _where(line: str, files: list[str]) -> str:
    """A line id as the reader made it (``2:X`` in the second of several files) in words: file name and line."""
    number, _, name = line.partition(":") if len(files) > 1 else ("1", "", line)
    path = files[int(number) - 1] if number.isdigit() and int(number) <= len(files) else ""
    file_name = str(path).rsplit("/", 1)[-1]
    return ", ".join(x for x in (file_name, f"line {name}" if name else "") if x)


def iso230_2_chart(lines: list[IsoLine], position_unit: str = "mm") -> bytes | None:
    if not lines:
        return None
    fig, axes = plt.subplots(len(lines), 1, figsize=(WIDTH_IN, 4.0 * len(lines)), squeeze=False)
    for ax, line in zip(axes.ravel(), lines):
        axis, result = line.axis, line.result
        p = np.array([t.position for t in result.targets])
        for attr, s, label, colour in (("mean_up", "s_up", "x̄↑", "tab:red"), ("mean_down", "s_down", "x̄↓", "tab:blue")):
            m = np.array([getattr(t, attr) for t in result.targets])
            sd = np.array([getattr(t, s) for t in result.targets])
            ax.plot(p, m, "o-", color=colour, ms=3, label=label)
            ax.fill_between(p, m - 2 * sd, m + 2 * sd, color=colour, alpha=0.15, label=f"{label} ± 2s")
        ax.axhline(0, color="0.6", lw=0.8)
        ax.set_xlabel(f"target position {axis} ({position_unit})")
        ax.set_ylabel("positional deviation (µm)")
        where = f" ({line.where})" if line.where else ""
        ax.set_title(f"ISO 230-2, axis {axis}{where}: A = {result.A:.3f}, B = {result.B:.3f}, E = {result.E:.3f}, "
                     f"M = {result.M:.3f}, R = {result.R:.3f} µm", fontsize=10)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return _png(fig)


# --- the loop's story --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class HistoryStep:
    """One model of the loop: its name, what it added to the one before, rms before (nominal) and after (µm), and
    the rms after of each measurement file (several instruments: each has its own noise), in the files' order."""

    name: str
    added: tuple[str, ...]
    rms_before: float
    rms_after: float
    file_rms: tuple[float, ...] = ()


@dataclass(frozen=True)
class FileNoiseLine:
    """One file's (instrument's) name and noise (µm): the level its residual should reach."""

    name: str
    noise: float


def history_chart(steps: list[HistoryStep], noise: list[FileNoiseLine]) -> bytes | None:
    """Each model's rms after the fit, per file when there are several (one colour per file, its own noise as a
    dashed line of that colour), against the nominal machine's rms; log scale, µm."""
    if not steps:
        return None
    fig, ax = plt.subplots(figsize=(WIDTH_IN, 4.2))
    x = np.arange(len(steps))
    several = len(noise) > 1 and all(len(s.file_rms) == len(noise) for s in steps)
    series = ([(f"{n.name}: rms after the fit", [s.file_rms[k] for s in steps], n) for k, n in enumerate(noise)]
              if several else [("rms after the fit", [s.rms_after for s in steps], noise[0] if noise else None)])
    for (label, rms, level), colour in zip(series, ("tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:pink")):
        ax.plot(x, rms, "o-", color=colour, label=label)
        for i, value in enumerate(rms):
            ax.annotate(f"{value:.3g}", (i, value), textcoords="offset points", xytext=(0, 6), ha="center",
                        fontsize=8, color=colour)
        if level is not None:
            ax.axhline(level.noise, color=colour if several else "tab:green", ls="--",
                       label=f"noise of {level.name}: {level.noise:.3g} µm")
    ax.axhline(steps[0].rms_before, color="0.5", ls=":", label=f"nominal machine {steps[0].rms_before:.3g} µm")
    ax.set_xticks(x)
    ax.set_xticklabels([s.name + ("\n+ " + ", ".join(s.added) if s.added else "") for s in steps], fontsize=8)
    ax.set_xlabel("model (step of the loop)")
    ax.set_ylabel("rms of the residual (µm)")
    ax.set_yscale("log")
    ax.set_title("The loop: each model's rms against the same data" + (", per file" if several else ""),
                 fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return _png(fig)
