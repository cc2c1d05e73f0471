"""Issue 14 item 1: candidates that explain each other are one group, named by the simplest physical reading.

Data from tests/reference.py (plain 4×4 transforms): XY ballbar circles of a vmc3-like machine with a 30 µrad X–Y
squareness. At one height the squareness, an X roll (EAX, Abbe arm = the tool's height) and a Y pitch (EBY) move the
tool alike; the group must be named by the squareness and list the other two.
"""

from __future__ import annotations

import numpy as np

from machinedsl.identify.candidates import Candidate
from machinedsl.identify.diagnose import diagnose
from machinedsl.identify.groups import choose, mutual, simplicity
from machinedsl.language import parse_machine
from machinedsl.measure import parse_measurements
from machinedsl.terms.call import ModelCall
from tests import reference as ref

MODEL = """machine m3 "three-axis, positioning only" {
    units length mm, angle deg, error um, tilt urad
    base bed
    linear Y: saddle on bed    along -y  range -250 .. 250
    linear X: table  on saddle along -x  range -400 .. 400
    linear Z: head   on bed    along +z  at (0, 0, 450) range -350 .. 0
    workpiece part on table at (0, 0, 80)
    tool tip on head at (0, 0, -120)
    errors { EXX = poly(1); EYY = poly(1) }
}
"""
SQUARENESS = ref.Errors(location={"X": ref.Small(ec=30.0)})
NOISE = 0.5


def ballbar_text(seed: int = 1, z: float = -100.0, centre=(50.0, 20.0)) -> str:
    """XY circles of radius 150 mm, both directions, 72 points each, read along u, one line per direction."""
    rng = np.random.default_rng(seed)
    machine = ref.vmc3()
    mid = {"X": centre[0], "Y": centre[1], "Z": z}
    c = ref.pose(machine, mid)[:3, 3]
    lines = ["# units: length mm, angle deg, error um, tilt urad", "X,Y,Z,dir_X,dir_Y,line,ux,uy,uz,e"]
    for sense, name in ((1.0, "ccw"), (-1.0, "cw")):
        for k in range(72):
            phi = sense * 2 * np.pi * (k + 0.5) / 72
            q = {"X": mid["X"] + 150 * np.cos(phi), "Y": mid["Y"] + 150 * np.sin(phi), "Z": z}
            d = {"X": -sense * np.sign(np.sin(phi)) or 1.0, "Y": sense * np.sign(np.cos(phi)) or 1.0}
            p = ref.pose(machine, q)[:3, 3]
            u = (p - c) / np.linalg.norm(p - c)
            e = float(u @ ref.error(machine, q, SQUARENESS, d)[:3]) + 2.0 + rng.normal(0, NOISE)
            lines.append(",".join(repr(float(v)) for v in (q["X"], q["Y"], q["Z"], d["X"], d["Y"])) + f",{name},"
                         + ",".join(repr(float(v)) for v in (*u, e)))
    return "\n".join(lines) + "\n"


def test_ballbar_squareness_named_first_with_its_group():
    machine = parse_machine(MODEL, "m3.machine")
    d = diagnose(machine, parse_measurements(ballbar_text(), machine, "ballbar.csv"))
    first = d.missing[0]
    assert first.candidate.label == "EC0X = const"
    assert {"EAX = poly(1)", "EBY = poly(1)"} <= set(first.group), first.group
    out = d.to_json()
    assert out["groups"][0]["name"] == "EC0X = const"
    assert set(out["groups"][0]["members"]) == set(first.group)
    assert out["missing"][0]["group"] == list(first.group)


def _cand(term: str, model: str, kind: str, *args: float) -> Candidate:
    return Candidate(term, term[-1], term[1], "0" in term, ModelCall(model, args), kind, "", True)


def test_group_named_by_the_simplest_reading_not_the_best_fit():
    """A motion error that fits a hair better than a squareness and a backlash of the same group: the squareness
    names it, then backlash, then the motion errors by number of parameters and order."""
    cands = [_cand("EYX", "poly", "motion error", 2), _cand("EC0X", "const", "squareness"),
             _cand("EXX", "backlash", "backlash"), _cand("EAX", "poly", "motion error", 1),
             _cand("EZX", "poly", "motion error", 1)]
    dof = {0: 2, 1: 1, 2: 1, 3: 1, 4: 1}
    bic = {0: -400.0, 1: -399.0, 2: -398.5, 3: -399.5, 4: -100.0}
    # j explains fraction[j] of its own directions; EZX (4) shares only half with the best
    overlap = mutual({1: 1.0, 2: 0.99, 3: 0.995, 4: 0.5}, {1: 1, 2: 1, 3: 1, 4: 1}, 2)
    assert overlap[1] == 0.5  # one direction of the best's two: half of each other
    overlap = mutual({1: 1.0, 2: 0.99, 3: 0.995, 4: 0.5}, {1: 1, 2: 1, 3: 1, 4: 1}, 1)
    choice = choose(0, cands, dof, {j: True for j in dof}, overlap, bic)
    assert choice.named == 1
    assert choice.members == (2, 3, 0)
    assert simplicity(cands[3], 1) < simplicity(cands[0], 2)
    # a simpler member that does not pass the stopping rule by itself does not name the group
    choice = choose(0, cands, dof, {0: True, 1: False, 2: False, 3: True, 4: True}, overlap, bic)
    assert choice.named == 3 and 1 in choice.members
