"""Approach directions at axis range ends: ``plan`` writes only approaches a machine can make from inside its ranges,
its G-code program arrives at every target moving as NEXT.csv says (checked in LinuxCNC's rs274 interpreter), and
a planned file with an impossible approach is refused, never clamped.

``dir_<AXIS>`` +1: the axis arrives moving in + (it starts the 1 mm / 1° overtravel below the target); −1: moving in
−. Everything here is checked by plain arithmetic on the files; the ranges are read from the machine files' text.
"""

from __future__ import annotations

import csv
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from machinedsl.errors import MachineDSLError
from machinedsl.language import load_machine
from machinedsl.measure.catalogue import catalogue
from machinedsl.measure.program import gcode_program
from tests.conftest import MACHINES, require_tool

OVERTRAVEL = 1.0  # mm on linear axes, degree on rotary ones (both machines are in mm and degrees)
#: rs274's canonical STRAIGHT_FEED(x, y, z, a, b, c): the axis letter of each value
CANON = ("X", "Y", "Z", "A", "B", "C")


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "machinedsl", *args], capture_output=True, text=True)


def ranges(name: str) -> dict[str, tuple[float, float]]:
    """Each axis's ``range LO .. HI`` as the machine file writes it."""
    text = (MACHINES / f"{name}.machine").read_text()
    found = re.findall(r"^\s*(?:linear|rotary)\s+(\w+):.*\brange\s+(-?[\d.]+)\s*\.\.\s*(-?[\d.]+)", text, re.M)
    return {axis: (float(lo), float(hi)) for axis, lo, hi in found}


def rows_of(path: Path) -> list[dict[str, str]]:
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    return list(csv.DictReader(lines))


@pytest.fixture(scope="module", params=["vmc3", "trt_gear5"])
def planned(request, tmp_path_factory) -> tuple[str, Path, Path]:
    """The default plan of a machine: its NEXT.csv and NEXT.ngc."""
    name = request.param
    out = tmp_path_factory.mktemp(name)
    next_csv, ngc = out / "next.csv", out / "next.ngc"
    done = _run("plan", str(MACHINES / f"{name}.machine"), "-o", str(next_csv), "--gcode", str(ngc))
    assert done.returncode == 0, done.stderr
    return name, next_csv, ngc


def test_every_planned_approach_starts_inside_the_range(planned):
    name, next_csv, _ = planned
    limits = ranges(name)
    assert set(limits) == {"vmc3": {"X", "Y", "Z"}, "trt_gear5": {"X", "A", "C", "Y", "Z"}}[name]
    at_minimum = at_maximum = 0
    for row in rows_of(next_csv):
        for axis, (lo, hi) in limits.items():
            q, d = float(row[axis]), float(row[f"dir_{axis}"])
            assert d in (1.0, -1.0), (row["line"], axis, d)
            start = q - d * OVERTRAVEL
            assert lo - 1e-9 <= start <= hi + 1e-9, (row["line"], axis, q, d)
            at_minimum += abs(q - lo) < 1e-9
            at_maximum += abs(q - hi) < 1e-9
    # the plans do put poses on the range ends (tracker-grid faces, diagonal corners, R-test steps): not vacuous
    assert at_minimum >= 8 and at_maximum >= 8, (at_minimum, at_maximum)


def arrivals(canonical: str) -> list[tuple[dict[str, float], dict[str, float]]]:
    """Each dwell of rs274's canonical output: where every axis is and the sign of its last move before it."""
    position = dict.fromkeys(CANON, 0.0)
    moved: dict[str, float] = {}
    out = []
    for line in canonical.splitlines():
        feed = re.search(r"STRAIGHT_FEED\(([^)]*)\)", line)
        if feed:
            new = dict(zip(CANON, (float(v) for v in feed.group(1).split(",")[:6])))
            for axis in CANON:
                if abs(new[axis] - position[axis]) > 1e-6:
                    moved[axis] = float(np.sign(new[axis] - position[axis]))
            position = new
        elif "DWELL(" in line:
            out.append((dict(position), dict(moved)))
        assert "STRAIGHT_TRAVERSE" not in line  # never a rapid
    return out


def test_the_program_arrives_at_every_target_moving_as_the_file_says(planned):
    require_tool("rs274")
    name, next_csv, ngc = planned
    done = subprocess.run(["rs274", "-g", str(ngc)], capture_output=True, text=True, cwd=ngc.parent, timeout=600)
    rows, seen = rows_of(next_csv), arrivals(done.stdout)
    assert len(seen) == len(rows), done.stdout[-2000:]
    limits = ranges(name)
    for k, (row, (position, moved)) in enumerate(zip(rows, seen)):
        for axis in limits:
            assert position[axis] == pytest.approx(float(row[axis]), abs=1e-3), (k, axis)
            assert moved[axis] == float(row[f"dir_{axis}"]), (k, row["line"], axis, row[axis])
    for line in re.findall(r"STRAIGHT_FEED\(([^)]*)\)", done.stdout):
        values = dict(zip(CANON, (float(v) for v in line.split(",")[:6])))
        for axis, (lo, hi) in limits.items():
            assert lo - 1e-4 <= values[axis] <= hi + 1e-4, (axis, values[axis])  # no move leaves a range


def _next_csv(path: Path, rows: list[tuple[float, float, float, int]]) -> Path:
    """A hand-written planned file for vmc3: (X, Y, Z, dir_X) per row, Y and Z approached from +."""
    text = ["# units: length mm, angle deg, error um, tilt urad", "# edited by hand",
            "X,Y,Z,dir_X,dir_Y,dir_Z,run,line,sigma,ex,ey,ez,ux,uy,uz,e"]
    text += [f"{x:g},{y:g},{z:g},{d},1,1,1,by hand,5,,,,,,," for x, y, z, d in rows]
    path.write_text("\n".join(text) + "\n")
    return path


