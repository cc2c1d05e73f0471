"""Seed 001 (KUKA KR5): the forward kinematics of Table 1 (eq. 1–3) and with the 30 errors of Table 3 (eq. 5–7).

The reference is built here directly from the paper's formulas, in numpy, with the numbers typed from its
tables — nothing is taken from machinedsl — and compared with ``ExactModel(kr5).poses(..., rotation="xyz")``.
"""

from __future__ import annotations

import numpy as np
from conftest import MACHINES

from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.kinematics.exact import ExactModel
from machinedsl.language import load_machine

DEG = np.pi / 180

# Table 1: per link (rotation axis, angle in deg), translation (mm); P_i = Trans(d)·Rot(...) (eq. 1)
TABLE_1 = [
    ("x", 180, (0, 0, 225)),
    ("x", 90, (180, 120, -175)),
    ("z", -90, (600, 0, -15)),
    ("x", 90, (120, 413.5, 135)),
    ("x", -90, (0, 0, -206.5)),
    ("x", 90, (0, 108.8, 0)),
    ("y", 180, (0, 0, -6.2)),
]
# Table 3: e_β, e_γ (deg), e_x, e_y, e_z (mm) per joint
TABLE_3 = [
    (-0.0331, 0.0218, -0.3702, -0.7174, -0.0005),
    (0.1813, 0.0068, -0.4168, 0.3069, 0.0014),
    (-0.0069, 0.0034, 0.9521, 0.5143, 0.0001),
    (-0.0295, 0.0031, 0.3414, -0.2313, 0.0002),
    (-0.0198, 0.0361, 0.4848, 0.3526, 0.0004),
    (-0.0129, 0.0772, -0.4767, -0.4767, 0.0007),
]


def rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    m = np.eye(4)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def trans(d) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = d
    return m


def p_matrix(i: int) -> np.ndarray:
    axis, angle, d = TABLE_1[i]
    return trans(d) @ rot(axis, angle * DEG)


def e_matrix(i: int, scale: float = 1.0) -> np.ndarray:
    """Eq. 6 as printed (e_β, e_γ converted from deg)."""
    eb, eg, ex, ey, ez = (scale * v for v in TABLE_3[i])
    b, g = eb * DEG, eg * DEG
    cb, sb, cg, sg = np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    return np.array([[cb, 0, sb, ex], [sb * sg, cg, -cb * sg, ey], [-sb * cg, sg, cb * cg, ez], [0, 0, 0, 1.0]])


def paper_pose(theta_deg, with_errors: bool, scale: float = 1.0) -> np.ndarray:
    """T = A1 A2 ... A7 (eq. 3) or A1 E1 A2 E2 ... A6 E6 A7 (eq. 7); A1 = P_0, A_{i+1} = Rot(z, θ_i) P_i (eq. 2)."""
    t = p_matrix(0)
    for i in range(6):
        if with_errors:
            t = t @ e_matrix(i, scale)
        t = t @ rot("z", theta_deg[i] * DEG) @ p_matrix(i + 1)
    return t


def _poses(n: int, seed: int = 1) -> np.ndarray:
    machine = load_machine(MACHINES / "kr5.machine")
    rng = np.random.default_rng(seed)
    lo = np.array([j.range[0] for j in machine.axes])
    hi = np.array([j.range[1] for j in machine.axes])
    return machine, lo + (hi - lo) * rng.random((n, 6))


def test_kr5_nominal_and_error_kinematics_match_the_papers_product_exactly():
    machine, thetas = _poses(40)
    model = ExactModel(machine)
    inputs = {f"A{i + 1}": thetas[:, i] for i in range(6)}
    nominal = model.poses(inputs, errors=False)
    actual = model.poses(inputs, rotation="xyz")
    for k, theta in enumerate(thetas):
        np.testing.assert_allclose(nominal[k], paper_pose(theta, False), rtol=0, atol=1e-9)
        np.testing.assert_allclose(actual[k], paper_pose(theta, True), rtol=0, atol=1e-9)
    # the errors matter: Table 3 moves the flange by about a millimetre (not a vacuous comparison)
    moved = np.linalg.norm(actual[:, :3, 3] - nominal[:, :3, 3], axis=-1)
    assert moved.min() > 0.1 and moved.max() < 10


def test_kr5_first_order_model_agrees_with_the_exact_product_to_second_order():
    machine, thetas = _poses(25, seed=2)
    inputs = {f"A{i + 1}": thetas[:, i] for i in range(6)}
    first = FirstOrderModel(machine)
    exact = ExactModel(machine)
    symbols = [p.symbol for p in machine.parameters]
    base = {p.symbol: p.value for p in machine.parameters}
    gaps = []
    for scale in (1.0, 0.5, 0.25):
        values = {s: scale * base[s] for s in symbols}
        e1 = first.error(inputs, values)[..., :3]  # µm
        # exact position error with the paper's E_i (Rx·Ry), from the paper's own product
        scaled = np.array([paper_pose(th, True, scale)[:3, 3] - paper_pose(th, False)[:3, 3] for th in thetas]) * 1000
        np.testing.assert_allclose(exact.error(inputs, values, rotation="xyz")[..., :3], scaled, atol=1e-6)
        gaps.append(np.abs(e1 - scaled).max())
        assert gaps[-1] < 0.02 * np.abs(scaled).max()  # first order: within 2 % of errors of ~1 mm
    # halving every error divides the first-order model's miss by four: it is exact to first order
    assert 3.5 < gaps[0] / gaps[1] < 4.5 and 3.5 < gaps[1] / gaps[2] < 4.5
