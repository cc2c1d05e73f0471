"""ISO 230-3 thermal-test figures (``machinedsl iso230-3``): a small example worked out by hand, and tests generated
here with plain numpy (no package code) whose figures are known from the generator."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from machinedsl.cli import main

# One pose, four readings 10 minutes apart:
#   t (s)      0     600   1200   1800
#   ez (um)    0      2      5      4     (written in mm, as the units line says: 0.002 mm = 2 um)
#   T_spindle 20     21     23     22
# By hand: drift from the first reading 0, 2, 5, 4 -> range 5, largest drift 5 at t = 1200 s, drift at the end 4.
#   mean T 21.5, mean ez 2.75; dT = -1.5 -0.5 1.5 0.5, de = -2.75 -0.75 2.25 1.25
#   Sxy = 4.125 + 0.375 + 3.375 + 0.625 = 8.5, Sxx = 2.25 + 0.25 + 2.25 + 0.25 = 5, Syy = 14.75
#   slope = 8.5 / 5 = 1.7 um/K, r = 8.5 / sqrt(5 * 14.75) = 8.5 / sqrt(73.75), T range 3 K.
# ex (mm too): 1, 1, 1, 3 um -> range 2, largest 2 at 1800, end 2.
HAND = """# units: error mm
X,Y,Z,t,ex,ez,T_spindle
0,0,-50,0,0.001,0,20
0,0,-50,600,0.001,0.002,21
0,0,-50,1200,0.001,0.005,23
0,0,-50,1800,0.003,0.004,22
"""


def _run(capsys, *argv) -> dict:
    assert main(["iso230-3", *map(str, argv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def _refused(capsys, *argv) -> str:
    assert main(["iso230-3", *map(str, argv)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_hand_example(tmp_path, capsys):
    path = tmp_path / "hand.csv"
    path.write_text(HAND)
    out = _run(capsys, path)
    assert out["sensors_from"] == "the columns named T_*" and out["duration_s"] == 1800 and out["n_rows"] == 4
    (pose,) = out["poses"]
    assert pose["coordinates"] == {"X": 0, "Y": 0, "Z": -50} and pose["line"] == 3
    ex, ez = pose["directions"]
    assert (ez["component"], ez["direction"], ez["unit"], ez["n"]) == ("ez", "Z", "um", 4)
    assert (ez["range"], ez["max_drift"], ez["t_max_drift_s"], ez["end_drift"]) == pytest.approx((5, 5, 1200, 4))
    (rel,) = ez["relations"]
    assert rel["sensor"] == "T_spindle" and rel["n"] == 4
    assert rel["slope_per_K"] == pytest.approx(1.7, abs=1e-12)
    assert rel["correlation"] == pytest.approx(8.5 / math.sqrt(73.75), abs=1e-12)
    assert rel["temperature_range_K"] == pytest.approx(3.0)
    assert (ex["range"], ex["max_drift"], ex["t_max_drift_s"], ex["end_drift"]) == pytest.approx((2, 2, 1800, 2))
    assert out["etve"]["ez"] == {"value": pytest.approx(5), "unit": "um", "direction": "Z", "pose": 0}
    (T,) = out["temperatures"]
    assert (T["start"], T["end"], T["min"], T["max"], T["range_K"]) == pytest.approx((20, 22, 20, 23, 3))


def _warmup(rng, hours=8.0, step_s=300.0):
    """A spindle warm-up (4 h) and cool-down with a drifting bed, every 5 minutes (plain numpy)."""
    t = np.arange(0.0, hours * 3600 + 1, step_s)
    on = np.minimum(t, 4 * 3600)
    spindle = 20 + 9 * (1 - np.exp(-on / 2400)) * np.where(t <= 4 * 3600, 1.0, np.exp(-(t - 4 * 3600) / 3000))
    bed = 20 + 1.5 * np.sin(2 * np.pi * t / (24 * 3600)) + 0.3 * t / 28800
    return t, spindle, bed


def test_five_point_test_against_the_generator(tmp_path, capsys):
    """The five-point test at one pose: Z grows 1.2 um/K with the spindle housing, the tilt B 3 urad/K, X follows the
    bed at 0.8 um/K; noise 0.1 um (urad). The slopes come back within 4 standard errors of the generator's, and every
    figure equals what plain numpy computes from the same columns."""
    rng = np.random.default_rng(7)
    t, spindle, bed = _warmup(rng)
    n = len(t)
    cols = {"ex": 0.8 * (bed - 20) + rng.normal(0, 0.1, n), "ey": rng.normal(0, 0.1, n),
            "ez": 1.2 * (spindle - 20) + rng.normal(0, 0.1, n), "ea": rng.normal(0, 0.1, n),
            "eb": 3.0 * (spindle - 20) + rng.normal(0, 0.1, n)}
    lines = ['# sensor: T_spindle "spindle housing" unit degC', "# sensor: T_bed unit degC",
             "X,Y,Z,t," + ",".join(cols) + ",T_spindle,T_bed"]
    lines += [f"100,50,-80,{t[i]:g}," + ",".join(f"{v[i]:.6f}" for v in cols.values()) + f",{spindle[i]:.6f},{bed[i]:.6f}"
              for i in range(n)]
    path = tmp_path / "five_point.csv"
    path.write_text("\n".join(lines) + "\n")
    out = _run(capsys, path)
    assert out["sensors_from"] == "the file's '# sensor:' lines"
    assert [(x["name"], x["label"]) for x in out["temperatures"]] == [("T_spindle", "spindle housing"), ("T_bed", "")]
    (pose,) = out["poses"]
    read = {c: np.round(v, 6) for c, v in cols.items()}
    temps = {"T_spindle": np.round(spindle, 6), "T_bed": np.round(bed, 6)}
    for d in pose["directions"]:
        e = read[d["component"]]
        drift = e - e[0]
        k = int(np.argmax(np.abs(drift)))
        assert (d["range"], d["max_drift"], d["t_max_drift_s"], d["end_drift"]) == pytest.approx(
            (e.max() - e.min(), drift[k], t[k], drift[-1]), abs=1e-9)
        for r in d["relations"]:
            T = temps[r["sensor"]]
            A = np.column_stack([np.ones(n), T])
            (_, slope), *_ = np.linalg.lstsq(A, e, rcond=None)
            assert r["slope_per_K"] == pytest.approx(slope, rel=1e-9, abs=1e-9)
            assert r["correlation"] == pytest.approx(np.corrcoef(T, e)[0, 1], abs=1e-9)
    by = {d["component"]: {r["sensor"]: r for r in d["relations"]} for d in pose["directions"]}
    # against the generator: the standard error of a slope is sigma / sqrt(Sxx)
    se = 0.1 / np.sqrt(np.sum((temps["T_spindle"] - temps["T_spindle"].mean()) ** 2))
    assert abs(by["ez"]["T_spindle"]["slope_per_K"] - 1.2) < 4 * se
    assert abs(by["eb"]["T_spindle"]["slope_per_K"] - 3.0) < 4 * se
    assert by["ez"]["T_spindle"]["correlation"] > 0.999
    se_bed = 0.1 / np.sqrt(np.sum((temps["T_bed"] - temps["T_bed"].mean()) ** 2))
    assert abs(by["ex"]["T_bed"]["slope_per_K"] - 0.8) < 4 * se_bed
    assert abs(by["ey"]["T_spindle"]["correlation"]) < 0.3  # noise only
    assert out["etve"]["ez"]["value"] == pytest.approx(np.ptp(read["ez"]))


def test_linear_axis_targets_each_their_own_pose(tmp_path, capsys):
    """The linear-axis test: X at three targets, each read every 10 minutes while the axis heats; the positioning
    error grows with the bed's temperature as the scale 11.5 ppm/K (ex = 11.5e-6 * X[mm] * 1000 * dT um): at each
    target the slope is 0.0115 * X um/K (exact without noise), and the ETVE of X is the largest range, at the far end."""
    t = np.arange(0.0, 3 * 3600 + 1, 600.0)
    bed = 20 + 2.0 * (1 - np.exp(-t / 3000))
    lines = ["X,Y,t,ex,T_bed"]
    for i in range(len(t)):
        for x in (-200.0, 10.0, 400.0):
            lines.append(f"{x:g},5,{t[i] + 2 + x / 100:g},{11.5e-3 * x * (bed[i] - 20):.9f},{bed[i]:.9f}")
    path = tmp_path / "linear.csv"
    path.write_text("\n".join(lines) + "\n")
    out = _run(capsys, path)
    assert [p["coordinates"]["X"] for p in out["poses"]] == [-200, 10, 400]
    for pose in out["poses"]:
        x = pose["coordinates"]["X"]
        (d,) = pose["directions"]
        assert d["relations"][0]["slope_per_K"] == pytest.approx(11.5e-3 * x, rel=1e-6)
        assert abs(d["relations"][0]["correlation"]) == pytest.approx(1.0, abs=1e-9)
        assert d["range"] == pytest.approx(11.5e-3 * abs(x) * (bed.max() - 20), rel=1e-6)
        assert pose["n"] == len(t)
    assert out["etve"]["ex"]["pose"] == 2
    assert out["etve"]["ex"]["value"] == pytest.approx(11.5e-3 * 400 * (bed.max() - 20), rel=1e-6)


def test_a_constant_temperature_has_no_slope_and_no_nan(tmp_path, capsys):
    path = tmp_path / "flat.csv"
    path.write_text("X,t,ez,T_room\n0,0,1,21\n0,60,2,21\n0,120,3,21\n")
    out = _run(capsys, path)
    (r,) = out["poses"][0]["directions"][0]["relations"]
    assert r["slope_per_K"] is None and r["correlation"] is None and r["temperature_range_K"] == 0
    assert main(["iso230-3", str(path)]) == 0
    assert "     -" in capsys.readouterr().out


def test_no_temperature_columns_gives_the_drift_alone(tmp_path, capsys):
    path = tmp_path / "etve.csv"
    path.write_text("X,t,ex,ey\n0,0,1,0\n0,3600,4,-1\n0,7200,2,1\n")
    out = _run(capsys, path)
    assert out["sensors_from"] == "none" and out["temperatures"] == []
    assert out["etve"]["ex"]["value"] == 3 and out["etve"]["ey"]["value"] == 2


def test_ambiguities_and_bad_files_refused_at_their_line(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    cases = [
        ("# sensor: T_a\nX,t,ez,T_a,T_b\n0,0,1,20,20\n0,9,2,21,20\n", f"{path}:2: column 'T_b' looks like a temperature"),
        ("# sensor: spindle\nX,t,ez,T_a\n0,0,1,20\n0,9,2,21\n", f"{path}:1: sensor spindle: the file has no column"),
        ("# sensor: T_a unit degF\nX,t,ez,T_a\n0,0,1,20\n0,9,2,21\n", f"{path}:1: sensor T_a: unit 'degF'"),
        ("# sensor: T_a\n# sensor: T_a\nX,t,ez,T_a\n0,0,1,20\n0,9,2,21\n", f"{path}:2: sensor T_a is named twice"),
        ("# sensor: T_a spindle\nX,t,ez,T_a\n0,0,1,20\n", f"{path}:1: cannot read the sensor line"),
        ("# sensor: ez\nX,t,ez\n0,0,1\n0,9,2\n", f"{path}:1: sensor ez: 'ez' is a measurement-file column"),
        ("X,ez,T_a\n0,1,20\n0,2,21\n", f"{path}:1: no column t"),
        ("X,t,ez,T_a\n0,,1,20\n0,9,2,21\n", f"{path}:2: column t: empty cell"),
        ("X,t,ez,T_a\n0,-5,1,20\n0,9,2,21\n", f"{path}:2: column t: -5"),
        ("X,t,ez,T_a\n0,0,1,20\n,9,2,21\n", f"{path}:3: column X: empty cell"),
        ("X,t,ez,T_a\n0,0,1,20\n1,9,2,21\n", f"{path}:2: ez is read once at this pose"),
        ("X,t,T_a\n0,0,20\n0,9,21\n", f"{path}:1: no measured direction"),
        ("X,t,ez,T_a\n0,0,1,\n0,9,2,\n", f"{path}: column T_a: no temperature given"),
        ("X,t,ez,T_a\n0,0,nan,20\n0,9,2,21\n", f"{path}:2:5: column ez: 'nan' is not a finite number"),
    ]
    for text, expected in cases:
        path.write_text(text)
        err = _refused(capsys, path)
        assert err.startswith(f"machinedsl iso230-3: {expected}"), (text, err)


def test_plot_and_text(tmp_path, capsys):
    path = tmp_path / "hand.csv"
    path.write_text(HAND)
    png = tmp_path / "drift.png"
    assert main(["iso230-3", str(path), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "ETVE (largest range of each direction over the test): X 2.000 um, Z 5.000 um" in text
    assert "T_spindle /K" in text and "1.700" in text
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 20000
    assert main(["iso230-3", str(path), "--plot", str(png)]) == 2  # exists: --force
    assert "--force" in capsys.readouterr().err


def test_api_is_the_json_and_takes_columns(tmp_path, capsys):
    import machinedsl

    path = tmp_path / "hand.csv"
    path.write_text(HAND.replace("# units: error mm\n", ""))
    out = _run(capsys, path)
    report = machinedsl.iso230_3(path)
    assert json.loads(json.dumps(report.to_dict())) == out
    assert report.etve == {"ex": pytest.approx(0.002), "ez": pytest.approx(0.005)} and report.temperatures == ("T_spindle",)
    columns = {"X": [0, 0, 0, 0], "Y": [0] * 4, "Z": [-50] * 4, "t": [0, 600, 1200, 1800],
               "ex": [0.001, 0.001, 0.001, 0.003], "ez": [0, 0.002, 0.005, 0.004], "T_spindle": [20, 21, 23, 22]}
    in_memory = machinedsl.iso230_3(columns).to_dict()
    assert {k: v for k, v in in_memory.items() if k not in ("data", "poses")} == {
        k: v for k, v in out.items() if k not in ("data", "poses")}
    assert in_memory["poses"][0]["directions"] == out["poses"][0]["directions"]
    assert "<img" in report._repr_html_() and "ISO 230-3" in report._repr_markdown_()


MACHINE = """machine vmc3t "vmc3 with temperatures" {
    units length mm, angle deg, error um, tilt urad
    param L = 120
    sensor spindle "spindle housing" unit degC range 15 .. 60
    sensor T_bed "bed" unit K
    base bed
    linear Y: saddle on bed    along -y  range -250 .. 250
    linear X: table  on saddle along -x  range -400 .. 400
    linear Z: head   on bed    along +z  at (0, 0, 450) range -350 .. 0
    workpiece part on table at (0, 0, 80)
    tool tip on head at (0, 0, -L)
    errors {
        EZZ += poly(1) of=spindle
        EXX += basis(X * (T_bed - 293.15))
    }
}
"""


def test_with_a_machine_its_sensors_are_the_temperatures(tmp_path, capsys):
    machine = tmp_path / "vmc3t.machine"
    machine.write_text(MACHINE)
    path = tmp_path / "warm.csv"
    path.write_text("X,Y,Z,t,ez,spindle,T_bed\n0,0,-100,0,0,20,293.15\n0,0,-100,600,3,22,293.65\n"
                    "0,0,-100,1200,6,24,293.15\n")
    out = _run(capsys, path, "--machine", machine)
    assert out["sensors_from"] == "the sensors of vmc3t"
    assert [(t["name"], t["label"], t["unit"]) for t in out["temperatures"]] == [
        ("spindle", "spindle housing", "degC"), ("T_bed", "bed", "K")]
    (d,) = out["poses"][0]["directions"]
    rel = {r["sensor"]: r for r in d["relations"]}
    assert rel["spindle"]["slope_per_K"] == pytest.approx(1.5) and rel["T_bed"]["temperature_range_K"] == pytest.approx(0.5)
    # without the machine the column 'spindle' is a pose coordinate (it changes: three poses, each read once)
    assert "ez is read once at this pose" in _refused(capsys, path)
    cases = [
        ("X,Y,Z,t,ez,spindle\n0,0,0,0,1,20\n0,0,0,9,2,21\n", f"{path}:1: no column for sensor T_bed of vmc3t"),
        ("X,Y,Z,t,ez,spindle,T_bed,T_oil\n0,0,0,0,1,20,293,20\n", f"{path}:1: column 'T_oil' is neither an axis"),
        ("# sensor: T_oil\nX,Y,Z,t,ez,spindle,T_bed\n0,0,0,0,1,20,293\n", f"{path}:1: sensor T_oil: vmc3t declares no such"),
    ]
    for text, expected in cases:
        path.write_text(text)
        err = _refused(capsys, path, "--machine", machine)
        assert err.startswith(f"machinedsl iso230-3: {expected}"), (text, err)


def test_each_line_at_a_pose_is_its_own_setup(tmp_path, capsys):
    """Two instrument setups (lines) at the same pose, each with its own zero (offsets 0 and 100 um): the drift counts
    within each, never across (mixed, the range would be about 100 um)."""
    path = tmp_path / "two.csv"
    path.write_text("X,t,line,ez\n0,0,a,0\n0,60,a,1\n0,120,b,100\n0,180,b,103\n0,240,a,2\n")
    out = _run(capsys, path)
    assert [(p["setup"], p["n"]) for p in out["poses"]] == [("a", 3), ("b", 2)]
    assert [p["directions"][0]["range"] for p in out["poses"]] == [2, 3]
    assert out["etve"]["ez"] == {"value": 3, "unit": "um", "direction": "Z", "pose": 1}
