"""Seed 001 eq. 11: offline compensation by the inverse error matrices, checked against the exact model."""

from __future__ import annotations

import numpy as np
from conftest import MACHINES
from test_seed_001_kinematics import DEG, e_matrix, p_matrix, paper_pose, rot

from machinedsl.compensate.robot import inverse_error_compensation
from machinedsl.language import load_machine


def paper_modified(theta_deg) -> np.ndarray:
    """Eq. 11 typed from the paper: A1 E1⁻¹ A2 E2⁻¹ ... A6 E6⁻¹ A7."""
    t = p_matrix(0)
    for i in range(6):
        t = t @ np.linalg.inv(e_matrix(i)) @ rot("z", theta_deg[i] * DEG) @ p_matrix(i + 1)
    return t


def _targets(n: int = 20, seed: int = 0):
    machine = load_machine(MACHINES / "kr5.machine")
    lo = np.array([j.range[0] for j in machine.axes])
    hi = np.array([j.range[1] for j in machine.axes])
    theta = lo + (hi - lo) * (0.2 + 0.6 * np.random.default_rng(seed).random((n, 6)))
    return machine, theta, {f"A{i + 1}": theta[:, i] for i in range(6)}


def test_programmed_pose_is_the_papers_eq_11_and_the_controller_reaches_it():
    machine, theta, targets = _targets()
    result = inverse_error_compensation(machine, targets)
    for k, th in enumerate(theta):
        np.testing.assert_allclose(result.programmed_pose[k], paper_modified(th), atol=1e-9)
        np.testing.assert_allclose(result.target_pose[k], paper_pose(th, False), atol=1e-9)
    # the commanded axis positions, put through the paper's *nominal* product, give the programmed pose
    commanded = np.column_stack([result.commanded[f"A{i + 1}"] for i in range(6)])
    for k, th in enumerate(commanded):
        np.testing.assert_allclose(paper_pose(th, False), result.programmed_pose[k], atol=1e-8)
    # and the real robot (eq. 7 with Table 3) at those positions lands near the target
    after = np.array([paper_pose(th, True)[:3, 3] for th in commanded]) - result.target_pose[:, :3, 3]
    np.testing.assert_allclose(after * 1000, result.error_after[:, :3], atol=1e-5)


def test_inverse_error_compensation_leaves_only_a_second_order_error():
    machine, _, targets = _targets()
    base = {p.symbol: p.value for p in machine.parameters}
    worst = []
    for scale in (1.0, 0.5):
        result = inverse_error_compensation(machine, targets, {s: scale * v for s, v in base.items()})
        before = np.linalg.norm(result.error_before[:, :3], axis=1)
        after = np.linalg.norm(result.error_after[:, :3], axis=1)
        assert before.min() > 300 * scale  # µm: Table 3 moves the flange by 0.3–4 mm
        assert np.all(after < 0.02 * before)  # more than 98 % removed at every target (paper: up to 90 %)
        worst.append(after.max())
    assert 3.6 < worst[0] / worst[1] < 4.4  # halving the errors quarters the residual: second order
