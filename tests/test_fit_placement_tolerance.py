"""The placement refits of a points file stop once a step is below PLACEMENT_TOLERANCE of the placements' standard
errors: fewer refits than settling to the absolute 1e-9, and the same values and placements to a tiny fraction of
their standard errors. Data: test_fit_instrument's tracker in three stations (tests/reference.py)."""

from __future__ import annotations

import numpy as np

from machinedsl.identify import fit as fit_module
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.language import parse_machine
from machinedsl.measure import parse_measurements
from machinedsl.measure.observations import NuisanceGroup
from tests.test_fit_instrument import MODEL, _csv, _readings

TOLERANCE = fit_module.PLACEMENT_TOLERANCE


def _counted_fit(monkeypatch, tolerance: float):
    machine = parse_machine(MODEL, "trt5.machine")
    meas = parse_measurements(_csv(_readings(), False), machine, "tracker.csv")
    calls = []
    solve = fit_module.solve

    def counting(problem, exact=True):
        calls.append(1)
        return solve(problem, exact)

    monkeypatch.setattr(fit_module, "PLACEMENT_TOLERANCE", tolerance)
    monkeypatch.setattr(fit_module, "solve", counting)
    result = fit_module.fit(machine, meas, first_order=FirstOrderModel(machine))
    return result, len(calls)


def test_refits_stop_within_the_noise_with_the_same_result(monkeypatch):
    settled, n_settled = _counted_fit(monkeypatch, 0.0)  # the absolute tolerance alone
    quick, n_quick = _counted_fit(monkeypatch, TOLERANCE)
    assert n_quick < n_settled <= fit_module.PLACEMENT_ITERATIONS + 1
    for a, b in zip(settled.parameters, quick.parameters):
        if a.std is not None:
            assert abs(a.value - b.value) < 1e-6 * a.std, a.parameter.symbol
            assert abs(a.std - b.std) < 1e-6 * a.std
    for a, b in zip(fit_module.placement_report(settled), fit_module.placement_report(quick)):
        shift = np.abs(np.subtract(a["translation"], b["translation"])) * 1e3  # mm -> um
        assert np.all(shift < 1e-6 * np.array(a["std_translation_um"]))
        rot = np.radians(np.subtract(a["rotation_deg"], b["rotation_deg"])) * 1e6
        assert np.all(np.abs(rot) < 1e-6 * np.array(a["std_rotation_urad"]))


def test_a_step_is_settled_below_the_tolerance_of_each_standard_error():
    rng = np.random.default_rng(2)
    raw = rng.normal(size=(60, 6)) * [1, 1, 1, 50, 50, 50]
    group = NuisanceGroup("station", np.arange(60), np.linalg.qr(raw)[0], ("dx", "dy", "dz", "rx", "ry", "rz"), raw, 0)
    residual = rng.normal(0.0, 2.0, 60)
    sigma = np.sqrt(np.mean(residual**2))
    std = sigma * np.sqrt(np.diag(np.linalg.inv(raw.T @ raw)))
    below, above = 0.5 * TOLERANCE * std, 0.5 * TOLERANCE * std
    above[4] = 2 * TOLERANCE * std[4]  # one unknown's step too large
    assert fit_module._settled([(group, below)], residual)
    assert not fit_module._settled([(group, below), (group, above)], residual)
    assert not fit_module._settled([(group, below)], None)  # no residual: the absolute tolerance alone
    assert not fit_module._settled([(group, below)], np.zeros(60))  # noise-free: no standard error to go by
