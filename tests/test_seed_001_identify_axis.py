"""Seed 001 §3.2: a joint's location errors from the circle its reflector draws (eq. 12–19), and the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import MACHINES

from machinedsl.cli import main
from machinedsl.identify.circle import (
    fit_circle_2d,
    fit_circle_3d,
    fit_plane,
    format_statements,
    identify_axis,
    reflector_points,
)
from machinedsl.kinematics.exact import ExactModel
from machinedsl.language import load_machine, parse_machine

KR5 = MACHINES / "kr5.machine"
# Table 3 (typed from the paper): e_x, e_y, e_z (mm), e_γ -> EA0, e_β -> EB0 (deg)
TABLE_3 = {
    "A2": {"EX0A2": -0.4168, "EY0A2": 0.3069, "EZ0A2": 0.0014, "EA0A2": 0.0068, "EB0A2": 0.1813},
    "A3": {"EX0A3": 0.9521, "EY0A3": 0.5143, "EZ0A3": 0.0001, "EA0A3": 0.0034, "EB0A3": -0.0069},
    "A5": {"EX0A5": 0.4848, "EY0A5": 0.3526, "EZ0A5": 0.0004, "EA0A5": 0.0361, "EB0A5": -0.0198},
}
# Table 2: interval, increment and pose of the other joints (deg)
TABLE_2 = {
    "A2": (-160, -24, 8, {"A1": -90}),
    "A3": (0, 140, 7, {"A1": 90, "A2": -90}),
    "A5": (-108, 108, 12, {"A1": 90, "A2": -90, "A3": 90, "A4": 0}),
}
REFLECTOR = (60.0, 40.0, 30.0)  # mm in the flange frame: a reflector on a jig, off every joint axis
TRACKER = np.array([2500.0, -800.0, 400.0])  # mm


def plan(joint: str) -> dict[str, np.ndarray]:
    lo, hi, step, pose = TABLE_2[joint]
    q = np.arange(lo, hi + 1e-9, step, dtype=float)
    inputs = {f"A{i}": np.full(len(q), float(pose.get(f"A{i}", 0.0))) for i in range(1, 7)}
    inputs[joint] = q
    return inputs


def tracker_noise(points: np.ndarray, rng) -> np.ndarray:
    """Faro ION accuracy (§3.1): 10 µm + 2.5 µm/m of distance, per coordinate (mm)."""
    sigma = (10 + 2.5 * np.linalg.norm(points - TRACKER, axis=1) / 1000) * 1e-3
    return points + rng.normal(size=points.shape) * sigma[:, None]


def test_circle_steps_recover_a_known_circle():
    rng = np.random.default_rng(0)
    normal = np.array([0.3, -0.5, 0.8])
    normal /= np.linalg.norm(normal)
    u = np.cross(normal, [1.0, 0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    phi = np.linspace(0.2, 2.6, 15)
    centre = np.array([120.0, -40.0, 700.0])
    pts = centre + 250.0 * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
    c, n = fit_plane(pts)
    assert abs(abs(n @ normal) - 1) < 1e-12 and abs((c - centre) @ normal) < 1e-9
    circle = fit_circle_3d(pts, orient=normal)
    np.testing.assert_allclose(circle.centre, centre, atol=1e-9)
    np.testing.assert_allclose(circle.normal, normal, atol=1e-12)
    assert circle.radius == pytest.approx(250.0, abs=1e-9)
    centre2, radius2 = fit_circle_2d(np.column_stack([3 + 2 * np.cos(phi), -1 + 2 * np.sin(phi)]))
    np.testing.assert_allclose(centre2, [3, -1], atol=1e-12)
    assert radius2 == pytest.approx(2.0)
    noisy = fit_circle_3d(pts + rng.normal(0, 0.01, pts.shape), orient=normal)
    assert 0.005 < noisy.point_sigma() < 0.02


@pytest.mark.parametrize("joint", ["A2", "A3", "A5"])
def test_identify_axis_recovers_table_3_exactly_without_noise(joint):
    machine = load_machine(KR5)  # every joint carries its Table 3 errors
    inputs = plan(joint)
    points = reflector_points(ExactModel(machine), inputs, None, REFLECTOR)
    result = identify_axis(machine, joint, inputs, points, REFLECTOR, n_boot=5)
    for name, value in TABLE_3[joint].items():
        assert result.values[name] == pytest.approx(value, abs=1e-9), name


def test_joint_after_joint_each_identification_gives_that_joints_own_errors():
    """From the nominal KR5 (no errors in the file): A2 absorbs A1's errors until A1's block is in the file.

    The joints measured later (downstream) are not in the file yet: they move the reflector along the joint's
    axis by Δh (about a millimetre here), which shifts e_x, e_y by Δh·tan(tilt) — second order, a micrometre.
    """
    full = load_machine(KR5)
    source = KR5.read_text()
    nominal_text = "\n".join(line for line in source.splitlines() if not line.strip().startswith("errors"))
    nominal = parse_machine(nominal_text, "kr5-nominal.machine")
    a1 = {"EX0A1": -0.3702, "EY0A1": -0.7174, "EZ0A1": -0.0005, "EA0A1": 0.0218, "EB0A1": -0.0331}
    TABLE_2["A1"] = (-54, 126, 9, {})
    try:
        def identify(machine, joint):
            inputs = plan(joint)
            points = reflector_points(ExactModel(full), inputs, None, REFLECTOR)  # the real robot: all 30 errors
            return identify_axis(machine, joint, inputs, points, REFLECTOR, n_boot=5)

        def check(result, table, position_tol):
            for name, value in table.items():
                if name.startswith("EZ0"):
                    continue  # along the joint's own axis: it takes up the downstream offsets along it (aliased)
                tol = position_tol if name[1] in "XYZ" else 1e-9  # tilts do not depend on the reflector height
                assert result.values[name] == pytest.approx(value, abs=tol), (name, result.values[name], value)

        first = identify(nominal, "A1")
        check(first, a1, 0.002)
        bare = identify(nominal, "A2")
        assert max(abs(bare.values[n] - v) for n, v in TABLE_3["A2"].items()) > 0.05  # A1's errors absorbed
        end = nominal_text.rstrip().rfind("}")
        with_a1 = parse_machine(nominal_text[:end] + format_statements(first) + nominal_text[end:], "kr5-a1.machine")
        check(identify(with_a1, "A2"), TABLE_3["A2"], 0.002)
    finally:
        del TABLE_2["A1"]


def test_identify_axis_recovers_errors_within_three_sigma_with_tracker_noise():
    machine = load_machine(KR5)
    inputs = plan("A3")
    exact = reflector_points(ExactModel(machine), inputs, None, REFLECTOR)
    result = identify_axis(machine, "A3", inputs, tracker_noise(exact, np.random.default_rng(11)), REFLECTOR)
    for name, value in TABLE_3["A3"].items():
        std = result.std[name]
        assert 0 < std < (0.05 if name[1] in "XYZ" else 0.005), (name, std)  # informative: mm / deg
        assert abs(result.values[name] - value) < 3 * std, (name, result.values[name], value, std)
    assert 0.010 < result.point_sigma < 0.025  # the tracker's 10 µm + 2.5 µm/m at ~2.5 m


def test_stated_uncertainty_matches_the_scatter_over_repeated_measurements():
    machine = load_machine(KR5)
    inputs = plan("A3")
    exact = reflector_points(ExactModel(machine), inputs, None, REFLECTOR)
    rng = np.random.default_rng(3)
    z = []
    for k in range(20):
        result = identify_axis(machine, "A3", inputs, tracker_noise(exact, rng), REFLECTOR, n_boot=60, seed=k)
        z.append([(result.values[n] - v) / result.std[n] for n, v in TABLE_3["A3"].items()])
    spread = np.std(np.array(z), axis=0)
    assert np.all(spread > 0.55) and np.all(spread < 1.6), spread  # σ neither much too small nor too large


def _write_points(path, inputs, points):
    names = [f"A{i}" for i in range(1, 7)]
    lines = ["# kr5 A3 circle, reflector at (60, 40, 30) mm in the flange frame", ",".join(names + ["x", "y", "z"])]
    for k in range(len(points)):
        lines.append(",".join([f"{inputs[n][k]:g}" for n in names] + [f"{c:.5f}" for c in points[k]]))
    path.write_text("\n".join(lines) + "\n")


def test_cli_writes_pasteable_statements_and_json(tmp_path, capsys):
    machine = load_machine(KR5)
    inputs = plan("A3")
    points = tracker_noise(reflector_points(ExactModel(machine), inputs, None, REFLECTOR), np.random.default_rng(2))
    csv = tmp_path / "a3.csv"
    _write_points(csv, inputs, points)
    out = tmp_path / "a3.machine"
    args = ["identify-axis", str(csv), "--joint", "A3", str(KR5), "--reflector", "60,40,30"]
    assert main(args + ["-o", str(out)]) == 0
    block = out.read_text()
    assert main(args + ["-o", str(out)]) == 2  # no overwrite without --force
    assert "exists" in capsys.readouterr().err
    assert main(args + ["-o", str(out), "--force"]) == 0
    # paste the block into kr5 in place of its A3 line: it parses, and the values are Table 3's within 3σ
    source = KR5.read_text()
    kept = "\n".join(line for line in source.splitlines() if not line.strip().startswith("errors A3"))
    end = kept.rstrip().rfind("}")
    pasted = parse_machine(kept[:end] + block + "}\n", "pasted.machine")
    assert "# EZ0A3 = " in block and "aliased" in block  # along the axis: a comment, not a statement
    assert "EZ0A3" not in {p.term for p in pasted.parameters}
    for name, value in TABLE_3["A3"].items():
        if name == "EZ0A3":
            continue
        got = next(p.value for p in pasted.parameters if p.term == name)
        std = float(next(line for line in block.splitlines() if line.strip().startswith(name)).split("±")[1].split()[0])
        assert abs(got - value) < 3 * std
    capsys.readouterr()
    assert main(args + ["--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [p["term"] for p in data["parameters"]] == list(TABLE_3["A3"])
    assert all(p["std"] > 0 and math.isfinite(p["value"]) for p in data["parameters"])
    assert data["parameters"][0]["unit"] == "mm" and data["parameters"][3]["unit"] == "deg"
    assert [p["aliased"] for p in data["parameters"]] == [False, False, True, False, False]


def test_cli_rejects_bad_input_with_one_line(tmp_path, capsys):
    machine = load_machine(KR5)
    inputs = plan("A3")
    points = reflector_points(ExactModel(machine), inputs, None, REFLECTOR)
    inputs["A5"] = inputs["A5"] + np.arange(len(points))  # a second joint moving: not a circle of A3
    csv = tmp_path / "bad.csv"
    _write_points(csv, inputs, points)
    assert main(["identify-axis", str(csv), "--joint", "A3", str(KR5)]) == 2
    assert "A5 varies" in capsys.readouterr().err
    csv.write_text("A1,A2,A3,A4,A5,A6,x,y\n0,0,0,0,0,0,1,2\n")
    assert main(["identify-axis", str(csv), "--joint", "A3", str(KR5)]) == 2
    assert "missing column" in capsys.readouterr().err
    csv.write_text("A1,A2,A3,A4,A5,A6,x,y,z\n0,0,0,0,0,0,1,2,abc\n")
    assert main(["identify-axis", str(csv), "--joint", "A3", str(KR5)]) == 2
    assert f"{csv}:2:17: column z: not a number" in capsys.readouterr().err
    assert main(["identify-axis", str(csv), "--joint", "Q7", str(KR5)]) == 2


def test_a_wrong_reflector_position_is_reported(tmp_path, capsys):
    machine = load_machine(KR5)
    inputs = plan("A3")
    points = tracker_noise(reflector_points(ExactModel(machine), inputs, None, REFLECTOR), np.random.default_rng(4))
    csv = tmp_path / "a3.csv"
    _write_points(csv, inputs, points)
    args = ["identify-axis", str(csv), "--joint", "A3", str(KR5), "--bootstrap", "20"]
    assert main(args + ["--reflector", "60,40,30"]) == 0
    assert "warning" not in capsys.readouterr().err
    assert main(args) == 0  # reflector left at the flange centre: the radius does not match
    assert "radius differs from the nominal one" in capsys.readouterr().err


def test_tolerance_depth_gives_table_4s_delta(tmp_path, capsys):
    machine = load_machine(KR5)
    inputs = plan("A2")
    points = reflector_points(ExactModel(machine), inputs, None, REFLECTOR)  # noise-free: Table 3's values
    csv = tmp_path / "a2.csv"
    _write_points(csv, inputs, points)
    assert main(["identify-axis", str(csv), "--joint", "A2", str(KR5), "--reflector", "60,40,30",
                 "--tolerance-depth", "55", "--json", "--bootstrap", "5"]) == 0
    tol = json.loads(capsys.readouterr().out)["tolerance"]
    assert round(tol["delta"], 4) == 0.1742  # Table 4, joint 2 (l = 55 mm, see test_seed_001_tolerancing)
    assert [round(v, 4) for v in tol["position"]] == [-0.4168, 0.3069, 0.0014]
