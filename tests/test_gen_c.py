"""The c target: compiled with strict gcc flags, called through ctypes, against the python target and the
exact numeric model; --float cross-compiled for a Cortex-M4F."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from conftest import require_tool
from test_gen_common import STRICT, CModel, compile_shared, machine, python_module, random_inputs, render, scaled_values, write

from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.kinematics.exact import ExactModel

N = 1000


def _build(tmp_path, m, flags, **options):
    folder = write(render(m, "c", **options), tmp_path / "c")
    return compile_shared(folder / f"{m.name}_error.c", flags, tmp_path / f"lib{m.name}.so")


@pytest.mark.parametrize("name", ["vmc3", "ca_head5", "trt_gear5"])
def test_c_matches_python_and_exact(tmp_path, name):
    require_tool("gcc")
    m = machine(name)
    rng = np.random.default_rng(sum(map(ord, name)))
    values = scaled_values(m, rng)  # every term within 50 um / 50 urad over the axis ranges
    inputs = random_inputs(m, rng, N)
    c = CModel(_build(tmp_path, m, STRICT, values=values), m)
    py = python_module(m, values=values)
    e_c = c.error(inputs)
    e_py = py.error(**inputs)
    assert np.abs(e_c - e_py).max() < 1e-9
    assert np.abs(c.nominal_position(inputs) - py.nominal_position(**inputs)).max() < 1e-9
    cmd_py = py.compensate(**inputs)
    assert np.abs(c.compensate(inputs) - np.stack([cmd_py[a] for a in m.axis_names], -1)).max() < 1e-9

    # against the exact (not linearised) model: the generated error carries the second-order terms, so what
    # remains is of third order — and without them the first-order remainder would be ~1e-2 µm here
    exact = ExactModel(m)
    truth = exact.error(inputs, values)
    d_full = np.abs(e_c - truth).max()
    first = FirstOrderModel(m).error(inputs, values)
    d_first = np.abs(first - truth).max()
    print(f"{name}: |C - exact| = {d_full:.2e} um/urad (errors up to 50 um/urad per term); "
          f"first order alone: {d_first:.2e}")
    assert np.abs(truth).max() > 50
    assert d_full < 1e-3  # µm / µrad
    assert d_first > 10 * d_full  # the second-order terms are what closes the gap


def _compensation_residual(m, values, inputs, commands):
    """µm between where the tool goes at the compensated commands and where the nominal machine puts it."""
    exact = ExactModel(m)
    target = exact.nominal_position(inputs)
    moved = dict(inputs)
    moved.update({a: commands[:, k] for k, a in enumerate(m.axis_names)})
    reached = exact.poses(moved, values)[..., :3, 3]
    return (reached - target) * float(m.units.length_to_um)


@pytest.mark.parametrize("name", ["vmc3", "trt_gear5"])
def test_compensated_command_puts_the_tool_on_target(tmp_path, name):
    require_tool("gcc")
    m = machine(name)
    rng = np.random.default_rng(3)
    values = scaled_values(m, rng)
    inputs = random_inputs(m, rng, 200)
    c = CModel(_build(tmp_path, m, STRICT, values=values), m)
    before = np.linalg.norm(_compensation_residual(m, values, inputs, np.stack([inputs[a] for a in m.axis_names], -1)), axis=-1)
    after = np.linalg.norm(_compensation_residual(m, values, inputs, c.compensate(inputs)), axis=-1)
    print(f"{name}: position error {before.max():.1f} um uncompensated -> {after.max():.4f} um compensated")
    assert before.max() > 20
    assert after.max() < 0.05


def _scaled_amplitudes(m, s):
    """The grinder's file values with every amplitude (sines a_k, constants) times s: term values scale by s."""
    return {p.symbol: p.value * (s if p.name.startswith("a") or p.model == "const" else 1.0) for p in m.parameters}


def test_grinder_to_second_order_with_the_seed_values(tmp_path):
    """The grinder with its file values (seed 000: EZZ, EZB of 2293 / 533 um amplitude): the C agrees with the
    python target to 1e-9 um, and with the exact model up to the third-order remainder (the generated error
    carries the second-order terms); first order alone leaves ~1e-3 µm, the seed's second-order remainder."""
    require_tool("gcc")
    m = machine("b2k3032_grinder")
    rng = np.random.default_rng(11)
    inputs = random_inputs(m, rng, N)
    c = CModel(_build(tmp_path, m, STRICT), m)
    e_c = c.error(inputs)
    assert np.abs(e_c - python_module(m).error(**inputs)).max() < 1e-9
    exact = ExactModel(m)
    d = np.abs(e_c - exact.error(inputs))
    tenth = _scaled_amplitudes(m, 0.1)
    d_tenth = np.abs(CModel(_build(tmp_path / "tenth", m, STRICT, values=tenth), m).error(inputs)
                     - exact.error(inputs, tenth))
    print(f"grinder: max |error| {np.abs(e_c).max():.1f} um; |generated - exact| position {d[:, :3].max():.2e} um, "
          f"orientation {d[:, 3:].max():.2e} urad; at 1/10 of the values {d_tenth[:, :3].max():.2e} um")
    d_first = np.abs(FirstOrderModel(m).error(inputs) - exact.error(inputs))
    print(f"grinder: first order alone differs from exact by {d_first[:, :3].max():.2e} um, {d_first[:, 3:].max():.2e} urad")
    assert d[:, :3].max() < 1e-6 and d[:, 3:].max() < 1e-6  # third order: at the round-off level here
    assert d_first[:, :3].max() > 100 * d[:, :3].max()  # the second-order terms close the gap
    assert d_tenth[:, :3].max() < 1e-6


