"""The planned file round trip (simulate --poses fills it; fit reads it) and the G-code program through the poses."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from machinedsl.language import load_machine
from machinedsl.measure.poses import read_poses
from machinedsl.measure.program import gcode_program
from tests.conftest import require_tool


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "machinedsl", *args], capture_output=True, text=True)


def test_plan_then_simulate_poses_then_fit(tmp_path):
    next_csv, filled, ngc = tmp_path / "next.csv", tmp_path / "filled.csv", tmp_path / "next.ngc"
    done = _run("plan", "machines/trt_gear5.machine", "-o", str(next_csv), "--gcode", str(ngc), "--max-tests", "2")
    assert done.returncode == 0, done.stderr
    assert _run("fit", "machines/trt_gear5.machine", str(next_csv)).returncode == 2  # empty cells: not data yet
    done = _run("simulate", "machines/trt_gear5.machine", "--poses", str(next_csv), "-o", str(filled))
    assert done.returncode == 0, done.stderr
    machine = load_machine("machines/trt_gear5.machine")
    planned, measured = read_poses(next_csv, machine), read_poses(filled, machine)
    for a in machine.axis_names:
        np.testing.assert_array_equal(planned.inputs[a], measured.inputs[a])
    assert list(planned.line) == list(measured.line)
    done = _run("fit", "machines/trt_gear5.machine", str(filled), "--json")
    assert done.returncode == 0, done.stderr


def test_gcode_sets_its_state_and_approaches_each_pose_from_its_direction():
    machine = load_machine("machines/vmc3.machine")
    inputs = {"X": np.array([0.0, 10.0, 5.0]), "Y": np.zeros(3), "Z": np.full(3, -100.0),
              "dir_X": np.array([1.0, 1.0, 1.0]), "dir_Y": np.ones(3), "dir_Z": np.ones(3)}
    text = gcode_program(machine, inputs, 500.0, 2.0)
    lines = text.splitlines()
    assert "G21 G90 G17 G94 G40 G49 G80" in lines and not any(line.startswith("G0") for line in lines)
    moves = [line for line in lines if line.startswith("G1 ")]
    # X = 5 after X = 10 with approach +: first to 4 (1 mm below), then up to 5
    assert moves[-2:] == ["G1 Y0 X4 Z-100", "G1 Y0 X5 Z-100"]
    assert lines.count("G4 P2") == 3


def test_gcode_runs_in_rs274(tmp_path):
    require_tool("rs274")
    machine = load_machine("machines/vmc3.machine")
    inputs = {"X": np.array([0.0, 10.0, 5.0]), "Y": np.array([1.0, 2.0, 3.0]), "Z": np.full(3, -100.0),
              "dir_X": np.ones(3), "dir_Y": np.ones(3), "dir_Z": np.ones(3)}
    program = tmp_path / "p.ngc"
    program.write_text(gcode_program(machine, inputs, 500.0, 1.0))
    done = subprocess.run(["rs274", "-g", str(program)], capture_output=True, text=True, cwd=tmp_path, timeout=60)
    feeds = re.findall(r"STRAIGHT_FEED\(([^)]*)\)", done.stdout)
    ends = [tuple(float(v) for v in f.split(",")[:3]) for f in feeds]
    assert ends[-1] == pytest.approx((5.0, 3.0, -100.0)), done.stdout
    assert done.stdout.count("DWELL") == 3
