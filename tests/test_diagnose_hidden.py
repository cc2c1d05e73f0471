"""diagnose finds the one effect a truth has and the model lacks; adding its statement brings fit to the noise.

Each case measures, on the independent reference (tests/reference.py: plain 4×4 transforms; m3's terms written
out in tests/identify_helpers.py, the five-axis head's and the robot's read from their files into plain functions
by ``reference_errors``), the model with plausible values plus one hidden effect — instrument offsets per line,
Gaussian noise σ = 1 µm.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from machinedsl.identify.candidates import library
from machinedsl.identify.diagnose import diagnose
from machinedsl.identify.fit import fit
from machinedsl.language import extend
from tests import reference as ref
from tests.conftest import MACHINES
from tests.identify_helpers import (
    m3_measurements,
    m3_text,
    machine_from,
    random_rows,
    random_values,
    reference_measurements,
    statement,
    truth_of,
)

NOISE = 1.0
M3_VALUES = random_values(machine_from(m3_text()), seed=3)


def _ca_head5_c_positioning_only() -> str:
    # ca_head5's geometry with C modelled by its positioning error only: with once-per-turn motion errors of C
    # in the model, the A zero offset is a combination of them (see test_full_ca_head5_reports_it_aliased)
    text = (MACHINES / "ca_head5.machine").read_text()
    return "\n".join(line for line in text.split("\n") if not re.match(r"\s+E[XYZAB]C = fourier", line))


def _cycle(s: float, c: float, period: float):
    """fourier(1, period=P) [s, c] written out: s sin(2πq/P) + c (cos(2πq/P) − 1) (µm)."""
    return lambda q, d, t: s * np.sin(2 * np.pi * q / period) + c * (np.cos(2 * np.pi * q / period) - 1)


def _m3(plan: str, extra_x=None, hidden: dict | None = None, **options):
    return lambda model: m3_measurements(model, M3_VALUES | (hidden or {}), plan, NOISE, 1, extra_x, **options)[0]


def _referenced(model_text: str, hidden_statement, hidden: dict, reference: ref.Machine, points: int, **units):
    """Random tracker poses measured on ``reference`` with the terms of ``model_text`` at plausible values plus the
    ``hidden`` statement and values (``units``: see ``reference_errors``)."""
    def measure(model):
        values = random_values(machine_from(model_text), seed=3) | hidden
        truth = truth_of(model_text, values, (hidden_statement,))
        return reference_measurements(truth, reference, model, random_rows(reference, points, 1), NOISE, 1,
                                      **units)[0]

    return measure


KR5 = (MACHINES / "kr5.machine").read_text()
KR5_UNITS = {"length_um": 1000.0, "tilt_urad": np.pi / 180 * 1e6}  # kr5 states errors in mm and deg


CASES = {
    # name: (model text, measurement of the truth, expected term, model, period (found to 0.3 %) or None)
    "xy squareness": (m3_text(), _m3("grid", hidden={"EC0X_v": 40.0}, points=5), "EC0X", "const", None),
    "backlash": (m3_text(), _m3("lines", lambda q, d, t: 6.0 / 2 * d), "EXX", "backlash", None),
    "thermal drift": (m3_text(), _m3("runs", lambda q, d, t: 0.02 * q * (1 - np.exp(-t / 1200)), duration=3600),
                      "EXX", "thermal", None),
    "lead-screw cyclic": (m3_text(), _m3("lines", _cycle(2.0, 1.0, 20.0), axes=("X",), points=41, runs=3), "EXX",
                          "fourier", 20.0),
    # not one of the listed pitches: found as the strongest period of the residuals' periodogram
    "lead-screw cyclic, unlisted period": (m3_text(), _m3("lines", _cycle(1.5, -1.0, 13.7), axes=("X",), points=161,
                                                          runs=2), "EXX", "fourier", 13.7),
    "five-axis A zero offset": (_ca_head5_c_positioning_only(),
                                _referenced(_ca_head5_c_positioning_only(), statement("EA0A", "=", "const"),
                                            {"EA0A_v": 30.0}, ref.ca_head5(), 300), "EA0A", "const", None),
    "robot joint offset": (KR5, _referenced(KR5, statement("EC0A2", "=", 0.005), {}, ref.kr5(), 200, **KR5_UNITS),
                           "EC0A2", "const", None),
}


@pytest.mark.parametrize("case", list(CASES))
def test_hidden_effect_is_named_first_and_its_snippet_fits_to_the_noise(case):
    model_text, measure, term, model_name, period = CASES[case]
    model = machine_from(model_text)
    meas = measure(model)
    d = diagnose(model, meas)
    out = d.to_json()
    assert out["verdict"] == "missing effect"
    first = out["missing"][0]
    call = d.missing[0].candidate.call
    assert first["term"] == term and call.name == model_name, out["missing"][:2]
    assert period is None or abs(call.keyword("period") / period - 1) < 3e-3, out["missing"][:2]
    assert first["p_value"] < 1e-6 and first["delta_bic"] < -10 and first["cause"]
    assert first["rms_after"] < out["rms"]
    assert 0.8 * NOISE < out["noise"] < 1.25 * NOISE
    # the named statement added to the model (what pasting its snippet does), fitted again
    refit = fit(extend(model, [d.missing[0].candidate.statement]), meas)
    assert refit.rms_after <= 1.25 * NOISE
    assert refit.rms_after < 0.8 * d.rms


def test_control_without_hidden_effect_is_consistent_with_noise():
    model = machine_from(m3_text())
    meas = _m3("grid", points=5)(model)
    out = diagnose(model, meas).to_json()
    assert out["verdict"] == "consistent with noise"
    assert out["missing"] == []
    # periods are estimated, not listed: on a regular 5-point grid no cycle is searched, the rest are all tried
    assert len(out["candidates"]) > 15 and not any(c["significant"] for c in out["candidates"])


def test_control_on_line_data_is_consistent_with_noise():
    model = machine_from(m3_text())
    meas = m3_measurements(model, M3_VALUES, "lines", NOISE, 2)[0]
    out = diagnose(model, meas).to_json()
    assert out["verdict"] == "consistent with noise" and out["missing"] == []
    # the periodogram always has a strongest period: offered, and corrected for the frequencies searched
    searched = [c for c in out["candidates"] if "periodogram" in c["cause"]]
    assert searched and not any(c["significant"] for c in searched)


def test_cyclic_error_on_a_regular_grid_is_reported_aliased_not_absent():
    # period 200 mm, tracker grid every 200 mm along X: the cycle is sampled at the same phase everywhere
    model = machine_from(m3_text())
    meas = _m3("grid", _cycle(3.0, 1.0, 200.0), points=5)(model)
    out = diagnose(model, meas, candidates=library(model, periods=(200.0,))).to_json()
    aliased = {(a["term"], a["model"]): a for a in out["aliased"]}
    assert ("EXX", "fourier(1, period=200)") in aliased
    assert "cannot see" in aliased[("EXX", "fourier(1, period=200)")]["reason"]
    assert not any(c["term"] == "EXX" and c["model"] == "fourier(1, period=200)" for c in out["candidates"])


def test_full_ca_head5_reports_the_a_zero_offset_aliased():
    text = (MACHINES / "ca_head5.machine").read_text()
    model = machine_from(text)
    truth = truth_of(text, random_values(model, seed=3))
    meas, _ = reference_measurements(truth, ref.ca_head5(), model, random_rows(ref.ca_head5(), 150, 1), NOISE, 1)
    out = diagnose(model, meas).to_json()
    assert any(a["term"] == "EA0A" for a in out["aliased"])
    # never proposed: translations along a rotary axis's own direction, or of a linear axis
    proposed = {c["term"] for c in out["candidates"]} | {a["term"] for a in out["aliased"]}
    assert not proposed & {"EZ0C", "EX0A", "EX0X", "EY0X", "EZ0X", "EX0Y", "EZ0Z"}


def test_cycle_found_by_the_periodogram_of_thousands_of_tracker_points():
    # 4500 random poses: the periodogram works on binned means (FFT), not on every point
    model = machine_from(m3_text())
    meas = m3_measurements(model, M3_VALUES, "random", NOISE, 4, _cycle(1.2, 0.8, 45.0), points=4500)[0]
    d = diagnose(model, meas)
    out = d.to_json()
    first = out["missing"][0]
    period = d.missing[0].candidate.call.keyword("period")
    assert first["term"] == "EXX" and abs(period - 45) < 0.5 and "periodogram" in first["cause"], out["missing"]
    refit = fit(extend(model, [d.missing[0].candidate.statement]), meas)
    assert refit.rms_after <= 1.25 * NOISE


def test_higher_order_snippet_adds_the_next_order_alone():
    model = machine_from(m3_text())  # EXX = legendre(3)
    p4 = ref.legendre_shape(4, -400.0, 400.0)
    meas = _m3("lines", lambda q, d, t: 3.0 * p4(q), axes=("X",), points=41, runs=3)(model)
    d = diagnose(model, meas)
    first = d.to_json()["missing"][0]
    assert first["snippet"] == "errors { EXX += legendre(4, first=4) }" and first["kind"] == "higher order"
    refit = fit(extend(model, [d.missing[0].candidate.statement]), meas)
    assert refit.rms_after <= 1.25 * NOISE
    assert not any("aliased" in w for w in refit.warnings)  # nothing it adds duplicates legendre(3)
