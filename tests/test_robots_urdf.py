"""URDF in and out, checked against an independent implementation: Pinocchio's forward kinematics of real URDFs shipped
by example-robot-data (a UR5; a Panda, down to its prismatic finger joint; a PR2's prismatic torso and 7-joint arm)."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from machinedsl.cli import main
from machinedsl.kinematics.exact import ExactModel
from machinedsl.language import load_machine
from machinedsl.language.edit import with_values
from machinedsl.robots.to_machine import names_of
from machinedsl.robots.urdf import read_chain


def robots_dir() -> Path:
    """Where example-robot-data puts its robots (its wheel installs them under cmeel.prefix/share)."""
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))


UR5 = ("ur_description/urdf/ur5_robot.urdf", "tool0")
PANDA_FINGER = ("panda_description/urdf/panda.urdf", "panda_leftfinger")  # 7 revolute + 1 prismatic
PANDA = ("panda_description/urdf/panda.urdf", "panda_hand")
PR2_ARM = ("pr2_description/urdf/pr2.urdf", "r_wrist_roll_link")  # a prismatic torso + a 7-joint arm, continuous joints


def _import(tmp_path, urdf, tool, point=(0.0, 0.0, 0.0), errors="none"):
    out = tmp_path / "robot.machine"
    args = ["import-urdf", str(urdf), "--tool", tool, "--tool-point", ",".join(map(repr, point)), "--errors", errors,
            "-o", str(out), "--force"]
    assert main(args) == 0
    return load_machine(out)


def _random_joints(urdf: Path, tool: str, n: int, seed: int):
    """(machine inputs in deg/mm, Pinocchio configurations in rad/m) for n random joint vectors within the limits."""
    chain = read_chain(str(urdf), tool)
    names = names_of(chain)
    model = pin.buildModelFromUrdf(str(urdf))
    rng = np.random.default_rng(seed)
    qs = np.tile(pin.neutral(model), (n, 1))
    inputs = {}
    for joint in chain.joints:
        if joint.type == "fixed":
            continue
        lo, hi = joint.limit if joint.limit else (-np.pi, np.pi)
        v = rng.uniform(lo, hi, n)
        pj = model.joints[model.getJointId(joint.name)]
        if pj.nq == 2:  # a continuous joint: (cos, sin)
            qs[:, pj.idx_q], qs[:, pj.idx_q + 1] = np.cos(v), np.sin(v)
        else:
            qs[:, pj.idx_q] = v
        inputs[names.joints[joint.name]] = v * 1000 if joint.type == "prismatic" else np.degrees(v)
    return inputs, model, qs


def _pinocchio_poses(model, qs, link: str) -> np.ndarray:
    data = model.createData()
    frame = model.getFrameId(link)
    out = np.empty((len(qs), 4, 4))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        out[k] = data.oMf[frame].homogeneous
    out[:, :3, 3] *= 1000.0  # mm
    return out


@pytest.mark.parametrize("robot", [UR5, PANDA_FINGER, PR2_ARM], ids=["ur5", "panda-finger", "pr2-torso-arm"])
def test_imported_nominal_chain_agrees_with_pinocchio(tmp_path, robot):
    urdf, tool = robots_dir() / robot[0], robot[1]
    point = (12.5, -30.0, 68.0)
    machine = _import(tmp_path, urdf, tool, point)
    inputs, model, qs = _random_joints(urdf, tool, 1000, 1)
    ours = ExactModel(machine).poses(inputs, errors=False)
    theirs = _pinocchio_poses(model, qs, tool) @ np.append(point, 1.0)
    assert np.abs(ours[:, :3, 3] - theirs[:, :3]).max() < 1e-9  # mm
    assert np.abs(ours[:, :3, :3] - _pinocchio_poses(model, qs, tool)[:, :3, :3]).max() < 1e-12


def test_pr2_torso_is_a_linear_axis_and_its_continuous_joints_have_no_range(tmp_path):
    machine = _import(tmp_path, robots_dir() / PR2_ARM[0], PR2_ARM[1])
    torso = machine.axis("torso_lift_joint")
    assert torso.kind == "linear" and torso.range is not None and torso.range[1] > 300  # mm
    assert machine.axis("r_forearm_roll_joint").range is None  # continuous
    assert len(machine.axis_names) == 8


def test_import_keeps_limits_units_and_refuses_nothing_it_should_keep(tmp_path):
    machine = _import(tmp_path, robots_dir() / PANDA_FINGER[0], PANDA_FINGER[1])
    finger = machine.axis("panda_finger_joint1")
    assert finger.kind == "linear" and finger.range == (0.0, 40.0)  # m -> mm
    j4 = machine.axis("panda_joint4")
    assert j4.kind == "rotary" and j4.range == pytest.approx((np.degrees(-3.0718), np.degrees(-0.0698)), abs=1e-12)
    text = (tmp_path / "robot.machine").read_text()
    assert "turn x -90" in text  # -1.5707963267948966 rad is exactly -90 deg as a double
    assert "at (0, 0, 333)" in text


def test_import_location_errors_declares_joints_base_and_tool_point(tmp_path):
    machine = _import(tmp_path, robots_dir() / PANDA[0], PANDA[1], (0, 0, 103.4), "location")
    names = {t.name for t in machine.terms}
    for k in range(1, 8):  # a joint about z: two positions across, two tilts, the zero offset; not EZ0 (along)
        axis = f"panda_joint{k}"
        assert {f"EX0{axis}", f"EY0{axis}", f"EA0{axis}", f"EB0{axis}", f"EC0{axis}"} <= names
        assert f"EZ0{axis}" not in names
    assert {f"E{c}0panda_link0" for c in "XYZABC"} <= names  # the base's registration
    assert {f"E{c}0tool_point" for c in "XYZ"} <= names
    assert len(machine.terms) == 7 * 5 + 6 + 3


def test_exported_urdf_reproduces_the_fitted_machine_in_pinocchio(tmp_path):
    urdf, tool = robots_dir() / PANDA[0], PANDA[1]
    point = (0.0, 0.0, 103.4)
    machine = _import(tmp_path, urdf, tool, point, "location")
    rng = np.random.default_rng(7)
    values = {}
    for p in machine.parameters:  # a fitted machine: µm-to-mm translations, up to 2 mrad rotations
        values[p.symbol] = float(rng.uniform(-800, 800) if p.term[1] in "XYZ" else rng.uniform(-2000, 2000))
    fitted = with_values(machine, values)
    from machinedsl.robots.export import export_urdf

    result = export_urdf(fitted, str(urdf))
    out = tmp_path / "calibrated.urdf"
    out.write_text(result.text)
    inputs, _, qs = _random_joints(urdf, tool, 200, 2)
    model = pin.buildModelFromUrdf(str(out))
    theirs = result.registration @ _pinocchio_poses(model, qs, tool) @ result.tool_point
    ours = ExactModel(fitted).poses(inputs, errors=True)
    nominal = ExactModel(fitted).poses(inputs, errors=False)
    assert np.abs(ours[:, :3, 3] - nominal[:, :3, 3]).max() > 1.0  # the errors move the point by mm
    assert np.abs(ours[:, :3, 3] - theirs[:, :3, 3]).max() < 1e-6  # mm
    # everything but the rewritten origins is the same XML
    from lxml import etree

    a, b = etree.parse(str(urdf)).getroot(), etree.parse(str(out)).getroot()
    for x, y in zip(a.iter(), b.iter()):
        assert x.tag == y.tag
        if x.tag == "origin" and x.getparent().tag == "joint" and x.getparent().get("name") in result.changed:
            continue
        assert dict(x.attrib) == dict(y.attrib) and (x.text or "").strip() == (y.text or "").strip()
    assert "panda_joint1" in result.changed and "panda_finger_joint1" not in result.changed
    original, written = urdf.read_text(), out.read_text()
    assert written.splitlines()[0] == original.splitlines()[0]  # the declaration (and anything before <robot>) kept
    assert written.count("<!--") == original.count("<!--")


TWO_TREES = """<?xml version="1.0"?>
<robot name="r">
  <link name="a"/><link name="b"/><link name="c"/><link name="d"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="c"/><child link="d"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""
