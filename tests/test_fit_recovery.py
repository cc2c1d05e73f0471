"""fit: recovers known values (noise-free to 1e-6 relative; with noise within 3 standard errors).

The data come from the independent reference (tests/reference.py: plain 4×4 transforms), the ballbar circles
(readings along u) too.
"""

from __future__ import annotations

import numpy as np

from machinedsl.identify.fit import fit
from machinedsl.measure import parse_measurements
from tests import reference as ref
from tests.identify_helpers import M3_REFERENCE, m3_errors, m3_measurements, m3_text, machine_from, random_values

MODEL = machine_from(m3_text("        EC0X = const"))
TRUTH_VALUES = random_values(MODEL, seed=3)


def test_noise_free_grid_recovers_every_value_to_1e6_relative():
    meas, _ = m3_measurements(MODEL, TRUTH_VALUES, "grid", noise=0.0, points=5)
    result = fit(MODEL, meas)
    assert result.identifiability["rank"] == len(TRUTH_VALUES), result.identifiability
    assert all(r.status == "fitted" for r in result.parameters)
    for r in result.parameters:
        truth = TRUTH_VALUES[r.parameter.symbol]
        assert abs(r.value - truth) <= 1e-6 * abs(truth), (r.parameter.symbol, r.value, truth)
    assert result.rms_after < 1e-6 * result.rms_before


def test_noisy_grid_recovers_values_within_three_standard_errors():
    meas, _ = m3_measurements(MODEL, TRUTH_VALUES, "grid", noise=1.0, seed=5, points=6)
    result = fit(MODEL, meas)
    for r in result.parameters:
        truth = TRUTH_VALUES[r.parameter.symbol]
        assert r.std is not None and r.std > 0
        assert abs(r.value - truth) <= 3 * r.std, (r.parameter.symbol, r.value, truth, r.std)
    assert 0.85 < result.sigma < 1.15  # the noise we put in, µm


def test_instrument_offsets_are_estimated_not_fitted_into_the_machine():
    # the same truth seen by an instrument with other offsets (another seed) gives the same values
    a, _ = m3_measurements(MODEL, TRUTH_VALUES, "grid", noise=0.0, seed=1, points=5)
    b, _ = m3_measurements(MODEL, TRUTH_VALUES, "grid", noise=0.0, seed=2, points=5)
    va, vb = fit(MODEL, a).values(), fit(MODEL, b).values()
    assert not np.allclose(a.values, b.values)  # the offsets differ ...
    for k in va:  # ... the machine does not
        assert abs(va[k] - vb[k]) <= 1e-6 * max(abs(va[k]), 1e-9)


def test_ballbar_and_diagonal_rows_fit_reference_offsets():
    rows = ref.circle_rows(M3_REFERENCE, ("Y", "X", "Z"))
    csv = ref.reading_csv(M3_REFERENCE, rows, m3_errors(TRUTH_VALUES), noise=0.0, seed=4)
    meas = parse_measurements(csv, MODEL, "circles.csv")
    assert "ux,uy,uz,e" in csv
    result = fit(MODEL, meas)
    # per circle: centre (3, seen through u in its plane: 2 independent) and length zero
    assert result.problem.obs.n_nuisance == 3 * 3
    # aliased parameters are held at 0, so only second-order differences of the exact chain remain
    assert result.rms_after < 1e-4 < result.rms_before


def test_nonlinear_sines_fit_with_analytic_jacobian():
    text = """machine s1 {
        base bed
        linear X: slide on bed along +x range 0 .. 500
        workpiece part on bed
        tool tip on slide
        errors X { EXX = sines(1) }
    }"""
    model = machine_from(text)
    slide = ref.Machine(tool=(ref.linear("X", (1, 0, 0)),), ranges={"X": (0.0, 500.0)})
    errors = ref.Errors(motion={"X": lambda q, d, t: ref.Small(ex=4.0 * np.sin(0.009 * q + 0.3))})
    rows = ref.line_rows(slide.ranges, "X", "ex", 41, 1, np.random.default_rng(2))
    meas = parse_measurements(ref.measurement_csv(slide, rows, errors, 0.0, 2), model, "line.csv")
    result = fit(model, meas)
    got = {r.parameter.name: r.value for r in result.parameters}
    assert result.rms_after < 1e-6
    assert abs(got["b1"] - 0.009) < 1e-6 * 0.009
