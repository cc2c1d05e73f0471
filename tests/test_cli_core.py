"""`check`, `derive` and `models` as a user runs them."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import sympy as sp
from conftest import MACHINES

from machinedsl import load_machine
from machinedsl.cli import main
from machinedsl.kinematics.evaluate import FirstOrderModel


def test_check_prints_tree_sides_and_parameter_counts(capsys):
    assert main(["check", str(MACHINES / "trt_gear5.machine")]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    row = next(line for line in lines if line.strip().startswith("├─ xtable") or "xtable" in line and "linear X" in line)
    assert "[workpiece side]" in row
    assert "[tool side]" in next(line for line in lines if "linear Z" in line)
    assert "[workpiece side]" in next(line for line in lines if "rotary C" in line)
    exx = next(line for line in lines if line.strip().startswith("EXX"))
    assert "spline(step=50) + backlash" in exx and "13 params" in exx  # 13 knots -300..300, 0 held, + backlash
    assert "error terms: 32 terms" in out


def test_check_reports_terms_without_effect(tmp_path, capsys):
    path = tmp_path / "m.machine"
    path.write_text("""machine m { base bed
        linear W: carriage on bed along +x
        linear X: table on carriage along -x
        workpiece part on table
        linear Z: head on carriage along +z
        tool tip on head
        errors { EXW = const; EXX = const }
    }""")
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "[common side]" in out and "no effect: axis on common chain" in out


def test_derive_json_expressions_parse_and_evaluate_like_the_model():
    path = MACHINES / "ca_head5.machine"
    out = subprocess.run([sys.executable, "-m", "machinedsl", "derive", str(path), "--format", "json"],
                         capture_output=True, text=True, check=True)
    data = json.loads(out.stdout)
    machine = load_machine(path)
    assert data["inputs"] == list(machine.inputs) and data["frame"] == "workpiece"
    names = {n: sp.Symbol(n) for n in list(machine.inputs) + [t.name for t in machine.terms]}
    columns = {t: [sp.sympify(e, locals=names) for e in col] for t, col in data["columns"].items()}
    error = [sp.sympify(data["error"][c], locals=names) for c in ("ex", "ey", "ez", "ea", "eb", "ec")]
    rng = np.random.default_rng(0)
    pose = {"X": 120.0, "Y": -40.0, "Z": -200.0, "C": 35.0, "A": -20.0, "L": 100.0}
    terms = {t.name: rng.normal() for t in machine.terms}
    subs = {names[k]: v for k, v in {**pose, **terms}.items()}
    from_json = np.array([float(e.subs(subs)) for e in error])
    cols = FirstOrderModel(machine).columns(pose)
    expected = cols @ np.array([terms[t.name] for t in machine.terms])
    assert np.allclose(from_json, expected, atol=1e-9)
    assert np.allclose([float(c.subs(subs)) for c in columns["EC0X"]], cols[:, [t.name for t in machine.terms].index("EC0X")])
    assert len(data["pose_jacobian"]["matrix"]) == 6 and len(data["pose_jacobian"]["matrix"][0]) == 5


def test_derive_text_and_latex(capsys):
    assert main(["derive", str(MACHINES / "vmc3.machine")]) == 0
    out = capsys.readouterr().out
    assert "ex = " in out and "EXX" in out and "terms:" in out
    assert main(["derive", str(MACHINES / "vmc3.machine"), "--format", "latex"]) == 0
    assert "e_x = " in capsys.readouterr().out


def test_console_script_and_module_entry_points_run():
    assert subprocess.run([sys.executable, "-m", "machinedsl", "--version"], capture_output=True, text=True,
                          check=True).stdout.startswith("machinedsl ")
    help_text = subprocess.run([sys.executable, "-m", "machinedsl", "--help"], capture_output=True, text=True,
                               check=True).stdout
    for command in ("check", "derive", "models"):
        assert command in help_text
    assert subprocess.run([sys.executable, "-m", "machinedsl", "nonsense"], capture_output=True).returncode == 2
