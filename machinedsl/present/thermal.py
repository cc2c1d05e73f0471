"""The thermal test's chart (matplotlib, Agg): the drift of each measured direction against time, each temperature on
a second axis (``iso230-3 --plot`` and the report's ISO 230-3 section; docs/thermal.md)."""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

#: colours of the temperatures on the second axis (the drifts take matplotlib's own cycle)
TEMPERATURE_COLOURS = ("tab:red", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
#: a pose's drift is drawn in this colour cycle (one colour per pose)
POSE_COLOURS = ("tab:blue", "tab:green", "tab:purple", "tab:gray", "navy", "teal", "black")
#: at most this many poses get a line of their own in each panel (a tracker test at many poses: the first ones)
MAX_POSES = 7


def _hours(t: np.ndarray) -> np.ndarray:
    return np.asarray(t, dtype=float) / 3600.0


def _temperature_log(poses) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Every reading's time (s) and temperatures, all poses together in time order."""
    t = np.concatenate([p.series.t for p in poses])
    order = np.argsort(t, kind="stable")
    names = list(poses[0].series.temperatures)
    return t[order], {n: np.concatenate([p.series.temperatures[n] for p in poses])[order] for n in names}


def drift_chart(result, title: str = "", predicted: dict | None = None) -> bytes:
    """PNG of an :class:`~machinedsl.compensate.iso230_3.Iso2303Result`: one panel per measured direction, the drift
    (reading minus the pose's first reading, µm or µrad) of each pose against time (h), each temperature on the right
    axis (its own unit). ``predicted``: optionally, pose index -> component -> the model's drift at the same readings
    (dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    poses = result.poses
    components = [c for c, _, _ in result.etve]
    n = max(len(components), 1)
    fig, axes = plt.subplots(n, 1, figsize=(11, 2.6 * n + 1.0), dpi=100, sharex=True, squeeze=False)
    t_log, temps = _temperature_log(poses)
    units = {t.name: t.unit for t in result.temperatures}
    for ax, component in zip(axes[:, 0], components):
        unit = next(d.unit for p in poses for d in p.drifts if d.component == component)
        for i, pose in enumerate(poses[:MAX_POSES]):
            e = pose.series.values.get(component)
            if e is None:
                continue
            given = np.isfinite(e)
            first = e[given][0]
            colour = POSE_COLOURS[i % len(POSE_COLOURS)]
            label = f"pose {i + 1}" if len(poses) > 1 else "measured"
            ax.plot(_hours(pose.series.t[given]), e[given] - first, ".-", ms=3, lw=1, color=colour, label=label)
            model = (predicted or {}).get(i, {}).get(component)
            if model is not None:
                ax.plot(_hours(pose.series.t[given]), model[given] - model[given][0], "--", lw=1.2, color=colour,
                        label="_model")
        ax.axhline(0, color="0.6", lw=0.7)
        ax.set_ylabel(f"drift {component} ({'µm' if unit == 'um' else 'µrad'})")
        ax.grid(alpha=0.3)
        if temps:
            right = ax.twinx()
            for k, (name, values) in enumerate(temps.items()):
                given = np.isfinite(values)
                right.plot(_hours(t_log[given]), values[given], "-", lw=1.4, alpha=0.8,
                           color=TEMPERATURE_COLOURS[k % len(TEMPERATURE_COLOURS)], label=name)
            right.set_ylabel("temperature (" + ", ".join(dict.fromkeys(units.values())).replace("degC", "°C") + ")")
    axes[-1, 0].set_xlabel("time (h)")
    handles, labels = [], []
    for ax in fig.axes:  # one legend for the figure, below the panels: the poses and the temperatures, once each
        for h, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(h)
                labels.append(label)
    if len(poses) > MAX_POSES:
        title = f"{title} (the first {MAX_POSES} of {len(poses)} poses)".strip()
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.35 / fig.get_figheight(), 1, 1))
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 8), fontsize=8, frameon=False)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return buffer.getvalue()


# --- the report's section on a fit whose machine reads temperatures ----------------------------------------------

@dataclass(frozen=True)
class PoseError:
    """One measured direction at one pose read again and again: the error before compensation (the measured
    deviations, the instrument offsets removed) and after it (the fit's residual), rms and range, µm or µrad."""

    pose: int
    where: str
    component: str
    unit: str
    n: int
    rms_before: float
    rms_after: float
    range_before: float
    range_after: float


@dataclass(frozen=True)
class Relation:
    """A fitted parameter of a term of a sensor (``EZZ += poly(1) of=T_spindle``): its value ± σ in its unit (µm/K,
    µm per mm·K for a scale ...)."""

    term: str
    model: str
    sensors: tuple[str, ...]
    symbol: str
    value: float
    std: float | None
    unit: str
    status: str


@dataclass(frozen=True)
class ThermalSection:
    """What the report shows of a machine's sensors: the chart (None without times or repeated poses), the
    fitted ``relations``, the ``errors`` before and after at each repeated pose, the ``sensors`` and the test's
    figures (``result``: an :class:`~machinedsl.compensate.iso230_3.Iso2303Result` of the measured drifts)."""

    png: bytes | None
    relations: tuple[Relation, ...]
    errors: tuple[PoseError, ...]
    sensors: tuple[str, ...]
    result: object | None

    def to_dict(self) -> dict:
        return {"sensors": list(self.sensors),
                "relations": [r.__dict__ | {"sensors": list(r.sensors)} for r in self.relations],
                "poses": [e.__dict__ for e in self.errors],
                "etve": {c: v for c, v, _ in self.result.etve} if self.result is not None else {}}


def sensor_relations(fit) -> tuple[Relation, ...]:
    """The fitted parameters of the models that use a sensor (``of=`` it, or a ``basis`` naming it)."""
    machine = fit.machine
    names = set(machine.sensor_names)
    out = []
    for r in fit.parameters:
        p = r.parameter
        use = machine.term(p.term).models[p.model_index]
        used = tuple(s for s in machine.sensor_names if s == use.variable or s in use.basis.axes)
        if used and names:
            out.append(Relation(p.term, use.text or use.model, used, p.symbol, float(r.value),
                                None if r.std is None else float(r.std), p.unit, r.status))
    return tuple(out)


def _repeated_poses(fit) -> list[tuple[str, np.ndarray]]:
    """(where, rows) of every pose (one file and line — one instrument's zero —, the same axis positions and tool
    point) read at two times or more, the rows in time order."""
    problem = fit.problem
    meas = problem.meas
    machine = fit.machine
    rows = np.unique(problem.obs.row)
    starts = np.cumsum([0] + [p.n_rows for p in problem.parts])
    file_of = np.searchsorted(starts, rows, side="right") - 1
    from machinedsl.kinematics.points import POINT

    point = meas.inputs.get(POINT)  # the tool point of each row, where the file names one
    groups: dict[tuple, list[int]] = {}
    for r, f in zip(rows.tolist(), file_of.tolist()):
        key = (f, str(meas.line[r]), *(round(float(meas.inputs[a][r]), 9) for a in machine.axis_names),
               str(int(point[r]) + 1) if point is not None else "")
        groups.setdefault(key, []).append(r)
    t = meas.inputs["t"]
    out = []
    for key, members in groups.items():
        members = np.array(members)
        if len(np.unique(t[members])) < 2:
            continue
        members = members[np.argsort(t[members], kind="stable")]
        where = ", ".join(f"{a} {v:g}" for a, v in zip(machine.axis_names, key[2:-1]))
        if len(problem.parts) > 1:
            where = f"{str(problem.parts[key[0]].path).rsplit('/', 1)[-1]}: {where}"
        out.append((where + (f", point {key[-1]}" if key[-1] else ""), members))
    return out


def thermal_section(fit) -> ThermalSection | None:
    """The report's section on the temperatures (docs/thermal.md) of a fit whose machine declares sensors, else
    None: the relations fitted, and where the data read poses again and again over time (a thermal test), the
    drift of each direction against time with the sensors on a second axis, measured and as the model predicts it,
    and the error before and after at each of those poses."""
    from machinedsl.compensate.iso230_3 import UNIT, Iso2303Result, Pose, Series, Temperature, etve, figures

    machine = fit.machine
    meas = fit.problem.meas
    sensors = tuple(s for s in machine.sensor_names if s in meas.inputs)
    if not sensors:
        return None
    relations = sensor_relations(fit)
    if "t" not in meas.inputs:
        return ThermalSection(None, relations, (), sensors, None)
    obs = fit.problem.obs
    y, residual = fit.problem.y_projected, np.asarray(fit.residual, dtype=float)
    poses, errors, predicted = [], [], {}
    for where, rows in _repeated_poses(fit):
        index = {r: k for k, r in enumerate(rows.tolist())}
        at = np.isin(obs.row, rows)
        values, model = {}, {}
        for component in [c for c in UNIT if np.any(at & (obs.label == c))]:
            sel = np.flatnonzero(at & (obs.label == component))
            k = np.array([index[r] for r in obs.row[sel]])
            measured = np.full(len(rows), np.nan)
            measured[k] = obs.value[sel]
            fitted = np.full(len(rows), np.nan)
            fitted[k] = obs.value[sel] - residual[sel]  # the model's prediction with the line's offset
            values[component], model[component] = measured, fitted
            errors.append(PoseError(len(poses) + 1, where, component, UNIT[component], len(sel),
                                    float(np.sqrt(np.mean(y[sel] ** 2))), float(np.sqrt(np.mean(residual[sel] ** 2))),
                                    float(np.ptp(y[sel])), float(np.ptp(residual[sel]))))
        if not values:
            continue
        t = meas.inputs["t"][rows]
        series = Series(t, values, {s: meas.inputs[s][rows] for s in sensors})
        predicted[len(poses)] = model
        poses.append(Pose((), "", 0, len(rows), float(t[0]), float(t[-1]),
                          figures(t, values, series.temperatures), series))
    if not poses:
        return ThermalSection(None, relations, (), sensors, None)
    temperatures = tuple(Temperature(s, machine.sensor(s).label, machine.sensor(s).unit, float(meas.inputs[s][0]),
                                     float(meas.inputs[s][-1]), float(np.min(meas.inputs[s])),
                                     float(np.max(meas.inputs[s]))) for s in sensors)
    result = Iso2303Result(tuple(poses), temperatures, etve(tuple(poses)), float(np.ptp(meas.inputs["t"])),
                           int(sum(p.n for p in poses)), f"the sensors of {machine.name}")
    png = drift_chart(result, f"{machine.name}: drift at the poses read over time (solid: measured, dashed: the fitted "
                      "model)", predicted)
    return ThermalSection(png, relations, tuple(errors), sensors, result)
