"""The linuxcnc-config target run for real: LinuxCNC 2.9 headless (tests/linuxcnc_display/display.py as the display
program, under /usr/bin/python3) from the generated INI, as an unprivileged user. It homes, runs a G-code program
through the interpreter and the motion planner with a dwell at each programmed point, samples the joints every
10 ms, and checks at the home position and at each dwell that the joints equal the python target's compensated
commands for the programmed position (the component computes the same model in C; test_gen_hal compares the two
in halrun) within 0.1 um. Then it changes one calibration parameter with setp while LinuxCNC runs: the joints stay
where they were until the commit (load), then move by the amount the model predicts."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import reference as ref
import rtapi_user
from conftest import require_tool
from identify_helpers import reference_errors
from test_gen_common import python_module, render, scaled_values, write

from machinedsl.errors import MachineDSLError
from machinedsl.language import parse_machine
from machinedsl.resources import machine_path

DISPLAY = Path(__file__).resolve().parent / "linuxcnc_display" / "display.py"
TOL_MM = 1e-4  # 0.1 um
DWELL_S = 1.5
STILL_MM = 1e-4  # a joint that moved less than this in one 10 ms sample stands (the offsets hunt ~10 nm at rest)

#: per machine: the programmed points (axis -> position), the parameter changed at run time and by how much
CASES = {
    "vmc3": ([{"X": 120.0, "Y": -80.0, "Z": -60.0}, {"X": -250.0, "Y": 150.0, "Z": -280.0},
              {"X": 310.0, "Y": 200.0, "Z": -150.0}], "EC0X_v", 25.0),
    "ca_head5": ([{"X": 150.0, "Y": -100.0, "Z": -80.0, "C": 30.0, "A": 20.0},
                  {"X": -300.0, "Y": 180.0, "Z": -250.0, "C": -120.0, "A": -45.0},
                  {"X": 220.0, "Y": 60.0, "Z": -150.0, "C": 75.0, "A": 60.0}], "EB0A_v", 100.0),
}


REFERENCES = {"vmc3": ref.vmc3, "ca_head5": ref.ca_head5}


def _program(points: list[dict[str, float]]) -> str:
    lines = ["G21 G90 G94"]
    for p in points:
        lines.append("G1 F3000 " + " ".join(f"{a}{v:.4f}" for a, v in p.items()))
        lines.append(f"G4 P{DWELL_S}")
    return "\n".join(lines + ["M2", ""])


def _dwells(samples: list[list[float]]) -> list[np.ndarray]:
    """The mean joint positions of every stretch of >= 0.8 s standing still (last half of it)."""
    rows = np.array(samples)
    t, q = rows[:, 0], rows[:, 2:]
    still = np.r_[False, np.abs(np.diff(q, axis=0)).max(axis=1) < STILL_MM]
    out, start = [], None
    for i, s in enumerate(np.r_[still, False]):
        if s and start is None:
            start = i
        elif not s and start is not None:
            if t[i - 1] - t[start] >= 0.8:
                half = start + (i - start) // 2
                out.append(q[half:i].mean(axis=0))
            start = None
    return out


def run_headless(folder: Path, ini: Path, job: dict) -> tuple[dict, str]:
    """Run LinuxCNC headless on ``ini`` as the unprivileged user with ``job`` (the program, the pins to set, the
    settle time: job.json, read by the display in the ini), everything stopped after it; the display's result and
    LinuxCNC's log."""
    (folder / "job.json").write_text(json.dumps(job))
    rtapi_user.give_to_user(folder)
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    with rtapi_user.realtime_lock():
        Path("/tmp/linuxcnc.lock").unlink(missing_ok=True)
        proc = subprocess.Popen(["su", rtapi_user.user(), "-c",
                                 f"unset DISPLAY; cd {folder} && script -qfec 'linuxcnc {ini.name}' log.txt"],
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)
        try:
            out, _ = proc.communicate(timeout=240)
        except subprocess.TimeoutExpired:
            out = "(timed out)"
        finally:
            _stop(proc)
            time.sleep(0.5)
            left = rtapi_user.live_processes()
    log = (folder / "log.txt").read_text(errors="replace") if (folder / "log.txt").exists() else ""
    assert not left, f"processes left running after the LinuxCNC run: {left}"
    assert (folder / "result.json").exists(), out[-3000:] + log[-3000:]
    run = json.loads((folder / "result.json").read_text())
    assert "failure" not in run, run.get("failure", "") + log[-3000:]
    return run, log


