"""Seed methods that run through fit, compensate and sensitivity (issue 6 items beyond the core)."""

from __future__ import annotations

import numpy as np
from conftest import MACHINES

from machinedsl import parse_machine
from machinedsl.compensate.points import correct
from machinedsl.compensate.sensitivity import influences
from machinedsl.identify.fit import fit
from machinedsl.measure import parse_measurements

# ---- seed 002: the ranking does not depend on the unit a parameter is written in ------------------------------


def test_sensitivity_ranking_is_invariant_to_a_parameters_unit():
    text = (MACHINES / "ca_head5.machine").read_text()
    um_rad = parse_machine(text, "a.machine")
    rng = np.random.default_rng(2)
    values = {p.symbol: float(rng.uniform(0.5, 5.0)) / 300.0 ** (p.unit.count("/mm") + p.unit.count("/deg"))
              for p in um_rad.parameters}
    ranked = [r.symbol for r in influences(um_rad, values, per_axis=4)]
    # the same machine with translations in mm and tilts in mrad: every value rescaled, the ranking unchanged
    milli = parse_machine(text.replace("error um, tilt urad", "error mm, tilt mrad"), "b.machine")
    scaled = {k: v / 1000 for k, v in values.items()}
    rows = influences(milli, scaled, per_axis=4)
    assert [r.symbol for r in rows] == ranked
    first = {r.symbol: r.max_position for r in influences(um_rad, values, per_axis=4)}
    assert all(abs(r.max_position - first[r.symbol]) <= 1e-9 * max(1.0, first[r.symbol]) for r in rows)


# ---- seed 000: sum-of-sines fit of eq. 24's δx(x), with the paper's goodness figures ---------------------------
SINES = """machine x1 {
    units length m, angle rad, error um, tilt urad
    base bed
    linear X: xslide on bed along +x range 0 .. 0.365
    tool wheel on xslide
    workpiece part on bed
    errors X { EXX = sines(3) }
}"""


def delta_x(x):
    """Eq. 24, δx(x) (µm; x in m, our reading of the paper's units)."""
    return 3.145 * np.sin(1.784 * x + 0.3403) + 1.638 * np.sin(3.492 * x + 1.196) + 1.055 * np.sin(12.57 * x - 2.129)


def test_sum_of_sines_fit_of_eq24_recovers_the_curve_with_consistent_goodness():
    machine = parse_machine(SINES, "x1.machine")
    rng = np.random.default_rng(24)
    x = np.linspace(0.0, 0.365, 40)
    measured = delta_x(x) + rng.normal(0, 0.02, x.size)
    csv = "X,line,ex\n" + "".join(f"{a:.6f},1,{b:.6f}\n" for a, b in zip(x, measured))
    result = fit(machine, parse_measurements(csv, machine, "dx.csv"))
    (good,) = result.goodness
    assert good.r2 >= 0.99
    # the four figures from their definitions, computed here from the fitted curve (one zero offset per line)
    values = result.values()
    curve = sum(values[f"EXX_a{k}"] * np.sin(values[f"EXX_b{k}"] * x + values[f"EXX_phi{k}"]) for k in (1, 2, 3))
    residual = measured - curve
    residual -= residual.mean()
    sse = float(residual @ residual)
    sst = float(((measured - measured.mean()) ** 2).sum())
    p = good.n_params
    assert good.n == 40 and 1 <= p <= 9
    assert np.isclose(good.sse, sse, rtol=1e-3)  # the fit's SSE is the one of its reported values
    assert np.isclose(good.r2, 1 - good.sse / sst, rtol=1e-9)
    assert np.isclose(good.adjusted_r2, 1 - (1 - good.r2) * (40 - 1) / (40 - p - 1), rtol=1e-9)
    assert np.isclose(good.rmse, np.sqrt(good.sse / (40 - p)), rtol=1e-9)
    assert np.abs(residual).max() < 0.1  # the fitted sum of sines follows eq. 24 within the noise


