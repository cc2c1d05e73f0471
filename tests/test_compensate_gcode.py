"""G-code rewriting, checked through LinuxCNC's rs274 interpreter and the exact model."""

from __future__ import annotations

import math
import re
import subprocess

import numpy as np
import pytest
from conftest import MACHINES, require_tool
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from machinedsl.cli import main
from machinedsl.compensate.gcode import compensate_program
from machinedsl.compensate.points import correct
from machinedsl.compensate.values import random_values
from machinedsl.errors import MachineDSLError
from machinedsl.kinematics.exact import ExactModel
from machinedsl.language import load_machine

PROGRAM = """%
(compensation test: arcs, G91 moves, comments)
G21 G90 G17 G54 ; metric, absolute
N10 G0 X10 Y20 Z-50 (rapid to start)
N20 G1 X100 Y-30 F500 (cut)
G2 X150 Y20 I50 J0 (cw arc, centre offsets)
G3 X100 Y70 R50
G91 G1 X-20 Y5 (incremental)
X-10 Z-5
G90 M8
G18 G2 X90 Z-55 I10 K0 (arc in ZX)
G17 G1 X-200 Y-150 Z-200
M2
%
"""
# the programmed end of each move line, by hand (X, Y, Z)
ENDS = {4: (10, 20, -50), 5: (100, -30, -50), 6: (150, 20, -50), 7: (100, 70, -50), 8: (80, 75, -50),
        9: (70, 75, -55), 11: (90, 75, -55), 12: (-200, -150, -200)}
# the programmed path of each move: ("line", start, end) or ("arc", centre, radius, plane axes)
GEOMETRY = {5: ("line", (10, 20, -50), (100, -30, -50)), 6: ("arc", (150, -30, -50), 50, (0, 1)),
            7: ("arc", (100, 20, -50), 50, (0, 1)), 8: ("line", (100, 70, -50), (80, 75, -50)),
            9: ("line", (80, 75, -50), (70, 75, -55)), 11: ("arc", (80, 75, -55), 10, (2, 0)),
            12: ("line", (90, 75, -55), (-200, -150, -200))}
DEBUG = "(DEBUG,P #<_metric> #<_x> #<_y> #<_z>)"


