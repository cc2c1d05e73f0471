"""What an error-term model plugin is: a factory that binds arguments to a ``Basis``.

A plugin (entry-point group ``machinedsl.terms``) is a class with a ``name``, a ``signature``,
a one-line ``summary``, the ``meaning`` of its known values, and ``bind(args, kwargs, axis)``.
``bind`` returns a :class:`Basis`: plain data holding the model's sympy expression written in the
placeholder symbols below, so two parses of the same text give equal machines.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

#: placeholder for the axis position (file units: length or angle)
Q = sp.Symbol("q", real=True)
#: placeholder for the approach direction (+1 or -1)
DIRECTION = sp.Symbol("dir", real=True)
#: placeholder for the time since the start of the measurement, s
TIME = sp.Symbol("t", real=True)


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
class AxisInfo:
    """What a model may know about the axis it is a function of, and the term it contributes to."""

    name: str
    kind: str  # "linear" | "rotary"
    range: tuple[float, float] | None
    position_unit: str  # e.g. "mm" or "deg"
    term_unit: str  # e.g. "um" or "urad"


@dataclass(frozen=True)
class Basis:
    """A bound model: its value as a sympy expression in ``Q``, ``DIRECTION``, ``TIME`` and ``p0..pn``.

    ``linear`` says the value is linear in the parameters (so identification is linear least
    squares); ``initial`` gives start values for the nonlinear ones.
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

    @property
    def n_params(self) -> int:
        return len(self.param_names)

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

    def bind(self, args: tuple[float, ...], kwargs: dict[str, float], axis: AxisInfo) -> Basis:
        raise NotImplementedError  # pragma: no cover - abstract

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
        if axis.range is None:
            raise ModelArgumentError(f"{self.name} is defined over the axis range, and axis {axis.name} has none",
                                     "give the axis a range, e.g. `range -400 .. 400`")
        lo, hi = axis.range
        if hi <= lo:
            raise ModelArgumentError(f"{self.name} needs an axis range with low < high", "fix the axis range")
        return lo, hi
