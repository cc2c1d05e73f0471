"""Issue 13 item 4: an over-parameterised model stays honest (KR5 with all 36 location errors declared).

Data from tests/reference.py (plain numpy): training poses move A2 and A3 over their ranges and A1, A4, A5, A6
within ±2°; the held-out poses move every joint over its range. Once without and once with an unmodelled
gravity-like sag as large as the noise. The oracle fits, by least squares, only the parameters the training data
identify (pivoted QR of the reference's own Jacobian, parameters at their prior size determined to t > 3).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from machinedsl.identify.fit import fit
from machinedsl.identify.fitted_file import fitted_text
from machinedsl.language import parse_machine
from machinedsl.measure import parse_measurements
from tests import reference as ref

JOINTS = ("A1", "A2", "A3", "A4", "A5", "A6")
COMPONENTS = ("ex", "ey", "ez", "ea", "eb", "ec")
NOISE = (20.0, 20.0, 20.0, 50.0, 50.0, 50.0)  # µm, µrad
SIZE = (300.0, 300.0, 300.0, 500.0, 500.0, 500.0)  # uniform ± of the true location errors, µm and µrad

MODEL = """# KR5 (machines/kr5.machine's geometry) with every location error of every joint declared, to be fitted
machine kr5_all "KR5, all 36 location errors" {
    units length mm, angle deg, error um, tilt urad
    base base
    workpiece world on base
    rotary A1: link1 on base  about +z  at (0, 0, 225)            turn x 180  range -170 .. 170
    rotary A2: link2 on link1 about +z  at (180, 120, -175)       turn x 90   range -190 .. 45
    rotary A3: link3 on link2 about +z  at (600, 0, -15)          turn z -90  range -120 .. 156
    rotary A4: link4 on link3 about +z  at (120, 413.5, 135)      turn x 90   range -185 .. 185
    rotary A5: link5 on link4 about +z  at (0, 0, -206.5)         turn x -90  range -120 .. 120
    rotary A6: link6 on link5 about +z  at (0, 108.8, 0)          turn x 90   range -350 .. 350
    tool flange on link6 at (0, 0, -6.2) turn y 180
""" + "\n".join(f"    errors {j} {{ " + "; ".join(f"E{c}0{j} = const" for c in "XYZABC") + " }" for j in JOINTS) + "\n}\n"


def _truth(seed: int = 11) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.uniform(-np.array(SIZE), SIZE) for _ in JOINTS])


def _errors(values: np.ndarray) -> ref.Errors:
    return ref.Errors(location={j: ref.Small(*values[6 * k:6 * k + 6]) for k, j in enumerate(JOINTS)})


def _poses(n: int, seed: int, still_deg: float | None) -> list[dict[str, float]]:
    """Poses; with ``still_deg`` A1, A4, A5, A6 stay within ± that (training), else every joint over its range."""
    rng = np.random.default_rng(seed)
    ranges = ref.kr5().ranges
    return [{j: float(rng.uniform(-still_deg, still_deg) if still_deg and j not in ("A2", "A3")
                      else rng.uniform(*ranges[j]))
             for j in JOINTS} for _ in range(n)]


def _measured(poses, values, sag_um: float) -> np.ndarray:
    """(n, 6) the deviations an instrument sees (no noise): the true location errors plus the unmodelled sag."""
    return ref.errors_at(ref.kr5(), poses, _errors(values)) + np.array([ref.gravity_sag(q, sag_um) for q in poses])


def _csv(poses, e: np.ndarray) -> str:
    lines = [",".join(JOINTS + COMPONENTS)]
    lines += [",".join(repr(float(v)) for v in [q[j] for j in JOINTS] + list(row)) for q, row in zip(poses, e)]
    return "\n".join(lines) + "\n"


def _position_rms(actual: np.ndarray, predicted: np.ndarray) -> float:
    """RMS of the position-error norm on held-out poses after the instrument's zero offsets (the mean)."""
    d = actual[:, :3] - predicted[:, :3]
    d = d - d.mean(axis=0)
    return float(np.sqrt(np.mean(np.sum(d**2, axis=1))))


def _oracle(poses, e: np.ndarray) -> np.ndarray:
    """Least squares over only the parameters identifiable from these poses (the reference's own Jacobian,
    offsets per component fitted alongside), refined twice against the reference's exact chain."""
    w = 1.0 / np.array(NOISE)
    jac = np.vstack([ref.location_jacobian(ref.kr5(), q) * w[:, None] for q in poses])  # (6n, 36)
    offsets = np.vstack([np.diag(w)] * len(poses))
    prior = np.tile(SIZE, 6) / np.sqrt(3.0)  # rms of the uniform truth
    q_basis, _ = np.linalg.qr(offsets)
    projected = jac - q_basis @ (q_basis.T @ jac)
    _, r, piv = scipy.linalg.qr(projected * prior, mode="economic", pivoting=True)
    chosen = piv[: int(np.sum(np.abs(np.diag(r)) > 3.0))]
    design = np.hstack([jac[:, chosen], offsets])
    x = np.zeros(36)
    for _ in range(3):
        residual = ((e - ref.errors_at(ref.kr5(), poses, _errors(x))) * w).ravel()
        step = np.linalg.lstsq(design, residual, rcond=None)[0]
        x[chosen] += step[: len(chosen)]
    return x


@pytest.mark.parametrize(("still_deg", "sag_um"), [(2.0, 0.0), (2.0, 20.0), (0.05, 20.0)],
                         ids=["2deg-no-unmodelled-effect", "2deg-unmodelled-sag", "0.05deg-unmodelled-sag"])
def test_kr5_all_location_errors_stay_honest(still_deg, sag_um):
    """(0.05°: the joints that "stay" barely move — plain least squares there predicted the held-out poses 4.8×
    worse than the nominal robot.)"""
    truth = _truth()
    training = _poses(800 if still_deg > 1 else 1700, 1, still_deg)
    rng = np.random.default_rng(7)
    e_train = _measured(training, truth, sag_um) + rng.normal(0.0, NOISE, (len(training), 6))
    held_out = _poses(200, 2, None)
    e_held = _measured(held_out, truth, sag_um)

    machine = parse_machine(MODEL, "kr5_all.machine")
    result = fit(machine, parse_measurements(_csv(training, e_train), machine, "train.csv"))
    values = result.values()
    fitted = np.array([values[f"E{c}0{j}_v"] for j in JOINTS for c in "XYZABC"])
    rms_fit = _position_rms(e_held, ref.errors_at(ref.kr5(), held_out, _errors(fitted)))
    rms_nominal = _position_rms(e_held, np.zeros_like(e_held))
    rms_oracle = _position_rms(e_held, ref.errors_at(ref.kr5(), held_out, _errors(_oracle(training, e_train))))

    print(f"held-out position rms: fit {rms_fit:.1f} um, oracle {rms_oracle:.1f} um, nominal {rms_nominal:.1f} um, "
          f"largest value {np.max(np.abs(fitted)):.1f} (truth {np.max(np.abs(truth)):.1f})")
    assert rms_fit <= 1.3 * rms_oracle, (rms_fit, rms_oracle)
    assert rms_fit < rms_nominal, (rms_fit, rms_nominal)
    assert np.max(np.abs(fitted)) <= 10 * np.max(np.abs(truth)), np.max(np.abs(fitted))
    # the directions the data do not determine are named, by their dominant parameters
    directions = result.identifiability["directions"]
    assert all(d["dominant"] and d["dominant"][0][0].startswith("E") for d in directions)

    again = parse_machine(fitted_text(result), "kr5_all.fitted.machine")
    refit = fit(again, parse_measurements(_csv(training, e_train), again, "train.csv"))
    assert refit.rms_after == pytest.approx(result.rms_after, rel=1e-9)
    assert not refit.parameters


def _instrument_csv(poses, values, sag_um: float, placement: np.ndarray, rng: np.random.Generator | None) -> str:
    """Tracker readings: the flange point (σ 20 µm) and orientation (σ 50 µrad) in the tracker's frame; without
    ``rng``, the readings without noise."""
    from scipy.spatial.transform import Rotation

    lines = ["# instrument: on world", ",".join(JOINTS + ("x", "y", "z", "qw", "qx", "qy", "qz"))]
    for q in poses:
        t = ref.pose(ref.kr5(), q, _errors(values))
        t[:3, 3] += ref.gravity_sag(q, sag_um)[:3] * ref.UM
        local = np.linalg.inv(placement) @ t
        point, turn = local[:3, 3], np.zeros(3)
        if rng is not None:
            point = point + rng.normal(0.0, NOISE[0] * ref.UM, 3)
            turn = rng.normal(0.0, NOISE[3] * ref.URAD, 3)
        spin = ref.rot(turn, np.linalg.norm(turn))[:3, :3] if np.any(turn) else np.eye(3)
        x, y, z, w = Rotation.from_matrix(spin @ local[:3, :3]).as_quat()
        lines.append(",".join(repr(float(v)) for v in [q[j] for j in JOINTS] + list(point) + [w, x, y, z]))
    return "\n".join(lines) + "\n"


def _readings(text: str) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) points (mm) and (n, 3, 3) rotations of an ``_instrument_csv`` text, read back with numpy only."""
    from scipy.spatial.transform import Rotation

    rows = np.array([[float(v) for v in line.split(",")] for line in text.splitlines()[2:]])
    w, x, y, z = rows[:, 9:13].T
    return rows[:, 6:9], Rotation.from_quat(np.column_stack([x, y, z, w])).as_matrix()


def _kabsch(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The rigid 4×4 that maps the (n, 3) ``source`` points onto ``target`` in least squares (Kabsch)."""
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - cs).T @ (target - ct))
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])
    r = vt.T @ d @ u.T
    return ref.trans(ct - r @ cs) @ np.block([[r, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]])