# ---- seed 003 §5.1: pitch error and backlash, fitted, then compensated -----------------------------------------
PITCH = """machine gearx {
    base bed
    linear X: xtable on bed along -x range -300 .. 300
    workpiece gear on xtable
    tool cutter on bed at (0, 0, 150)
    errors X { EXX = spline(step=50) + backlash }
}"""


def test_pitch_and_backlash_fitted_then_compensated():
    model = parse_machine(PITCH, "gearx.machine")
    knots = np.arange(-300, 301, 50.0)
    rng = np.random.default_rng(3)
    pitch = np.cumsum(rng.normal(0, 1.3, knots.size))
    pitch -= np.interp(0.0, knots, pitch)  # an 8 µm-class pitch error, zero at the reference
    truth = {f"EXX_v{i}": float(v) for i, v in enumerate(pitch) if knots[i] != 0.0}
    truth["EXX_b"] = 20.0  # 20 µm of lost motion
    from machinedsl.kinematics.exact import ExactModel

    exact = ExactModel(model)
    targets = np.sort(rng.uniform(-295, 295, 41))
    rows = []
    for run in range(3):
        for d in (1.0, -1.0):
            e = exact.error({"X": targets, "dir_X": np.full(targets.size, d)}, truth)[:, 0]
            e = e + rng.normal(0, 0.1, targets.size) + 5.0 * run  # the interferometer re-zeroed for each run
            rows += [f"{q:.4f},{d:+.0f},{run},{v:.5f}\n" for q, v in zip(targets, e)]  # one bidirectional line a run
    data = parse_measurements("X,dir_X,line,ex\n" + "".join(rows), model, "pitch.csv")
    result = fit(model, data)
    fitted = result.values()
    assert abs(fitted["EXX_b"] - 20.0) < 0.3
    # the compensated commands on both approach directions, checked against the truth (exact model)
    check = np.linspace(-290, 290, 59)
    worst_before, worst_after = 0.0, 0.0
    for d in (1.0, -1.0):
        intended = {"X": check, "dir_X": np.full(check.size, d)}
        before = np.abs(exact.error(intended, truth)[:, 0])
        corrected = correct(model, intended, fitted, mode="position").commands["X"]
        reached = exact.poses({"X": corrected, "dir_X": intended["dir_X"]}, truth)[:, 0, 3]
        nominal = exact.nominal_position(intended)[:, 0]
        worst_before = max(worst_before, before.max())
        worst_after = max(worst_after, np.abs(reached - nominal).max() * 1000)
    assert worst_before > 8.0  # positioning error of the order of the paper's 8 µm plus the 20 µm reversal
    assert worst_after < 0.5  # §5.1: under 0.5 µm after compensation, reversal hysteresis removed


