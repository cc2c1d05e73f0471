"""diagnose finds the one effect a truth has and the model lacks; adding its snippet brings fit to the noise.

Each case simulates (exact chain, instrument offsets, Gaussian noise σ = 1 µm) a truth that is the
model with plausible values plus one hidden effect.
"""

from __future__ import annotations

import re

import pytest

from machinedsl.identify.diagnose import diagnose
from machinedsl.identify.fit import fit
from machinedsl.language import extend
from tests.conftest import MACHINES
from tests.identify_helpers import m3_text, machine_from, random_values, simulate, statement, truth_of

NOISE = 1.0


def _ca_head5_c_positioning_only() -> str:
    # ca_head5's geometry with C modelled by its positioning error only: with once-per-turn motion errors of C
    # in the model, the A zero offset is a combination of them (see test_full_ca_head5_reports_it_aliased)
    text = (MACHINES / "ca_head5.machine").read_text()
    return "\n".join(line for line in text.split("\n") if not re.match(r"\s+E[XYZAB]C = fourier", line))


CASES = {
    # name: (model text, hidden statement, hidden values, plan, plan options, expected term, expected model prefix)
    "xy squareness": (m3_text(), statement("EC0X", "=", "const"), {"EC0X_v": 40.0}, "grid", {"points": 5},
                      "EC0X", "const"),
    "backlash": (m3_text(), statement("EXX", "+=", "backlash"), {"EXX_b": 6.0}, "iso230-2", {}, "EXX", "backlash"),
    "thermal drift": (m3_text(), statement("EXX", "+=", "thermal", tau=1200), {"EXX_a": 0.02}, "runs",
                      {"duration": 3600}, "EXX", "thermal"),
    "lead-screw cyclic": (m3_text(), statement("EXX", "+=", "fourier", 1, period=20), {"EXX_s1": 2.0, "EXX_c1": 1.0},
                          "iso230-2", {"axis": "X", "points": 41, "runs": 3}, "EXX", "fourier(1, period=20)"),
    # not one of the listed pitches: found as the strongest period of the residuals' periodogram
    "lead-screw cyclic, unlisted period": (m3_text(), statement("EXX", "+=", "fourier", 1, period=13.7),
                                           {"EXX_s1": 1.5, "EXX_c1": -1.0}, "iso230-2",
                                           {"axis": "X", "points": 161, "runs": 2}, "EXX", "fourier(1, period=13.7"),
    "five-axis A zero offset": (_ca_head5_c_positioning_only(), statement("EA0A", "=", "const"), {"EA0A_v": 30.0},
                                "random", {"points": 300}, "EA0A", "const"),
    "robot joint offset": ((MACHINES / "kr5.machine").read_text(), statement("EC0A2", "=", 0.005), {}, "random",
                           {"points": 200}, "EC0A2", "const"),
}


def _truth(model_text: str, hidden_statement, hidden: dict) -> object:
    values = random_values(machine_from(model_text), seed=3)
    values.update(hidden)
    return truth_of(model_text, values, (hidden_statement,))


@pytest.mark.parametrize("case", list(CASES))
def test_hidden_effect_is_named_first_and_its_snippet_fits_to_the_noise(case):
    model_text, snippet, hidden, plan, options, term, model_prefix = CASES[case]
    model = machine_from(model_text)
    meas, _ = simulate(_truth(model_text, snippet, hidden), model, plan, noise=NOISE, seed=1, **options)
    d = diagnose(model, meas)
    out = d.to_json()
    assert out["verdict"] == "missing effect"
    first = out["missing"][0]
    assert first["term"] == term and first["model"].startswith(model_prefix), out["missing"][:2]
    assert first["p_value"] < 1e-6 and first["delta_bic"] < -10 and first["cause"]
    assert first["rms_after"] < out["rms"]
    assert 0.8 * NOISE < out["noise"] < 1.25 * NOISE
    # the named statement added to the model (what pasting its snippet does), fitted again
    refit = fit(extend(model, [d.missing[0].candidate.statement]), meas)
    assert refit.rms_after <= 1.25 * NOISE
    assert refit.rms_after < 0.8 * d.rms


def _control():
    model_text = m3_text()
    model = machine_from(model_text)
    truth = truth_of(model_text, random_values(model, seed=3))
    return model, truth


