"""One evaluation context per machine (as Pinocchio's Model/Data): the frozen ``Machine`` is the model; a
``Context`` owns what every numeric consumer computes from it — the order and symbols of the inputs, the
symbolic chains and derivations, the compiled functions and their caches.

Consumers (the first-order and exact models, point compensation, controller tables, fit) take a ``Context``
(or a ``Machine``, for which ``context_of`` makes one), so that one machine's input order, symbols and pose
Jacobian are built once, not once per consumer. A context is cheap to make: everything is computed when first
asked for.

Inputs by name (``machine.inputs``): axis positions in the file's units, ``dir_<AXIS>`` (+1/-1, default +1),
``t`` (s, default 0), the used sensors' values (their declared unit, no default: docs/thermal.md) and params (default:
the file's values).
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from machinedsl.kinematics.chain import Chains, axis_symbol
from machinedsl.kinematics.derive import (
    TIME_SYMBOL,
    Derivation,
    derive,
    direction_symbol,
    parameter_symbols,
    pose_jacobian,
    sensor_symbol,
    term_value,
)
from machinedsl.kinematics.inputs import argument_order, normalize_inputs, parameter_vector
from machinedsl.kinematics.lags import lag_inputs
from machinedsl.model import Machine

if TYPE_CHECKING:
    from machinedsl.kinematics.evaluate import FirstOrderModel
    from machinedsl.kinematics.exact import ExactModel


class Context:
    """Everything evaluated for one machine, built once and shared (see module docstring)."""

    def __init__(self, machine: Machine):
        self.machine = machine
        self._derivations: dict[str, Derivation] = {}
        self._first_order: dict[str, FirstOrderModel] = {}

    # ---- inputs and symbols -----------------------------------------------------------------------
    @cached_property
    def argument_names(self) -> tuple[str, ...]:
        """The order in which the compiled functions take the inputs: axes, every ``dir_<AXIS>``, ``t``, the used
        sensors, params."""
        return tuple(argument_order(self.machine))

    @cached_property
    def argument_symbols(self) -> tuple[sp.Symbol, ...]:
        """The symbols of ``argument_names``, in that order."""
        m = self.machine
        out = [axis_symbol(a) for a in m.axis_names] + [direction_symbol(a) for a in m.axis_names]
        out += [TIME_SYMBOL] + [sensor_symbol(s) for s in m.used_sensors]
        out += [sp.Symbol(lag.name, real=True) for lag in lag_inputs(m)]
        return tuple(out + [sp.Symbol(p.name, real=True) for p in m.params])

    @cached_property
    def param_symbols(self) -> tuple[sp.Symbol, ...]:
        """The symbols of the machine's named params (``L``), file order."""
        return tuple(sp.Symbol(p.name, real=True) for p in self.machine.params)

    @cached_property
    def parameter_symbols(self) -> dict[str, sp.Symbol]:
        """The error-model parameters' symbols by qualified name (``EXX_a1``), ``machine.parameters`` order."""
        return parameter_symbols(self.machine)

    def arguments(self, inputs: Mapping[str, object]) -> tuple[list[np.ndarray], tuple[int, ...]]:
        """The inputs as arrays in ``argument_names`` order (defaults filled in), and their broadcast shape."""
        full, shape = normalize_inputs(self.machine, inputs)
        return [full[name] for name in self.argument_names], shape

    def parameter_vector(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """Error-parameter values in ``machine.parameters`` order (``values`` by symbol, else known, else 0)."""
        return parameter_vector(self.machine, values)

    # ---- symbolic -----------------------------------------------------------------------------------
    @cached_property
    def chains(self) -> Chains:
        return Chains(self.machine)

    def derivation(self, frame: str = "workpiece") -> Derivation:
        """The first-order error columns in the workpiece (default) or tool frame, derived once per frame."""
        if frame not in self._derivations:
            self._derivations[frame] = derive(self.machine, frame, self.chains)
        return self._derivations[frame]

    @cached_property
    def term_values(self) -> dict[str, sp.Expr]:
        """Each term's value (file's error/tilt unit) in the inputs and the parameter symbols, by term name."""
        return {t.name: term_value(self.machine, t) for t in self.machine.terms}

    @cached_property
    def pose_jacobian(self) -> sp.ImmutableMatrix:
        """6 × n_axes nominal pose Jacobian (``derive.pose_jacobian``)."""
        return pose_jacobian(self.machine, self.chains)

    @cached_property
    def linear_jacobian_is_fixed(self) -> bool:
        """Whether ∂(position)/∂(linear axes) is free of the linear axes' positions (so of prismatic joints): the
        position Jacobian of the linear axes is then the same, to the bit, at every point that differs from
        another only in the linear axes."""
        linear = {axis_symbol(j.axis) for j in self.machine.axes if j.is_linear}
        columns = [k for k, j in enumerate(self.machine.axes) if j.is_linear]
        return not any(self.pose_jacobian[i, k].free_symbols & linear for i in range(3) for k in columns)

    # ---- compiled -----------------------------------------------------------------------------------
    @cached_property
    def _pose_jacobian_fn(self):
        args = [axis_symbol(a) for a in self.machine.axis_names] + list(self.param_symbols)
        return sp.lambdify(args, self.pose_jacobian.tolist(), modules="numpy", docstring_limit=0)

    def pose_jacobian_at(self, inputs: Mapping[str, object]) -> np.ndarray:
        """(..., 6, n_axes): ∂(position [file length unit], orientation [rad]) / ∂(axis [file unit]), nominal."""
        full, shape = normalize_inputs(self.machine, inputs)
        m = self.machine
        raw = self._pose_jacobian_fn(*[full[a] for a in m.axis_names], *[full[p.name] for p in m.params])
        out = np.empty(shape + (6, len(m.axis_names)))
        for i in range(6):
            for k in range(len(m.axis_names)):
                out[..., i, k] = np.broadcast_to(np.asarray(raw[i][k], dtype=float), shape)
        return out

    @cached_property
    def _term_values_fn(self):
        from machinedsl.kinematics.evaluate import compile_batch

        args = list(self.argument_symbols) + list(self.parameter_symbols.values())
        return compile_batch([self.term_values[t.name] for t in self.machine.terms], args)

    def term_values_at(self, inputs: Mapping[str, object], values: Mapping[str, float] | None = None) -> np.ndarray:
        """(..., K): each term's value (file's error/tilt unit) at the inputs, ``machine.terms`` order; compiled once
        per machine and shared by the first-order and the exact model."""
        args, shape = self.arguments(inputs)
        return self._term_values_fn(shape, *args, *self.parameter_vector(values))

    def first_order(self, frame: str = "workpiece") -> FirstOrderModel:
        """The compiled first-order model in ``frame``, made once per frame."""
        from machinedsl.kinematics.evaluate import FirstOrderModel

        if frame not in self._first_order:
            self._first_order[frame] = FirstOrderModel(self, frame)
        return self._first_order[frame]

    @cached_property
    def exact(self) -> ExactModel:
        """The compiled exact (not linearised) model."""
        from machinedsl.kinematics.exact import ExactModel

        return ExactModel(self)


def context_of(source: Machine | Context) -> Context:
    """``source`` itself if it is a context, else a new context of the machine."""
    return source if isinstance(source, Context) else Context(source)


__all__ = ["Context", "context_of"]
