"""What an error-term model plugin is: a factory that binds arguments to a ``Basis``, and all it knows.

A plugin (entry-point group ``machinedsl.terms``) is a class with a ``name``, a ``signature``,
a one-line ``summary``, the ``meaning`` of its known values, and ``bind(args, kwargs, axis)``.
``bind`` returns a :class:`Basis`: plain data holding the model's sympy expression written in the
placeholder symbols below, so two parses of the same text give equal machines. The basis says what the
bound model is: linear in its parameters or not (and then their start values and which of them are
frequencies), position-dependent or not (``Basis.position_dependent``), which functions its value needs
(``Basis.functions``: what a code target must be able to print).

Optional hooks make a model take part in ``diagnose`` like the built-ins do (nothing in the core names
a model): ``candidates(context)`` lists what the model would add to one axis of a machine,
``next_order(calls, axis)`` proposes a higher order of a term that uses the model already, and
``cycle(period)`` / ``period_of(call)`` make it the model of a cycle found in the residuals' periodogram, and
``estimates`` / ``at(value)`` / ``shape(value, q, t)`` let diagnose estimate one nonlinear argument (a period, a
time constant) from the data instead of trying listed values.
A model whose value uses a function some target language lacks (``tanh`` in rs274ngc) writes it in more
elementary ones in ``definitions``; each target reads that (``machinedsl.targets.functions``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import ClassVar

import numpy as np
import sympy as sp

from machinedsl.terms.call import ModelCall, Proposal
from machinedsl.terms.context import AxisContext, AxisInfo
from machinedsl.terms.kinds import CandidateKind

#: placeholder for the axis position (file units: length or angle)
Q = sp.Symbol("q", real=True)
#: placeholder for the approach direction (+1 or -1)
DIRECTION = sp.Symbol("dir", real=True)
#: placeholder for the time since the start of the measurement, s
TIME = sp.Symbol("t", real=True)


def function_names(expr: sp.Expr) -> frozenset[str]:
    """The sympy functions ``expr`` uses, by class name (``sin``, ``exp``, ``Piecewise`` ...)."""
    return frozenset(type(f).__name__ for f in expr.atoms(sp.Function))


def param_symbol(k: int) -> sp.Symbol:
    """Placeholder for the k-th parameter of a model (0-based)."""
    return sp.Symbol(f"p{k}", real=True)


class ModelArgumentError(ValueError):
    """Arguments a model cannot take; ``hint`` says what it would take."""

    def __init__(self, message: str, hint: str = ""):
        super().__init__(message)
        self.message = message
        self.hint = hint


@dataclass(frozen=True)
class Basis:
    """A bound model: its value as a sympy expression in ``Q``, ``DIRECTION``, ``TIME`` and ``p0..pn``.

    ``linear`` says the value is linear in the parameters (so identification is linear least
    squares); ``initial`` gives start values for the nonlinear ones, and ``frequencies`` the indices of
    those that are frequencies (the fit tries their start at several multiples).
    """

    model: str
    param_names: tuple[str, ...]
    param_units: tuple[str, ...]
    expression: sp.Expr
    linear: bool = True
    uses_direction: bool = False
    uses_time: bool = False
    initial: tuple[float, ...] | None = None
    description: str = ""
    frequencies: tuple[int, ...] = ()

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    @property
    def position_dependent(self) -> bool:
        """Whether the value changes with the axis position (fitted, it extrapolates outside the measured span)."""
        return self.expression.has(Q)

    @property
    def axes(self) -> frozenset[str]:
        """The axes and sensors whose values the value uses by their own names (``basis(cos(A2 + A3))``: A2, A3;
        ``basis(X * (T_bed - 20))``: X, T_bed), besides the placeholder ``Q`` of the model's variable; empty for a
        model of one variable."""
        own = {Q, DIRECTION, TIME}
        return frozenset(s.name for s in self.expression.free_symbols
                         if s not in own and not (s.name[:1] == "p" and s.name[1:].isdigit()))

    @property
    def functions(self) -> frozenset[str]:
        """The sympy functions the value uses (``sin``, ``exp``, ``Piecewise`` ...): what a code target must print."""
        return function_names(self.expression)

    def value(self, q: sp.Expr, direction: sp.Expr, time: sp.Expr, params: tuple[sp.Expr, ...]) -> sp.Expr:
        """The model's value with the placeholders replaced (xreplace: no re-simplification)."""
        mapping = {Q: q, DIRECTION: direction, TIME: time}
        mapping.update({param_symbol(k): p for k, p in enumerate(params)})
        return self.expression.xreplace(mapping)