def _flange_points(poses, values) -> np.ndarray:
    return np.array([ref.pose(ref.kr5(), q, _errors(values))[:3, 3] for q in poses])


def _registered_rms(poses, values, points: np.ndarray) -> float:
    """Held-out position-error rms (µm) of the robot with ``values``: the tracker's points registered onto the
    predicted flange points (the placement is all that is fitted), rms of what is left."""
    predicted = _flange_points(poses, values)
    mapped = (_kabsch(points, predicted) @ np.column_stack([points, np.ones(len(points))]).T).T[:, :3]
    return float(np.sqrt(np.mean(np.sum((mapped - predicted) ** 2, axis=1)))) / ref.UM


def _tracker_oracle(poses, points: np.ndarray, turns: np.ndarray) -> np.ndarray:
    """Least squares over only the parameters the tracker readings identify, with the tracker's placement fitted
    alongside: Gauss–Newton on the reference's exact chain, the placement updated as a small twist in the world
    frame (position d + θ × w, orientation θ), started from a Kabsch registration on the nominal points."""
    w = 1.0 / np.array(NOISE)
    x = np.zeros(36)
    placement = _kabsch(points, _flange_points(poses, x))
    jac = np.vstack([ref.location_jacobian(ref.kr5(), q) * w[:, None] for q in poses])  # (6n, 36)

    def deviations(placement):
        world = np.einsum("ij,nj->ni", placement[:3, :3], points) + placement[:3, 3]
        return world, np.vstack([
            np.concatenate([(p - t[:3, 3]) / ref.UM,
                            ref.rotvec(placement[:3, :3] @ r @ t[:3, :3].T) / ref.URAD])
            for p, r, t in zip(world, turns, (ref.pose(ref.kr5(), q, _errors(x)) for q in poses))])

    def twist_columns(world):
        blocks = []
        for p in world:
            g = np.eye(6)
            g[:3, 3:] = -np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]]) * ref.URAD / ref.UM
            blocks.append(g * w[:, None])
        return np.vstack(blocks)

    world, _ = deviations(placement)
    g = twist_columns(world)
    q_basis, _ = np.linalg.qr(g)
    projected = jac - q_basis @ (q_basis.T @ jac)
    _, r, piv = scipy.linalg.qr(projected * np.tile(SIZE, 6) / np.sqrt(3.0), mode="economic", pivoting=True)
    chosen = piv[: int(np.sum(np.abs(np.diag(r)) > 3.0))]
    for _ in range(4):
        world, e = deviations(placement)
        step = np.linalg.lstsq(np.hstack([jac[:, chosen], -twist_columns(world)]), (e * w).ravel(), rcond=None)[0]
        x[chosen] += step[: len(chosen)]
        d, theta = step[len(chosen):len(chosen) + 3], step[len(chosen) + 3:]
        placement = ref.trans(d * ref.UM) @ ref.rot(theta, np.linalg.norm(theta * ref.URAD)) @ placement
    return x


