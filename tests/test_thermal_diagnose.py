"""Diagnosis with sensors and the lag (docs/thermal.md): measured data from an independent reference
(tests/reference_thermal.py: numpy 4×4 transforms and thermal formulas written out there), a vmc3 whose Z grows
1.2 µm/K with the spindle housing and whose X scale follows the bed at 11.5 ppm/K, five fixed poses every 5 minutes
over 8 hours of a spindle warm-up and cool-down with a drifting bed, noise 0.5 µm; a second day with other
temperatures; and the housing lagging the spindle's sensor by 40 minutes."""

from __future__ import annotations

import pytest

from machinedsl import api
from machinedsl.errors import MachineDSLError
from machinedsl.identify.heldout import folds
from machinedsl.identify.problem import Problem
from machinedsl.inputs import read_measurements
from machinedsl.language import parse_machine
from tests import reference_thermal as rt

LAG_TAU = 2400.0  # s: the housing 40 minutes behind the spindle


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The four test days: without and with the lag, each a first and a second day (other temperatures)."""
    folder = tmp_path_factory.mktemp("thermal")
    out = {}
    for name, day, tau, seed in (("day1", rt.DAY_ONE, None, 11), ("day2", rt.DAY_TWO, None, 12),
                                 ("lag1", rt.LAG_DAY_ONE, LAG_TAU, 13), ("lag2", rt.LAG_DAY_TWO, LAG_TAU, 14)):
        path = folder / f"{name}.csv"
        rt.write_day(path, day, tau, seed)
        out[name] = str(path)
    (folder / "vmc3t.machine").write_text(rt.MACHINE_TEXT)
    out["machine"] = str(folder / "vmc3t.machine")
    return out


@pytest.fixture(scope="module")
def plain(files):
    return api.diagnose(files["machine"], files["day1"])


@pytest.fixture(scope="module")
def lagging(files):
    return api.diagnose(files["machine"], files["lag1"])


def _missing(report) -> dict[str, dict]:
    return {m["term"] + " " + m["model"]: m for m in report.to_dict()["missing"]}


def _explains(report) -> dict[str, list[dict]]:
    return {f["sensor"]: f["explains"] for f in report.to_dict()["sensors"]}


def _refit_ratio(report) -> float:
    d = report.to_dict()
    return d["missing"][-1]["rms_after"] / rt.NOISE


def _predicts(files, report, train: str, test: str) -> float:
    """rms of the second day (µm) over the noise, the model with diagnose's statements fitted to the first."""
    grown = api.extend(files["machine"], *[m["snippet"] for m in report.to_dict()["missing"]])
    fitted = api.fit(grown, files[train], test=files[test])
    return float(fitted.held_out.files[-1].rms) / rt.NOISE


def test_diagnose_names_both_sensor_effects(plain):
    missing = _missing(plain)
    assert "EZZ poly(1) of=T_spindle" in missing, list(missing)
    assert "EXX basis(X * (T_bed - 20))" in missing, list(missing)
    assert plain.verdict == "missing effect"
    explains = _explains(plain)
    (z,) = explains["T_spindle"]
    (x,) = explains["T_bed"]
    assert z["term"] == "EZZ" and abs(z["gain"] - rt.Z_GAIN) < 0.03 * rt.Z_GAIN  # um/K
    assert x["term"] == "EXX" and abs(x["gain"] - rt.X_PPM * 1e-3) < 0.03 * rt.X_PPM * 1e-3  # um/mm/K
    text = "\n".join(plain.lines())
    assert "T_spindle (spindle housing) explains EZZ" in text and "T_bed (machine bed) explains EXX" in text


def test_refit_with_both_is_at_the_noise(plain):
    assert _refit_ratio(plain) <= 1.25


def test_fitted_machine_predicts_the_second_day(files, plain):
    assert _predicts(files, plain, "day1", "day2") <= 1.5