def test_runtime_params_and_sanitizers(tmp_path):
    require_tool("gcc")
    m = machine("ca_head5")
    rng = np.random.default_rng(5)
    values = scaled_values(m, rng)
    inputs = random_inputs(m, rng, 200)
    lib = _build(tmp_path, m, STRICT + ["-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"],
                 runtime_params=True)
    order = [p.symbol for p in m.parameters]
    header = (tmp_path / "c" / "ca_head5_error.h").read_text()
    assert f'#define CA_HEAD5_PARAMS "{",".join(order)}"' in header
    assert '#define CA_HEAD5_INPUTS "Y,X,Z,C,A,L"' in header
    # run the sanitized build in a child process (ASan must be loaded first)
    script = tmp_path / "run.py"
    np.save(tmp_path / "in.npy", np.stack([inputs[n] for n in m.inputs], -1))
    np.save(tmp_path / "p.npy", np.array([values[s] for s in order]))
    script.write_text(f"""
import ctypes, numpy as np
lib = ctypes.CDLL({str(lib)!r})
rows = np.load({str(tmp_path / 'in.npy')!r}); p = np.load({str(tmp_path / 'p.npy')!r})
out = np.zeros((len(rows), 6)); cmd = np.zeros((len(rows), 5))
pd = ctypes.POINTER(ctypes.c_double)
for i in range(len(rows)):
    r = np.ascontiguousarray(rows[i])
    lib.ca_head5_error(r.ctypes.data_as(pd), p.ctypes.data_as(pd), out[i].ctypes.data_as(pd))
    lib.ca_head5_compensate(r.ctypes.data_as(pd), p.ctypes.data_as(pd), cmd[i].ctypes.data_as(pd))
np.save({str(tmp_path / 'out.npy')!r}, out)
""")
    asan = subprocess.run(["gcc", "-print-file-name=libasan.so"], capture_output=True, text=True).stdout.strip()
    ubsan = subprocess.run(["gcc", "-print-file-name=libubsan.so"], capture_output=True, text=True).stdout.strip()
    env = {"LD_PRELOAD": f"{asan} {ubsan}", "ASAN_OPTIONS": "detect_leaks=0", "PATH": "/usr/bin:/bin"}
    import sys
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "runtime error" not in result.stderr
    out = np.load(tmp_path / "out.npy")
    assert np.abs(out - python_module(m, values=values).error(**inputs)).max() < 1e-9


@pytest.mark.parametrize("name", ["ca_head5", "trt_gear5"])
def test_float_build_for_cortex_m4f(tmp_path, name):
    gcc = require_tool("arm-none-eabi-gcc")
    nm = require_tool("arm-none-eabi-nm")
    size = require_tool("arm-none-eabi-size")
    m = machine(name)
    folder = write(render(m, "c", float32=True, runtime_params=True), tmp_path)
    source = folder / f"{name}_error.c"
    text = source.read_text()
    assert "double" not in text and "sin(" not in text and "cos(" not in text
    host = subprocess.run(["gcc", *STRICT, "-Wdouble-promotion", "-Wconversion", "-c", str(source), "-o",
                           str(tmp_path / "host.o")], capture_output=True, text=True)
    assert host.returncode == 0, host.stderr
    obj = tmp_path / f"{name}.o"
    flags = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-Os", "-c"]
    result = subprocess.run([gcc, *flags, *STRICT[:-1], "-Wdouble-promotion", "-Wconversion", str(source), "-o",
                             str(obj)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    undefined = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True).stdout.split()
    symbols = sorted(s for s in undefined if s != "U")
    libm = {"sinf", "cosf", "expf", "sqrtf", "powf", "logf", "fabsf"}
    assert set(symbols) <= libm, symbols
    text_size = subprocess.run([size, str(obj)], capture_output=True, text=True).stdout
    print(f"{name} Cortex-M4F (-Os, float, runtime params): undefined {symbols}\n{text_size}")