def test_a_planned_file_with_an_impossible_approach_is_refused_with_its_line(tmp_path):
    ngc = tmp_path / "next.ngc"
    # line 5: X at its minimum (-400) approached from below: the overtravel would start at -401
    bad = _next_csv(tmp_path / "old.csv", [(0.0, 0.0, -100.0, 1), (-400.0, 0.0, -100.0, 1), (10, 0, -100, 1)])
    done = _run("plan", str(MACHINES / "vmc3.machine"), "--poses", str(bad), "--gcode", str(ngc))
    assert done.returncode == 2
    assert (f"{bad}:5: axis X at -400 mm approached with dir_X +1 would start at -401, outside its range "
            "-400 .. 400") in done.stderr
    assert "dir_X -1" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not ngc.exists()
    # within the overtravel of the minimum is refused too, even where the previous pose lies below it
    near = _next_csv(tmp_path / "near.csv", [(-399.8, 0.0, -100.0, 1), (-399.5, 0.0, -100.0, 1)])
    done = _run("plan", str(MACHINES / "vmc3.machine"), "--poses", str(near), "--gcode", str(ngc))
    assert done.returncode == 2 and f"{near}:4: axis X at -399.8 mm" in done.stderr and "-400.8" in done.stderr
    # the same poses approached from inside are written, and reach the minimum moving down
    good = _next_csv(tmp_path / "good.csv", [(0.0, 0.0, -100.0, 1), (-400.0, 0.0, -100.0, -1)])
    done = _run("plan", str(MACHINES / "vmc3.machine"), "--poses", str(good), "--gcode", str(ngc))
    assert done.returncode == 0, done.stderr
    moves = [line for line in ngc.read_text().splitlines() if line.startswith("G1 ")]
    assert moves[-1] == "G1 Y0 X-400 Z-100" and "X-401" not in ngc.read_text()


def test_the_writer_refuses_instead_of_clamping():
    machine = load_machine(MACHINES / "vmc3.machine")
    inputs = {"X": np.array([0.0, -400.0]), "Y": np.zeros(2), "Z": np.array([-100.0, 0.0]),
              "dir_X": np.array([1.0, 1.0]), "dir_Y": np.ones(2), "dir_Z": np.ones(2)}
    with pytest.raises(MachineDSLError, match=r"^pose 2: axis X at -400 mm approached with dir_X \+1"):
        gcode_program(machine, inputs, 500.0, 1.0)
    inputs["dir_X"] = np.array([1.0, 0.0])
    with pytest.raises(MachineDSLError, match=r"^pose 2: dir_X is 0"):
        gcode_program(machine, inputs, 500.0, 1.0)
    inputs["dir_X"] = np.array([1.0, -1.0])
    inputs["X"] = np.array([0.0, -400.5])
    with pytest.raises(MachineDSLError, match=r"^pose 2: axis X at -400.5 mm is outside its range -400 .. 400"):
        gcode_program(machine, inputs, 500.0, 1.0)
    inputs["X"] = np.array([0.0, -400.0])
    # Z at its maximum (0) approached with +1 starts at -1: fine; with -1 it would start at +1
    inputs["dir_X"], inputs["dir_Z"] = np.array([1.0, -1.0]), np.array([1.0, -1.0])
    with pytest.raises(MachineDSLError, match=r"axis Z at 0 mm approached with dir_Z -1 would start at 1, outside"):
        gcode_program(machine, inputs, 500.0, 1.0)


@pytest.mark.parametrize("name", ["vmc3", "trt_gear5"])
def test_iso230_2_lines_keep_both_directions_at_every_target(name):
    machine = load_machine(MACHINES / f"{name}.machine")
    limits = ranges(name)
    lines = [t for t in catalogue(machine) if t.kind == "iso230-2"]
    assert lines
    for test in lines:
        axis = test.rows.line[0]
        q, d = np.asarray(test.rows.inputs[axis]), np.asarray(test.rows.inputs[f"dir_{axis}"])
        lo, hi = limits[axis]
        for target in np.unique(q):
            assert set(d[q == target]) == {1.0, -1.0}, (test.name, target)
        assert q.min() - OVERTRAVEL >= lo - 1e-9 and q.max() + OVERTRAVEL <= hi + 1e-9, test.name


def test_a_hostile_poses_path_adds_no_line_to_the_program(tmp_path):
    """The program's heading names the poses file: a name holding a newline, parentheses and a move stays in one
    comment (rs274 reads the program and moves only to the two poses)."""
    from machinedsl import api

    folder = tmp_path / "x)\nG0 X399 Y249 Z0\n(y"
    folder.mkdir()
    poses = _next_csv(folder / "next.csv", [(0.0, 0.0, -100.0, 1), (10.0, 0.0, -100.0, 1)])
    text = api.poses_gcode(MACHINES / "vmc3.machine", poses)
    assert not any(line.startswith("G0") or line.startswith("(y") for line in text.splitlines())
    assert "X399" not in "".join(line for line in text.splitlines() if not line.startswith(";"))
    require_tool("rs274")
    ngc = tmp_path / "hostile.ngc"
    ngc.write_text(text)
    done = subprocess.run(["rs274", "-g", str(ngc)], capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert len(arrivals(done.stdout)) == 2, done.stdout[-2000:]
    assert "399" not in done.stdout
