"""Inputs of evaluated functions by name: axis positions, ``dir_<AXIS>``, ``t`` and params, broadcast together."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.kinematics.lags import lag_inputs, lagged
from machinedsl.model import Machine


def normalize_inputs(machine: Machine, inputs: Mapping[str, object]) -> tuple[dict[str, np.ndarray], tuple[int, ...]]:
    """Every input the machine's functions take, as float arrays of one broadcast shape.

    Axis positions are required (file units); ``dir_<AXIS>`` defaults to +1, ``t`` to 0 s, params to the
    file's values. The value of every sensor a term uses (``machine.used_sensors``, its declared unit) is required:
    a machine's state is never guessed (docs/thermal.md); a declared sensor no term uses may be given and is not
    used. Unknown or missing names raise MachineDSLError naming them.
    """
    axes = machine.axis_names
    lags = lag_inputs(machine)
    allowed = (set(axes) | {f"dir_{a}" for a in axes} | {"t"} | {p.name for p in machine.params}
               | set(machine.sensor_names) | {lag.name for lag in lags})
    unknown = set(inputs) - allowed
    if unknown:
        raise MachineDSLError(f"unknown inputs: {', '.join(sorted(unknown))} (the machine takes {', '.join(machine.inputs)})")
    missing = [a for a in axes if a not in inputs]
    if missing:
        raise MachineDSLError(f"missing axis positions: {', '.join(missing)}")
    unread = [s for s in machine.used_sensors if s not in inputs]
    if unread:
        listing = ", ".join(f"{s} ({machine.sensor(s).unit})" for s in unread)
        raise MachineDSLError(f"missing sensor values: {listing} — the machine's terms depend on "
                              f"{'them' if len(unread) > 1 else 'it'}; give each as an input (a measurement column "
                              "of that name)")
    arrays = {k: np.asarray(v, dtype=float) for k, v in inputs.items()}
    if lags:  # a lag not given: over the rows in time order, as one record (docs/thermal.md, "The lag")
        arrays.update(lagged(machine, arrays))
    shape = np.broadcast_shapes(*(a.shape for a in arrays.values())) if arrays else ()
    full = {a: np.broadcast_to(arrays[a], shape) for a in axes}
    for a in axes:
        full[f"dir_{a}"] = np.broadcast_to(arrays.get(f"dir_{a}", 1.0), shape)
    full["t"] = np.broadcast_to(arrays.get("t", 0.0), shape)
    for name in machine.used_sensors:
        full[name] = np.broadcast_to(arrays[name], shape)
    for lag in lags:
        full[lag.name] = np.broadcast_to(arrays[lag.name], shape)
    for p in machine.params:
        full[p.name] = np.broadcast_to(arrays.get(p.name, p.value), shape)
    return full, shape


def argument_order(machine: Machine) -> list[str]:
    """The order in which lambdified functions of this package take the inputs: axes, every ``dir_<AXIS>``, ``t``,
    the used sensors (``machine.used_sensors``), the lagged sensors (``kinematics.lags``), params."""
    return (list(machine.axis_names) + [f"dir_{a}" for a in machine.axis_names] + ["t"] + list(machine.used_sensors)
            + [lag.name for lag in lag_inputs(machine)] + [p.name for p in machine.params])


def parameter_vector(machine: Machine, values: Mapping[str, float] | None = None) -> np.ndarray:
    """Error-parameter values in ``machine.parameters`` order: ``values`` (by symbol, e.g. EXX_a1), else the
    file's known value, else 0."""
    given = dict(values or {})
    symbols = {p.symbol for p in machine.parameters}
    unknown = set(given) - symbols
    if unknown:
        raise MachineDSLError(f"unknown error parameters: {', '.join(sorted(unknown))}")
    return np.array([float(given.get(p.symbol, p.value if p.value is not None else 0.0)) for p in machine.parameters])
