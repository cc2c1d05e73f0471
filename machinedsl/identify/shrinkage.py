"""What the data determine: least squares with a prior in physical units (an over-parameterised model stays honest).

Users declare every error a machine may have; a data set determines only some combinations of them. Plain least
squares (in column-scaled coordinates) lets barely-excited combinations grow to whatever fits the noise and the
unmodelled residuals best — values of metres that predict nonsense away from the measured poses. Here:

1. **Physical units.** Each free parameter p_k gets a scale c_k: the rms, over a fixed sample of the axis-range
   box, of the tool's position and orientation error that one unit of p_k makes (µm; angles count µrad × 1 m =
   µm). z_k = c_k · p_k is then "µm of effect over the workspace", the same for a location error, a polynomial
   coefficient or a spline value, and independent of the data.
2. **Weights.** Each observation is divided by its group's σ (``sigma``: the noise plus whatever the model leaves
   unexplained, estimated from the residual — variance components), so the design in these units is
   B = W · A · C⁻¹ = U S Vᵀ (offsets already projected out of A).
3. **Prior.** z ~ N(0, τ² I): an error's effect over the workspace is of the size τ. τ is the empirical-Bayes
   (marginal-likelihood) estimate from the data, never above the rms of the measured deviations themselves, where
   too few poses allow the choice by prediction (module ``crossval``, docs/identify.md "Choosing by prediction")
   (the prior keeps barely-seen parameters physically small). The estimate is the posterior mean:
   direction i of V is fitted with the filter f_i = s_i² / (s_i² + 1/τ²): 1 for what the data determine
   (least squares there), 0 for what they do not (those get the value that changes nothing, 0).
4. **Report.** A direction is *determined* when f_i ≥ 1/2 (the data say more about it than the prior); the others are
   *not determined*, each named by its dominant parameters.

Chosen by validation on held-out poses that extrapolate (KR5, 36 location errors, training data moving A2/A3 over
their ranges and A1/A4–A6 within ±2° or ±0.05°, held-out set moving every joint; with and without an unmodelled
sag): see docs/identify.md, "Over-parameterised models".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.kinematics.lags import lag_inputs
from machinedsl.model import Machine

#: poses sampled over the axis-range box (fixed seed: the scales depend on the machine only)
BOX_POSES = 512
#: a direction is determined by the data when its filter factor is at least this
DETERMINED = 0.5
#: a parameter is listed among a direction's dominant ones when its share of the direction is at least this
DOMINANT = 0.3


@dataclass(frozen=True)
class Direction:
    """One direction of the physical-unit design: filter factor, standard error (µm) and dominant parameters."""

    determined: bool
    filter: float
    std_um: float
    dominant: tuple[tuple[int, float], ...]  # (parameter index among the free ones, component of the unit vector)


@dataclass(frozen=True)
class Shrinkage:
    """The result of one solve: parameter values and posterior covariance (parameter units), the directions."""

    x: np.ndarray
    cov: np.ndarray
    tau: float
    directions: tuple[Direction, ...]
    effective: float  # Σ f_i: the number of parameters the data determine, as a dof count
    scale: np.ndarray  # (P,) c_k of every free parameter (0 for those not solved for)
    #: (P,) the variance (µm²) of each parameter's physical effect from the data alone (no prior; inf where the data
    #: do not fix it), and the noise of one position measurement (µm, rms of the observations' σ)
    data_var: np.ndarray | None = None
    noise: float = 0.0

    def data_determined(self, k: int) -> bool:
        """Whether the data alone fix parameter k's effect over the workspace to within one measurement's noise —
        whatever its value (a well-measured offset of about 0 is determined)."""
        return self.data_var is not None and bool(self.data_var[k] <= self.noise**2)

    @property
    def scale_sq(self) -> np.ndarray:
        return self.scale**2


def box_inputs(machine: Machine, data_inputs: Mapping[str, np.ndarray], n: int = BOX_POSES) -> dict[str, np.ndarray]:
    """``n`` poses uniform over the axis-range box (the measured span for an axis without a range), both approach
    directions, times over the measured span, sensor values over each sensor's range (else the measured span);
    deterministic."""
    rng = np.random.default_rng(20260)
    out: dict[str, np.ndarray] = {}
    for joint in machine.axes:
        if joint.range is not None:
            lo, hi = joint.range
        elif joint.axis in data_inputs and len(data_inputs[joint.axis]):
            lo, hi = float(np.min(data_inputs[joint.axis])), float(np.max(data_inputs[joint.axis]))
        else:
            lo = hi = 0.0
        out[joint.axis] = rng.uniform(lo, hi, n)
        out[f"dir_{joint.axis}"] = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    if machine.uses_time:
        t = data_inputs.get("t")
        out["t"] = rng.uniform(0.0, float(np.max(t)) if t is not None and len(t) else 0.0, n)
    for sensor in machine.sensors:  # temperatures over the sensor's range, else over the measured span
        values = data_inputs.get(sensor.name)
        if sensor.range is not None:
            lo, hi = sensor.range
        elif values is not None and len(values):
            lo, hi = float(np.min(values)), float(np.max(values))
        else:
            lo = hi = sensor.reference
        out[sensor.name] = rng.uniform(lo, hi, n)
    for lag in lag_inputs(machine):  # a lagged sensor over its measured span (its history is the data's)
        v = np.asarray(data_inputs.get(lag.name, ()), dtype=float)
        out[lag.name] = rng.uniform(float(v.min()), float(v.max()), n) if len(v) else np.zeros(n)
    return out


def physical_scales(first_order: FirstOrderModel, free: list[int], box: Mapping[str, np.ndarray],
                    values: Mapping[str, float] | None = None) -> np.ndarray:
    """(P,) c_k: rms over ``box`` of |error| per unit of each free parameter (µm; µrad count as µm at 1 m)."""
    design = first_order.design_matrix(box, values)[..., free]  # (n, 6, P)
    c = np.sqrt(np.mean(np.sum(design**2, axis=1), axis=0))
    positive = c[c > 0]
    return np.where(c > 0, c, positive.min() if len(positive) else 1.0)


def estimate_tau(s: np.ndarray, d: np.ndarray, ceiling: float) -> float:
    """Empirical Bayes: the τ (µm) maximising the marginal likelihood of the projections d_i ~ N(0, s_i²τ² + 1),
    at most ``ceiling``."""
    if not len(s) or ceiling <= 0:
        return max(ceiling, 0.0)

    def nll(log_tau: float) -> float:
        v = s**2 * np.exp(2 * log_tau) + 1.0
        return float(np.sum(np.log(v) + d**2 / v))

    hi = np.log(ceiling)
    best = minimize_scalar(nll, bounds=(hi - 25.0, hi), method="bounded")
    return float(min(np.exp(best.x), ceiling))


def factor(b: np.ndarray, gram: np.ndarray | None = None) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    """U (None when from the Gram matrix), S, Vᵀ of the weighted physical design ``b`` (or of its Gram ``gram``)."""
    if gram is not None:
        lam, v = np.linalg.eigh(gram)
        order = np.argsort(lam)[::-1]
        return None, np.sqrt(np.clip(lam[order], 0.0, None)), v[:, order].T
    u, s, vt = np.linalg.svd(b, full_matrices=False)
    return u, s, vt


def solve(s: np.ndarray, vt: np.ndarray, g: np.ndarray, z0: np.ndarray, tau: float,
          scale: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The step of the posterior mean from the current physical values ``z0``.

    ``g`` = Bᵀ r (r the weighted residual at z0). Minimises ‖r − B dz‖² + ‖z0 + dz‖²/τ²:
    (S² + 1/τ²) Vᵀ dz = Vᵀ g − Vᵀ z0 / τ². Returns dx (parameter units), the posterior covariance (parameter
    units²) and the filter factors.
    """
    prior = 1.0 / tau**2 if tau > 0 else np.inf
    denom = s**2 + prior
    coord = (vt @ g - (vt @ z0) * prior) / denom
    dz = vt.T @ coord
    cov_z = (vt.T / denom) @ vt
    f = s**2 / denom
    d = 1.0 / scale
    return dz * d, cov_z * np.outer(d, d), f


def directions(s: np.ndarray, vt: np.ndarray, f: np.ndarray) -> tuple[Direction, ...]:
    """Directions, most determined first, each with the parameters that make up ≥ DOMINANT of it."""
    out = []
    for i in range(len(s)):
        v = vt[i]
        share = v**2
        idx = [int(k) for k in np.argsort(share)[::-1] if share[k] >= DOMINANT**2][:4] or [int(np.argmax(share))]
        out.append(Direction(bool(f[i] >= DETERMINED), float(f[i]), float(1.0 / s[i]) if s[i] > 0 else float("inf"),
                             tuple((k, float(v[k])) for k in idx)))
    return tuple(out)