# ---- seed 000 eq. 33–35: the compensation dosage through `compensate --orientation` ---------------------------
def test_grinder_dosage_is_the_pseudo_inverse_of_derives_jacobian(tmp_path):
    import json
    import subprocess
    import sys

    import sympy as sp

    from machinedsl.kinematics.exact import ExactModel

    path = MACHINES / "b2k3032_grinder.machine"
    machine = parse_machine(path.read_text(), str(path))
    rng = np.random.default_rng(35)
    n = 8
    poses = {"X": rng.uniform(0.05, 0.3, n), "Z": rng.uniform(0.2, 1.3, n), "B": rng.uniform(0.2, 1.2, n),
             "C": rng.uniform(0, 6, n)}
    points = tmp_path / "in.csv"
    points.write_text("X,Z,B,C\n" + "".join(",".join(f"{poses[a][k]:.9f}" for a in "XZBC") + "\n" for k in range(n)))
    out = tmp_path / "out.csv"
    cli = [sys.executable, "-m", "machinedsl"]
    run = subprocess.run(cli + ["compensate", str(path), "--points", str(points), "-o", str(out), "--orientation",
                                "--single-step"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    rows = [line.split(",") for line in out.read_text().splitlines() if not line.startswith("#")]
    header, body = rows[0], np.array([[float(v) for v in r] for r in rows[1:]])
    commands = {a: body[:, header.index(a)] for a in "XZBC"}
    # eq. 35 by hand: the Jacobian as `derive` shows it (sympy strings), the error from the exact chain
    derived = json.loads(subprocess.run(cli + ["derive", str(path), "--format", "json"], capture_output=True,
                                        text=True, check=True).stdout)["pose_jacobian"]
    names = {a: sp.Symbol(a) for a in derived["axes"]}
    jac = sp.lambdify(list(names.values()), sp.Matrix([[sp.sympify(e, locals=names) for e in row]
                                                       for row in derived["matrix"]]), "numpy")
    exact = ExactModel(machine)
    error = exact.error({a: poses[a] for a in "XZBC"})  # µm, µrad
    tool_axis = exact.poses({a: poses[a] for a in "XZBC"}, errors=False)[:, :3, 2]
    for k in range(n):
        j = np.array(jac(*(poses[a][k] for a in derived["axes"])), dtype=float)  # m and rad per m or rad
        spin = np.eye(3) - np.outer(tool_axis[k], tool_axis[k])  # the wheel's own spin is not an error
        a = np.vstack([j[:3], spin @ j[3:]])  # µm per µm, µrad per µrad: the m and rad factors cancel
        e = np.concatenate([error[k, :3], spin @ error[k, 3:]])
        dosage = -np.linalg.pinv(a) @ e  # (dx, dz, db, dc) in µm and µrad, eq. 35
        got = np.array([commands[axis][k] - poses[axis][k] for axis in derived["axes"]]) * 1e6
        assert np.allclose(got, dosage, rtol=1e-6, atol=2e-3), (k, got, dosage)  # the CSV keeps 1e-9 m, 1e-9 rad
    # and the dosage takes away what the four axes can reach: the exact error left is smaller
    after = exact.poses(commands)
    target = exact.poses({a: poses[a] for a in "XZBC"}, errors=False)
    left = np.linalg.norm((after[:, :3, 3] - target[:, :3, 3]) * 1e6, axis=-1)
    assert np.all(left < np.linalg.norm(error[:, :3], axis=-1))


# ---- seed 001 eq. 11: offline compensation by inverse error matrices, through `compensate` --------------------
def test_robot_offline_compensation_through_the_cli(tmp_path):
    import subprocess
    import sys

    from machinedsl.compensate.robot import inverse_error_compensation
    from machinedsl.kinematics.exact import ExactModel

    path = MACHINES / "kr5.machine"
    machine = parse_machine(path.read_text(), str(path))
    rng = np.random.default_rng(11)
    n = 6
    targets = {"A1": rng.uniform(-60, 60, n), "A2": rng.uniform(-120, -40, n), "A3": rng.uniform(20, 120, n),
               "A4": rng.uniform(-90, 90, n), "A5": rng.uniform(20, 90, n), "A6": rng.uniform(-90, 90, n)}
    points = tmp_path / "targets.csv"
    points.write_text(",".join(targets) + "\n" + "".join(
        ",".join(f"{targets[a][k]:.9f}" for a in targets) + "\n" for k in range(n)))
    out = tmp_path / "commands.csv"
    run = subprocess.run([sys.executable, "-m", "machinedsl", "compensate", str(path), "--points", str(points),
                          "-o", str(out), "--inverse-errors"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    rows = [line.split(",") for line in out.read_text().splitlines() if not line.startswith("#")]
    got = {a: np.array([float(r[rows[0].index(a)]) for r in rows[1:]]) for a in targets}
    expected = inverse_error_compensation(machine, targets)
    for a in targets:
        assert np.allclose(got[a], expected.commanded[a], atol=1e-8)
    # checked against the exact model (the paper's Rx·Ry error matrices): the mm-sized errors fall to µm
    exact = ExactModel(machine)
    nominal = exact.poses(targets, errors=False)[:, :3, 3]
    before = np.linalg.norm(exact.poses(targets, rotation="xyz")[:, :3, 3] - nominal, axis=-1) * 1000
    after = np.linalg.norm(exact.poses(got, rotation="xyz")[:, :3, 3] - nominal, axis=-1) * 1000
    assert before.min() > 500 and after.max() < 0.02 * before.min()
