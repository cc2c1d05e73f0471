"""Seed 002: ca_head5 carries exactly the 37 error parameters of Table 1 — 6 motion errors for each of
X, Y, Z, C, A (30) and the 7 squareness errors, mapped as the file's header says."""

from __future__ import annotations

from conftest import MACHINES

from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.language import load_machine

# Table 1's 30 motion errors: δx(i), δy(i), δz(i), εx(i), εy(i), εz(i) for i = X, Y, Z, C, A
MOTION = {f"E{c}{axis}" for axis in "XYZCA" for c in "XYZABC"}
# the 7 squareness errors, as the header maps them
SQUARENESS = {
    "EC0X": "εxy (X slide turned about z relative to Y)",
    "EA0Z": "εyz (Z slide turned about x)",
    "EB0Z": "εxz (Z slide turned about y)",
    "EA0C": "εCx (C axis turned about x relative to Z)",
    "EB0C": "εCy (C axis turned about y relative to Z)",
    "EB0A": "εAy (A axis turned about y relative to C)",
    "EC0A": "εAz (A axis turned about z relative to C)",
}


def test_ca_head5_has_the_37_parameters_of_table_1():
    machine = load_machine(MACHINES / "ca_head5.machine")
    names = {t.name for t in machine.terms}
    assert len(machine.terms) == 37 and names == MOTION | set(SQUARENESS)
    for term in machine.terms:
        assert term.is_location == (term.name in SQUARENESS)
        if term.is_location:  # a squareness is one constant, fitted
            assert [u.model for u in term.models] == ["const"] and term.models[0].values is None
            assert not term.translational
    # the two rotary axes are in the tool chain, the three slides split as in Figures 1-3
    assert machine.axis_side("C") == machine.axis_side("A") == machine.axis_side("Z") == "tool"
    assert machine.axis_side("X") == machine.axis_side("Y") == "workpiece"
    assert machine.axis("C").direction == (0, 0, 1) and machine.axis("A").direction == (1, 0, 0)
    # and every one of them reaches the tool: each term's column is non-zero somewhere
    columns = FirstOrderModel(machine).columns({"X": 120.0, "Y": -80.0, "Z": -150.0, "C": 30.0, "A": 40.0})
    assert (abs(columns).max(axis=0) > 0).all()