def test_control_without_hidden_effect_is_consistent_with_noise():
    model, truth = _control()
    meas, _ = simulate(truth, model, "grid", noise=NOISE, seed=1, points=5)
    out = diagnose(model, meas).to_json()
    assert out["verdict"] == "consistent with noise"
    assert out["missing"] == []
    assert len(out["candidates"]) > 30 and not any(c["significant"] for c in out["candidates"])


def test_control_on_line_data_is_consistent_with_noise():
    model, truth = _control()
    meas, _ = simulate(truth, model, "iso230-2", noise=NOISE, seed=2)
    out = diagnose(model, meas).to_json()
    assert out["verdict"] == "consistent with noise" and out["missing"] == []
    # the periodogram always has a strongest period: offered, and corrected for the frequencies searched
    searched = [c for c in out["candidates"] if "periodogram" in c["cause"]]
    assert searched and not any(c["significant"] for c in searched)


def test_cyclic_error_on_a_regular_grid_is_reported_aliased_not_absent():
    # period 200 mm, tracker grid every 200 mm along X: the cycle is sampled at the same phase everywhere
    model_text = m3_text()
    truth = _truth(model_text, statement("EXX", "+=", "fourier", 1, period=200), {"EXX_s1": 3.0, "EXX_c1": 1.0})
    model = machine_from(model_text)
    meas, _ = simulate(truth, model, "grid", noise=NOISE, seed=1, points=5)
    out = diagnose(model, meas).to_json()
    aliased = {(a["term"], a["model"]): a for a in out["aliased"]}
    assert ("EXX", "fourier(1, period=200)") in aliased
    assert "cannot see" in aliased[("EXX", "fourier(1, period=200)")]["reason"]
    assert not any(c["term"] == "EXX" and c["model"] == "fourier(1, period=200)" for c in out["candidates"])


def test_full_ca_head5_reports_the_a_zero_offset_aliased():
    text = (MACHINES / "ca_head5.machine").read_text()
    model = machine_from(text)
    truth = truth_of(text, random_values(model, seed=3))
    meas, _ = simulate(truth, model, "random", noise=NOISE, seed=1, points=150)
    out = diagnose(model, meas).to_json()
    assert any(a["term"] == "EA0A" for a in out["aliased"])
    # never proposed: translations along a rotary axis's own direction, or of a linear axis
    proposed = {c["term"] for c in out["candidates"]} | {a["term"] for a in out["aliased"]}
    assert not proposed & {"EZ0C", "EX0A", "EX0X", "EY0X", "EZ0X", "EX0Y", "EZ0Z"}


def test_cycle_found_by_the_periodogram_of_thousands_of_tracker_points():
    # 4500 random poses: the periodogram works on binned means (FFT), not on every point
    model_text = m3_text()
    model = machine_from(model_text)
    truth = _truth(model_text, statement("EXX", "+=", "fourier", 1, period=45), {"EXX_s1": 1.2, "EXX_c1": 0.8})
    meas, _ = simulate(truth, model, "random", noise=NOISE, seed=4, points=4500)
    d = diagnose(model, meas)
    out = d.to_json()
    first = out["missing"][0]
    period = d.missing[0].candidate.call.keyword("period")
    assert first["term"] == "EXX" and abs(period - 45) < 0.5 and "periodogram" in first["cause"], out["missing"]
    refit = fit(extend(model, [d.missing[0].candidate.statement]), meas)
    assert refit.rms_after <= 1.25 * NOISE


def test_higher_order_snippet_adds_the_next_order_alone():
    model_text = m3_text()  # EXX = legendre(3)
    model = machine_from(model_text)
    truth = _truth(model_text, statement("EXX", "+=", "legendre", 4, first=4), {"EXX_a4": 3.0})
    meas, _ = simulate(truth, model, "iso230-2", noise=NOISE, seed=1, axis="X", points=41, runs=3)
    d = diagnose(model, meas)
    first = d.to_json()["missing"][0]
    assert first["snippet"] == "errors { EXX += legendre(4, first=4) }" and first["kind"] == "higher order"
    refit = fit(extend(model, [d.missing[0].candidate.statement]), meas)
    assert refit.rms_after <= 1.25 * NOISE
    assert not any("aliased" in w for w in refit.warnings)  # nothing it adds duplicates legendre(3)
