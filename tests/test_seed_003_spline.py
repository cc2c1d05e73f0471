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


def evaluator(basis):
    fn = sp.lambdify([Q] + [param_symbol(k) for k in range(basis.n_params)], basis.expression, "numpy")
    return lambda q, params: float(fn(q, *params))


def piece_polynomial(piece: sp.Expr, n_params: int, a: float, b: float) -> np.ndarray:
    """(n_params, 5): per unit of each parameter, the piece's coefficients of 1, t, ..., t⁴ in t = q − a,
    from its values at 5 points of [a, b] (exact for a polynomial of degree ≤ 4)."""
    params = [param_symbol(k) for k in range(n_params)]
    fn = sp.lambdify([Q, params], piece, "numpy")
    t = np.linspace(0.0, b - a, 5)
    vander = np.vander(t, 5, increasing=True)
    return np.array([np.linalg.solve(vander, [float(fn(a + tk, list(unit))) for tk in t]) for unit in np.eye(n_params)])


def derivatives(coeffs: np.ndarray, t: float) -> np.ndarray:
    """(4, n_params): value and first three derivatives at t of the polynomials ``coeffs`` (n_params, 5)."""
    out = []
    c = coeffs.T
    for _ in range(4):
        out.append(np.polynomial.polynomial.polyval(t, c))
        c = np.polynomial.polynomial.polyder(c)
    return np.array(out)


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
    n = basis.n_params
    coeffs = [piece_polynomial(poly, n, knots[m], knots[m + 1]) for m, poly in enumerate(polys)]
    for c in coeffs:  # cubic: no t⁴ part
        assert np.abs(c[:, 4]).max() < 1e-12 * np.abs(c).max() + 1e-15
    for m, knot in enumerate(knots[1:-1]):
        step = knot - knots[m]
        jump = derivatives(coeffs[m], step) - derivatives(coeffs[m + 1], 0.0)
        for order in range(3):  # S, S', S'' join, for every compensation value's influence
            assert np.abs(jump[order]).max() < 1e-8 * step ** -order, (name, knot, order)
        # the third derivative does jump: these are genuine cubics, not one polynomial
        assert np.abs(jump[3]).max() > 1e-3 * step ** -3


@pytest.mark.parametrize("name", list(KNOTS))
def test_spline_takes_its_parameters_at_the_knots_vanishes_at_zero_and_has_natural_ends(name):
    machine = load_machine(MACHINES / "trt_gear5.machine")
    basis = dict(spline_terms(machine))[name]
    knots = KNOTS[name]
    free = [k for k in knots if k != 0]
    assert basis.n_params == len(free)  # one value per compensation point, the one at q = 0 held at zero
    values = np.random.default_rng(1).normal(0, 5.0, basis.n_params)  # µm
    spline = evaluator(basis)
    for k, v in zip(free, values):
        assert spline(k, values) == pytest.approx(v, abs=1e-9)
    assert spline(0.0, values) == pytest.approx(0.0, abs=1e-9)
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
    spline = evaluator(basis)
    offset = spline(0.0, values)
    assert offset == pytest.approx(0.0, abs=1e-9)
    polys = pieces(basis)
    for m, knot in enumerate([70, 120, 170]):
        for order in range(3):
            jump = sp.diff(polys[m] - polys[m + 1], Q, order).subs(Q, knot)
            assert abs(float(jump.subs({param_symbol(k): v for k, v in enumerate(values)}))) < 1e-9
    # the knot values hold up to the one constant that makes the model zero at the reference
    at_knots = [spline(k, values) for k in (20, 70, 120, 170, 220)]
    shifts = np.array(at_knots) - values
    assert np.ptp(shifts) < 1e-9
