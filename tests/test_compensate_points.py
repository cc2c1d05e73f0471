"""Point compensation: the exact model at the corrected commands reaches the intended pose."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MACHINES

from machinedsl.cli import main
from machinedsl.compensate.points import PoseSolver, correct
from machinedsl.compensate.values import random_values
from machinedsl.kinematics.exact import ExactModel
from machinedsl.kinematics.transforms import np_rotvec
from machinedsl.language import load_machine


def _points(machine, n, seed):
    rng = np.random.default_rng(seed)
    pts = {j.axis: rng.uniform(*j.range, n) for j in machine.axes}
    for a in machine.direction_axes:
        pts[f"dir_{a}"] = rng.choice([-1.0, 1.0], n)
    return pts


@pytest.mark.parametrize("name", ["vmc3", "ca_head5", "trt_gear5"])
def test_position_lands_within_0_01_um(name):
    machine = load_machine(MACHINES / f"{name}.machine")
    values = random_values(machine, seed=3)
    intended = _points(machine, 40, seed=4)
    exact = ExactModel(machine)
    before = np.linalg.norm(exact.error(intended, values)[..., :3], axis=-1)
    assert 10.0 < before.max() < 200.0, "uncompensated errors should be tens of um"
    result = correct(machine, intended, values)
    run = dict(intended)
    run.update(result.commands)
    reached = exact.poses(run, values)[..., :3, 3]
    wanted = exact.nominal_position(intended)
    miss = np.linalg.norm(reached - wanted, axis=-1) * 1000.0
    assert miss.max() < 0.01
    # rotary axes keep their commands in position mode
    for j in machine.axes:
        if j.kind == "rotary":
            assert np.array_equal(result.commands[j.axis], intended[j.axis])


def test_first_order_model_also_within_0_01_um():
    machine = load_machine(MACHINES / "vmc3.machine")
    values = random_values(machine, seed=5)
    intended = _points(machine, 30, seed=6)
    result = correct(machine, intended, values, model="first-order")
    run = dict(intended)
    run.update(result.commands)
    exact = ExactModel(machine)
    miss = np.linalg.norm(exact.poses(run, values)[..., :3, 3] - exact.nominal_position(intended), axis=-1) * 1000
    assert miss.max() < 0.01


@pytest.mark.parametrize("name", ["ca_head5", "trt_gear5"])
def test_orientation_mode_corrects_tool_direction_and_flags_singular_poses(name):
    machine = load_machine(MACHINES / f"{name}.machine")
    values = random_values(machine, seed=7)
    intended = _points(machine, 30, seed=8)
    intended["A"][:3] = 0.0  # tool axis on the C axis: C cannot turn the tool direction (singular)
    result = correct(machine, intended, values, mode="orientation")
    run = dict(intended)
    run.update(result.commands)
    exact = ExactModel(machine)
    actual = exact.poses(run, values)
    nominal = exact.poses(intended, values, errors=False)
    miss = np.linalg.norm(actual[:, :3, 3] - nominal[:, :3, 3], axis=-1) * 1000
    assert miss.max() < 0.01
    # tool direction (tool frame z) error, µrad, computed independently from the two poses
    za, zn = actual[:, :3, 2], nominal[:, :3, 2]
    direction_error = np.arcsin(np.linalg.norm(np.cross(za, zn), axis=-1)) * 1e6
    before = exact.poses(intended, values)[:, :3, 2]
    before_error = np.arcsin(np.linalg.norm(np.cross(before, zn), axis=-1)) * 1e6
    assert before_error.max() > 5.0
    assert result.limited[:3].all()
    ok = ~result.limited
    assert ok.sum() >= 20
    assert direction_error[ok].max() < 0.01
    # where limited, the command change stays bounded (no blow-up through the singular direction)
    assert np.max(np.abs(result.commands["C"][:3] - intended["C"][:3])) < 0.1


def test_pose_jacobian_matches_finite_differences():
    machine = load_machine(MACHINES / "ca_head5.machine")
    solver = PoseSolver(machine)
    q = {"X": np.array([10.0]), "Y": np.array([-20.0]), "Z": np.array([-50.0]), "C": np.array([30.0]),
         "A": np.array([20.0])}
    jac = solver.jacobian(q)[0]
    base = solver.nominal(q)[0]
    for k, axis in enumerate(machine.axis_names):
        moved = dict(q)
        moved[axis] = q[axis] + 1e-5
        pose = solver.nominal(moved)[0]
        dp = (pose[:3, 3] - base[:3, 3]) / 1e-5
        dw = np_rotvec(pose[:3, :3] @ base[:3, :3].T) / 1e-5
        assert np.allclose(jac[:3, k], dp, atol=1e-5)
        assert np.allclose(jac[3:, k], dw, atol=1e-7)


def test_cli_points_round_trip(tmp_path, capsys):
    import json

    machine = load_machine(MACHINES / "trt_gear5.machine")
    values = random_values(machine, seed=9)
    (tmp_path / "v.json").write_text(json.dumps(values))
    pts = _points(machine, 5, seed=10)
    names = list(pts)
    lines = ["# intended positions", ",".join(names)]
    lines += [",".join(f"{pts[n][i]:.6f}" for n in names) for i in range(5)]
    (tmp_path / "in.csv").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.csv"
    args = ["compensate", str(MACHINES / "trt_gear5.machine"), "--points", str(tmp_path / "in.csv"),
            "-o", str(out), "--values", str(tmp_path / "v.json")]
    assert main(args) == 0
    assert main(args) == 2  # no overwrite without --force
    assert "--force" in capsys.readouterr().err
    rows = [r for r in out.read_text().splitlines() if not r.startswith("#")]
    header = rows[0].split(",")
    data = np.array([[float(c) for c in r.split(",")] for r in rows[1:]])
    commands = {h: data[:, i] for i, h in enumerate(header)}
    exact = ExactModel(machine)
    intended = {n: np.round(pts[n], 6) for n in names}
    miss = np.linalg.norm(exact.poses(commands, values)[..., :3, 3] - exact.nominal_position(intended), axis=-1)
    assert miss.max() * 1000 < 0.01


def test_cli_points_errors(tmp_path, capsys):
    (tmp_path / "in.csv").write_text("X,Y\n1,2\n")
    args = ["compensate", str(MACHINES / "vmc3.machine"), "--points", str(tmp_path / "in.csv"), "-o",
            str(tmp_path / "o.csv")]
    assert main(args) == 2
    assert "no value" in capsys.readouterr().err
    machine = load_machine(MACHINES / "vmc3.machine")
    import json

    (tmp_path / "v.json").write_text(json.dumps(random_values(machine, 1)))
    assert main(args + ["--values", str(tmp_path / "v.json")]) == 2
    assert "no column for axis Z" in capsys.readouterr().err
    (tmp_path / "in.csv").write_text("X,Y,Z\n1,2,abc\n")
    assert main(args + ["--values", str(tmp_path / "v.json")]) == 2
    assert f"{tmp_path / 'in.csv'}:2:5: column Z: not a number" in capsys.readouterr().err


def test_robot_full_pose_and_wrist_singularity():
    machine = load_machine(MACHINES / "kr5.machine")
    values = random_values(machine, seed=12)
    intended = {"A1": np.array([10.0, 0.0, 30.0, -40.0]), "A2": np.array([-60.0, -90.0, -45.0, -70.0]),
                "A3": np.array([80.0, 90.0, 60.0, 100.0]), "A4": np.array([5.0, 0.0, 20.0, -30.0]),
                "A5": np.array([30.0, 0.0, -40.0, 50.0]), "A6": np.array([0.0, 0.0, 10.0, 5.0])}
    exact = ExactModel(machine)
    before = exact.error(intended, values)
    assert np.linalg.norm(before[:, :3], axis=-1).min() > 10.0
    result = correct(machine, intended, values, mode="orientation")
    run = dict(intended)
    run.update(result.commands)
    actual, nominal = exact.poses(run, values), exact.poses(intended, values, errors=False)
    miss = np.linalg.norm(actual[:, :3, 3] - nominal[:, :3, 3], axis=-1) * 1000
    turn = np.linalg.norm(np_rotvec(actual[:, :3, :3] @ np.swapaxes(nominal[:, :3, :3], -1, -2)), axis=-1) * 1e6
    assert list(result.limited) == [False, True, False, False]  # A5 = 0: the wrist singularity
    assert miss.max() < 0.01  # the position is met everywhere, also at the singular pose
    assert turn[~result.limited].max() < 0.01  # six axes: the full orientation where the pose is regular
    with pytest.raises(Exception, match="no linear axes"):
        correct(machine, intended, values)
