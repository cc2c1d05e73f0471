"""The linuxcnc-hal target: built with halcompile, run in halrun (1 ms servo thread) as an unprivileged user,
pins set at 20 poses, outputs compared with the python target inside HAL (sum2: out - expected, so getp's
7 printed digits show the residual, not the value)."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
import rtapi_user
from conftest import require_tool
from test_gen_common import machine, python_module, random_inputs, render, scaled_values, write

from machinedsl.language import parse_machine

POSES = 20


def _halrun(folder, lines: list[str]) -> subprocess.CompletedProcess:
    """Run a HAL script as the unprivileged user, then unload everything (call it holding the realtime lock)."""
    script = folder / "test.hal"
    script.write_text("\n".join(lines) + "\n")
    rtapi_user.give_to_user(folder)
    user = rtapi_user.user()
    result = subprocess.run(["su", user, "-c", f"halrun -f {script}"], capture_output=True, text=True, timeout=300)
    subprocess.run(["su", user, "-c", "halrun -U"], capture_output=True, text=True)
    return result


def _numbers(text: str) -> list[float]:
    out = []
    for line in text.splitlines():
        try:
            out.append(float(line.strip()))
        except ValueError:
            continue
    return out


def _install(tmp_path, m, values):
    files = render(m, "linuxcnc-hal", values=values)
    assert set(files) == {f"{m.name}_comp.comp", f"{m.name}_comp.hal", f"{m.name}_eoffset.ini"}
    write(files, tmp_path)
    result = subprocess.run(["halcompile", "--install", f"{m.name}_comp.comp"], cwd=tmp_path, capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    return files


@pytest.mark.parametrize("name", ["vmc3", "trt_gear5"])
def test_hal_component_in_halrun(name):
    require_tool("halcompile")
    require_tool("halrun")
    rtapi_user.require_root()
    with rtapi_user.user_folder() as folder, rtapi_user.realtime_lock():
        _component_in_halrun(folder, name)


def _component_in_halrun(tmp_path, name):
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
    lines.append(f"setp {inst}.load 1")
    py_changed = python_module(m, values=changed)
    for i in range(3):
        lines += pose(i, py_changed)
    lines += ["getp servo.time", "getp servo.tmax", f"getp {inst}.time", f"getp {inst}.tmax", "stop"]
    result = _halrun(tmp_path, lines)
    numbers = _numbers(result.stdout)
    n_out = len(outs)
    assert len(numbers) == (POSES + 3) * n_out + 4, result.stdout[-3000:] + result.stderr[-3000:]
    residual = np.array(numbers[:-4]).reshape(POSES + 3, n_out)
    residual[:, 6:] *= 1000  # commands: mm -> um
    print(f"{name}: max |HAL - python| = {np.abs(residual).max():.2e} um/urad; servo thread time "
          f"{numbers[-4]:.0f} ns, tmax {numbers[-3]:.0f} ns; {inst} time {numbers[-2]:.0f}, tmax {numbers[-1]:.0f} "
          f"(CPU clocks: rtapi_get_clocks is the TSC; benchmarks/hal_comp_time.py converts to ns)")
    assert np.abs(residual).max() < 1e-6
    # the run-time parameter change did change the outputs, as the python target predicts
    before = np.array(expected_rows[:3])
    after = np.array(expected_rows[POSES:])
    assert np.abs(after - before).max() > 1.0
    assert shutil.which("halcmd")


def test_calibration_commit_is_atomic():
    """Four parameters changed by four setp's, with time between them: every servo period (sampled by halsampler)
    puts out the old commands until the commit, the new ones after it, never a mix; getp after each setp shows the
    old ones still, and load reads 0 again once taken."""
    require_tool("halcompile")
    require_tool("halrun")
    require_tool("halsampler")
    rtapi_user.require_root()
    text = machine("vmc3").source.replace("machine vmc3 ", "machine atomic_vmc3 ", 1)
    m = parse_machine(text, "atomic_vmc3.machine")
    rng = np.random.default_rng(3)
    values = scaled_values(m, rng)
    params = ["EC0X_v", "EXX_a1", "EZY_a2", "EBZ_c1"]
    changed = dict(values, **{p: values[p] + 20.0 * (k + 1) / (1.0 if p.endswith("_v") or "_a" in p else 400.0)
                              for k, p in enumerate(params)})
    pose = {"X": 250.0, "Y": -180.0, "Z": -220.0}

    def commands(vals):
        c = python_module(m, values=vals).compensate(**pose)
        return np.array([float(c[a]) for a in m.axis_names])

    old, new = commands(values), commands(changed)
    mixes = [commands(dict(values, **{p: changed[p] for p in params[:k]})) for k in range(1, len(params))]
    # the test can tell a mix from the old and the new commands (by more than 1 um)
    for mix in mixes:
        assert min(np.abs(mix - old).max(), np.abs(mix - new).max()) > 1e-3
    inst = "atomic-vmc3-comp.0"
    outs = [f"cmd-{a.lower()}" for a in m.axis_names]
    lines = ["loadrt threads name1=servo period1=1000000", f"loadrt {m.name}_comp",
             f"loadrt sampler depth=4000 cfg={'f' * len(outs)}", f"addf {inst} servo", "addf sampler.0 servo"]
    lines += [f"net o{k} {inst}.{o} => sampler.0.pin.{k}" for k, o in enumerate(outs)]
    lines += [f"setp {inst}.{a.lower()} {pose[a]!r}" for a in m.axis_names]
    lines += ["setp sampler.0.enable 0", "start", "loadusr -w sleep 0.05", "setp sampler.0.enable 1",
              "loadusr -w sleep 0.02"]
    for p in params:
        lines += [f"setp {inst}.{p.lower().replace('_', '-')} {changed[p]!r}", "loadusr -w sleep 0.02"]
        lines += [f"getp {inst}.{o}" for o in outs]
    lines += [f"getp {inst}.load", f"setp {inst}.load 1", "loadusr -w sleep 0.05", "setp sampler.0.enable 0",
              f"getp {inst}.load", f"getp {inst}.commits"] + [f"getp {inst}.{o}" for o in outs]
    with rtapi_user.user_folder() as folder, rtapi_user.realtime_lock():
        write(render(m, "linuxcnc-hal", values=values), folder)
        # every period sampled, however long the steps above took on a busy machine (the FIFO holds 4000)
        (folder / "drain.sh").write_text('exec halsampler -n "$(halcmd getp sampler.0.curr-depth)"\n')
        built = subprocess.run(["halcompile", "--install", f"{m.name}_comp.comp"], cwd=folder, capture_output=True,
                               text=True)
        assert built.returncode == 0, built.stdout + built.stderr
        result = _halrun(folder, lines + [f"loadusr -w sh {folder / 'drain.sh'}", "stop"])
    text = result.stdout
    getp = [line.strip() for line in text.splitlines() if line.strip() and len(line.split()) == 1]
    rows = np.array([[float(v) for v in line.split()] for line in text.splitlines() if len(line.split()) == len(outs)])
    n = len(outs)
    staged = np.array([float(v) for v in getp[:n * len(params)]]).reshape(len(params), n)
    load_before, load_after, commits = getp[n * len(params):n * len(params) + 3]
    committed = np.array([float(v) for v in getp[n * len(params) + 3:n * len(params) + 3 + n]])
    assert 100 < len(rows) < 4000, text[-3000:] + result.stderr[-3000:]
    # halsampler prints 6 decimals (1 nm), getp 4 (0.1 um); a mix is more than 1 um from both
    is_old = np.abs(rows - old).max(axis=1) < 2e-6
    is_new = np.abs(rows - new).max(axis=1) < 2e-6
    first_new = int(np.argmax(is_new))
    print(f"atomic commit: {len(rows)} servo periods sampled: {int(is_old.sum())} old, {int(is_new.sum())} new, "
          f"{int((~is_old & ~is_new).sum())} other; first new at period {first_new}; after each setp the commands "
          f"moved by at most {np.abs(staged - old).max() * 1000:.2e} um (getp: 4 decimals); the commit moved them by "
          f"{np.abs(new - old).max() * 1000:.3f} um; load {load_before} -> {load_after}, commits {commits}")
    assert np.all(is_old | is_new)  # never a mix
    assert is_old[:first_new].all() and is_new[first_new:].all() and 0 < first_new
    assert np.abs(staged - old).max() < 1e-4  # each setp alone changed nothing
    assert np.abs(committed - new).max() < 1e-4
    assert (load_before, load_after, commits) == ("FALSE", "FALSE", "1")
