"""The ISO 230-3 tests planned (``plan --iso230-3 etve|spindle|linear-axes``) and simulated with a temperature profile
(``simulate --poses PLAN --temperatures PROFILE``): the poses and times as the standard lays them out, the simulated
readings against plain numpy transforms with the thermal formulas written out by hand (tests/reference.py), the
profile's refusals located; then ``iso230-3`` on the simulated file gives back the slopes of the truth."""

from __future__ import annotations

import json

import numpy as np
import pytest
import reference as ref
from test_sensors_language import HEAD

from machinedsl.cli import main
from machinedsl.measure.table import read_table

TRUTH = HEAD + """    errors {
        EZZ += poly(1) of=T_spindle [1.2]
        EXX += basis(X * (T_bed - 20)) [0.0115]
    }
}
"""


def _profile(path, hours=8.0, step=600.0):
    """A spindle warm-up for half the test and its cool-down, a bed drifting 0.8 K (plain numpy)."""
    t = np.arange(0.0, hours * 3600 + 1, step)
    half = hours * 1800
    spindle = 20 + 9 * (1 - np.exp(-np.minimum(t, half) / 2400)) * np.where(t <= half, 1.0, np.exp(-(t - half) / 3000))
    bed = 20 + 0.8 * t / t[-1] + 0.3 * np.sin(t / 5000)
    path.write_text("t,T_spindle,T_bed\n" + "".join(f"{a:g},{b:.6f},{c:.6f}\n" for a, b, c in zip(t, spindle, bed)))
    return t, spindle, bed


