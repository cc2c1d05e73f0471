"""The loop on a robot from its URDF (docs/robots.md): import the Panda, measure it with an independent reference
(Pinocchio on a perturbed URDF: two link lengths changed, every joint's zero offset), fit with --errors location,
diagnose, export, and check the calibrated URDF in Pinocchio against the truth on held-out postures."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import reference as ref

from machinedsl.cli import main

sys.path.insert(0, str(Path(__file__).parent))
from test_robots_urdf import robots_dir  # noqa: E402

POINT = np.array([0.0, 0.0, 0.1034, 1.0])  # the tool point in panda_hand, m
OFFSETS = np.radians([0.05, -0.08, 0.03, 0.06, -0.04, 0.07, -0.05])  # joint zero offsets of the truth
NOISE_UM = 5.0


def _truth_urdf(urdf: Path, out: Path) -> None:
    """Two link errors: joint 4's origin 0.4 mm longer in x, joint 5's 0.3 mm in x (across their axes)."""
    text = urdf.read_text()
    for old, new in (('rpy="1.5707963267948966 0 0" xyz="0.0825 0 0"', 'rpy="1.5707963267948966 0 0" xyz="0.0829 0 0"'),
                     ('rpy="-1.5707963267948966 0 0" xyz="-0.0825 0.384 0"',
                      'rpy="-1.5707963267948966 0 0" xyz="-0.0822 0.384 0"')):
        assert text.count(old) == 1
        text = text.replace(old, new)
    out.write_text(text)


def _point(model, q) -> np.ndarray:
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return (data.oMf[model.getFrameId("panda_hand")].homogeneous @ POINT)[:3] * 1000.0  # mm


def _postures(model, n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = pin.neutral(model).copy()
        for k in range(7):
            i = model.joints[model.getJointId(f"panda_joint{k + 1}")].idx_q
            q[i] = rng.uniform(0.8 * model.lowerPositionLimit[i], 0.8 * model.upperPositionLimit[i])
        out.append(q)
    return out


def _index(model) -> list[int]:
    return [model.joints[model.getJointId(f"panda_joint{k + 1}")].idx_q for k in range(7)]


def _measure(nominal, truth, postures, seed: int) -> list[dict]:
    """A registered tracker: the truth's tool point minus the nominal one, µm, with noise."""
    rng = np.random.default_rng(seed)
    rows = []
    for q in postures:
        actual = q.copy()
        actual[_index(nominal)] += OFFSETS
        e = (_point(truth, actual) - _point(nominal, q)) * 1000.0 + rng.normal(0, NOISE_UM, 3)
        row = {f"panda_joint{k + 1}": float(np.degrees(q[i])) for k, i in enumerate(_index(nominal))}
        rows.append({**row, "ex": e[0], "ey": e[1], "ez": e[2]})
    return rows


def test_the_loop_on_a_urdf_robot(tmp_path, capsys):
    urdf = robots_dir() / "panda_description/urdf/panda.urdf"
    _truth_urdf(urdf, tmp_path / "truth.urdf")
    nominal, truth = pin.buildModelFromUrdf(str(urdf)), pin.buildModelFromUrdf(str(tmp_path / "truth.urdf"))
    columns = [f"panda_joint{k + 1}" for k in range(7)] + ["ex", "ey", "ez"]
    ref.write_csv(tmp_path / "train.csv", columns, _measure(nominal, truth, _postures(nominal, 60, 1), 11),
                  ["registered: yes"])
    machine = tmp_path / "panda.machine"
    assert main(["import-urdf", str(urdf), "--tool", "panda_hand", "--tool-point", "0,0,103.4", "--errors", "location",
                 "-o", str(machine)]) == 0
    fitted = tmp_path / "panda.fitted.machine"
    capsys.readouterr()
    assert main(["fit", str(machine), str(tmp_path / "train.csv"), "-o", str(fitted), "--json"]) == 0
    fit = json.loads(capsys.readouterr().out)
    assert fit["rms_before"] > 200 and fit["rms_after"] < 1.2 * NOISE_UM  # the errors move the point by ~0.5 mm
    assert main(["diagnose", str(fitted), str(tmp_path / "train.csv"), "--json"]) in (0, 1)
    diagnosis = json.loads(capsys.readouterr().out)
    assert diagnosis["verdict"] == "consistent with noise"
    calibrated = tmp_path / "calibrated.urdf"
    assert main(["export-urdf", str(fitted), "--urdf", str(urdf), "-o", str(calibrated)]) == 0
    # held out: the calibrated URDF (Pinocchio) against the truth, without noise
    from machinedsl.language import load_machine
    from machinedsl.robots.export import export_urdf

    result = export_urdf(load_machine(fitted), str(urdf))
    model = pin.buildModelFromUrdf(str(calibrated))
    before, after = [], []
    for q in _postures(nominal, 40, 2):
        actual = q.copy()
        actual[_index(nominal)] += OFFSETS
        true_point = _point(truth, actual)
        data = model.createData()
        pin.framesForwardKinematics(model, data, q)
        hand = data.oMf[model.getFrameId("panda_hand")].homogeneous.copy()
        hand[:3, 3] *= 1000.0
        point = (result.registration @ hand @ result.tool_point)[:3, 3]
        before.append(np.linalg.norm(true_point - _point(nominal, q)))
        after.append(np.linalg.norm(true_point - point))
    print(f"fit rms {fit['rms_before']:.1f} -> {fit['rms_after']:.2f} um; held-out tool point off the truth: "
          f"{np.mean(before) * 1000:.0f} um before, {np.mean(after) * 1000:.1f} um after (noise {NOISE_UM} um)")
    assert np.mean(before) > 0.3  # mm
    assert np.mean(after) < 0.01  # mm: 10 µm, a few times the noise over 60 postures