def _interpret(text: str, tmp_path, name: str) -> list[tuple[int | None, np.ndarray]]:
    """Run a program through rs274 with a position report after every line: (source line tag, XYZ mm)."""
    rs274 = require_tool("rs274")
    lines = text.splitlines()
    out = []
    tags = []
    for line in lines:
        out.append(line)
        if line.strip() and line.strip() != "%" and not line.strip().startswith("M2"):
            out.append(DEBUG)
            m = re.search(r"\(line (\d+)\)", line)
            tags.append(int(m.group(1)) if m else None)
    path = tmp_path / f"{name}.ngc"
    path.write_text("\n".join(out) + "\n")
    result = subprocess.run([rs274, "-g", str(path)], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    messages = re.findall(r'MESSAGE\("P ([-\d. ]+)"\)', result.stdout)
    assert len(messages) == len(tags), result.stdout[-2000:] + result.stderr
    positions = []
    for tag, msg in zip(tags, messages):
        metric, *xyz = (float(v) for v in msg.split())
        positions.append((tag, np.array(xyz) * (1.0 if metric else 25.4)))
    return positions


def _distance_to(geometry, p: np.ndarray) -> float:
    """Distance (mm) from axis-space point p to a programmed line segment or arc (hand geometry)."""
    if geometry[0] == "line":
        a, b = np.array(geometry[1], float), np.array(geometry[2], float)
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
        return float(np.linalg.norm(p - (a + t * (b - a))))
    _, centre, radius, (i, j) = geometry
    c = np.array(centre, float)
    k = 3 - i - j
    in_plane = math.hypot(p[i] - c[i], p[j] - c[j]) - radius
    return math.hypot(in_plane, p[k] - c[k])


@pytest.fixture(scope="module")
def vmc3():
    machine = load_machine(MACHINES / "vmc3.machine")
    return machine, random_values(machine, seed=11)


def test_rs274_endpoints_and_path_within_tol(vmc3, tmp_path):
    machine, values = vmc3
    tol = 0.5
    new, summary = compensate_program(machine, PROGRAM, values, tol_um=tol)
    positions = _interpret(new, tmp_path, "compensated")
    # 1. the last interpreted position of each source line is the corrected command of its programmed end
    last = {}
    for tag, xyz in positions:
        if tag is not None:
            last[tag] = xyz
    assert set(last) == set(ENDS)
    ends = np.array([ENDS[k] for k in sorted(ENDS)], float)
    expected = correct(machine, {"X": ends[:, 0], "Y": ends[:, 1], "Z": ends[:, 2]}, values).commands
    got = np.array([last[k] for k in sorted(ENDS)])
    for col, axis in enumerate("XYZ"):
        assert np.max(np.abs(got[:, col] - expected[axis])) < 2e-6  # mm: the 6-decimal output and report
    assert np.max(np.abs(got - ends)) > 0.003  # and the corrections are real (µm-size)
    # 2. the exact model along the interpreted straight moves stays within tol of the programmed path
    exact = ExactModel(machine)
    origin = exact.nominal_position({"X": 0.0, "Y": 0.0, "Z": 0.0})
    for axis_index, axis in enumerate("XYZ"):  # nominal tool position = axis commands + a constant (vmc3)
        unit = {a: 0.0 for a in "XYZ"}
        unit[axis] = 1.0
        assert np.allclose(exact.nominal_position(unit) - origin, np.eye(3)[axis_index])
    worst = 0.0
    for (_, a), (tag, b) in zip(positions[:-1], positions[1:]):
        if tag not in GEOMETRY:
            continue
        u = np.linspace(0, 1, 9)[:, None]
        q = a + u * (b - a)
        actual = exact.poses({"X": q[:, 0], "Y": q[:, 1], "Z": q[:, 2]}, values)[:, :3, 3] - origin
        worst = max(worst, max(_distance_to(GEOMETRY[tag], p) for p in actual) * 1000.0)
    assert worst < tol
    # without the correction the same path is far off: the test can see a failure
    unc = _interpret(PROGRAM, tmp_path, "plain")
    q = np.array([xyz for _, xyz in unc])
    plain = exact.poses({"X": q[:, 0], "Y": q[:, 1], "Z": q[:, 2]}, values)[:, :3, 3] - origin
    assert np.max(np.linalg.norm(plain - q, axis=-1)) * 1000.0 > 5.0
    assert summary["segments"] > 100


def test_round_trip_with_zero_errors(tmp_path):
    machine = load_machine(MACHINES / "vmc3.machine")
    zero = {p.symbol: 0.0 for p in machine.parameters}
    new, _ = compensate_program(machine, PROGRAM, zero, tol_um=0.5)
    # comments and unrecognised words survive, in order; lines without moves are untouched
    comments = lambda text: re.findall(r"\([^)]*\)|;.*", text)  # noqa: E731
    assert [c for c in comments(new) if not c.startswith("(line ")] == comments(PROGRAM)
    for number, line in enumerate(PROGRAM.splitlines(), start=1):
        if number not in ENDS:
            assert line in new.splitlines()
    for word in ("N10", "N20", "F500", "G54", "M8", "G91", "G18", "G17"):
        assert word in new
    # the interpreter ends every source line where the original program does
    original = _interpret(PROGRAM, tmp_path, "original")
    rewritten = _interpret(new, tmp_path, "rewritten")
    plain_lines = [n for n, line in enumerate(PROGRAM.splitlines(), start=1)
                   if line.strip() and line.strip() != "%" and not line.startswith("M2")]
    by_line = dict(zip(plain_lines, (xyz for _, xyz in original)))
    last = {}
    for tag, xyz in rewritten:
        if tag is not None:
            last[tag] = xyz
    for number, xyz in last.items():
        assert np.max(np.abs(xyz - by_line[number])) < 1e-6
        assert np.allclose(xyz, ENDS[number], atol=1e-6)


def test_cli_gcode(tmp_path, vmc3, capsys):
    import json

    machine, values = vmc3
    (tmp_path / "v.json").write_text(json.dumps(values))
    (tmp_path / "in.ngc").write_text(PROGRAM)
    args = ["compensate", str(MACHINES / "vmc3.machine"), "--gcode", str(tmp_path / "in.ngc"), "-o",
            str(tmp_path / "out.ngc"), "--values", str(tmp_path / "v.json"), "--tol", "1.0"]
    assert main(args) == 0
    assert "straight moves within 1 um" in capsys.readouterr().out
    assert "(line 6)" in (tmp_path / "out.ngc").read_text()


@pytest.mark.parametrize("text,where,what", [
    ("G1 X10\nG28 X0\n", "2:1", "G28"),
    ("G1 X10\nG1 X#1\n", "2:4", "not a word"),
    ("G1 X10 (open\n", "1:8", "not closed"),
    ("G1 X1000\n", "1:4", "outside the axis range"),
    ("G1 X10 Q1 A5\n", "1:11", "no such axis"),
    ("G2 X10 Y0 I1 J0\n", "1:4", "radius"),
    ("X10\n", "1:1", "without a motion mode"),
    ("o100 sub\nG1 X1\no100 endsub\n", "1:1", "control flow"),
    ("G1 X10 Y5 G0 X2\n", "1:11", "two motion"),
    ("G3 X10 Y0 R2\n", "1:11", "too small"),
])
def test_errors_name_line_and_column(text, where, what):
    machine = load_machine(MACHINES / "vmc3.machine")
    zero = {p.symbol: 0.0 for p in machine.parameters}
    with pytest.raises(MachineDSLError) as info:
        compensate_program(machine, text, zero, path="p.ngc")
    assert str(info.value).startswith(f"p.ngc:{where}:"), str(info.value)
    assert what in str(info.value)


_MACHINE = load_machine(MACHINES / "vmc3.machine")
_VALUES = random_values(_MACHINE, seed=2)
_number = st.floats(-60, 60, allow_nan=False).map(lambda v: f"{v:.3f}")
_word = st.one_of(
    st.sampled_from(["G0", "G1", "G2", "G3", "G90", "G91", "G17", "G18", "G19", "G20", "G21", "G90.1", "G91.1",
                     "M3", "M5", "S1000", "F200", "T1", "G54", "G28", "G92", "G80", "(c)", "; x", "#1=2", "[1]",
                     "(", "O100", "o1 sub", "/", "%", "N5", "P2", "E3", "A1", "Q", "X", "@", "G64 P0.01"]),
    st.builds(lambda letter, v: letter + v, st.sampled_from(list("XYZIJKR")), _number),
)
_program = st.lists(st.lists(_word, max_size=6).map(" ".join), max_size=8).map("\n".join)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_program)
def test_random_programs_never_crash(text):
    try:
        new, _ = compensate_program(_MACHINE, text, _VALUES, tol_um=2.0, path="r.ngc")
    except MachineDSLError as err:
        assert re.match(r"r\.ngc:\d+:\d+: ", str(err)), str(err)
    else:
        assert isinstance(new, str)
