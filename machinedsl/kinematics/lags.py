"""The first-order lag of a sensor (``lag(tau=T) of=T_spindle``) as an input of the machine's functions.

A lag's value at a row depends on the sensor's history, not on the row alone, so it enters the machine's
functions as a derived input: one column per (sensor, τ) the terms use (``lag_inputs``), named ``_lag_...`` (a name
no file can give: the language refuses names starting with ``_``). It is computed from the sensor's column and
``t`` over the time-ordered rows of each measurement file (``lagged``; docs/thermal.md, "The lag"):

    τ dL/dt = T(t) − L(t),   L(t₀) = T(t₀),

T the sensor's value (its declared unit) taken as linear between rows, t₀ the file's first time: the lagged body
starts in equilibrium with the sensor. Between rows the solution is exact for that linear T (no step-size error):

    L₊ = T₊ − s τ + (L − T + s τ) e^(−h/τ),   h the time step, s = (T₊ − T)/h;

rows at the same time share one value.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.model import Machine
from machinedsl.terms.lag import LAG_MODEL, lag_name


@dataclass(frozen=True)
class LagInput:
    """One lagged sensor a term uses: its input ``name``, the ``sensor`` and the time constant ``tau`` (s)."""

    name: str
    sensor: str
    tau: float


def lag_inputs(machine: Machine) -> tuple[LagInput, ...]:
    """Every (sensor, τ) some term of ``machine`` lags, in term order, once each."""
    seen: dict[str, LagInput] = {}
    for term in machine.terms:
        for use in term.models:
            if use.model != LAG_MODEL:
                continue
            tau = float(dict(use.kwargs)["tau"])
            name = lag_name(use.variable, tau)
            seen.setdefault(name, LagInput(name, use.variable, tau))
    return tuple(seen.values())


def first_order_lag(t: np.ndarray, value: np.ndarray, tau: float) -> np.ndarray:
    """(n,) the lag of ``value`` (any unit) with time constant ``tau`` (s) over the rows at times ``t`` (s), in the
    rows' own order; the time order is taken from ``t`` (stable: rows at one time keep theirs). Module docstring."""
    t = np.asarray(t, dtype=float)
    value = np.asarray(value, dtype=float)
    out = np.empty_like(value)
    if not len(t):
        return out
    order = np.argsort(t, kind="stable")
    ts, us = t[order], value[order]
    h = np.diff(ts)
    decay = np.exp(-h / tau)
    slope_tau = np.divide(np.diff(us), h, out=np.zeros_like(h), where=h > 0) * tau
    lagged = np.empty_like(us)
    lagged[0] = us[0]
    for k in range(len(h)):
        if h[k] > 0:
            lagged[k + 1] = us[k + 1] - slope_tau[k] + (lagged[k] - us[k] + slope_tau[k]) * decay[k]
        else:
            lagged[k + 1] = lagged[k]
    out[order] = lagged
    return out


def lagged(machine: Machine, inputs: Mapping[str, np.ndarray], files: np.ndarray | None = None,
           where: str = "") -> dict[str, np.ndarray]:
    """The lag columns ``machine`` needs (``lag_inputs``) from one or more files' rows: ``inputs`` holds each lagged
    sensor's column and ``t``; ``files`` (n,) the file of every row (None: one file). A lag already in ``inputs`` is
    kept as given. Refuses rows without time: the lag's state cannot be known (``where`` names the data)."""
    out: dict[str, np.ndarray] = {}
    needed = [lag for lag in lag_inputs(machine) if lag.name not in inputs]
    if not needed:
        return out
    if "t" not in inputs:
        lag = needed[0]
        raise MachineDSLError(f"{where or 'inputs'}: the machine lags sensor {lag.sensor} (lag(tau={lag.tau:g}) "
                              f"of={lag.sensor}), whose value depends on the sensor's history — give the time t (s) "
                              "of every row (docs/thermal.md, \"The lag\")")
    t = np.asarray(inputs["t"], dtype=float).ravel()
    ids = np.zeros(len(t), dtype=int) if files is None else np.asarray(files).ravel()
    for lag in needed:
        if lag.sensor not in inputs:
            continue  # the missing sensor itself is refused where the inputs are checked
        value = np.asarray(inputs[lag.sensor], dtype=float).ravel()
        column = np.empty(len(t))
        for f in np.unique(ids):
            rows = np.flatnonzero(ids == f)
            column[rows] = first_order_lag(t[rows], value[rows], lag.tau)
        out[lag.name] = column.reshape(np.shape(inputs[lag.sensor]))
    return out