FLOATING = TWO_TREES.replace('<link name="c"/>', '').replace(  # j2 joins b and d, floating
    'name="j2" type="revolute"><parent link="c"/>', 'name="j2" type="floating"><parent link="b"/>')


@pytest.mark.parametrize("text, args, message", [
    ("this is not xml <", ["--tool", "b"], "bad.urdf:1:"),
    ("<robot name='r'><link name='a'/></robot", ["--tool", "a"], "bad.urdf:1:"),
    (TWO_TREES, ["--tool", "nowhere"], "--tool nowhere: no such link"),
    (TWO_TREES, ["--tool", "d", "--base", "a"], "bad.urdf:3: link 'd' is not connected to 'a'"),
    (TWO_TREES, ["--tool", "d"], "bad.urdf:3: the links form 2 trees (roots: a, c), not one: a disconnected tree"),
    (FLOATING, ["--tool", "d"], "bad.urdf:6: joint 'j2' is floating"),
])
def test_bad_urdf_is_a_located_one_line_error(tmp_path, capsys, text, args, message):
    bad = tmp_path / "bad.urdf"
    bad.write_text(text)
    assert main(["import-urdf", str(bad), *args, "-o", str(tmp_path / "x.machine")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x.machine").exists()


def test_a_mimic_joint_on_the_chain_is_refused_by_name(tmp_path, capsys):
    urdf = robots_dir() / PANDA[0]
    assert main(["import-urdf", str(urdf), "--tool", "panda_rightfinger", "-o", str(tmp_path / "x.machine")]) == 2
    err = capsys.readouterr().err.strip()
    assert f"{urdf}:" in err and "joint 'panda_finger_joint2' mimics 'panda_finger_joint1'" in err


def test_export_refuses_a_machine_that_was_not_fitted(tmp_path, capsys):
    urdf, tool = robots_dir() / PANDA[0], PANDA[1]
    _import(tmp_path, urdf, tool, errors="location")
    args = ["export-urdf", str(tmp_path / "robot.machine"), "--urdf", str(urdf), "-o", str(tmp_path / "c.urdf")]
    assert main(args) == 2
    assert "have no values: fit the machine first" in capsys.readouterr().err
    assert not (tmp_path / "c.urdf").exists()
