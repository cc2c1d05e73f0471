"""The closed-form first-order model, compiled to numpy: errors, term columns and the design matrix.

e(pose) = Σ_k column_k(pose) · value_k(pose; p)   (µm, µrad; workpiece frame unless asked otherwise)

``design_matrix`` gives ∂e/∂p for every error-model parameter — for the linear models the fit's
design matrix, for nonlinear ones (sines) the Jacobian at the given values.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cached_property

import numpy as np
import sympy as sp

from machinedsl.kinematics.chain import axis_symbol
from machinedsl.kinematics.context import Context, context_of
from machinedsl.kinematics.derive import TIME_SYMBOL, Derivation, direction_symbol
from machinedsl.model import Machine


def compile_groups(exprs: list[sp.Expr], args: list[sp.Symbol], use_cse) -> list[tuple[list[int], object]]:
    """numpy functions for ``exprs``: [(indices, fn)], one fn for the expressions ``use_cse(expr)`` says gain from
    sympy's cse and one for the rest; ``fn(*args)`` returns the values of its expressions (arrays or scalars)."""
    wants = [bool(use_cse(e)) for e in exprs]
    groups = [[i for i, w in enumerate(wants) if w == flag] for flag in (True, False)]
    # docstring_limit=0: lambdify would print every expression a second time for a docstring nobody reads
    return [(idx, sp.lambdify(args, [exprs[i] for i in idx], modules="numpy", cse=flag, docstring_limit=0))
            for idx, flag in zip(groups, (True, False)) if idx]


def compile_batch(exprs: list[sp.Expr], args: list[sp.Symbol], cse: bool = True):
    """One numpy function for many expressions, sharing subexpressions (sympy cse).

    Piecewise expressions (splines) are compiled apart without cse: cse gains nothing on them and
    takes seconds; polynomial series (legendre) gain much from it.
    """
    parts = compile_groups(exprs, args, lambda e: cse and not e.has(sp.Piecewise))

    def evaluate(shape, *values):
        if not exprs:
            return np.zeros(shape + (0,))
        out = np.empty(shape + (len(exprs),))
        for idx, fn in parts:
            for i, v in zip(idx, fn(*values)):
                out[..., i] = np.broadcast_to(np.asarray(v, dtype=float), shape)
        return out

    return evaluate


class FirstOrderModel:
    """Numeric evaluation of a machine's first-order error model (see module docstring).

    ``source``: the machine's evaluation context (or the machine, for a context of its own); ``Context.first_order``
    gives the shared one."""

    def __init__(self, source: Machine | Context, frame: str = "workpiece", derivation: Derivation | None = None):
        self.context = context_of(source)
        self.machine = self.context.machine
        self.derivation = derivation or self.context.derivation(frame)
        self._args = list(self.context.argument_symbols)
        self._psyms = list(self.context.parameter_symbols.values())

    @cached_property
    def _columns(self):
        terms = [t.name for t in self.machine.terms]
        exprs = [self.derivation.columns[name][i] for name in terms for i in range(6)]
        return compile_batch(exprs, self._args)

    @cached_property
    def _basis(self):
        """∂value_term/∂p_j for every parameter j (in the term the parameter belongs to).

        For a model linear in its parameters that is its value with the parameters set to a unit vector
        (cheap, exact); nonlinear ones (sines) are differentiated.
        """
        syms = self.context.parameter_symbols
        exprs = []
        for p in self.machine.parameters:
            use = self.machine.term(p.term).models[p.model_index]
            own = [q for q in self.machine.parameters if q.term == p.term and q.model_index == p.model_index]
            if use.basis.linear:
                unit = tuple(sp.Integer(1 if q is p else 0) for q in own)
                exprs.append(use.basis.value(axis_symbol(use.variable), direction_symbol(use.variable), TIME_SYMBOL, unit))
            else:
                value = use.basis.value(axis_symbol(use.variable), direction_symbol(use.variable), TIME_SYMBOL,
                                        tuple(syms[q.symbol] for q in own))
                exprs.append(sp.diff(value, syms[p.symbol]))
        return compile_batch(exprs, self._args + self._psyms)

    @cached_property
    def _term_index(self) -> np.ndarray:
        names = [t.name for t in self.machine.terms]
        return np.array([names.index(p.term) for p in self.machine.parameters], dtype=int)

    def _prepare(self, inputs: Mapping[str, object]):
        return self.context.arguments(inputs)

    def columns(self, inputs: Mapping[str, object]) -> np.ndarray:
        """(..., 6, K): the error that one unit of each term's value makes, K = number of terms."""
        args, shape = self._prepare(inputs)
        flat = self._columns(shape, *args)
        return flat.reshape(shape + (len(self.machine.terms), 6)).swapaxes(-1, -2)

    def term_values(self, inputs: Mapping[str, object], values: Mapping[str, float] | None = None) -> np.ndarray:
        """(..., K): each term's value (file's error/tilt unit) at the inputs."""
        return self.context.term_values_at(inputs, values)

    def error(self, inputs: Mapping[str, object], values: Mapping[str, float] | None = None,
              term_values: np.ndarray | None = None) -> np.ndarray:
        """(..., 6): first-order error, µm and µrad; ``term_values``: (..., K) the terms' values at ``inputs``
        (``term_values``), if the caller has them."""
        values_now = self.term_values(inputs, values) if term_values is None else term_values
        return np.einsum("...ik,...k->...i", self.columns(inputs), values_now)

    def free_term_values(self, basis: np.ndarray, free, x: np.ndarray) -> np.ndarray:
        """(..., K): the terms' values that the parameters ``free`` (indices in ``machine.parameters``) at ``x`` add,
        Σ_p basis_p · x_p into each parameter's term; ``basis``: (..., len(free)) their basis at the inputs."""
        incidence = np.zeros((len(free), len(self.machine.terms)))
        incidence[np.arange(len(free)), self.term_index[free]] = x
        return basis @ incidence

    @property
    def term_index(self) -> np.ndarray:
        """(P,): for each parameter of ``machine.parameters``, the index of its term in ``machine.terms``."""
        return self._term_index

    def basis(self, inputs: Mapping[str, object], values: Mapping[str, float] | None = None) -> np.ndarray:
        """(..., P): ∂(its term's value)/∂parameter for every parameter (at ``values``; file's units)."""
        args, shape = self._prepare(inputs)
        return self._basis(shape, *args, *self.context.parameter_vector(values))

    def design_matrix(self, inputs: Mapping[str, object], values: Mapping[str, float] | None = None) -> np.ndarray:
        """(..., 6, P): ∂error/∂parameter for every parameter of ``machine.parameters`` (at ``values``).

        ``columns(...)[..., term_index] * basis(...)[..., None, :]``: a term's column times its model's basis.
        """
        return self.columns(inputs)[..., self._term_index] * self.basis(inputs, values)[..., None, :]
