"""Error-term models: expressions, parameter names and units, linearity, and vanishing at the reference."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy.interpolate import CubicSpline

from machinedsl import parse_machine
from machinedsl.cli import main
from machinedsl.kinematics.derive import parameter_symbols, term_value
from machinedsl.terms import available_models

TEMPLATE = """machine m {{
    base bed
    linear X: s on bed along +x range -100 .. 300
    rotary C: r on bed about +z range -180 .. 180
    workpiece w on r
    tool t on s
    errors {{ {terms} }}
}}"""


def value_of(model_text: str, axis: str = "X"):
    term = "EXX" if axis == "X" else "ECC"
    m = parse_machine(TEMPLATE.format(terms=f"{term} = {model_text}"))
    expr = term_value(m, m.term(term))
    return m, expr, [parameter_symbols(m)[p.symbol] for p in m.parameters]


def test_builtin_models_are_all_registered_through_entry_points():
    from importlib.metadata import entry_points

    names = {ep.name for ep in entry_points(group="machinedsl.terms")}
    assert {"const", "poly", "legendre", "fourier", "sines", "spline", "backlash", "drift", "thermal"} <= names
    assert names <= set(available_models())


@pytest.mark.parametrize("text,n,linear", [
    ("const", 1, True), ("poly(3)", 3, True), ("legendre(4)", 4, True), ("fourier(2, period=25)", 4, True),
    ("sines(2)", 6, False), ("spline(step=100)", 4, True), ("spline(knots=5)", 4, True), ("spline(knots=4)", 4, True),
    ("backlash", 1, True),
    ("drift", 1, True), ("drift(tau=300)", 1, True), ("thermal(tau=600)", 1, True),
])
def test_parameter_counts_and_linearity(text, n, linear):
    m, expr, params = value_of(text)
    assert len(params) == n
    assert m.term("EXX").models[0].basis.linear == linear
    hessian_zero = all(sp.diff(expr, a, b) == 0 for a in params for b in params)
    assert hessian_zero == linear


@pytest.mark.parametrize("text", ["poly(3)", "legendre(4)", "fourier(2, period=25)", "spline(step=100)",
                                  "spline(knots=4)", "thermal(tau=600)"])
def test_position_models_vanish_at_the_reference(text):
    _, expr, params = value_of(text)
    rng = np.random.default_rng(0)
    subs = {p: sp.Float(rng.normal()) for p in params}
    x, t = sp.Symbol("X", real=True), sp.Symbol("t", real=True)
    assert abs(float(expr.xreplace(subs).subs({x: 0, t: 100.0}))) < 1e-12
    assert abs(float(expr.xreplace(subs).subs({x: 137.0, t: 100.0}))) > 1e-6


def test_values_mean_what_design_md_says():
    x = sp.Symbol("X", real=True)
    _, e, p = value_of("poly(2) [0.5, -0.25]")
    assert sp.simplify(e.xreplace(dict(zip(p, p))) - (p[0] * x + p[1] * x**2)) == 0
    _, e, p = value_of("legendre(2)")  # s = (2q - lo - hi)/(hi - lo) over -100 .. 300
    s, s0 = (2 * x - 200) / 400, sp.Rational(-200, 400)
    expected = p[0] * (s - s0) + p[1] * ((3 * s**2 - 1) / 2 - (3 * s0**2 - 1) / 2)
    assert sp.simplify(e - expected) == 0
    _, e, p = value_of("fourier(1, period=50)")
    assert sp.simplify(e - (p[0] * sp.sin(2 * sp.pi * x / 50) + p[1] * (sp.cos(2 * sp.pi * x / 50) - 1))) == 0
    _, e, p = value_of("sines(1)")
    assert sp.simplify(e - p[0] * sp.sin(p[1] * x + p[2])) == 0
    _, e, p = value_of("backlash")
    assert sp.simplify(e - p[0] / 2 * sp.Symbol("dir_X", real=True)) == 0
    t = sp.Symbol("t", real=True)
    _, e, p = value_of("drift(tau=300)")
    assert sp.simplify(e - p[0] * (1 - sp.exp(-t / 300))) == 0
    _, e, p = value_of("thermal(tau=600)")
    assert sp.simplify(e - p[0] * x * (1 - sp.exp(-t / 600))) == 0


def test_spline_interpolates_its_knot_values_and_is_c2():
    m, e, p = value_of("spline(step=100)")  # knots -100, 0, 100, 200, 300; the value at 0 is held at zero
    values = [1.5, -2.0, 0.5, 3.0]
    x = sp.Symbol("X", real=True)
    f = sp.lambdify(x, e.xreplace(dict(zip(p, values))), "numpy")
    knots = [-100, 0, 100, 200, 300]
    reference = CubicSpline(knots, [1.5, 0.0, -2.0, 0.5, 3.0], bc_type="natural")
    q = np.linspace(-100, 300, 401)
    assert np.allclose([f(v) for v in q], reference(q), atol=1e-9)
    assert [p_.name for p_ in m.parameters] == ["v0", "v2", "v3", "v4"]
    pieces = e.xreplace(dict(zip(p, values))).args
    for k, knot in enumerate(knots[1:-1]):
        left, right = pieces[k][0], pieces[k + 1][0]
        for order in range(3):
            dl, dr = (sp.diff(side, x, order).subs(x, knot) for side in (left, right))
            assert abs(float(dl - dr)) < 1e-9, (knot, order)


def test_parameter_units_follow_the_file_units():
    m = parse_machine(TEMPLATE.format(terms="EXX = poly(2); EAX = poly(1); ECC = fourier(1, period=360); "
                                            "EZX = thermal(tau=60); EYX = drift; EBX = sines(1)"))
    units = {p.symbol: p.unit for p in m.parameters}
    assert units["EXX_c1"] == "um/mm" and units["EXX_c2"] == "um/mm^2"
    assert units["EAX_c1"] == "urad/mm" and units["ECC_s1"] == "urad"
    assert units["EZX_a"] == "um/mm" and units["EYX_a"] == "um/s"
    assert (units["EBX_a1"], units["EBX_b1"], units["EBX_phi1"]) == ("urad", "rad/mm", "rad")


def test_of_makes_a_model_a_function_of_another_axis():
    m = parse_machine(TEMPLATE.format(terms="EZX = poly(1, of=C)"))
    e = term_value(m, m.term("EZX"))
    assert e.free_symbols == {sp.Symbol("C", real=True), sp.Symbol("EZX_c1", real=True)}
    assert m.parameters[0].unit == "um/deg"


def test_models_command_lists_every_model_with_its_values(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    for name in ("const", "poly(n[, first=k])", "legendre(n[, first=k])", "fourier(n, period=P)", "sines(n)", "spline(step=S)",
                 "backlash", "drift", "thermal(tau=T)"):
        assert name in out
    assert "b/2 * dir" in out and "sum c_k q^k" in out


@pytest.mark.parametrize("family, names", [("poly", ["c3", "c4"]), ("legendre", ["a3", "a4"])])
def test_first_starts_a_series_at_order_k(family, names):
    m_full, full, p_full = value_of(f"{family}(4)")
    m_part, part, p_part = value_of(f"{family}(4, first=3)")
    assert [p.name for p in m_part.parameters] == names
    assert [p.unit for p in m_part.parameters] == [p.unit for p in m_full.parameters][2:]
    # the full series with its first two coefficients zero, the other two renamed
    rest = full.xreplace({p_full[0]: 0, p_full[1]: 0, p_full[2]: p_part[0], p_full[3]: p_part[1]})
    assert sp.simplify(part - rest) == 0


@pytest.mark.parametrize("text, says", [("poly(3, first=4)", "above the order"), ("legendre(3, first=0)", "first"),
                                         ("poly(3, first=1.5)", "whole number")])
def test_first_out_of_range_is_refused_with_the_call_that_works(text, says):
    with pytest.raises(Exception, match=says):
        parse_machine(TEMPLATE.format(terms=f"EXX = {text}"))


@pytest.mark.parametrize("text,position,functions,frequencies", [
    ("const", False, set(), ()), ("poly(3)", True, set(), ()), ("legendre(2)", True, set(), ()),
    ("fourier(1, period=25)", True, {"sin", "cos"}, ()), ("sines(2)", True, {"sin"}, ("b1", "b2")),
    ("spline(knots=5)", True, {"Piecewise"}, ()), ("backlash", False, set(), ()), ("drift", False, set(), ()),
    ("drift(tau=300)", False, {"exp"}, ()), ("thermal(tau=600)", True, {"exp"}, ()),
])
def test_what_a_bound_model_declares_about_itself(text, position, functions, frequencies):
    # what fit (extrapolation warnings, multi-start) and code targets (functions to print) read from a model
    m = parse_machine(TEMPLATE.format(terms=f"EXX = {text}"))
    basis = m.term("EXX").models[0].basis
    assert basis.position_dependent is position
    assert basis.functions == functions
    assert tuple(basis.param_names[k] for k in basis.frequencies) == frequencies


def test_builtin_next_order_adds_the_next_order_alone():
    from machinedsl.terms import ModelCall

    legendre = available_models()["legendre"]
    calls = [ModelCall("legendre", (3.0,)), ModelCall("legendre", (5.0,), (("first", 5.0),))]
    assert legendre.next_order(calls, None) == (1, ModelCall("legendre", (6.0,), (("first", 6.0),)))
    assert available_models()["const"].next_order([ModelCall("const")], None) is None


def test_spline_cardinal_pieces_are_scipys_natural_cubic_splines_to_the_bit():
    """``cardinal_pieces`` does CubicSpline's arithmetic without importing scipy.interpolate: the same numbers, so
    that the generated code of a machine with splines stays byte-identical (golden hashes)."""
    from machinedsl.terms.builtin import cardinal_pieces

    rng = np.random.default_rng(7)
    knot_sets = [[-300.0, -250.0, -200.0, -150.0, -100.0, -50.0, 0.0, 50.0, 100.0, 150.0, 200.0, 250.0, 300.0],
                 [0.0, 1.0, 3.0], list(np.linspace(-12.5, 487.3, 17))]
    knot_sets += [sorted(set(np.round(np.cumsum(rng.uniform(0.1, 50, n)) - 200, int(d)).tolist()))
                  for n, d in zip(rng.integers(3, 60, 60), rng.integers(0, 12, 60))]
    for knots in knot_sets:
        n = len(knots)
        reference = np.empty((n - 1, n, 4))
        for i in range(n):
            reference[:, i, :] = CubicSpline(knots, np.eye(n)[i], bc_type="natural").c.T
        pieces = cardinal_pieces(knots)
        np.testing.assert_array_equal(pieces, reference)
        assert np.array_equal(np.signbit(pieces), np.signbit(reference))
