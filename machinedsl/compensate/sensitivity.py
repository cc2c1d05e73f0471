"""Sensitivity and influence of every error parameter over the workspace (seed 002: Δ = ∂E/∂u · u).

For each error-model parameter u and each error component E (ex, ey, ez in µm; ea, eb, ec in µrad):
the sensitivity ∂E/∂u (per unit of u) and the influence Δ = ∂E/∂u · u, evaluated at every point of the
workspace (default: a grid over the axis ranges of up to ~20 000 points, both approach directions where a model uses them) —
reported as the largest |Δ| and the RMS per component, ranked by the largest position influence.

Values: the file's known values, then ``values`` (e.g. from ``--values FILE.json``). A parameter
without a value gets a *typical magnitude*: the value for which its term alone peaks at 10 µm
(translational terms) or 10 µrad (angular terms) over the axis stroke — so that unknown parameters
are compared by how strongly their shape couples into the tool position, at equal size. Such rows are
marked ``typical``. Nonlinear parameters without a value (e.g. the frequency of ``sines``) have no
meaningful scale and are reported with Δ = 0 and source ``unknown``. Parameters a nonlinear model is
not linear in (the frequency and phase of ``sines``; its amplitudes are fine) are not error sizes: their
Δ is only the linearised effect of a 100 % change; they are marked ``linear: false`` and ranked last.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np
import sympy as sp

from machinedsl.compensate.values import TYPICAL_UM, TYPICAL_URAD, typical_values, workspace_grid
from machinedsl.kinematics.derive import COMPONENT_NAMES
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.model import Machine
from machinedsl.terms.base import param_symbol


@dataclass(frozen=True)
class Influence:
    """One parameter's influence: ``max``/``rms`` per component (µm ×3, µrad ×3) and the sensitivity."""

    term: str
    symbol: str
    unit: str
    value: float
    source: str  # "file" | "given" | "typical" | "unknown"
    max: tuple[float, ...]
    rms: tuple[float, ...]
    sensitivity: tuple[float, ...]  # max |∂E/∂u| per component, per unit of u
    max_position: float  # max over points of |Δ position| (µm)
    max_orientation: float  # max over points of |Δ orientation| (µrad)
    linear: bool = True  # False: a parameter of a nonlinear model (sines): Δ is linearised, ranked after the rest


def with_directions(machine: Machine, inputs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The points twice, approached +1 and −1 on every axis whose models use the direction."""
    if not machine.direction_axes:
        return dict(inputs)
    n = len(next(iter(inputs.values())))
    out = {k: np.concatenate([np.asarray(v, float)] * 2) for k, v in inputs.items()}
    for a in machine.direction_axes:
        out[f"dir_{a}"] = np.concatenate([np.ones(n), -np.ones(n)])
    return out


def default_grid_size(machine: Machine, budget: int = 20_000) -> int:
    """Points per axis of the default grid: as many as fit in ``budget`` points, 3 to 21, odd (includes 0)."""
    n = int(budget ** (1.0 / max(len(machine.axis_names), 1)))
    n = max(3, min(21, n))
    return n if n % 2 else n - 1


def influences(machine: Machine, values: Mapping[str, float] | None = None,
               inputs: Mapping[str, np.ndarray] | None = None, per_axis: int | None = None) -> list[Influence]:
    """Every parameter's influence over ``inputs`` (default: a grid of ``per_axis`` points per axis), ranked."""
    given = dict(values or {})
    per_axis = per_axis or default_grid_size(machine)
    points = dict(inputs) if inputs is not None else workspace_grid(machine, per_axis)
    if not any(k.startswith("dir_") for k in points):
        points = with_directions(machine, points)
    typical = typical_values(machine)
    chosen: dict[str, float] = {}
    source: dict[str, str] = {}
    for p in machine.parameters:
        if p.symbol in given:
            chosen[p.symbol], source[p.symbol] = given[p.symbol], "given"
        elif p.value is not None:
            chosen[p.symbol], source[p.symbol] = p.value, "file"
        elif p.symbol in typical:
            chosen[p.symbol], source[p.symbol] = typical[p.symbol], "typical"
        else:
            chosen[p.symbol], source[p.symbol] = 0.0, "unknown"
    model = FirstOrderModel(machine)
    design = model.design_matrix(points, chosen)  # (N, 6, P)
    out = []
    for j, p in enumerate(machine.parameters):
        d = design[:, :, j]
        delta = d * chosen[p.symbol]
        out.append(Influence(
            term=p.term, symbol=p.symbol, unit=p.unit, value=float(chosen[p.symbol]), source=source[p.symbol],
            max=tuple(float(v) for v in np.max(np.abs(delta), axis=0)),
            rms=tuple(float(v) for v in np.sqrt(np.mean(delta**2, axis=0))),
            sensitivity=tuple(float(v) for v in np.max(np.abs(d), axis=0)),
            max_position=float(np.max(np.linalg.norm(delta[:, :3], axis=-1))),
            max_orientation=float(np.max(np.linalg.norm(delta[:, 3:], axis=-1))),
            linear=_is_scale(machine, p)))
    return sorted(out, key=lambda r: (not r.linear, -r.max_position, -r.max_orientation, r.symbol))


def _is_scale(machine: Machine, p) -> bool:
    """Whether the model is linear in this parameter (an amplitude, a coefficient): then Δ is an error size."""
    use = machine.term(p.term).models[p.model_index]
    if use.basis.linear:
        return True
    k = [q.symbol for q in machine.parameters if q.term == p.term and q.model_index == p.model_index].index(p.symbol)
    sym = param_symbol(k)
    return not sp.diff(use.basis.expression, sym).has(sym)


def as_json(machine: Machine, rows: list[Influence], n_points: int) -> dict:
    return {
        "machine": machine.name,
        "points": n_points,
        "components": list(COMPONENT_NAMES),
        "units": {"position": "um", "orientation": "urad"},
        "typical": {"translational_um": TYPICAL_UM, "angular_urad": TYPICAL_URAD},
        "parameters": [asdict(r) for r in rows],
    }


def plot(rows: list[Influence], path, title: str, top: int = 30) -> None:
    """Horizontal bars: the largest position influence (µm) and its RMS, the top ``top`` parameters."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = rows[:top][::-1]
    fig, ax = plt.subplots(figsize=(8, 0.28 * len(shown) + 1.5), dpi=100)
    y = np.arange(len(shown))
    ax.barh(y, [r.max_position for r in shown], color="tab:red", alpha=0.7, label="max |Δ position|")
    rms = [float(np.sqrt(sum(v * v for v in r.rms[:3]))) for r in shown]
    ax.barh(y, rms, color="tab:blue", alpha=0.8, height=0.4, label="RMS |Δ position|")
    ax.set_yticks(y, [f"{r.symbol}{' *' if r.source == 'typical' else ''}" for r in shown], fontsize=8)
    ax.set_xlabel("influence Δ = ∂E/∂u · u on the tool position (µm)")
    ax.set_title(title + ("  (* typical magnitude: no value known)" if any(r.source == "typical" for r in shown) else ""),
                 fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
