"""The order in which sympy's printers write the terms of a sum and the factors of a product, found with less work.

sympy orders terms (``Expr.as_ordered_terms``) lexicographically by their monomials in the generators sorted by
``sort_key``, and factors (``Mul.as_ordered_factors``) by ``sort_key``. A sort key is a tuple whose first element,
the class key, is cheap (``head_key``); the rest recurses through the whole subexpression (for a spline's
piecewise cubic: every branch, with a ``complex()`` of every coefficient on the way). Here the class keys sort
first and the full keys are computed only where the class keys leave a tie that decides the order; everything
unusual (numeric factors such as ``sqrt(2)``, non-commuting factors, ``Order`` terms, two terms with the same
monomial) is left to sympy. The result is sympy's order, element for element (tests/test_printer_ordering.py
compares them on every sum and product the shipped machines print).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import groupby

import sympy as sp
from sympy.core.exprtools import decompose_power
from sympy.core.mul import _keep_coeff
from sympy.core.sorting import default_sort_key


def head_key(expr: sp.Basic) -> tuple:
    """The first element of ``default_sort_key(expr)``: the class key of what ``Expr.sort_key`` keys on (a
    power's base), computed directly where that is plain, else taken from the full key."""
    if type(expr).sort_key is sp.Expr.sort_key and not expr.is_Mul:
        if not expr.is_Pow:
            return expr.class_key()
        if expr.base is not sp.S.Exp1:
            return expr.base.class_key()
    return default_sort_key(expr)[0]


def sorted_by_sort_key(items: Sequence[sp.Basic]) -> list[sp.Basic]:
    """``sorted(items, key=default_sort_key)`` (stable), full keys only among items of equal class key."""
    heads = [head_key(e) for e in items]
    by_head = sorted(range(len(items)), key=heads.__getitem__)
    out: list[sp.Basic] = []
    for _, run in groupby(by_head, key=heads.__getitem__):
        group = [items[i] for i in run]
        out.extend(group if len(group) == 1 else sorted(group, key=default_sort_key))
    return out


def ordered_factors(expr: sp.Expr) -> list[sp.Expr]:
    """``expr.as_ordered_factors()``: the commuting factors by sort key, then the others as they stand."""
    if not expr.is_Mul:
        return [expr]
    commuting, others = expr.args_cnc()
    return sorted_by_sort_key(commuting) + others


def _single(factor: sp.Expr) -> bool:
    """A factor a float multiplies without changing it: a symbol, a function, a power of something not a number."""
    return bool(factor.is_Symbol or factor.is_Function or (factor.is_Pow and not factor.base.is_Number))


def negated_factors(coeff: sp.Expr, rest: sp.Expr) -> list[sp.Expr]:
    """``ordered_factors(_keep_coeff(-coeff, rest))``: the factors a code printer writes after the minus sign of
    ``coeff * rest`` (``coeff < 0``). A negative float times one plain factor (every term of a spline's cubic) is
    ``[-coeff, rest]`` in sort-key order, without building the product and its assumptions."""
    if coeff.is_Float and _single(rest):
        return sorted_by_sort_key([-coeff, rest])
    return ordered_factors(_keep_coeff(-coeff, rest))


def _monomial(term: sp.Expr) -> dict[sp.Expr, int] | None:
    """The term's generators and their exponents as ``Expr.as_terms`` finds them, or None where its numeric
    coefficient would take part in the order (a numeric factor beyond the leading number, a non-commuting one)."""
    if term.is_Order:
        return None
    _, rest = term.as_coeff_Mul()
    powers: dict[sp.Expr, int] = {}
    if rest is not sp.S.One:
        for factor in sp.Mul.make_args(rest):
            if factor.is_number or not factor.is_commutative:
                return None
            base, exp = decompose_power(factor)
            powers[base] = exp
    return powers


def _special_pair(expr: sp.Add) -> list[sp.Expr] | None:
    """``as_ordered_terms``'s own case of ``a + c*x`` with a > 0 > c (a number first), else None."""
    def late(x: sp.Expr) -> bool:
        return not isinstance(x, (sp.Number, sp.NumberSymbol))

    args = sorted(sp.Add.make_args(expr), key=late)
    if len(args) == 2 and isinstance(args[0], (sp.Number, sp.NumberSymbol)) and isinstance(args[1], sp.Mul):
        factors = sorted(sp.Mul.make_args(args[1]), key=late)
        if len(factors) == 2 and isinstance(factors[0], sp.Number) and args[0].is_positive and factors[0].is_negative:
            return args
    return None


def _lex_order(monomials: list[dict], buckets: list[list[sp.Expr]], indices: list[int], level: int) -> list[int]:
    """``indices`` in descending lexicographic order of their monomials over the generators, which are grouped in
    ``buckets`` by class key (in order); a bucket's generators are sorted by full key only when it decides."""
    if len(indices) < 2 or level == len(buckets):
        return indices
    bucket = buckets[level]
    if len({tuple(monomials[i].get(g, 0) for g in bucket) for i in indices}) == 1:
        return _lex_order(monomials, buckets, indices, level + 1)
    gens = bucket if len(bucket) == 1 else sorted(bucket, key=default_sort_key)

    def key(i: int) -> tuple[int, ...]:
        return tuple(-monomials[i].get(g, 0) for g in gens)

    out: list[int] = []
    for _, run in groupby(sorted(indices, key=key), key=key):
        out.extend(_lex_order(monomials, buckets, list(run), level + 1))
    return out


def ordered_terms(expr: sp.Expr) -> list[sp.Expr]:
    """``expr.as_ordered_terms()`` (sympy's default order of a sum's terms for printing)."""
    if not expr.is_Add:
        return expr.as_ordered_terms()
    special = _special_pair(expr)
    if special is not None:
        return special
    terms = list(sp.Add.make_args(expr))
    monomials = [_monomial(t) for t in terms]
    if any(m is None for m in monomials) or len({frozenset(m.items()) for m in monomials}) < len(terms):
        return expr.as_ordered_terms()  # the coefficients would decide somewhere: sympy's own way
    gens = {g for m in monomials for g in m}
    heads = {g: head_key(g) for g in gens}
    buckets = [list(run) for _, run in groupby(sorted(gens, key=heads.__getitem__), key=heads.__getitem__)]
    return [terms[i] for i in _lex_order(monomials, buckets, list(range(len(terms))), 0)]


__all__ = ["head_key", "negated_factors", "ordered_factors", "ordered_terms", "sorted_by_sort_key"]
