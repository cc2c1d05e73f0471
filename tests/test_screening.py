"""The coefficient-space screen scores candidates exactly as explicit least squares would.

Reference: for each candidate, the residual sum of squares of a plain ``numpy.linalg.lstsq`` on
[offsets | model | chosen effects | candidate] against the data, and the numerical rank of the
projected candidate columns — nothing from the screen itself.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from machinedsl.identify.candidates import library
from machinedsl.identify.diagnose import augmented, diagnose
from machinedsl.identify.fit import fit
from machinedsl.identify.screening import CandidateColumns, ModelSpan, Screen, linear_basis
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.terms import AxisInfo, available_models, param_symbol
from tests.identify_helpers import m3_text, machine_from, random_values, simulate, statement, truth_of


def _setup(plan: str = "grid", **options):
    text = m3_text()
    model = machine_from(text)
    truth = truth_of(text, random_values(model, seed=3) | {"EXX_b": 4.0}, (statement("EXX", "+=", "backlash"),))
    meas, _ = simulate(truth, model, plan, noise=1.0, seed=1, **options)
    result = fit(model, meas, exact=False)
    problem = result.problem
    # listed cycle lengths (diagnose estimates its own; listed ones exercise the screen on many cyclic columns)
    cands = library(model, 0.0, periods=(1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10, 12, 12.5, 16, 20, 25, 32, 40, 50, 64, 80,
                                         100, 125, 160, 200))
    aug = augmented(model, cands)
    term_columns = problem.obs.design(FirstOrderModel(aug).columns(problem.inputs))
    source = CandidateColumns(problem, term_columns, {t.name: k for k, t in enumerate(aug.terms)}, cands)
    return result, source


def _offsets(problem) -> np.ndarray:
    cols = []
    for g in problem.obs.groups:
        block = np.zeros((problem.obs.n, g.basis.shape[1]))
        block[g.index] = g.basis
        cols.append(block)
    return np.hstack(cols) if cols else np.zeros((problem.obs.n, 0))


def _rss(design: np.ndarray, y: np.ndarray) -> float:
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    r = y - design @ coef
    return float(r @ r)


def _rank_added(base: np.ndarray, extra: np.ndarray) -> int:
    """Directions of ``extra`` (columns scaled to norm 1) outside span(base), to the screen's tolerance."""
    q, _ = np.linalg.qr(base)
    rest = extra - q @ (q.T @ extra)
    scale = np.linalg.norm(extra, axis=0)
    s = np.linalg.svd(rest / np.where(scale > 0, scale, 1.0), compute_uv=False)
    return int(np.sum(s > 1e-6))


@pytest.mark.parametrize("plan, options", [("grid", {"points": 5}), ("iso230-2", {})])
def test_screen_matches_explicit_least_squares(plan, options):
    result, source = _setup(plan, **options)
    problem = result.problem
    y = problem.y
    model_cols = problem.jacobian(result.x)[:, list(result.kept)]
    base = np.hstack([_offsets(problem), model_cols])
    rss_model = _rss(base, y)
    span = ModelSpan.of(problem.design(result.x)[0], result.kept)
    r = span.remove(problem.obs.project(result.residual))
    screen = Screen.open(source, span, r)
    assert abs(float(r @ r) - rss_model) < 1e-9 * rss_model
    checked = 0
    for j, cand in enumerate(source.candidates):
        c = source.columns(j)
        expected_rank = _rank_added(base, c)
        assert screen.adds(j) == expected_rank, cand.label
        if expected_rank:
            explained = rss_model - _rss(np.hstack([base, c]), y)
            assert screen.explained(j) == pytest.approx(explained, rel=1e-6, abs=1e-9 * rss_model), cand.label
            checked += 1
    assert checked > 20


