"""Issue 13 items 5 and 6: ``evaluate`` and ``fit --test`` on held-out data; the prediction uncertainty against the
scatter of 100 refits on re-simulated data. Data from tests/reference.py."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from machinedsl.identify.fit import fit
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.language import parse_machine
from machinedsl.measure import parse_measurements
from tests import reference as ref
from tests import test_fit_overparameterised as kr5


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "machinedsl", *args], capture_output=True, text=True)


def test_evaluate_and_fit_test_on_held_out_kr5(tmp_path):
    truth = kr5._truth()
    rng = np.random.default_rng(3)
    training = kr5._poses(800, 1, 2.0)
    held_out = kr5._poses(200, 2, None)
    e_train = kr5._measured(training, truth, 20.0) + rng.normal(0.0, kr5.NOISE, (800, 6))
    e_held = kr5._measured(held_out, truth, 20.0) + rng.normal(0.0, kr5.NOISE, (200, 6))
    model, train, test = tmp_path / "kr5_all.machine", tmp_path / "train.csv", tmp_path / "heldout.csv"
    model.write_text(kr5.MODEL)
    train.write_text(kr5._csv(training, e_train))
    test.write_text(kr5._csv(held_out, e_held))
    fitted = tmp_path / "fitted.machine"
    run = _cli("fit", str(model), str(train), "--test", str(test), "-o", str(fitted), "--json")
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    ev = _cli("evaluate", str(fitted), str(test), "--json")
    assert ev.returncode == 0, ev.stderr
    held = json.loads(ev.stdout)["files"][0]
    assert held["rms"] == pytest.approx(out["test"][0]["rms"], rel=1e-9)
    assert out["train"][0]["rms"] == pytest.approx(out["rms_after"], rel=1e-9)  # the written file means what was fitted

    # the position-error norm, computed independently: measured minus the reference's prediction, offsets removed
    machine = parse_machine(fitted.read_text(), "fitted.machine")
    values = {p.symbol: p.value for p in machine.parameters}
    fitted_errors = np.array([values[f"E{c}0{j}_v"] for j in kr5.JOINTS for c in "XYZABC"])
    d = e_held[:, :3] - ref.errors_at(ref.kr5(), held_out, kr5._errors(fitted_errors))[:, :3]
    norms = np.linalg.norm(d - d.mean(axis=0), axis=1)
    stats = held["position_error"]
    assert stats["n_points"] == 200
    assert stats["mean"] == pytest.approx(norms.mean(), rel=1e-6)
    assert stats["std"] == pytest.approx(norms.std(), rel=1e-5)
    assert stats["max"] == pytest.approx(norms.max(), rel=1e-6)
    nominal = np.linalg.norm(e_held[:, :3] - e_held[:, :3].mean(axis=0), axis=1)
    assert held["rms_nominal"] > held["rms"] and nominal.mean() > stats["mean"]

    text = _cli("fit", str(model), str(train), "--test", str(test)).stdout
    assert "train" in text and "test" in text and "|position error| mean (um)" in text


LOC_MODEL = """machine loc3 "three-axis, location and scale errors" {
    units length mm, angle deg, error um, tilt urad
    base bed
    linear Y: saddle on bed    along -y  range -250 .. 250
    linear X: table  on saddle along -x  range -400 .. 400
    linear Z: head   on bed    along +z  at (0, 0, 450) range -350 .. 0
    workpiece part on table at (0, 0, 80)
    tool tip on head at (0, 0, -120)
    errors { EC0X = const; EA0Z = const; EB0Z = const; EXX = poly(1); EYY = poly(1); EZZ = poly(1) }
}
"""
#: the truth: squareness and tilts (µrad), scale errors (µm/mm)
TRUE = {"EC0X": 30.0, "EA0Z": -20.0, "EB0Z": 15.0, "EXX": 0.01, "EYY": -0.008, "EZZ": 0.005}


def _errors(v: dict[str, float]) -> ref.Errors:
    return ref.Errors(location={"X": ref.Small(ec=v["EC0X"]), "Z": ref.Small(ea=v["EA0Z"], eb=v["EB0Z"])},
                      motion={"X": lambda q, d, t: ref.Small(ex=v["EXX"] * q),
                              "Y": lambda q, d, t: ref.Small(ey=v["EYY"] * q),
                              "Z": lambda q, d, t: ref.Small(ez=v["EZZ"] * q)})


def test_prediction_uncertainty_matches_the_scatter_of_100_refits():
    machine = parse_machine(LOC_MODEL, "loc3.machine")
    first_order = FirstOrderModel(machine)
    grid = [{"X": x, "Y": y, "Z": z} for x in np.linspace(-400, 400, 4) for y in np.linspace(-250, 250, 4)
            for z in np.linspace(-350, 0, 3)]
    rng = np.random.default_rng(11)
    box = [{"X": rng.uniform(-400, 400), "Y": rng.uniform(-250, 250), "Z": rng.uniform(-350, 0)} for _ in range(300)]
    clean = ref.errors_at(ref.vmc3(), grid, _errors(TRUE))[:, :3]
    noise = 1.0

    def data(k):
        e = clean + np.random.default_rng(100 + k).normal(0.0, noise, clean.shape)
        lines = ["X,Y,Z,ex,ey,ez"] + [",".join(repr(float(c)) for c in (q["X"], q["Y"], q["Z"], *row))
                                      for q, row in zip(grid, e)]
        return parse_measurements("\n".join(lines) + "\n", machine, f"grid{k}.csv")

    first = fit(machine, data(0), first_order=first_order)
    at_grid, at_box = [], []
    for k in range(100):
        v = fit(machine, data(k), first_order=first_order).values()
        truthlike = {"EC0X": v["EC0X_v"], "EA0Z": v["EA0Z_v"], "EB0Z": v["EB0Z_v"], "EXX": v["EXX_c1"],
                     "EYY": v["EYY_c1"], "EZZ": v["EZZ_c1"]}
        at_grid.append(ref.errors_at(ref.vmc3(), grid, _errors(truthlike))[:, :3])
        at_box.append(ref.errors_at(ref.vmc3(), box, _errors(truthlike))[:, :3])

    def scatter(predictions):
        p = np.array(predictions)  # (refits, poses, 3)
        u = np.sqrt(np.sum(np.var(p, axis=0, ddof=1), axis=1))
        return float(np.sqrt(np.mean(u**2))), float(np.max(u))

    u = first.prediction
    grid_rms, grid_max = scatter(at_grid)
    box_rms, _ = scatter(at_box)
    print(f"prediction uncertainty: fit {u.measured_rms:.4g} / {u.box_rms:.4g} um, refits {grid_rms:.4g} / "
          f"{box_rms:.4g} um (measured poses / box)")
    assert u.measured_rms == pytest.approx(grid_rms, rel=0.2)
    assert u.measured_max == pytest.approx(grid_max, rel=0.2)
    assert u.box_rms == pytest.approx(box_rms, rel=0.2)