class TermModel:
    """Base class for term-model plugins; subclasses set the class attributes and ``bind``."""

    name: str = ""
    signature: str = ""
    summary: str = ""
    meaning: str = ""
    #: keyword arguments the model accepts (besides ``of``, which every model takes)
    keywords: tuple[str, ...] = ()
    #: True: the value at a row depends on the history of the model's variable (``lag``: a state through time), not
    #: on the row alone; generated code, which reads the present inputs only, refuses it
    history: bool = False
    #: True: the positional arguments are expressions of the axis positions (``basis(cos(A2), cos(A2 + A3))``),
    #: handed to ``bind`` as sympy expressions in the axes' real symbols, not as numbers
    axis_expressions: bool = False
    #: functions of the model's value that a target language may lack, each written in more elementary ones
    #: (``{"tanh": lambda x: 1 - 2 / (sp.exp(2 * x) + 1)}``); a target that cannot print one uses this
    definitions: ClassVar[Mapping[str, Callable[..., sp.Expr]]] = MappingProxyType({})
    #: the kinds of candidate its proposals and estimates are (``Proposal.kind``, ``estimated_kind``), each with its
    #: rank and listing order (:mod:`machinedsl.terms.kinds`)
    kinds: ClassVar[tuple[CandidateKind, ...]] = ()

    def bind(self, args: tuple[float, ...], kwargs: dict[str, float], axis: AxisInfo) -> Basis:
        raise NotImplementedError  # pragma: no cover - abstract

    def candidates(self, context: AxisContext) -> list[Proposal]:
        """What diagnose may propose with this model for one axis (``context``: the machine, the axis, the terms
        present, the time span of the data; see ``machinedsl.terms.context.AxisContext``). None by default."""
        return []

    def cycle(self, period: float) -> ModelCall | None:
        """The call of this model that is one cycle of ``period`` (file units), which diagnose proposes at the
        strongest period of the residuals' periodogram; None if the model is no such cycle."""
        return None

    def period_of(self, call: ModelCall) -> float | None:
        """The period of ``call`` if it is one cycle (as ``cycle`` makes it), else None."""
        return None

    #: the one nonlinear argument diagnose estimates from the data for this model on a linear axis's positioning
    #: ("period": over the measured positions; "tau": over the measured times), "" for none
    estimates: str = ""
    #: the kind of candidate an estimated call is (``cyclic``, ``thermal``, ``drift``)
    estimated_kind: str = ""

    def estimated_cause(self, axis: str, value: float, unit: str, searched: int) -> str:
        """The physical cause, in a sentence, of this model estimated on ``axis``'s positioning at ``value``
        (``unit``: the file's length unit, or s for a time; ``searched``: the independent values tried)."""
        what = {"period": "period", "tau": "time constant"}.get(self.estimates, self.estimates)
        return (f"{axis} positioning follows {self.name} with a {what} of {value:.4g} {unit} estimated from the data "
                f"({self.estimated_kind or 'an effect'} of the model {self.name})")

    def at(self, value: float) -> ModelCall:
        """The call of this model with its estimated argument set to ``value`` (file units, s for a time)."""
        raise NotImplementedError  # pragma: no cover - only for models that set ``estimates``

    def shape(self, value: float, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(k, n) the basis functions of ``at(value)`` at positions ``q`` and times ``t`` (numbers, as ``bind``
        writes them; the profile over ``value`` evaluates them thousands of times, never through sympy)."""
        raise NotImplementedError  # pragma: no cover - only for models that set ``estimates``

    def next_order(self, calls: Sequence[ModelCall], axis: AxisInfo) -> tuple[int, ModelCall] | None:
        """A higher order for a term that uses this model as ``calls`` (on the term's own axis): the index of the
        call it goes beyond and the addition (``legendre(3)`` -> ``legendre(4, first=4)``), or None."""
        return None

    # helpers for subclasses ------------------------------------------------------------------
    def expect(self, args: tuple[float, ...], kwargs: dict[str, float], n_args: int,
               required: tuple[str, ...] = (), optional: tuple[str, ...] = ()) -> None:
        """Check the argument count and keyword names, with a message that shows the right call."""
        if len(args) != n_args:
            raise ModelArgumentError(
                f"{self.name} takes {n_args} positional argument{'s' if n_args != 1 else ''}, got {len(args)}",
                f"write {self.signature}",
            )
        for key in kwargs:
            if key not in required + optional:
                allowed = ", ".join(f"{k}=" for k in required + optional + ("of",))
                raise ModelArgumentError(f"{self.name} has no argument {key}=", f"it takes {allowed}")
        for key in required:
            if key not in kwargs:
                raise ModelArgumentError(f"{self.name} needs {key}=", f"write {self.signature}")

    def order(self, value: float, what: str = "n") -> int:
        if value != int(value) or value < 1 or value > 64:
            raise ModelArgumentError(f"{self.name}: {what} must be a whole number from 1 to 64, got {value:g}",
                                     f"write {self.signature}")
        return int(value)

    def need_range(self, axis: AxisInfo) -> tuple[float, float]:
        if axis.range is None and axis.kind == "sensor":
            raise ModelArgumentError(f"{self.name} is defined over the range of its variable, and sensor {axis.name} "
                                     "has none", "give the sensor a range, e.g. `range 15 .. 45`")
        if axis.range is None:
            raise ModelArgumentError(f"{self.name} is defined over the axis range, and axis {axis.name} has none",
                                     "give the axis a range, e.g. `range -400 .. 400`")
        lo, hi = axis.range
        if hi <= lo:
            raise ModelArgumentError(f"{self.name} needs an axis range with low < high", "fix the axis range")
        return lo, hi
