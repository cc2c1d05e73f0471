"""The thermal test's chart (matplotlib, Agg): the drift of each measured direction against time, each temperature on
a second axis (``iso230-3 --plot`` and the report's ISO 230-3 section; docs/thermal.md)."""

from __future__ import annotations

import io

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
    fig, axes = plt.subplots(n, 1, figsize=(11, 2.6 * n + 0.8), dpi=100, sharex=True, squeeze=False)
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
                        label=f"model, pose {i + 1}" if len(poses) > 1 else "model")
        ax.axhline(0, color="0.6", lw=0.7)
        ax.set_ylabel(f"drift {component} ({'µm' if unit == 'um' else 'µrad'})")
        ax.grid(alpha=0.3)
        lines, labels = ax.get_legend_handles_labels()
        if temps:
            right = ax.twinx()
            for k, (name, values) in enumerate(temps.items()):
                given = np.isfinite(values)
                right.plot(_hours(t_log[given]), values[given], "-", lw=1.4, alpha=0.8,
                           color=TEMPERATURE_COLOURS[k % len(TEMPERATURE_COLOURS)], label=name)
            right.set_ylabel("temperature (" + ", ".join(dict.fromkeys(units.values())).replace("degC", "°C") + ")")
            more, names = right.get_legend_handles_labels()
            lines, labels = lines + more, labels + names
        ax.legend(lines, labels, fontsize=7, loc="upper left", ncol=min(len(labels), 4))
    axes[-1, 0].set_xlabel("time (h)")
    if len(poses) > MAX_POSES:
        title = f"{title} (the first {MAX_POSES} of {len(poses)} poses)".strip()
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return buffer.getvalue()
