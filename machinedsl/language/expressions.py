"""Arithmetic of the language (numbers, params, + - * / ^, sqrt, pi) evaluated to exact sympy values."""

from __future__ import annotations

from collections.abc import Mapping

import sympy as sp

from machinedsl.language.ast import BinOp, Call, Expr, Neg, Num, Ref

FUNCTIONS = {"sqrt": sp.sqrt, "abs": sp.Abs}
CONSTANTS = {"pi": sp.pi}


class ExpressionError(ValueError):
    def __init__(self, message: str, hint: str, node: Expr):
        super().__init__(message)
        self.message, self.hint, self.node = message, hint, node


#: largest and smallest non-zero magnitude of any intermediate value (beyond them a value is refused, so
#: that exact arithmetic cannot grow without bound: ``((1e300^64)^64)^64`` would never finish)
MAX_MAGNITUDE = 1e300
MIN_MAGNITUDE = 1e-300


def _checked(value: sp.Expr, node: Expr) -> sp.Expr:
    """``value`` if it is finite, real and of sane magnitude (when it is a number), else ExpressionError."""
    if not value.is_number:
        if value.has(sp.zoo, sp.nan, sp.oo, sp.S.NegativeInfinity):
            raise ExpressionError("not a finite number", "check for a division by zero", node)
        return value
    approx = value.evalf(15)
    if approx.is_real is not True or not approx.is_finite:
        raise ExpressionError("not a finite real number", "use real arithmetic (no even root of a negative number)", node)
    if abs(approx) > MAX_MAGNITUDE or (approx != 0 and abs(approx) < MIN_MAGNITUDE):
        raise ExpressionError("number out of range", f"values stay between {MIN_MAGNITUDE:g} and {MAX_MAGNITUDE:g} "
                              "in magnitude", node)
    return value


def to_sympy(expr: Expr, names: Mapping[str, sp.Expr], functions: Mapping[str, object] = FUNCTIONS) -> sp.Expr:
    """Exact value of ``expr``; ``names`` maps param names to a number or a symbol, ``functions`` the function
    names a call may use (by default ``sqrt`` and ``abs``; a model's axis expressions add ``trig_functions``)."""
    if isinstance(expr, Num):
        return _number(expr)
    if isinstance(expr, Ref):
        return _reference(expr, names)
    return _checked(_operation(expr, names, functions), expr)


def trig_functions(angle_to_rad: sp.Expr) -> dict[str, object]:
    """``sqrt``, ``abs`` and ``sin``, ``cos``, ``tan`` of an angle in the file's angle unit (``angle_to_rad``: rad
    per unit, pi/180 for degrees), as an axis expression of a model writes them (``cos(A2 + A3)``)."""
    return {**FUNCTIONS, "sin": lambda x: sp.sin(x * angle_to_rad), "cos": lambda x: sp.cos(x * angle_to_rad),
            "tan": lambda x: sp.tan(x * angle_to_rad)}


def _number(expr: Num) -> sp.Expr:
    mantissa, _, exponent = expr.text.lower().partition("e")
    digits = exponent.lstrip("+-")
    if len(mantissa) > 40 or len(digits) > 4 or (digits and int(digits) > 300):
        shown = expr.text if len(expr.text) <= 24 else expr.text[:20] + "..."
        raise ExpressionError(f"number out of range: {shown}", "use at most 40 digits and |exponent| <= 300", expr)
    return _checked(sp.Rational(expr.text) if any(c in expr.text for c in ".eE") else sp.Integer(expr.text), expr)


def _reference(expr: Ref, names: dict[str, sp.Expr]) -> sp.Expr:
    if expr.name in names:
        return names[expr.name]
    if expr.name in CONSTANTS:
        return CONSTANTS[expr.name]
    known = ", ".join(sorted(names)) or "none yet"
    raise ExpressionError(f"unknown name '{expr.name}'", f"params defined so far: {known}", expr)


def _operation(expr: Expr, names: dict[str, sp.Expr], functions: Mapping[str, object]) -> sp.Expr:
    if isinstance(expr, Neg):
        return -to_sympy(expr.operand, names, functions)
    if isinstance(expr, Call):
        if expr.func not in functions:
            raise ExpressionError(f"unknown function '{expr.func}'", f"use {', '.join(functions)}", expr)
        return functions[expr.func](to_sympy(expr.arg, names, functions))
    if isinstance(expr, BinOp):
        left, right = to_sympy(expr.left, names, functions), to_sympy(expr.right, names, functions)
        if expr.op == "+":
            return left + right
        if expr.op == "-":
            return left - right
        if expr.op == "*":
            return left * right
        if expr.op == "/":
            if right == 0:
                raise ExpressionError("division by zero", "check the divisor", expr)
            return left / right
        if not (right.is_number and right.is_real and abs(float(right)) <= 64):
            raise ExpressionError("exponent must be a number of magnitude at most 64", "check the exponent", expr)
        if left == 0 and right.is_negative:
            raise ExpressionError("zero to a negative power", "check the exponent", expr)
        return left**right
    raise TypeError(f"not an expression: {expr!r}")  # pragma: no cover


class _AsSympy(Mapping):
    """A read-only view of param values as sympy numbers, converted on lookup (so one evaluation costs what the
    expression references, not what the file defines: 10,000 params stay linear)."""

    def __init__(self, values: Mapping[str, float | sp.Basic]):
        self._values = values

    def __getitem__(self, name: str) -> sp.Basic:
        v = self._values[name]
        return v if isinstance(v, sp.Basic) else sp.Float(v)

    def __iter__(self):
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)


def to_float(expr: Expr, values: Mapping[str, float]) -> float:
    """Numeric value of ``expr`` with params at their values; finite or ExpressionError."""
    value = to_sympy(expr, _AsSympy(values))
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ExpressionError("not a real number", "use real arithmetic", expr) from None
    if number != number or number in (float("inf"), float("-inf")):
        raise ExpressionError("not a finite number", "use a finite value", expr)
    return checked_value(number, expr)


#: the largest magnitude of a value a machine file may give (a param, a coordinate, a known error value) in any of
#: the language's units. 1e12 mm is a million km, 1e12 µrad a million radians: nothing physical comes near, and
#: below it every product the kinematic chain and the compensation form stays far from float64 overflow (1.8e308),
#: where 1e300 would come out as inf and then NaN in the written files.
MAX_VALUE = 1e12


def checked_value(number: float, node: Expr) -> float:
    """``number`` if its magnitude is at most MAX_VALUE, else ExpressionError pointing at ``node``."""
    if abs(number) > MAX_VALUE:
        raise ExpressionError(f"value {number:.6g} is beyond what any machine quantity can be",
                              f"values stay within ±{MAX_VALUE:g} in the file's units", node)
    return number


def axis_expression(expr: Expr, params: Mapping[str, float | sp.Basic], axes: tuple[str, ...],
                    angle_to_rad: sp.Expr) -> sp.Expr:
    """An expression of the machine's axis positions, as a model that takes them writes it (``cos(A2 + A3)``):
    each axis name stands for its position in the file's units (a real symbol of that name, as the derivation
    names axis positions), params for their values, and ``sin``/``cos``/``tan`` take angles in the file's angle
    unit (``angle_to_rad`` rad per unit). Exact; ExpressionError as for any expression."""
    names = {name: (v if isinstance(v, sp.Basic) else sp.Float(v)) for name, v in params.items()}
    names.update({a: sp.Symbol(a, real=True) for a in axes})
    return to_sympy(expr, names, trig_functions(angle_to_rad))
