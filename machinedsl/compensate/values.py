"""Error-parameter values for compensation: from the machine file, a JSON file, or typical magnitudes.

A compensation needs numbers for every parameter. The file's known values (``[...]``, bare numbers, or a
file written by ``fit -o``) are used first; ``--values FILE.json`` (an object by parameter symbol, e.g.
``{"EXX_a1": 2.5}``, in the term's units) adds or overrides them. ``typical_values`` gives, for parameters
without a value, one whose term alone reaches a typical magnitude over the workspace (used by
``sensitivity`` for unknown values, and to make test machines).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.model import Machine

#: typical size of one error term over the stroke when nothing is known: µm (translational), µrad (angular)
TYPICAL_UM = 10.0
TYPICAL_URAD = 10.0


def load_values(machine: Machine, path: str | Path | None) -> dict[str, float]:
    """Values by parameter symbol from a JSON object file (None: no file, an empty dict)."""
    if path is None:
        return {}
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise MachineDSLError(f"{path}: cannot read: {err.strerror}") from None
    except json.JSONDecodeError as err:
        raise MachineDSLError(f"{path}:{err.lineno}:{err.colno}: not JSON: {err.msg}") from None
    if not isinstance(data, dict):
        raise MachineDSLError(f"{path}: expected a JSON object {{symbol: value}}")
    symbols = {p.symbol for p in machine.parameters}
    out: dict[str, float] = {}
    for key, value in data.items():
        if key not in symbols:
            raise MachineDSLError(f"{path}: unknown error parameter {key!r} (the machine has {', '.join(sorted(symbols))})")
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not np.isfinite(value):
            raise MachineDSLError(f"{path}: {key}: expected a finite number, got {value!r}")
        out[key] = float(value)
    return out


def missing_parameters(machine: Machine, values: Mapping[str, float] | None) -> list[str]:
    """Symbols of parameters with neither a file value nor one in ``values``."""
    given = values or {}
    return [p.symbol for p in machine.parameters if p.value is None and p.symbol not in given]


def workspace_grid(machine: Machine, per_axis: int = 5) -> dict[str, np.ndarray]:
    """A grid over every axis range (an axis without a range: 0 only), flattened; file units."""
    axes = []
    for joint in machine.axes:
        if joint.range is None:
            axes.append(np.array([0.0]))
        else:
            axes.append(np.linspace(joint.range[0], joint.range[1], per_axis))
    mesh = np.meshgrid(*axes, indexing="ij")
    return {name: m.ravel() for name, m in zip(machine.axis_names, mesh)}


def axis_sweeps(machine: Machine, n: int = 101) -> dict[str, np.ndarray]:
    """Each axis swept over its range (n points) with the others at 0, one after the other; file units."""
    axes = machine.axis_names
    out = {a: np.zeros(n * len(axes)) for a in axes}
    for k, joint in enumerate(machine.axes):
        lo, hi = joint.range if joint.range is not None else (-1.0, 1.0)
        out[joint.axis][k * n:(k + 1) * n] = np.linspace(lo, hi, n)
    return out


def typical_values(machine: Machine, inputs: Mapping[str, np.ndarray] | None = None,
                   um: float = TYPICAL_UM, urad: float = TYPICAL_URAD) -> dict[str, float]:
    """A value (in the term's unit) for every parameter such that its term, with that parameter alone, peaks
    at ``um`` (µm) or ``urad`` (µrad) over ``inputs`` (default: each axis swept over its range). Backlash and
    other direction models are evaluated with both approach directions. Nonlinear parameters keep 0 (their
    value is not a scale)."""
    model = FirstOrderModel(machine)
    if inputs is None:
        inputs = axis_sweeps(machine, 101)
    inputs = dict(inputs)
    n = len(next(iter(inputs.values())))
    both = {k: np.concatenate([np.asarray(v, float), np.asarray(v, float)]) for k, v in inputs.items()}
    for axis in machine.direction_axes:
        both[f"dir_{axis}"] = np.concatenate([np.ones(n), -np.ones(n)])
    zero = {p.symbol: 0.0 for p in machine.parameters}
    base = model.term_values(both, zero)
    names = [t.name for t in machine.terms]
    out: dict[str, float] = {}
    for p in machine.parameters:
        term = machine.term(p.term)
        if not term.models[p.model_index].basis.linear:
            continue
        one = dict(zero)
        one[p.symbol] = 1.0
        k = names.index(p.term)
        peak = float(np.max(np.abs(model.term_values(both, one)[..., k] - base[..., k])))
        # the magnitude in the term's own unit (the file's error / tilt unit)
        size = um / float(machine.units.error_to_um) if term.translational else urad / float(machine.units.tilt_to_urad)
        out[p.symbol] = size / peak if peak > 0 else 0.0
    return out


def random_values(machine: Machine, seed: int, um: float = 15.0, urad: float = 15.0) -> dict[str, float]:
    """Random known errors of typical size (random sign and 0.3..1 × the typical magnitude), for simulations."""
    rng = np.random.default_rng(seed)
    typical = typical_values(machine, um=um, urad=urad)
    return {k: float(v * rng.choice([-1, 1]) * rng.uniform(0.3, 1.0) / max(1, _n_params_of_term(machine, k)) ** 0.5)
            for k, v in typical.items()}


def _n_params_of_term(machine: Machine, symbol: str) -> int:
    term = next(p.term for p in machine.parameters if p.symbol == symbol)
    return sum(1 for p in machine.parameters if p.term == term)
