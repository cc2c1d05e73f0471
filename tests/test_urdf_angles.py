"""Angles as URDF files write them (π/2 as 1.57079632679): the derivation is as small as with round angles, and
the exact chain's poses are those of the literal angles (checked against the independent reference,
tests/reference.py), within 1e-8 mm of the derived nominal.

kr5 is restated in rad, once with URDF-style angles and once with exact ``pi`` multiples."""

from __future__ import annotations

import re

import numpy as np
import reference as ref
import sympy as sp

from machinedsl.kinematics.chain import turn_angle
from machinedsl.kinematics.derive import derive
from machinedsl.kinematics.exact import ExactModel
from machinedsl.language import load_machine, parse_machine

URDF = {"180": "3.14159265359", "90": "1.57079632679", "-90": "-1.57079632679"}
EXACT = {"180": "pi", "90": "pi/2", "-90": "-pi/2"}


def kr5_in_rad(angles: dict[str, str]) -> str:
    """machines/kr5.machine with positions and turns in rad, the turns spelled by ``angles``."""
    text = load_machine("machines/kr5.machine").source.replace("angle deg", "angle rad")
    text = re.sub(r"turn ([xyz]) (-?\d+)", lambda m: f"turn {m.group(1)} {angles[m.group(2)]}", text)
    return re.sub(r"range (-?\d+) \.\. (-?\d+)",
                  lambda m: f"range {np.radians(float(m.group(1))):.6f} .. {np.radians(float(m.group(2))):.6f}", text)


def test_urdf_angles_derive_the_same_expressions_as_exact_ones():
    urdf = derive(parse_machine(kr5_in_rad(URDF), "kr5_urdf.machine"))
    exact = derive(parse_machine(kr5_in_rad(EXACT), "kr5_exact.machine"))
    assert urdf.columns == exact.columns
    assert urdf.nominal == exact.nominal


def test_urdf_angles_give_the_poses_of_the_angles_as_written():
    machine = parse_machine(kr5_in_rad(URDF), "kr5_urdf.machine")
    rng = np.random.default_rng(3)
    rows = [{a: rng.uniform(-2.0, 2.0) for a in machine.axis_names} for _ in range(20)]
    # the reference with the literal URDF angles (not 90°): 5e-12 rad apart, nothing a machine resolves
    def joint(j):  # the machine file's joint as the reference writes it, turns as parsed (1.57079632679 rad)
        at, turns = [float(c) for c in j.at], [(ax, np.degrees(float(v))) for ax, v in j.turn]
        return ref.rotary(j.axis, (0, 0, 1), at, turns) if j.is_axis else ref.fixed(at, turns)

    literal = ref.Machine(tool=tuple(joint(j) for j in machine.chain_to(machine.tool)))
    package = ExactModel(machine).poses({a: np.array([r[a] for r in rows]) for a in machine.axis_names}, errors=False)
    for k, row in enumerate(rows):
        expected = ref.pose(literal, {a: np.degrees(v) for a, v in row.items()})
        assert np.abs(package[k] - expected).max() < 1e-9  # mm (the arm reaches ~1 m)
    # the derived (first-order) nominal takes the turns as exact multiples of 90°: 5e-12 rad apart
    nominal = sp.lambdify([sp.Symbol(a, real=True) for a in machine.axis_names], derive(machine).nominal[:3, 3], "numpy")
    derived = np.array([np.ravel(nominal(*[r[a] for a in machine.axis_names])) for r in rows])
    assert 0 < np.abs(derived - package[:, :3, 3]).max() < 1e-8


def test_an_angle_off_a_round_one_is_kept_as_written():
    assert turn_angle(sp.Rational("1.57079632679")) == sp.pi / 2  # 5e-12 rad off: taken as π/2
    assert turn_angle(sp.Rational("1.5708")) == sp.Rational("1.5708")  # 3.7e-6 rad off: kept
    assert turn_angle(sp.Symbol("a") + 1) == sp.Symbol("a") + 1  # with params: kept
    text = kr5_in_rad(URDF).replace("turn x 1.57079632679   range", "turn x 1.5708   range", 1)
    assert text != kr5_in_rad(URDF)
    machine = parse_machine(text, "kr5_off.machine")
    q = {a: np.array([0.3]) for a in machine.axis_names}
    off = ExactModel(machine).poses(q, errors=False)[0]
    round_ = ExactModel(parse_machine(kr5_in_rad(URDF), "kr5_urdf.machine")).poses(q, errors=False)[0]
    # the placement turned 3.7e-6 rad more about x moves the flange by µm over the arm's ~1 m: not snapped
    assert 1e-4 < np.abs(off[:3, 3] - round_[:3, 3]).max() < 1e-2
