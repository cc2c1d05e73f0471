"""The linuxcnc-hal target: built with halcompile, run in halrun (1 ms servo thread) as an unprivileged user,
pins set at 20 poses, outputs compared with the python target inside HAL (sum2: out - expected, so getp's
7 printed digits show the residual, not the value)."""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest
from conftest import IN_CI, require_tool
from test_gen_common import machine, python_module, random_inputs, render, scaled_values, write

USER = "mdslhal"
POSES = 20


def _user() -> str:
    if subprocess.run(["id", USER], capture_output=True).returncode != 0:
        subprocess.run(["useradd", "-m", USER], check=True)
    return USER


def _install(tmp_path, m, values):
    files = render(m, "linuxcnc-hal", values=values)
    assert set(files) == {f"{m.name}_comp.comp", f"{m.name}_comp.hal", f"{m.name}_eoffset.ini"}
    write(files, tmp_path)
    result = subprocess.run(["halcompile", "--install", f"{m.name}_comp.comp"], cwd=tmp_path, capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    return files


@pytest.mark.parametrize("name", ["vmc3", "trt_gear5"])
def test_hal_component_in_halrun(tmp_path, name):
    require_tool("halcompile")
    require_tool("halrun")
    if os.geteuid() != 0:
        if IN_CI:
            pytest.fail("the HAL test needs root (to create the unprivileged user and install the component)")
        pytest.skip("needs root to create the unprivileged user and install the component")
    m = machine(name)
    rng = np.random.default_rng(21)
    values = scaled_values(m, rng)
    inputs = random_inputs(m, rng, POSES)
    files = _install(tmp_path, m, values)
    comp = files[f"{m.name}_comp.comp"]
    for n in m.inputs:
        assert f"pin in float {n.lower()} " in comp
    py = python_module(m, values=values)
    inst = f"{m.name.replace('_', '-')}-comp.0"
    outs = ["ex", "ey", "ez", "ea", "eb", "ec"] + [f"cmd-{a.lower()}" for a in m.axis_names]
    changed = dict(values)
    param = m.parameters[-1].symbol  # one fitted value changed at run time
    changed[param] = values[param] + 10.0
    lines = ["loadrt threads name1=servo period1=1000000", f"loadrt {m.name}_comp", f"loadrt sum2 count={len(outs)}",
             f"addf {inst} servo"] + [f"addf sum2.{k} servo" for k in range(len(outs))]
    lines += [f"net n{k} {inst}.{o} => sum2.{k}.in0" for k, o in enumerate(outs)] + ["start"]
    expected_rows = []

    def pose(i, model):
        e = model.error(**{n: inputs[n][i] for n in m.inputs})
        c = model.compensate(**{n: inputs[n][i] for n in m.inputs})
        row = list(e) + [float(c[a]) for a in m.axis_names]
        expected_rows.append(row)
        out = [f"setp {inst}.{n.lower().replace('_', '-')} {float(inputs[n][i])!r}" for n in m.inputs]
        out += [f"setp sum2.{k}.in1 {-float(v)!r}" for k, v in enumerate(row)]
        return out + ["loadusr -w sleep 0.01"] + [f"getp sum2.{k}.out" for k in range(len(outs))]

    for i in range(POSES):
        lines += pose(i, py)
    lines.append(f"setp {inst}.{param.lower().replace('_', '-')} {changed[param]!r}")
    py_changed = python_module(m, values=changed)
    for i in range(3):
        lines += pose(i, py_changed)
    lines += ["getp servo.time", "getp servo.tmax", f"getp {inst}.time", f"getp {inst}.tmax", "stop"]
    script = tmp_path / "test.hal"
    script.write_text("\n".join(lines) + "\n")
    os.chmod(tmp_path, 0o755)
    for p in (tmp_path, *tmp_path.parents):
        if str(p) in ("/", "/tmp"):
            break
        os.chmod(p, 0o755)
    user = _user()
    result = subprocess.run(["su", user, "-c", f"halrun -f {script}"], capture_output=True, text=True, timeout=300)
    subprocess.run(["su", user, "-c", "halrun -U"], capture_output=True, text=True)
    numbers = []
    for line in result.stdout.splitlines():
        try:
            numbers.append(float(line.strip()))
        except ValueError:
            continue
    n_out = len(outs)
    assert len(numbers) == (POSES + 3) * n_out + 4, result.stdout[-3000:] + result.stderr[-3000:]
    residual = np.array(numbers[:-4]).reshape(POSES + 3, n_out)
    residual[:, 6:] *= 1000  # commands: mm -> um
    print(f"{name}: max |HAL - python| = {np.abs(residual).max():.2e} um/urad; servo thread time "
          f"{numbers[-4]:.0f} ns, tmax {numbers[-3]:.0f} ns; {inst} time {numbers[-2]:.0f}, tmax {numbers[-1]:.0f} "
          f"(CPU cycles or ns, as rtapi reports them)")
    assert np.abs(residual).max() < 1e-6
    # the run-time parameter change did change the outputs, as the python target predicts
    before = np.array(expected_rows[:3])
    after = np.array(expected_rows[POSES:])
    assert np.abs(after - before).max() > 1.0
    assert shutil.which("halcmd")
