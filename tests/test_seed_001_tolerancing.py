"""Seed 001 §4.3: Table 4 (tolerancing) reproduced from Table 3 (errors) through eq. 8, 20; eq. 9–10 checked.

The paper does not print the depths l. Solving eq. 8 for l with Table 3's tilts and Table 4's δ gives, per
joint, an interval of depths consistent with δ's four printed decimals; each holds one round number, the
depth used here: l = 50, 55, 10, 28, 12, 12 mm for joints 1–6. All six δ then match to the printed
precision (joint 3's δ has only two significant digits, so its l is loose: 9.3–10.1 mm). The position
columns of Table 4 are Table 3's e_x, e_y, e_z unchanged.
"""

from __future__ import annotations

import math

import pytest
from conftest import MACHINES

from machinedsl.identify.tolerancing import (
    direction_tolerance,
    format_table,
    joint_tolerances,
    tilt_angle,
    tilts_from_tolerance,
    tolerance_depth,
)
from machinedsl.language import load_machine

# typed from the paper: Table 3 (e_β, e_γ in deg) and Table 4 (δ, x, y, z in mm)
TABLE_3_TILTS = [(-0.0331, 0.0218), (0.1813, 0.0068), (-0.0069, 0.0034), (-0.0295, 0.0031), (-0.0198, 0.0361),
                 (-0.0129, 0.0772)]
TABLE_4 = [
    (0.0346, -0.3702, -0.7174, -0.0005),
    (0.1742, -0.4168, 0.3069, 0.0014),
    (0.0013, 0.9521, 0.5143, 0.0001),
    (0.0145, 0.3414, -0.2313, 0.0002),
    (0.0086, 0.4848, 0.3526, 0.0004),
    (0.0164, -0.4767, -0.4767, 0.0007),
]
DEPTHS = {"A1": 50, "A2": 55, "A3": 10, "A4": 28, "A5": 12, "A6": 12}  # mm, derived below


def test_the_depths_follow_from_the_papers_numbers():
    for (eb, eg), row, depth in zip(TABLE_3_TILTS, TABLE_4, DEPTHS.values()):
        theta = math.radians(tilt_angle(eb, eg))
        lo = tolerance_depth(row[0] - 0.00005, theta)
        hi = tolerance_depth(row[0] + 0.00005, theta)
        assert lo <= depth <= hi, (depth, lo, hi)
        assert [n for n in range(1, 100) if lo <= n <= hi] == [depth]  # the one round depth


def test_table_4_reproduced_from_table_3():
    machine = load_machine(MACHINES / "kr5.machine")  # holds Table 3 as EA0 = e_γ, EB0 = e_β (deg), EX0.. (mm)
    rows = joint_tolerances(machine, DEPTHS)
    for row, printed in zip(rows, TABLE_4):
        assert round(row.delta, 4) == pytest.approx(printed[0], abs=1e-12), (row.axis, row.delta)
        assert tuple(round(v, 4) for v in row.position) == pytest.approx(printed[1:], abs=1e-12)
    text = format_table(rows)
    assert "A2" in text and "0.1742" in text and "-0.7174" in text


def test_eq_9_10_round_trip_and_agree_with_eq_8_to_first_order():
    for eb, eg in TABLE_3_TILTS:
        b, g = math.radians(eb), math.radians(eg)
        delta, mu = direction_tolerance(b, g, 40.0)
        back = tilts_from_tolerance(delta, mu, 40.0)
        assert back == pytest.approx((b, g), abs=1e-15)
        eq8 = 40.0 * math.tan(tilt_angle(b, g))
        assert abs(delta - eq8) < 1e-5 * eq8  # the two definitions differ only at third order in the tilt