@pytest.mark.parametrize("sag_um", [0.0, 20.0], ids=["no-unmodelled-effect", "unmodelled-sag"])
def test_kr5_in_a_tracker_frame_reaches_the_oracle(sag_um):
    """The robot measured as a tracker would: points and quaternions in a frame 2 m away, turned 30° about z and
    tilted 0.5 mrad, A1, A4, A5, A6 within ±2°. A1's six location errors act like a move of the tracker and are
    named so. On held-out poses moving every joint (the placement registered, nothing of the machine fitted) the fit
    is within 1.3× of the oracle on the same readings and better than the nominal robot; no fitted value exceeds 10×
    the largest true error; fitting the written file again gives the same rms."""
    placement = ref.trans((2000.0, 300.0, -100.0)) @ ref.rot((0, 0, 1), np.radians(30)) @ ref.rot((1, 0, 0), 0.5e-3)
    truth = _truth()
    training, held_out = _poses(800, 1, 2.0), _poses(200, 2, None)
    train_text = _instrument_csv(training, truth, sag_um, placement, np.random.default_rng(7))
    held_points, _ = _readings(_instrument_csv(held_out, truth, sag_um, placement, None))

    machine = parse_machine(MODEL, "kr5_all.machine")
    result = fit(machine, parse_measurements(train_text, machine, "tracker.csv"))
    status = {r.parameter.symbol: r for r in result.parameters}
    for c in "XYZABC":
        assert status[f"E{c}0A1_v"].status == "aliased"
        assert status[f"E{c}0A1_v"].aliases == ("instrument placement",)
    values = result.values()
    fitted = np.array([values[f"E{c}0{j}_v"] for j in JOINTS for c in "XYZABC"])
    rms_fit = _registered_rms(held_out, fitted, held_points)
    rms_oracle = _registered_rms(held_out, _tracker_oracle(training, *_readings(train_text)), held_points)
    rms_nominal = _registered_rms(held_out, np.zeros(36), held_points)
    print(f"held-out position rms (tracker frame): fit {rms_fit:.1f} um, oracle {rms_oracle:.1f} um, "
          f"nominal {rms_nominal:.1f} um, largest value {np.max(np.abs(fitted)):.1f} (truth {np.max(np.abs(truth)):.1f})")
    assert rms_fit <= 1.3 * rms_oracle, (rms_fit, rms_oracle)
    assert rms_fit < rms_nominal, (rms_fit, rms_nominal)
    assert np.max(np.abs(fitted)) <= 10 * np.max(np.abs(truth)), np.max(np.abs(fitted))

    again = parse_machine(fitted_text(result), "kr5_all.fitted.machine")
    refit = fit(again, parse_measurements(train_text, again, "tracker.csv"))
    assert refit.rms_after == pytest.approx(result.rms_after, rel=1e-6)
    assert not refit.parameters
