"""Seed 000: the TW differential-motion matrices of the grinder's bodies (the foundation issue's must-show).

The matrices are typed from the paper in tests/test_seed_000_grinder.py. Eq. 19 as printed has `z` in
row 2, column 4 (repeated from eq. 18); the tool relative to the bed is (x, 0, 0) there, so the entry is 0.
"""

from __future__ import annotations

import json
import subprocess
import sys

import sympy as sp
from conftest import MACHINES
from test_seed_000_grinder import EQ18, EQ19, EQ20  # typed from the paper there

from machinedsl import load_machine
from machinedsl.kinematics.derive import tw_matrices

X, Z, B = sp.symbols("X Z B", real=True)


def test_tw_matrices_equal_eq_18_19_20():
    tw = tw_matrices(load_machine(MACHINES / "b2k3032_grinder.machine"))
    for body, expected in (("zslide", EQ18), ("bed", EQ19), ("xslide", EQ20)):
        assert sp.simplify(tw[body] - expected) == sp.zeros(6, 6), body
    assert tw["turntable"] == sp.eye(6)  # eq. 21: TW[M_b^t] = E6 (the tool sits on the B turntable)
    assert tw["bed"][1, 3] == 0  # not the printed z


def test_derive_json_gives_the_tw_matrices_as_sympy_strings():
    out = subprocess.run([sys.executable, "-m", "machinedsl", "derive", str(MACHINES / "b2k3032_grinder.machine"),
                          "--frame", "tool", "--format", "json"], capture_output=True, text=True, check=True)
    data = json.loads(out.stdout)
    names = {"X": X, "Z": Z, "B": B}
    parsed = sp.Matrix([[sp.sympify(e, locals=names) for e in row] for row in data["tw"]["zslide"]])
    assert sp.simplify(parsed - EQ18) == sp.zeros(6, 6)
    assert set(data["error"]) == {"ex", "ey", "ez", "ea", "eb", "ec"}