def _json(capsys, *argv) -> dict:
    assert main([*map(str, argv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def _refused(capsys, *argv) -> str:
    assert main(list(map(str, argv))) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.fixture
def truth(tmp_path):
    path = tmp_path / "vmc3t.machine"
    path.write_text(TRUTH)
    return path


def test_spindle_test_five_point_at_the_middle_every_interval(tmp_path, capsys, truth):
    plan = tmp_path / "plan.csv"
    out = _json(capsys, "plan", truth, "--iso230-3", "spindle", "-o", plan)
    # 8 h every 300 s: readings at 0, 300, ..., 28800 -> 97 at one pose
    assert (out["test"], out["n_rows"], out["n_poses"], out["duration_s"], out["interval_s"]) == (
        "spindle", 97, 1, 28800, 300)
    assert out["components"] == ["ex", "ey", "ez", "ea", "eb"] and out["sensors"] == ["T_spindle", "T_bed"]
    table = read_table(plan, ("line", "run"), empty=True)
    assert table.header[-7:] == ("ex", "ey", "ez", "ea", "eb", "T_spindle", "T_bed")
    assert np.array_equal(table.columns["t"], np.arange(97) * 300.0)
    # the middle of the travel: X -400..400 -> 0, Y -250..250 -> 0, Z -350..0 -> -175
    assert set(table.columns["X"]) == {0} and set(table.columns["Y"]) == {0} and set(table.columns["Z"]) == {-175}
    assert all(np.isnan(table.columns[c]).all() for c in ("ez", "eb", "T_spindle"))  # to be measured
    text = plan.read_text()
    assert "# between readings: the spindle runs from t = 0 to 14400 s (4.00 h), then stands still" in text
    assert '# sensor: T_spindle "spindle housing" unit degC' in text


def test_etve_with_a_tracker_at_the_box_corners_and_linear_axes_targets(tmp_path, capsys, truth):
    plan = tmp_path / "etve.csv"
    out = _json(capsys, "plan", truth, "--iso230-3", "etve", "--tracker", "--duration", "7200", "--interval", "600",
                "-o", plan)
    # 9 poses (the centre and the 8 corners 10 % inside each range) read 10 s apart: a cycle takes 80 s, so the
    # cycles start at 0, 600, ..., 6600 (the one at 7200 would end after the test): 12 cycles
    assert (out["n_rows"], out["n_poses"], out["components"], out["sigma"]) == (108, 9, ["ex", "ey", "ez"], 5.0)
    table = read_table(plan, ("line", "run"), empty=True)
    corners = {(x, y, z) for x in (-320, 320) for y in (-200, 200) for z in (-315, -35)}
    poses = set(zip(table.columns["X"], table.columns["Y"], table.columns["Z"]))
    assert poses == corners | {(0, 0, -175)}
    first = table.labels["line"] == "iso230-3 etve: pose 2"
    assert np.array_equal(table.columns["t"][first], np.arange(12) * 600.0 + 10)  # 10 s after pose 1 in each cycle
    plan = tmp_path / "x.csv"
    out = _json(capsys, "plan", truth, "--iso230-3", "linear-axes", "--axis", "X", "--interval", "900", "-o", plan)
    # 4 h every 900 s at 3 targets (10 % inside each end of -400..400 and the middle) 10 s apart, read along X (ex):
    # cycles at 0, 900, ..., 13500 (the one at 14400 would end 20 s after the test): 16 cycles
    assert (out["n_rows"], out["n_poses"], out["components"], out["sigma"]) == (48, 3, ["ex"], 0.3)
    table = read_table(plan, ("line", "run"), empty=True)
    assert list(table.columns["X"][:3]) == [-320, 0, 320]
    assert "# between readings: X runs its duty cycle between -320 and 320" in plan.read_text()
    out = _json(capsys, "plan", truth, "--iso230-3", "spindle", "--at", "X=100,Z=-50", "--at", "Y=-200", "-o",
                tmp_path / "at.csv", "--force")
    table = read_table(tmp_path / "at.csv", ("line", "run"), empty=True)
    assert set(zip(table.columns["X"], table.columns["Y"], table.columns["Z"])) == {(100, 0, -50), (0, -200, -175)}


def test_plan_refusals(tmp_path, capsys, truth):
    out = tmp_path / "p.csv"
    assert "--at 'W=1': 'W=1' — write AXIS=VALUE" in _refused(capsys, "plan", truth, "--iso230-3", "etve", "--at",
                                                             "W=1", "-o", out)
    assert "X = 900 is outside its range -400 .. 400" in _refused(capsys, "plan", truth, "--iso230-3", "etve", "--at",
                                                                 "X=900", "-o", out)
    assert "--duration is an option of an ISO 230-3 test" in _refused(capsys, "plan", truth, "--duration", "60",
                                                                     "-o", out)
    assert "--interval 600 s is longer than the test" in _refused(capsys, "plan", truth, "--iso230-3", "etve",
                                                                  "--duration", "300", "--interval", "600", "-o", out)
    assert "--axis Q: not a linear axis" in _refused(capsys, "plan", truth, "--iso230-3", "linear-axes", "--axis",
                                                      "Q", "-o", out)
    assert "--noise circle: with --iso230-3" in _refused(capsys, "plan", truth, "--iso230-3", "etve", "--noise",
                                                          "circle=1", "-o", out)
    assert "--noise tracker=0: a standard deviation > 0" in _refused(capsys, "plan", truth, "--iso230-3", "etve",
                                                                     "--tracker", "--noise", "tracker=0", "-o", out)
    assert not out.exists()


def test_simulated_spindle_test_against_numpy_transforms(tmp_path, capsys, truth):
    """Every reading of the simulated five-point and tracker tests is the truth's error at the profile's temperatures
    (interpolated linearly at the reading's time) written out by hand — Z grows 1.2 um/K of the spindle housing above
    20 degC, X's scale 11.5 ppm/K of the bed — through plain 4x4 transforms, plus one offset per pose (line)."""
    profile = tmp_path / "profile.csv"
    tp, spindle, bed = _profile(profile)
    for extra in ([], ["--tracker"]):
        plan, data = tmp_path / "plan.csv", tmp_path / "data.csv"
        assert main(["plan", str(truth), "--iso230-3", "spindle", *extra, "--noise", "five-point=1e-6", "--noise",
                     "tracker=1e-6", "-o", str(plan), "--force"]) == 0
        assert main(["simulate", str(truth), "--poses", str(plan), "--temperatures", str(profile), "--noise", "0",
                     "-o", str(data), "--force"]) == 0
        capsys.readouterr()
        table = read_table(data, ("line", "run"), empty=True)
        t = table.columns["t"]
        assert np.allclose(table.columns["T_spindle"], np.interp(t, tp, spindle), atol=1e-9)
        assert np.allclose(table.columns["T_bed"], np.interp(t, tp, bed), atol=1e-9)
        geometry = ref.vmc3()
        expected = []
        for k in range(table.n_rows):
            s, b = table.columns["T_spindle"][k], table.columns["T_bed"][k]
            motion = {"Z": lambda q, d, tt, s=s: ref.Small(ez=1.2 * (s - 20.0)),
                      "X": lambda q, d, tt, b=b: ref.Small(ex=11.5e-6 * q * 1e3 * (b - 20.0))}
            expected.append(ref.error(geometry, {a: table.columns[a][k] for a in "XYZ"}, ref.Errors(motion=motion)))
        expected = np.array(expected)
        components = [c for c in ("ex", "ey", "ez", "ea", "eb") if c in table.columns]
        lines = table.labels["line"]
        for j, c in enumerate(components):
            got = table.columns[c]
            for line in dict.fromkeys(lines):  # one unknown offset per pose: the readings less their first
                at = lines == line
                d_got, d_ref = got[at] - got[at][0], expected[at, j] - expected[at, j][0]
                assert np.allclose(d_got, d_ref, atol=1e-4), (extra, c, line)
        assert np.ptp(table.columns["ez"]) > 10  # the warm-up shows: 1.2 um/K over about 9 K


def test_iso230_3_gives_back_the_truths_slopes(tmp_path, capsys, truth):
    """The tracker test simulated with noise 0.2 um: at each corner, ez against the spindle housing comes back at
    1.2 um/K and ex against the bed at 0.0115 * X um/K (the scale), each within 4 standard errors of the slope."""
    profile = tmp_path / "profile.csv"
    _profile(profile)
    plan, data = tmp_path / "plan.csv", tmp_path / "data.csv"
    assert main(["plan", str(truth), "--iso230-3", "spindle", "--tracker", "--noise", "tracker=0.2", "-o",
                 str(plan)]) == 0
    assert main(["simulate", str(truth), "--poses", str(plan), "--temperatures", str(profile), "--seed", "3",
                 "-o", str(data)]) == 0
    capsys.readouterr()
    out = _json(capsys, "iso230-3", data, "--machine", truth)
    assert out["sensors_from"] == "the sensors of vmc3t" and len(out["poses"]) == 9
    table = read_table(data, ("line", "run"), empty=True)
    for k, pose in enumerate(out["poses"], start=1):
        rows = table.labels["line"] == f"iso230-3 spindle: pose {k}"
        by = {d["component"]: {r["sensor"]: r for r in d["relations"]} for d in pose["directions"]}
        for component, sensor, slope in (("ez", "T_spindle", 1.2), ("ex", "T_bed", 0.0115 * pose["coordinates"]["X"])):
            T = table.columns[sensor][rows]
            se = 0.2 / np.sqrt(np.sum((T - T.mean()) ** 2))  # the standard error of a least-squares slope
            assert abs(by[component][sensor]["slope_per_K"] - slope) < 4 * se, (pose["coordinates"], component)
    # X's scale: the range of ex at X = +-320 is 11.5 ppm/K * 320 mm * the bed's range, within the noise's reach
    bed = table.columns["T_bed"]
    corners = [p for p in out["poses"] if p["coordinates"]["X"] != 0]
    assert len(corners) == 8
    for p in corners:
        (ex,) = [d for d in p["directions"] if d["component"] == "ex"]
        assert ex["range"] == pytest.approx(11.5e-3 * 320 * np.ptp(bed), abs=8 * 0.2)


def test_temperature_profile_refusals(tmp_path, capsys, truth):
    plan, data, profile = tmp_path / "plan.csv", tmp_path / "d.csv", tmp_path / "profile.csv"
    assert main(["plan", str(truth), "--iso230-3", "spindle", "-o", str(plan)]) == 0
    _profile(profile, hours=4.0)
    capsys.readouterr()
    err = _refused(capsys, "simulate", truth, "--poses", plan, "--temperatures", profile, "-o", data)
    # the first reading past 4 h: t = 14700 s, row 49 after the first (line 8: six comment lines and the header)
    assert err.startswith(f"machinedsl simulate: {plan}:57: t = 14700 s is after its last row in the temperature "
                          f"profile {profile} (0 s at line 2 .. 14400 s at line 26)"), err
    cases = [
        ("t,T_spindle\n0,20\n9,21\n", f"{profile}:1: no column for sensor T_bed of vmc3t"),
        ("t,T_spindle,T_bed,T_oil\n0,20,20,20\n9,21,20,20\n", f"{profile}:1: column 'T_oil' is not a sensor of vmc3t"),
        ("t,T_spindle,T_bed\n0,20,20\n9,21,20\n9,22,20\n", f"{profile}:4: column t: 9 s after 9 s"),
        ("T_spindle,T_bed\n20,20\n", f"{profile}:1: no column t"),
        ("t,T_spindle,T_bed\n0,20,20\n9,21,-300\n", f"{profile}:3: column T_bed: -300 degC is below absolute zero"),
        ("t,T_spindle,T_bed\n0,20,20\n9,,20\n", f"{profile}:3:3: column T_spindle: empty cell"),
    ]
    for text, expected in cases:
        profile.write_text(text)
        err = _refused(capsys, "simulate", truth, "--poses", plan, "--temperatures", profile, "-o", data)
        assert err.startswith(f"machinedsl simulate: {expected}"), (text, err)
    # without a profile the planned file's own sensor cells are read: empty, they are refused at the first one
    _profile(profile)
    filled = tmp_path / "filled.csv"  # the plan's temperature columns measured, and a profile given too
    text = plan.read_text().splitlines()
    filled.write_text("\n".join(text[:7] + [row[:-1] + "21,20" for row in text[7:]]) + "\n")
    err = _refused(capsys, "simulate", truth, "--poses", filled, "--temperatures", profile, "-o", data)
    assert err.startswith(f"machinedsl simulate: {filled}: column T_spindle gives the temperatures and so does "
                          f"--temperatures {profile}"), err
    assert main(["simulate", str(truth), "--poses", str(filled), "-o", str(data)]) == 0  # its own columns alone
    assert set(read_table(data, ("line", "run"), empty=True).columns["T_spindle"]) == {21}
    data.unlink()
    capsys.readouterr()
    err = _refused(capsys, "simulate", truth, "--poses", plan, "-o", data)
    assert err.startswith(f"machinedsl simulate: {plan}:8:"), err
    assert "column T_spindle: empty — every pose needs the reading of sensor T_spindle (degC)" in err
    assert "--temperatures" in err
    _profile(profile)
    err = _refused(capsys, "simulate", truth, "--plan", "grid", "--temperatures", profile, "-o", data)
    assert "--temperatures: plan grid has no times" in err
    assert not data.exists()


def test_a_timed_plan_takes_the_profile_too(tmp_path, capsys, truth):
    profile, data = tmp_path / "profile.csv", tmp_path / "runs.csv"
    tp, spindle, _ = _profile(profile)
    assert main(["simulate", str(truth), "--plan", "runs", "--duration", "28800", "--temperatures", str(profile),
                 "--noise", "0", "-o", str(data)]) == 0
    table = read_table(data, ("line", "run"), empty=True)
    assert table.header[-2:] == ("T_spindle", "T_bed")
    assert np.allclose(table.columns["T_spindle"], np.interp(table.columns["t"], tp, spindle), atol=1e-9)
