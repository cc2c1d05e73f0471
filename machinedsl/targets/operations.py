"""Operation counts of generated statements: ``sympy.count_ops`` (visual=False), the same number, found faster.

``count_ops`` walks every node of every statement; the splines' piecewise cubics repeat the same sub-expressions
(``(X + 300)**3``, coefficients, conditions) many times over, and the same statements appear in several generated
functions, so ``operation_count`` keeps each node's count in a ``memo`` shared by the caller. The rules per node are
``count_ops``'s (sympy 1.14, ``sympy/core/function.py``): a negative coefficient is one NEG, a division one DIV, a
sum of n terms n − 1 ADD/SUB, a product of n factors n − 1 MUL, a power or a function call one each, E and exp
one EXP. ``tests/test_gen_lowering_fast.py`` compares the two on every statement of the shipped machines.
"""

from __future__ import annotations

from collections.abc import Iterable

import sympy as sp
from sympy.concrete.summations import Sum
from sympy.core.function import Derivative, _coeff_isneg
from sympy.core.operations import LatticeOp
from sympy.integrals.integrals import Integral
from sympy.simplify.radsimp import fraction


def operation_count(exprs: Iterable[sp.Basic], memo: dict[sp.Basic, int] | None = None) -> int:
    """Σ ``sympy.count_ops(e)`` over ``exprs``; ``memo`` (node -> count) may be shared between calls."""
    memo = {} if memo is None else memo
    total = 0
    for expr in exprs:
        if isinstance(expr, sp.Expr) and not expr.is_Relational:
            total += _count(sp.sympify(expr), memo)
        else:  # not met in generated statements: sympy's own rules for the other kinds
            total += int(sp.count_ops(expr))
    return total


def _count(a: sp.Basic, memo: dict[sp.Basic, int]) -> int:
    hit = memo.get(a)
    if hit is None:
        hit = memo[a] = _node(a, memo)
    return hit


def _node(a: sp.Basic, memo: dict[sp.Basic, int]) -> int:
    """The operations of node ``a`` and everything below it (count_ops's loop body, children by ``_count``)."""
    ops = 0
    if a.is_Rational:
        if a is not sp.S.One:
            return int(a.p < 0) + int(a.q != 1)
    elif a.is_Mul:
        fast = _product(a, memo)
        if fast is not None:
            return fast
        if _coeff_isneg(a):
            ops += 1
            a = a.as_two_terms()[1] if a.args[0] is sp.S.NegativeOne else -a
        n, d = fraction(a)
        if n.is_Integer:
            return ops + 1 + int(bool(n < 0)) + _count(d, memo)
        if d is not sp.S.One:
            return ops + 1 + (0 if d.is_Integer else _count(d, memo)) + _count(n, memo)
    elif a.is_Add:
        terms = a.args
        negs = 0
        for i, term in enumerate(terms):
            if _coeff_isneg(term):
                negs += 1
                fast = _negated(term, memo)
                ops += _count(-term, memo) if fast is None else fast
            else:
                ops += _count(term, memo)
            ops += int(i > 0)
        # all terms negative: -x - y = NEG + SUB (a negative first term is SUB instead of ADD: the same count)
        return ops + int(negs == len(terms))
    if a.is_Pow and a.exp is sp.S.NegativeOne:
        return ops + 1 + _count(a.base, memo)
    if a == sp.S.Exp1:
        return ops + 1
    if a.is_Pow and a.base == sp.S.Exp1:
        return ops + 1 + _count(a.exp, memo)
    if a.is_Mul or isinstance(a, LatticeOp):
        ops += len(a.args) - 1
    elif a.args and (a.is_Pow or a.is_Function or isinstance(a, (Derivative, Integral, Sum))):
        ops += 1
    if not a.is_Symbol:
        ops += sum(_count(arg, memo) for arg in a.args)
    return ops


def _plain(factor: sp.Basic) -> bool:
    """A factor ``fraction`` leaves in the numerator: no negative power, no fraction."""
    if factor.is_Pow or isinstance(factor, sp.exp):
        return not factor.is_commutative or bool(factor.as_base_exp()[1].is_positive)
    return not (factor.is_Rational and not factor.is_integer)


def _product(a: sp.Mul, memo: dict[sp.Basic, int]) -> int | None:
    """The count of a product without fractions (positive, or with a negative float coefficient other than −1),
    without building ``fraction(a)`` or ``-a``; None for the other products."""
    args = a.args
    if _coeff_isneg(a):
        c = args[0]
        if not (c.is_Float and c != -1 and all(_plain(f) for f in args[1:])):
            return None
        return 1 + len(args) - 1 + sum(_count(f, memo) for f in args[1:])  # NEG; the positive float counts 0
    if not all(_plain(f) for f in args):
        return None
    return len(args) - 1 + sum(_count(f, memo) for f in args)


def _negated(term: sp.Basic, memo: dict[sp.Basic, int]) -> int | None:
    """The count of ``-term`` for a term with a negative coefficient, without building it where that is plain:
    a negative float (0), or a product with a negative float coefficient other than −1; else None."""
    if term.is_Float:
        return 0
    if term.is_Mul:
        args = term.args
        c = args[0]
        if c.is_Float and c != -1 and all(_plain(f) for f in args[1:]):
            return len(args) - 1 + sum(_count(f, memo) for f in args[1:])
    return None


__all__ = ["operation_count"]