def test_lag_is_named_and_its_time_constant_estimated(lagging):
    missing = _missing(lagging)
    lag = [m for k, m in missing.items() if k.startswith("EZZ lag(") and "of=T_spindle" in k]
    assert lag, list(missing)
    assert "EXX basis(X * (T_bed - 20))" in missing, list(missing)
    (z,) = _explains(lagging)["T_spindle"]
    assert z["tau_s"] is not None and abs(z["tau_s"] - LAG_TAU) <= 0.1 * LAG_TAU, z
    assert abs(z["gain"] - rt.Z_GAIN) < 0.05 * rt.Z_GAIN
    assert _refit_ratio(lagging) <= 1.25


def test_lagged_machine_predicts_the_second_day(files, lagging):
    assert _predicts(files, lagging, "lag1", "lag2") <= 1.5


def test_without_the_lag_the_spindle_sensor_alone_does_not_reach_the_noise(files):
    """The lag is needed: the spindle's sensor taken as the housing's leaves a residual well above the noise."""
    text = rt.MACHINE_TEXT.replace("EA0Z = const\n", "EA0Z = const\n        EZZ = poly(1) of=T_spindle\n"
                                   "        EXX = basis(X * (T_bed - 20))\n")
    fitted = api.fit(text, files["lag1"])
    assert fitted.rms_after > 2 * rt.NOISE


def test_folds_are_blocks_of_time(files):
    """A machine with sensors is held-out checked on stretches of the test: each fold a contiguous time block."""
    machine = parse_machine(rt.MACHINE_TEXT)
    problem = Problem(machine, read_measurements(files["day1"], machine))
    fold = folds(problem)
    t = problem.meas.inputs["t"][problem.obs.row]
    spans = [(t[fold == f].min(), t[fold == f].max()) for f in range(5)]
    assert all(spans[f][1] < spans[f + 1][0] for f in range(4)), spans


def test_lag_needs_the_time_of_the_rows(files, tmp_path):
    text = rt.MACHINE_TEXT.replace("EA0Z = const\n", "EA0Z = const\n        EZZ = lag(tau=2400) of=T_spindle\n")
    rows = rt.rows(rt.LAG_DAY_ONE, LAG_TAU, seed=1)[:40]
    path = tmp_path / "no_time.csv"
    rt.ref.write_csv(path, [c for c in rt.COLUMNS if c != "t"], rows)
    with pytest.raises(MachineDSLError, match="give the time t"):
        api.fit(text, str(path))


def test_temperatures_that_explain_nothing_are_not_proposed(files, tmp_path):
    """The same temperatures logged, no thermal error: diagnose proposes no sensor effect and says so."""
    path = tmp_path / "cold.csv"
    rt.write_day(path, rt.LAG_DAY_ONE, LAG_TAU, seed=15, z_gain=0.0, x_ppm=0.0)
    report = api.diagnose(files["machine"], str(path))
    d = report.to_dict()
    assert d["verdict"] == "consistent with noise", [m["name"] for m in d["missing"]]
    assert all(f["explains"] == [] for f in d["sensors"])
    assert "T_spindle (spindle housing): explains none of the missing effects" in "\n".join(report.lines())


def test_plan_after_data_with_sensors_seeks_no_geometric_test_for_a_sensor_effect(files, tmp_path):
    """On this first day (seed 1) a 36 s lag of the spindle's sensor and its linear effect are one group; the
    catalogue's tests hold the temperatures still and tell them from nothing, so plan leaves the group out (it used
    to fail on the lag's input)."""
    path = tmp_path / "day1_seed1.csv"
    rt.write_day(path, rt.DAY_ONE, None, seed=1)
    d = api.diagnose(files["machine"], str(path)).to_dict()
    assert any(m["model"] == "poly(1) of=T_spindle" and any("lag(" in g for g in m["group"]) for m in d["missing"])
    planned = api.plan(files["machine"], str(path)).to_dict()
    assert not any("of=T_spindle" in str(g) for g in planned["groups"])
