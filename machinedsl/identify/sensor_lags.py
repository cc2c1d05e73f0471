"""The lag candidates of diagnose: ``E<c><A> += lag(tau=τ) of=S`` on each component at the tool, τ estimated.

For each declared sensor S in the data and each component c of the axis A that carries the tool
(``candidates_sensors.tool_axis``), the family ``lag(tau=τ) of=S`` is searched along τ as ``continuous`` searches a
time constant: its column is the observed effect of one unit of the term times the sensor lagged over each file's
rows in time order (``kinematics.lags``) less the reference, the profile of the residual it explains scanned on a log
grid of τ (a 1000th of the data's duration to ``LONGEST`` times it) and refined (``continuous.estimate_tau``); an
estimate at either end of the grid proposes nothing. The held-out check
estimates τ again on each training set (``continuous.Estimate.refound``). docs/thermal.md, "Diagnosis with sensors".
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from machinedsl.identify.candidates import Candidate
from machinedsl.identify.candidates_sensors import COMPONENTS, named, tool_axis, what
from machinedsl.identify.continuous import EXACT_BUDGET, Estimate, Profile, estimate_tau
from machinedsl.identify.problem import Problem
from machinedsl.identify.screening import ModelSpan
from machinedsl.kinematics.lags import first_order_lag
from machinedsl.model.iso import split_iso_name
from machinedsl.terms.call import ModelCall
from machinedsl.terms.lag import LAG_MODEL, SENSOR_LAG, lag_name

#: the longest time constant searched, times the data's duration: a lag much longer than the test integrates the
#: sensor, a drift in time that ``drift`` proposes (a lag of a random-walk bed temperature at 10× the duration took an
#: instrument's drift in benchmarks/thermal_diagnose.py)
LONGEST = 1.0
#: an estimate above this fraction of the longest, or below the shortest (a 1000th of that) over it, is at an end of
#: the grid (a scan step is 6 %): no lag is proposed — at the short end it is the sensor itself (``poly(1) of=S``)
EDGE = 0.9


@dataclass(frozen=True)
class LagFamily:
    """The family ``lag(tau=τ) of=SENSOR`` along τ for ``continuous.Estimate``: its basis function at the
    observations is the sensor lagged over each file's rows in time order, less the reference (K)."""

    sensor: str
    reference: float
    t: np.ndarray  # (n_rows,) s
    value: np.ndarray  # (n_rows,) the sensor's readings
    files: np.ndarray  # (n_rows,) the file of each row
    rows: np.ndarray  # (n_obs,) the row of each observation
    estimates: str = "tau"

    def lag_rows(self, tau: float) -> np.ndarray:
        """(n_rows,) the lagged sensor at every row."""
        out = np.empty(len(self.t))
        for f in np.unique(self.files):
            sel = np.flatnonzero(self.files == f)
            out[sel] = first_order_lag(self.t[sel], self.value[sel], tau)
        return out

    def shape(self, value: float, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        return (self.lag_rows(value) - self.reference)[self.rows][None, :]

    def at(self, value: float) -> ModelCall:
        return ModelCall(LAG_MODEL, (), (("tau", float(value)),), of=self.sensor)


def estimate_lag(family: LagFamily, profile: Profile) -> tuple[float, int] | None:
    """(τ s, independent values searched) of the lag that explains the most of ``profile``'s residual over the
    observations it sees, on the grid up to ``LONGEST`` times their duration; None at an end of the grid (a drift,
    or the sensor itself)."""
    seen = profile.w != 0
    span = float(np.ptp(profile.t[seen])) if seen.any() else 0.0
    if span <= 0:
        return None
    tau, searched = estimate_tau(profile, family.shape, span * LONGEST / 10)  # the grid: its argument / 100 .. × 10
    shortest = span * LONGEST / 1000
    return None if tau >= EDGE * LONGEST * span or tau <= shortest / EDGE else (tau, searched)


@dataclass(frozen=True)
class LagEstimate(Estimate):
    """An estimated lag: on a training set τ is estimated again on the same grid (``estimate_lag``)."""

    def refound(self, train: np.ndarray) -> np.ndarray:
        p = self.profile
        found = estimate_lag(self.model, replace(p, w=p.w * train, r=p.r * train))
        value = found[0] if found is not None else float(self.candidate.call.keyword("tau"))
        return p.problem.obs.project((self.model.shape(value, p.q, p.t) * p.w).T)


def sensor_estimates(problem: Problem, term_columns: np.ndarray, term_index: dict[str, int], model: ModelSpan | None,
                     r: np.ndarray) -> tuple[list[Estimate], dict[str, np.ndarray]]:
    """The lag candidates, τ estimated (module docstring), and the lagged columns at every row their screening needs
    (by input name: ``kinematics.lags.lag_name``)."""
    machine, meas, obs = problem.machine, problem.meas, problem.obs
    axis = tool_axis(machine)
    if axis is None or "t" not in meas.inputs or np.ptp(meas.inputs["t"][obs.row]) <= 0:
        return [], {}
    exact = model if model is not None and obs.n * model.q1.shape[1] <= EXACT_BUDGET else None
    files = np.repeat(np.arange(len(problem.parts)), [p.n_rows for p in problem.parts])
    t_rows = np.asarray(meas.inputs["t"], dtype=float)
    estimates, extra = [], {}
    for sensor in machine.sensors:
        if sensor.name not in meas.inputs or np.ptp(meas.inputs[sensor.name][obs.row]) <= 0:
            continue
        family = LagFamily(sensor.name, sensor.reference, t_rows, np.asarray(meas.inputs[sensor.name], dtype=float),
                           files, obs.row)
        who = named(machine, sensor.name)
        for c in COMPONENTS:
            term = f"E{c}{axis}"
            w = term_columns[:, term_index[term]]
            if not np.any(w):
                continue
            profile = Profile(problem, w, meas.inputs[axis][obs.row], t_rows[obs.row], r, exact)
            found = estimate_lag(family, profile)
            if found is None:
                continue
            tau, searched = float(f"{found[0]:.4g}"), found[1]
            iso = split_iso_name(term, machine.axis_names)
            cand = Candidate(term, iso.axis, iso.component, False, family.at(tau), SENSOR_LAG.name,
                             f"the tool {what(c)} with {who} lagged by a first-order lag of {tau:.4g} s "
                             f"({tau / 60:.3g} min) estimated from the data: the structure warms and cools after the "
                             "sensor (a housing after its spindle)",
                             all(t.name != term for t in machine.terms), searched, sensor.name)
            estimates.append(LagEstimate(cand, family, profile, 0.0))
            extra[lag_name(sensor.name, tau)] = family.lag_rows(tau)
    return estimates, extra
