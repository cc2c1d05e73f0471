"""``compensate --gcode --sensors``: a program compensated for the temperatures it will run at, on a machine whose
errors follow its sensors (docs/thermal.md). The output, pushed through the independent reference (tests/reference.py,
plain 4x4 transforms, with the thermal formula of tests/test_sensors_fit.py written out there) at those
temperatures, lands on the input's path; what cannot be known is refused."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest
from conftest import require_tool
from test_sensors_fit import BED_PPM_PER_K, MACHINE, SPINDLE_UM_PER_K, thermal_errors

from machinedsl import api
from machinedsl.cli import main
from machinedsl.errors import MachineDSLError
from machinedsl.language import parse_machine
from tests import reference as ref

KNOWN = MACHINE.replace("poly(1) of=T_spindle", f"poly(1) of=T_spindle [{SPINDLE_UM_PER_K}]").replace(
    "basis(X * (T_bed - 20))", f"basis(X * (T_bed - 20)) [{BED_PPM_PER_K * 1e-3}]")
PROGRAM = """G21 G90 G17
G0 X-300 Y-100 Z-100
G1 X300 F800
G1 Y150 Z-250
G1 X-250 Y-200 Z-50
M2
"""
START = {"X": 0.0, "Y": 0.0, "Z": 0.0}
HELD = {"T_spindle": 34.0, "T_bed": 23.5}
MOVE = re.compile(r"^(G[01])\b")


def commands(text: str) -> list[dict[str, float]]:
    """The axis positions the output commands, move by move (absolute, mm), from the start."""
    position, out = dict(START), [dict(START)]
    for line in text.splitlines():
        code = re.sub(r"\([^)]*\)", "", line)
        if MOVE.match(code.strip()):
            for letter, value in re.findall(r"([XYZ])\s*(-?[\d.]+)", code):
                position[letter] = float(value)
            out.append(dict(position))
    return out


def off_path_um(text: str, temperatures: dict[str, float]) -> float:
    """The largest distance (µm) of the reference machine's tool, along every commanded straight move of ``text`` at
    ``temperatures``, from the input program's path."""
    corners = [ref.nominal_position(ref.vmc3(), q) for q in commands(PROGRAM)]
    worst = 0.0
    done = commands(text)[1:]  # from the first move's end: the machine starts where it stands, uncompensated
    for a, b in zip(done, done[1:]):
        for s in np.linspace(0.0, 1.0, 11):
            q = {k: a[k] + s * (b[k] - a[k]) for k in "XYZ"}
            actual = ref.pose(ref.vmc3(), q, thermal_errors(q | temperatures))[:3, 3]
            worst = max(worst, min(_to_segment(actual, p, r) for p, r in zip(corners, corners[1:])))
    return worst * 1e3


def _to_segment(x: np.ndarray, p: np.ndarray, r: np.ndarray) -> float:
    d = r - p
    s = np.clip(np.dot(x - p, d) / max(np.dot(d, d), 1e-300), 0.0, 1.0)
    return float(np.linalg.norm(x - (p + s * d)))


def test_a_program_compensated_for_its_temperatures_lands_on_its_path():
    machine = parse_machine(KNOWN, "vmc3t.machine")
    report = api.compensate_gcode(machine, PROGRAM, start=START, sensors=HELD)
    text = report.text
    # said before the first move, and the program's own lines kept
    first_move = next(k for k, line in enumerate(text.splitlines()) if MOVE.match(line))
    assert text.splitlines()[first_move - 1] == ("(compensated for the temperatures T_spindle = 34 degC, T_bed = 23.5 "
                                                 "degC: run it at those - docs/thermal.md)")
    assert text.splitlines()[0] == "G21 G90 G17" and text.rstrip().endswith("M2")
    assert off_path_um(text, HELD) < 0.5
    # the same program at other temperatures is off by the thermal errors: 1.2 um/K of the housing and more
    assert off_path_um(text, {"T_spindle": 24.0, "T_bed": 20.0}) > 10.0
    assert off_path_um(PROGRAM, HELD) > 15.0


