"""Issue's must-show: a 7-joint arm measured at a point 68 mm off its last axis (reference-simulated). Joint zero
offsets alone, with the last joint's along-axis translation, cover two of the point's three directions; the tool
point's location errors (EX0tip, EY0tip, EZ0tip) cover the third, and the calibrated held-out error reaches the
oracle's (the truth's own, i.e. the noise) within 5 %.

Measured here (mean distance on 300 held-out postures, 200 µm noise per component): oracle 317 µm; tool point freed
324 µm with 150 training postures (331 µm with 100; 415 µm with 37, where the fit's prior still shrinks EC0A7, the
direction EY0tip is aliased with, to 84 %); held 455 µm."""

from __future__ import annotations

import numpy as np
import reference as ref

from machinedsl.cli import main
from machinedsl.kinematics.exact import ExactModel
from machinedsl.language import load_machine

GEOMETRY = [  # a Panda-like 7-joint arm, every joint about its own z
    ("A1", (0, 0, 333), []), ("A2", (0, 0, 0), [("x", -90)]), ("A3", (0, -316, 0), [("x", 90)]),
    ("A4", (82.5, 0, 0), [("x", 90)]), ("A5", (-82.5, 384, 0), [("x", -90)]), ("A6", (0, 0, 0), [("x", 90)]),
    ("A7", (88, 0, 0), [("x", 90)]),
]
TIP = (68.0, 0.0, 210.0)  # 68 mm off A7's axis
RANGE = (-160.0, 160.0)


def arm() -> ref.Machine:
    joints = tuple(ref.rotary(a, (0, 0, 1), at=at, turns=turns) for a, at, turns in GEOMETRY)
    return ref.Machine(tool=joints + (ref.fixed(at=TIP, name="tip"),), ranges={a: RANGE for a, _, _ in GEOMETRY})


def machine_text(errors: str) -> str:
    lines = ['machine arm7 "a 7-joint arm, the measured point 68 mm off the last axis" {', "    base world",
             "    workpiece tracker on world"]
    parent = "world"
    for k, (axis, at, turns) in enumerate(GEOMETRY):
        turn = (" turn " + ", ".join(f"{a} {v}" for a, v in turns)) if turns else ""
        lines.append(f"    rotary {axis}: l{k + 1} on {parent} about +z at {at}{turn} range {RANGE[0]} .. {RANGE[1]}")
        parent = f"l{k + 1}"
    lines += [f"    tool tip on {parent} at {TIP}", f"    {errors}", "}"]
    return "\n".join(lines) + "\n"


OFFSETS = [870.0, -1400.0, 520.0, 1050.0, -700.0, 1220.0, -870.0]  # µrad: 0.03-0.08 deg
TRUTH = ref.Errors(location={**{f"A{k + 1}": ref.Small(ec=v) for k, v in enumerate(OFFSETS)},
                             "tip": ref.Small(ex=300.0, ey=-1900.0, ez=250.0)})  # the point moved 1.94 mm
NOISE = 200.0  # µm per component
TRAINING = 150  # postures


def _data(path, n: int, seed: int) -> tuple[list[dict], np.ndarray]:
    rng = np.random.default_rng(seed)
    rows = [{a: float(rng.uniform(*RANGE)) for a, _, _ in GEOMETRY} for _ in range(n)]
    e = ref.errors_at(arm(), rows, TRUTH)[:, :3] + rng.normal(0, NOISE, (n, 3))
    for row, v in zip(rows, e):
        row.update(ex=v[0], ey=v[1], ez=v[2])
    ref.write_csv(path, [a for a, _, _ in GEOMETRY] + ["ex", "ey", "ez"], rows, ["registered: yes"])
    return rows, e


def _held_out_error(fitted, rows, measured) -> float:
    """Mean distance (µm) between the measured held-out points and the calibrated model's."""
    inputs = {a: np.array([r[a] for r in rows]) for a, _, _ in GEOMETRY}
    predicted = ExactModel(load_machine(fitted)).error(inputs)[:, :3]
    return float(np.mean(np.linalg.norm(measured - predicted, axis=1)))


def test_the_tool_point_errors_reach_the_oracle_on_held_out_data(tmp_path, capsys):
    _data(tmp_path / "train.csv", TRAINING, 1)
    rows, measured = _data(tmp_path / "test.csv", 300, 2)
    truth = ref.errors_at(arm(), rows, TRUTH)[:, :3]
    oracle = float(np.mean(np.linalg.norm(measured - truth, axis=1)))
    offsets = "; ".join(f"EC0A{k + 1} = const" for k in range(7))
    results = {}
    for name, extra in (("held", "EZ0A7 = const"), ("freed", "EX0tip = const; EY0tip = const; EZ0tip = const")):
        path = tmp_path / f"{name}.machine"
        path.write_text(machine_text(f"errors {{ {offsets}; {extra} }}"))
        fitted = tmp_path / f"{name}.fitted.machine"
        assert main(["fit", str(path), str(tmp_path / "train.csv"), "-o", str(fitted), "--json"]) == 0
        capsys.readouterr()
        results[name] = _held_out_error(fitted, rows, measured)
    print(f"held-out mean error: oracle {oracle:.1f} um, held {results['held']:.1f} um, freed {results['freed']:.1f} um")
    assert results["freed"] < 1.05 * oracle, (results, oracle)
    assert results["held"] > 1.05 * oracle, (results, oracle)  # the third direction of the point stays uncovered


def test_check_calls_the_last_joints_axial_translation_physical(tmp_path, capsys):
    """EZ0A7 on this arm is turned by A1..A6: observable, not 'not a physical effect' (the issue's wrong note)."""
    path = tmp_path / "arm7.machine"
    path.write_text(machine_text("errors { EZ0A7 = const; EZ0A1 = const; EX0tip = const }"))
    assert main(["check", str(path)]) == 0
    lines = {x.split()[0]: x for x in capsys.readouterr().out.splitlines() if x.startswith("  E")}
    assert "a physical offset, observable" in lines["EZ0A7"] and "not a physical effect" not in lines["EZ0A7"]
    assert "a constant offset of tool relative to workpiece" in lines["EZ0A1"]  # the first joint: a base offset
    assert "placement of tip in x" in lines["EX0tip"] and "offset" not in lines["EX0tip"]
