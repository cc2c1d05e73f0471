"""Spindle-synchronised moves and probes with LinuxCNC's interpreter in front: each is one corrected move, G33
keeps its K where the corrected length is within tol and scales it by the length ratio where not, and a move
after a probe is compensated only where it does not depend on where the probe trips (else refused, located).

Checked with rs274 on the output and the independent exact model (tests/reference.py); the K rule with the
lengths rs274 reads from the output and the programmed ones."""

from __future__ import annotations

import os
import re
import subprocess

import numpy as np
import pytest
import reference as ref
from conftest import MACHINES, require_tool
from identify_helpers import M3_REFERENCE, m3_errors

from machinedsl.compensate.gcode import compensate_gcode_file
from machinedsl.errors import MachineDSLError
from machinedsl.language import load_machine

VALUES = {"EXX_a1": 6.0, "EYY_a1": -5.0, "EZZ_a1": 4.0, "EZZ_a2": 2.0, "EA0Z_v": 25.0, "EB0Z_v": -20.0,
          "EC0X_v": 30.0}
START = {"X": 0.0, "Y": 0.0, "Z": 0.0}
SYNC = re.compile(r"START_SPEED_FEED_SYNC\(([-\d.]+),\s*0\)")
FEED = re.compile(r"(STRAIGHT_FEED|STRAIGHT_TRAVERSE|STRAIGHT_PROBE)\(([^)]*)\)")


def compensate(tmp_path, text: str, values: dict) -> str:
    require_tool("rs274")
    machine = load_machine(MACHINES / "vmc3.machine")
    program = tmp_path / "in.ngc"
    program.write_text(text)
    compensate_gcode_file(machine, program, tmp_path / "out.ngc", {p.symbol: 0.0 for p in machine.parameters} | values,
                          tol_um=0.5, force=True, interpreter="linuxcnc", start=START)
    return (tmp_path / "out.ngc").read_text()


def canonical(tmp_path, text: str) -> str:
    (tmp_path / "run.ngc").write_text(text)
    (tmp_path / "run.var").write_text("")
    (tmp_path / "empty.tbl").write_text("")
    run = subprocess.run([require_tool("rs274"), "-t", str(tmp_path / "empty.tbl"), "-v", str(tmp_path / "run.var"),
                          "-g", str(tmp_path / "run.ngc")], capture_output=True, text=True, cwd=tmp_path,
                         env={**os.environ, "HOME": str(tmp_path)}, timeout=300)
    assert run.returncode == 0, run.stderr[-400:]
    return run.stdout


def positions(stdout: str) -> list[np.ndarray]:
    return [np.array([float(v) for v in m.group(2).split(",")[:3]]) for m in FEED.finditer(stdout)]


@pytest.mark.parametrize("ezz, scaled", [(0.0, False), (4.0, True)])
def test_g33_thread_is_one_corrected_move_with_its_lead(tmp_path, ezz, scaled):
    """Z's positioning error (EZZ, 4 um over the range) changes the thread's corrected length by 2.7 um: K is
    scaled; without it the length changes by far less than tol (squareness only): K stays."""
    text = "G21 G90 G0 X10 Y10 Z10\nS500 M3\nG33 Z-40 K1.5\nG0 X20\nM2\n"
    values = VALUES | {"EZZ_a1": ezz, "EZZ_a2": ezz / 2}
    out = compensate(tmp_path, text, values)
    assert sum(line.startswith("G33 ") for line in out.splitlines()) == 1
    stdout = canonical(tmp_path, out)
    (k,) = [float(v) for v in SYNC.findall(stdout)]
    q = positions(stdout[:stdout.index("START_SPEED_FEED_SYNC")])
    start = q[-1]  # where the thread starts, corrected (mm), and its end: the feed after the sync
    end = positions(stdout[stdout.index("START_SPEED_FEED_SYNC"):])[0]
    corrected, nominal = np.linalg.norm(end - start), 50.0
    assert (abs(corrected - nominal) * 1000 > 0.5) == scaled
    assert k == pytest.approx(1.5 * corrected / nominal if scaled else 1.5, abs=5e-6)  # lengths to 0.1 um
    # the corrected thread line through the exact model lies on the programmed one within tol
    errors = m3_errors(values)
    base = ref.pose(M3_REFERENCE, dict(zip("XYZ", [10.0, 10.0, 10.0])))[:3, 3]
    tip = ref.pose(M3_REFERENCE, dict(zip("XYZ", [10.0, 10.0, -40.0])))[:3, 3]
    for s in np.linspace(0, 1, 21):
        actual = ref.pose(M3_REFERENCE, dict(zip("XYZ", start + s * (end - start))), errors)[:3, 3]
        t = np.clip(np.dot(actual - base, tip - base) / np.dot(tip - base, tip - base), 0, 1)
        assert np.linalg.norm(actual - (base + t * (tip - base))) * 1000 <= 0.5


def test_probe_is_one_corrected_line_and_the_g0_after_it_gives_every_axis(tmp_path):
    out = compensate(tmp_path, "G21 G90 G0 X10 Y10 Z10\nG38.2 Z-20 F100\nG0 Z10\nG0 X30\nM2\n", VALUES)
    lines = out.splitlines()
    (probe,) = [k for k, line in enumerate(lines) if line.startswith("G38.2 ")]
    assert re.match(r"G0 X\S+ Y\S+ Z\S+ \(line 3\)", lines[probe + 1]), lines[probe + 1]
    q = positions(canonical(tmp_path, out))
    errors = m3_errors(VALUES)
    for command, nominal in zip(q[1:4], ([10, 10, 10], [10, 10, -20], [10, 10, 10])):
        actual = ref.pose(M3_REFERENCE, dict(zip("XYZ", command)), errors)[:3, 3]
        assert np.linalg.norm(actual - ref.pose(M3_REFERENCE, dict(zip("XYZ", nominal)))[:3, 3]) * 1000 < 0.1  # rs274: 4 decimals


@pytest.mark.parametrize("after, line, why", [
    ("G1 X5 F100", 3, "starts where the probe of line 2 stopped"),
    ("G91 G0 Z2", 3, "starts where the probe of line 2 stopped"),
    ("G0 X0", 3, "gives Z absolutely"),
    ("#1=#5063\nG0 Z[#1+5]", 3, "reads the probe result #5063"),
    ("(LOG,#5063)\nO1 if [#5070 EQ 0]\nG0 Z10\nO1 endif", 4, "reads the probe result #5070"),
])
def test_what_depends_on_where_the_probe_trips_is_refused_at_its_line(tmp_path, after, line, why):
    with pytest.raises(MachineDSLError) as err:
        compensate(tmp_path, f"G21 G90 G0 X10 Y10 Z10\nG38.2 Z-20 F100\n{after}\nG0 Z10\nM2\n", VALUES)
    assert str(err.value).startswith(f"{tmp_path / 'in.ngc'}:{line}:") and why in str(err.value), str(err.value)