def test_the_output_is_a_program_linuxcnc_reads(tmp_path):
    """The note is one well-formed comment: rs274 reads the output to the same moves."""
    rs274 = require_tool("rs274")
    machine = parse_machine(KNOWN, "vmc3t.machine")
    text = api.compensate_gcode(machine, PROGRAM, start=START, sensors=HELD).text
    (tmp_path / "out.ngc").write_text(text)
    result = subprocess.run([rs274, "-g", str(tmp_path / "out.ngc")], capture_output=True, text=True,
                            cwd=tmp_path, timeout=120, env={"HOME": str(tmp_path), "PATH": "/usr/bin:/bin"})
    assert "COMMENT(\"compensated for the temperatures T_spindle = 34 degC" in result.stdout
    assert result.stdout.count("STRAIGHT_FEED") == 3 and not re.search(r"error", result.stdout + result.stderr,
                                                                        re.IGNORECASE)


@pytest.mark.parametrize(("sensors", "message"), [
    (None, r"depend on T_spindle \(degC\), T_bed \(degC\): give the temperatures the program will run at, "
           r"--sensors T_spindle=20,T_bed=20 .*HAL component"),
    ({"T_spindle": 30.0}, r"depend on T_bed \(degC\)"),
    ({"T_spindle": 30.0, "T_bed": 20.0, "T_oil": 25.0}, r"has no sensor T_oil \(it declares: T_spindle, T_bed\)"),
    ({"T_spindle": 30.0, "T_bed": 40.0}, r"T_bed=40 degC is outside the sensor's range 15 .. 30 degC"),
    ({"T_spindle": -300.0, "T_bed": 20.0}, r"T_spindle=-300: not a temperature in degC"),
    ({"T_spindle": float("nan"), "T_bed": 20.0}, r"not a temperature"),
])
def test_what_cannot_be_known_is_refused(sensors, message):
    machine = parse_machine(KNOWN, "vmc3t.machine")
    with pytest.raises(MachineDSLError, match=message):
        api.compensate_gcode(machine, PROGRAM, start=START, sensors=sensors)


def test_a_lag_is_left_to_the_run_time_compensation():
    lagged = KNOWN.replace(f"poly(1) of=T_spindle [{SPINDLE_UM_PER_K}]", "lag(tau=2400) of=T_spindle [1.2]")
    machine = parse_machine(lagged, "vmc3t.machine")
    with pytest.raises(MachineDSLError, match=r"lags sensor T_spindle \(lag\(tau=2400\)\): its value depends on the "
                                              r"temperatures' history.*linuxcnc-hal"):
        api.compensate_gcode(machine, PROGRAM, start=START, sensors=HELD)


def test_the_command_line(tmp_path, capsys):
    (tmp_path / "m.machine").write_text(KNOWN)
    (tmp_path / "p.ngc").write_text(PROGRAM)
    out = tmp_path / "c.ngc"
    args = ["compensate", str(tmp_path / "m.machine"), "--gcode", str(tmp_path / "p.ngc"), "-o", str(out),
            "--interpreter", "own", "--start", "X=0,Y=0,Z=0"]
    assert main(args + ["--sensors", "T_spindle=34,T_bed=23.5"]) == 0
    assert off_path_um(out.read_text(), HELD) < 0.5
    assert main(args + ["--force"]) == 2
    assert "--sensors T_spindle=20,T_bed=20" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        main(args + ["--force", "--sensors", "T_spindle=warm"])
    assert stop.value.code == 2 and "write SENSOR=NUMBER" in capsys.readouterr().err
    points = tmp_path / "pts.csv"
    points.write_text("X,Y,Z,T_spindle,T_bed\n0,0,-100,30,21\n")
    assert main(["compensate", str(tmp_path / "m.machine"), "--points", str(points), "-o", str(tmp_path / "o.csv"),
                 "--sensors", "T_spindle=30"]) == 2
    assert "--sensors is for --gcode" in capsys.readouterr().err
