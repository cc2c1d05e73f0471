"""The shortcuts of the lowering give what sympy gives.

- The operation count of generated functions (``N operations`` in their comments) is sympy's ``count_ops``:
  ``operation_count`` must give the same number on every statement the shipped machines lower to (with runtime
  parameters, with values put in, in degrees as rs274ngc / Macro B lower them), and on the node kinds its fast
  paths do not cover.
- A spline term's value at the first-order corrected commands (``_q1_EXX``), renamed without re-evaluation, prints
  as the same text as ``xreplace`` gives, and has the same values.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from conftest import SHIPPED
from test_gen_common import machine

from machinedsl.kinematics.chain import axis_symbol
from machinedsl.kinematics.derive import derive
from machinedsl.targets.lowering import _renamed, hoist_piecewise, lower
from machinedsl.targets.operations import operation_count
from machinedsl.targets.options import CodeOptions


def filled(m) -> dict[str, float]:
    unknown = [p.symbol for p in m.parameters if not p.known]
    return {symbol: (-1) ** k * 0.25 * (1 + k % 7) for k, symbol in enumerate(unknown)}


@pytest.mark.parametrize("name", SHIPPED)
def test_operation_count_is_count_ops_on_every_statement(name):
    m = machine(name)
    variants = [(CodeOptions(runtime_params=True), False), (CodeOptions(values=filled(m)), True),
                (CodeOptions(values=filled(m), order=1), False)]
    checked = 0
    for options, degrees in variants:
        low = lower(m, options, degrees=degrees)
        for function in (low.error, low.nominal, low.compensate, hoist_piecewise(low.error)):
            memo: dict = {}
            for st in function.statements:
                assert operation_count([st.expr], memo) == sp.count_ops(st.expr), (name, function.name, st.name)
                checked += 1
            assert function.operations == sum(sp.count_ops(st.expr) for st in function.statements)
    assert checked > 20


def test_operation_count_on_the_kinds_the_fast_paths_leave_to_sympy():
    x, y, z = sp.symbols("x y z", real=True)
    exprs = [x / y, -x / (2 * y), sp.Rational(-1, 3) * x, -x - y, -x + y, x - 2.5 * y * z, -x * y, -1.0 * x * y,
             sp.exp(-x) * y, sp.E ** x, sp.E, x ** -1, 1 / (x + y) ** 2, sp.sin(x) ** 2 - 3 * sp.cos(y),
             sp.Piecewise((x ** 3 - 0.5 * x, x < -2), (-x, True)), sp.Integer(-4), sp.Rational(3, 7),
             sp.Max(x, y, z), sp.sqrt(x) * sp.pi, -sp.pi * x / 4, sp.Float(-0.25), -2.0 * (x + 300) ** 3]
    for e in exprs:
        assert operation_count([e]) == sp.count_ops(e), e
    assert operation_count(exprs) == sum(sp.count_ops(e) for e in exprs)


def test_renamed_spline_values_print_and_evaluate_as_xreplace():
    from machinedsl.targets.printers import NumpyPrinter

    m = machine("trt_gear5")
    values = derive(m).term_values
    splines = {name: v for name, v in values.items() if v.has(sp.Piecewise)}
    assert len(splines) >= 3
    moved = {axis_symbol(a): sp.Symbol(f"_q1_{a}", real=True) for a in ("X", "Y", "Z")}
    rng = np.random.default_rng(4)
    for name, value in splines.items():
        fast, slow = _renamed(value, moved), value.xreplace(moved)
        assert NumpyPrinter().doprint(fast) == NumpyPrinter().doprint(slow), name
        symbols = sorted(slow.free_symbols, key=lambda s: s.name)
        assert fast.free_symbols == slow.free_symbols
        points = [rng.uniform(-400, 400, 50) if s.name.startswith("_q1_") else rng.normal(size=50) for s in symbols]
        np.testing.assert_array_equal(sp.lambdify(symbols, fast, "numpy")(*points),
                                      sp.lambdify(symbols, slow, "numpy")(*points))
