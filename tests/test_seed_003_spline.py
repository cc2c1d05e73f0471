"""Seed 003 §3: cubic spline interpolation between compensation points — the continuity conditions
S_i(x_{i+1}) = S_{i+1}(x_{i+1}), S'_i = S'_{i+1}, S''_i = S''_{i+1} at every interior knot, S(x_i) = y_i (the
values at the knots are the model's parameters), and machinedsl's own conditions: zero at q = 0 (the axis
reference) and natural ends (S'' = 0 at the range ends), checked on trt_gear5's pitch splines.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from conftest import MACHINES

from machinedsl.language import load_machine, parse_machine
from machinedsl.terms.base import Q, param_symbol

# spline(step=50) over each axis's range (trt_gear5.machine): the compensation points, typed here
KNOTS = {
    "EXX": list(range(-300, 301, 50)),
    "EYY": list(range(-250, 251, 50)),
    "EZZ": list(range(-400, 1, 50)),
}


def pieces(basis) -> list[sp.Expr]:
    expr = basis.expression
    assert isinstance(expr, sp.Piecewise)
    return [branch.expr for branch in expr.args]


def evaluate(basis, q: float, params: np.ndarray) -> float:
    fn = sp.lambdify([Q] + [param_symbol(k) for k in range(basis.n_params)], basis.expression, "numpy")
    return float(fn(q, *params))


def spline_terms(machine):
    for name in KNOTS:
        use = machine.term(name).models[0]
        assert use.model == "spline"
        yield name, use.basis


@pytest.mark.parametrize("name", list(KNOTS))
def test_spline_pieces_join_with_continuous_value_slope_and_curvature(name):
    machine = load_machine(MACHINES / "trt_gear5.machine")
    basis = dict(spline_terms(machine))[name]
    knots = KNOTS[name]
    polys = pieces(basis)
    assert len(polys) == len(knots) - 1
    params = [param_symbol(k) for k in range(basis.n_params)]
    for m, knot in enumerate(knots[1:-1]):
        left, right = polys[m], polys[m + 1]
        for order in range(3):  # S, S', S''
            jump = sp.expand(sp.diff(left - right, Q, order).subs(Q, knot))
            for p in params:  # every compensation value's influence must join
                assert abs(float(jump.coeff(p))) < 1e-9 * 50.0 ** -order, (name, knot, order, p)
        # the third derivative does jump: these are genuine cubics, not one polynomial
        jumps3 = [abs(float(sp.expand(sp.diff(left - right, Q, 3)).coeff(p))) for p in params]
        assert max(jumps3) > 1e-8
    for poly in polys:
        assert sp.Poly(sp.expand(poly), Q).degree() == 3


@pytest.mark.parametrize("name", list(KNOTS))
def test_spline_takes_its_parameters_at_the_knots_vanishes_at_zero_and_has_natural_ends(name):
    machine = load_machine(MACHINES / "trt_gear5.machine")
    basis = dict(spline_terms(machine))[name]
    knots = KNOTS[name]
    free = [k for k in knots if k != 0]
    assert basis.n_params == len(free)  # one value per compensation point, the one at q = 0 held at zero
    values = np.random.default_rng(1).normal(0, 5.0, basis.n_params)  # µm
    for k, v in zip(free, values):
        assert evaluate(basis, k, values) == pytest.approx(v, abs=1e-9)
    assert evaluate(basis, 0.0, values) == pytest.approx(0.0, abs=1e-9)
    polys = pieces(basis)
    subs = {param_symbol(k): float(v) for k, v in enumerate(values)}
    assert abs(float(sp.diff(polys[0], Q, 2).subs(Q, knots[0]).subs(subs))) < 1e-9
    assert abs(float(sp.diff(polys[-1], Q, 2).subs(Q, knots[-1]).subs(subs))) < 1e-9


def test_spline_over_a_range_without_zero_still_vanishes_at_zero_and_joins():
    machine = parse_machine("""machine s1 {
        base bed
        linear X: slide on bed along +x range 20 .. 220
        workpiece part on bed
        tool tip on slide
        errors X { EXX = spline(step=50) }
    }""")
    basis = machine.term("EXX").models[0].basis
    values = np.array([1.0, -2.0, 0.5, 3.0, -1.0])  # knots 20, 70, 120, 170, 220
    assert basis.n_params == 5
    offset = evaluate(basis, 0.0, values)
    assert offset == pytest.approx(0.0, abs=1e-9)
    polys = pieces(basis)
    for m, knot in enumerate([70, 120, 170]):
        for order in range(3):
            jump = sp.diff(polys[m] - polys[m + 1], Q, order).subs(Q, knot)
            assert abs(float(jump.subs({param_symbol(k): v for k, v in enumerate(values)}))) < 1e-9
    # the knot values hold up to the one constant that makes the model zero at the reference
    at_knots = [evaluate(basis, k, values) for k in (20, 70, 120, 170, 220)]
    shifts = np.array(at_knots) - values
    assert np.ptp(shifts) < 1e-9