def _stop(proc: subprocess.Popen) -> None:
    """Stop the linuxcnc script and everything the user still runs; unload rtapi; drop a stale lock."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    for pid, _ in rtapi_user.live_processes():
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    subprocess.run(["su", rtapi_user.user(), "-c", "halrun -U"], capture_output=True, text=True, timeout=60)
    Path("/tmp/linuxcnc.lock").unlink(missing_ok=True)


@pytest.mark.parametrize("name", sorted(CASES))
def test_linuxcnc_runs_the_compensation(name):
    for tool in ("linuxcnc", "halcompile", "halcmd", "script"):
        require_tool(tool)
    if not Path("/usr/bin/python3").exists() or subprocess.run(
            ["/usr/bin/python3", "-c", "import linuxcnc"], capture_output=True).returncode != 0:
        pytest.fail("/usr/bin/python3 cannot import linuxcnc: .ci/run must install linuxcnc-uspace")
    rtapi_user.require_root()
    points, param, change = CASES[name]
    # a name of its own, so that the installed component is not another test's
    text = machine_path(name).read_text().replace(f"machine {name} ", f"machine lcnc_{name} ", 1)
    m = parse_machine(text, f"lcnc_{name}.machine")
    values = scaled_values(m, np.random.default_rng(15))
    with rtapi_user.user_folder() as folder:
        _run(m, name, values, folder)


def _run(m, name, values, folder):
    points, param, change = CASES[name]
    write(render(m, "linuxcnc-config", values=values), folder)
    ini = folder / f"{m.name}.ini"
    result = subprocess.run(["halcompile", "--install", f"{m.name}_comp.comp"], cwd=folder, capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    text = ini.read_text()
    assert "\nDISPLAY = axis\n" in text
    ini.write_text(text.replace("\nDISPLAY = axis\n", f"\nDISPLAY = {DISPLAY}\n"))
    (folder / "prog.ngc").write_text(_program(points))
    letters = [line.split("=", 1)[1].strip() for line in text.splitlines() if line.startswith("COORDINATES")][0]
    hal = m.name.replace("_", "-") + "-comp.0"
    pin = param.lower().replace("_", "-")
    job = {"joints": len(letters), "program": str(folder / "prog.ngc"), "settle": 0.6, "timeout": 120,
           "setp": [[f"{hal}.{pin}", values[param] + change]], "commit": f"{hal}.load"}
    run, log = run_headless(folder, ini, job)

    py = python_module(m, values=values)
    changed = dict(values, **{param: values[param] + change})
    py_changed = python_module(m, values=changed)

    def joints(model, point):
        q = {a: point.get(a, 0.0) for a in m.axis_names}
        cmd = model.compensate(**q)
        return np.array([float(cmd[a]) for a in letters]), np.array([q[a] for a in letters])

    dwells = _dwells(run["samples"])
    assert len(dwells) == len(points), f"{len(dwells)} dwells seen for {len(points)} points:\n" + log[-2000:]
    rows = [("home", {}, np.array(run["home"]))] + [(f"point {k + 1}", p, d) for k, (p, d) in
                                                     enumerate(zip(points, dwells))]
    print(f"\n{name}: joints {letters}; measured joint - programmed, expected (model) - programmed, "
          f"measured - expected, um")
    worst, largest = 0.0, 0.0
    for label, point, measured in rows:
        expected, programmed = joints(py, point)
        residual = (measured - expected) * 1000
        worst = max(worst, float(np.abs(residual).max()))
        largest = max(largest, float(np.abs(expected - programmed).max()) * 1000)
        print(f"  {label:8s} {' '.join(f'{a}{point.get(a, 0.0):g}' for a in letters)}")
        print(f"    measured-programmed {np.array2string((measured - programmed) * 1000, precision=4)}")
        print(f"    expected-programmed {np.array2string((expected - programmed) * 1000, precision=4)}")
        print(f"    measured-expected   {np.array2string(residual, precision=5)}")
    assert largest > 5.0  # the compensation is large enough for the check to mean something
    assert worst < TOL_MM * 1000

    # independently (tests/reference.py): at the sampled joints the tool is where the nominal machine puts it at
    # the programmed position, and without the compensation it would not be
    reference = REFERENCES[name]()
    errors = reference_errors(m, reference, values)
    gaps, uncompensated = [], []
    for _label, point, measured in rows:
        q = {a: point.get(a, 0.0) for a in m.axis_names}
        nominal = ref.pose(reference, q)[:3, 3]
        actual = ref.pose(reference, dict(zip(letters, measured)), errors)[:3, 3]
        gaps.append(float(np.abs(actual - nominal).max()) * 1000)
        uncompensated.append(float(np.abs(ref.pose(reference, q, errors)[:3, 3] - nominal).max()) * 1000)
    print(f"  tool - nominal (reference chain), um: compensated {' '.join(f'{g:.5f}' for g in gaps)}; "
          f"uncompensated {' '.join(f'{g:.3f}' for g in uncompensated)}")
    assert max(gaps) < TOL_MM * 1000
    assert max(uncompensated) > 5.0

    # run-time change of one parameter: nothing moves until the commit, then the predicted amount
    last = points[-1]
    old, _ = joints(py, last)
    new, _ = joints(py_changed, last)
    before, staged, after = (np.array(run[k]) for k in ("before", "staged", "after"))
    print(f"  setp {param} {values[param]:+.4f} -> {values[param] + change:+.4f} at point {len(points)}:")
    print(f"    predicted move       {np.array2string((new - old) * 1000, precision=4)} um")
    print(f"    after setp (staged)  {np.array2string((staged - before) * 1000, precision=5)} um")
    print(f"    after load (commit)  {np.array2string((after - before) * 1000, precision=4)} um; "
          f"commits {run['commits']}, load reads {run['load_after']}")
    assert np.abs(new - old).max() * 1000 > 1.0
    assert np.abs(staged - before).max() < TOL_MM
    assert np.abs(after - new).max() < TOL_MM
    assert run["commits"] == ["0", "1"] and run["load_after"] == "FALSE"
    assert shutil.which("halcmd")


@pytest.mark.parametrize("name, says", [
    ("kr5", "axes A1, A2, A3, A4, A5, A6 are not LinuxCNC axis letters"),
    ("b2k3032_grinder", "LinuxCNC works in mm or in and deg or rad, the file in m / rad"),
])
def test_config_refuses_what_linuxcnc_cannot_run(name, says):
    m = parse_machine(machine_path(name).read_text(), f"{name}.machine")
    with pytest.raises(MachineDSLError, match=says):
        render(m, "linuxcnc-config", values={p.symbol: 0.0 for p in m.parameters})


def test_config_refuses_an_axis_without_range():
    text = """machine xz "two axes" {
    base bed
    linear X: table on bed along -x range -100 .. 100
    linear Z: head on bed along +z
    workpiece part on table
    tool tip on head
    errors X { EXX = poly(1) }
}
"""
    m = parse_machine(text, "xz.machine")
    with pytest.raises(MachineDSLError, match="axes Z have no range"):
        render(m, "linuxcnc-config", values={p.symbol: 0.0 for p in m.parameters})


def test_config_files_and_hal_modules_loaded_once():
    """Every file the README names is written; each HAL module is loaded by one loadrt (LinuxCNC refuses a second
    one: "already exists"), and the component's function is added after the motion controller's."""
    m = parse_machine(machine_path("trt_gear5").read_text(), "trt_gear5.machine")
    files = render(m, "linuxcnc-config", values={p.symbol: 0.0 for p in m.parameters})
    assert set(files) == {"trt_gear5.ini", "trt_gear5_sim.hal", "trt_gear5_comp.hal", "trt_gear5_comp.comp",
                          "trt_gear5.tbl", "README.md"}
    hal = files["trt_gear5_sim.hal"] + files["trt_gear5_comp.hal"]
    modules = [line.split()[1] for line in hal.splitlines() if line.startswith("loadrt ")]
    assert len(modules) == len(set(modules)), modules
    addf = [line.split()[1] for line in hal.splitlines() if line.startswith("addf ")]
    assert addf.index("motion-controller") < addf.index("trt-gear5-comp.0") < addf.index("trt-gear5-comp-offset-x")
    assert "eoffset =>" not in hal and "axis.x.eoffset " not in hal  # the applied offset is not fed back
    ini = files["trt_gear5.ini"]
    assert "KINEMATICS = trivkins coordinates=XYZAC" in ini and "JOINTS = 5" in ini
    assert "pin in float l = 150.0" in files["trt_gear5_comp.comp"]