def test_screen_after_adding_an_effect_matches_explicit_least_squares():
    result, source = _setup("iso230-2")
    problem = result.problem
    y = problem.y
    span = ModelSpan.of(problem.design(result.x)[0], result.kept)
    r = span.remove(problem.obs.project(result.residual))
    screen = Screen.open(source, span, r)
    best = max(screen.active, key=screen.explained)
    assert source.candidates[best].model == "backlash"
    basis = screen.orthonormal(best, span, [])
    screen.active.remove(best)
    fraction = screen.remove(basis, r, span, [])
    base = np.hstack([_offsets(problem), problem.jacobian(result.x)[:, list(result.kept)], source.columns(best)])
    rss_base = _rss(base, y)
    for j in screen.active:
        c = source.columns(j)
        assert screen.adds(j) == _rank_added(base, c), source.candidates[j].label
        explained = rss_base - _rss(np.hstack([base, c]), y)
        assert screen.explained(j) == pytest.approx(explained, rel=1e-6, abs=1e-9 * rss_base)
    # a candidate that is the chosen effect in other words is taken whole (its fraction is 1) and drops out
    gone = [j for j, f in fraction.items() if f > 0.999]
    assert all(j not in screen.active for j in gone)


def test_candidate_columns_leave_out_what_the_term_already_fits():
    result, source = _setup()
    problem = result.problem
    j = next(j for j, c in enumerate(source.candidates) if c.label == "EXX += legendre(4, first=4)")
    # m3 fits EXX = legendre(3): the candidate adds P4 alone
    assert source.widths[j] == 1 and source.candidates[j].kind == "higher order"
    info = AxisInfo("X", "linear", (-400.0, 400.0), "mm", "um")
    expression = available_models()["legendre"].bind((4,), {}, info).expression
    p4 = expression.xreplace({param_symbol(k): int(k == 3) for k in range(4)})
    x = problem.meas.inputs["X"][problem.obs.row]
    exx = [t.name for t in augmented(problem.machine, list(source.candidates)).terms].index("EXX")
    expected = source.term_columns[:, exx] * sp.lambdify(sp.Symbol("q", real=True), p4)(x)
    assert np.allclose(source.columns(j)[:, 0], expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name, args, kwargs", [("legendre", (5,), {}), ("fourier", (2,), {"period": 7.5}),
                                                ("poly", (3,), {}), ("const", (), {}), ("backlash", (), {}),
                                                ("drift", (), {}), ("drift", (), {"tau": 100.0}),
                                                ("thermal", (), {"tau": 50.0})])
def test_linear_basis_is_the_value_at_unit_parameters(name, args, kwargs):
    info = AxisInfo("X", "linear", (-400.0, 400.0), "mm", "um")
    basis = available_models()[name].bind(args, kwargs, info)
    fast = linear_basis(basis.expression, basis.n_params)
    for k, f in enumerate(fast):
        unit = {param_symbol(j): int(j == k) for j in range(basis.n_params)}
        assert sp.simplify(f - basis.expression.xreplace(unit)) == 0


def test_a_cycle_sampled_at_its_zeros_is_unseen_not_a_noise_direction():
    # grid along Z every 87.5 mm: a 2.5 mm cycle is sin(70πk) there, zero but for rounding (~1e-13)
    result, source = _setup("grid", points=5)
    out = diagnose(result.machine, result.problem.meas, result=result, candidates=list(source.candidates)).to_json()
    reasons = {(a["term"], a["model"]): a["reason"] for a in out["aliased"]}
    assert "cannot see" in reasons[("EZZ", "fourier(1, period=2.5)")]
    assert not any(c["term"] == "EZZ" and c["model"] == "fourier(1, period=2.5)" for c in out["candidates"])


def test_generated_batches_match_columns_and_errors_reach_the_caller(monkeypatch):
    _, source = _setup("grid", points=5)
    assert len(source.batches) > 2
    for batch, ct in source.generate():  # produced in a second thread, in order
        for j in batch.members:
            lo, hi = source.starts[j] - batch.first, source.starts[j + 1] - batch.first
            assert np.array_equal(ct[lo:hi].T, source.columns(j)), source.candidates[j].label
    for _ in source.generate():  # leaving early stops the producer (no hang)
        break

    def broken(b, out, keep):
        raise ZeroDivisionError("in the producer")

    monkeypatch.setattr(source, "_fill", broken)
    with pytest.raises(ZeroDivisionError, match="in the producer"):
        list(source.generate())
