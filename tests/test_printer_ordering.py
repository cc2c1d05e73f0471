"""machinedsl.targets.ordering gives sympy's own order of terms and factors, and the numpy printer that uses it
(and looks up subexpressions it printed before) prints the same text as sympy's printer: on hand-made sums whose
order hangs on each rule, and on every statement the python target prints for the shipped machines (with and
without runtime parameters)."""

from __future__ import annotations

import pytest
import sympy as sp
from conftest import MACHINES, SHIPPED
from sympy.core.mul import _keep_coeff
from sympy.printing.numpy import NumPyPrinter

from machinedsl.language import load_machine
from machinedsl.targets import available_targets
from machinedsl.targets.ordering import negated_factors, ordered_factors, ordered_terms
from machinedsl.targets.printers import NumpyPrinter

x, y, z = sp.symbols("x y z", real=True)
X, A = sp.symbols("X A", real=True)
v0, v1, v10 = sp.symbols("EXX_v0 EXX_v1 EXX_v10", real=True)
a, b = sp.symbols("a b", commutative=False)

CASES = [
    x + y + z,
    x**2 + x * y + y**2 + 1,
    3 * x**3 - 2 * x + sp.Float("0.5"),
    1 - 2 * x,  # the special pair: a number first
    2 - x,
    -1 + 2 * x,
    sp.sqrt(2) * x + x,  # the same monomial: the coefficients decide (left to sympy)
    sp.pi * x + 3 * x + y,
    x / y + y / x + 1 / (x * y),
    sp.sqrt(x) + x ** sp.Rational(3, 2) + x,
    sp.exp(x) + sp.exp(2 * x) + sp.exp(y),
    sp.sin(A) * x + sp.cos(A) * x + sp.sin(2 * A) + sp.cos(A) ** 2,
    (X + 300) ** 3 * sp.Float("2.1e-6") + sp.Float("-0.025") * X + sp.Float("6.7e-20") * (X + 300) ** 2 - 6,
    v0 * (X + 1) + v1 * (X + 2) + v10 * (X**2 + 3),
    (x + 1) * (y + 2) + (x + 2) * (y + 1) + (x + 1) ** 2,  # generators of one class (sums) decide the order
    sp.Piecewise((x, x < 0), (y, True)) * z + x * y + sp.Piecewise((x**2, y < 1), (1, True)),
    a * b + b * a + x,  # non-commuting factors: left to sympy
    sp.O(x**2) + 1 + x,
    sp.I * x + x + y,
]


@pytest.mark.parametrize("expr", CASES, ids=str)
def test_ordered_terms_and_factors_are_sympys(expr):
    assert ordered_terms(expr) == expr.as_ordered_terms()
    for sub in sp.preorder_traversal(expr):
        if isinstance(sub, sp.Add):
            assert ordered_terms(sub) == sub.as_ordered_terms()
        if isinstance(sub, sp.Mul):
            assert ordered_factors(sub) == sub.as_ordered_factors()


def test_ordered_terms_finds_the_order_the_class_keys_leave_open():
    """Two sums as generators, only their full sort keys tell which comes first: both ways round."""
    first, second = x + 1, x + 2
    for expr in (first * y + second, second * y + first, first**2 + second * first + second**2):
        assert ordered_terms(expr) == expr.as_ordered_terms()


NEGATED = [x, (X + 300) ** 3, (X - 50) ** 2, sp.sin(A), sp.sqrt(x), sp.exp(x), 2**x, 1 / (x + 1), x * y, x + 1,
           sp.Piecewise((x, x < 0), (y, True)), sp.sqrt(2)]


@pytest.mark.parametrize("rest", NEGATED, ids=str)
@pytest.mark.parametrize("coeff", [sp.Float("-2.5e-6"), sp.Float(-1.0), sp.Integer(-3), sp.Rational(-1, 2)], ids=str)
def test_negated_factors_are_those_of_the_positive_product(coeff, rest):
    assert negated_factors(coeff, rest) == ordered_factors(_keep_coeff(-coeff, rest))
    assert negated_factors(coeff, rest) == _keep_coeff(-coeff, rest).as_ordered_factors()


class SympysNumpyPrinter(NumpyPrinter):
    """The numpy printer with sympy's own ordering of terms and factors, every subexpression printed anew (the
    reference)."""

    def _print(self, expr, **kwargs):
        return NumPyPrinter._print(self, expr, **kwargs)

    def _as_ordered_terms(self, expr, order=None):
        return NumPyPrinter._as_ordered_terms(self, expr, order=order)

    def _print_Mul(self, expr):
        return NumPyPrinter._print_Mul(self, expr)


@pytest.mark.parametrize("runtime", [False, True], ids=["values", "runtime-params"])
@pytest.mark.parametrize("name", SHIPPED)
def test_python_statements_print_as_sympy_prints_them(name, runtime):
    machine = load_machine(MACHINES / f"{name}.machine")
    target = available_targets()["python"]
    values = {p.symbol: 0.25 * (1 + k % 7) for k, p in enumerate(machine.parameters) if not p.known}
    options = target.Options(runtime_params=True) if runtime else target.Options(values=values)
    low = target.lowered(machine, options)
    ours, reference = NumpyPrinter(), SympysNumpyPrinter()
    seen = set()
    for function in (low.error, low.nominal, low.compensate):
        for st in function.statements:
            if st.expr not in seen:
                seen.add(st.expr)
                assert ours.doprint(st.expr) == reference.doprint(st.expr), f"{name} {function.name} {st.name}"
