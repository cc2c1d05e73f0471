"""Seed 003 §4.1: the compensation buffer 4 × (Nx+1)(Ny+1)(Nz+1) as a generated C table with a trilinear lookup.

Compiled with gcc -std=c99 -pedantic -Wall -Wextra -Werror (and -Wdouble-promotion for the float build), called
through ctypes, and compared with the first-order model at random points within the tolerance it states.
"""

from __future__ import annotations

import ctypes
import subprocess

import numpy as np
import pytest
from conftest import MACHINES, require_tool

from machinedsl.errors import MachineDSLError
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.language import load_machine
from machinedsl.targets import available_targets
from machinedsl.targets.rt_buffer import RtBufferOptions, build_buffer, trilinear

FLAGS = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-fPIC"]


def gear_values(seed: int = 0) -> dict[str, float]:
    """Plausible error values for trt_gear5 (its file leaves them to be fitted): µm, µrad, and per mm."""
    machine = load_machine(MACHINES / "trt_gear5.machine")
    rng = np.random.default_rng(seed)
    return {p.symbol: float(rng.normal(0, 0.002 if "/" in p.unit else 2.0)) for p in machine.parameters}


@pytest.fixture(scope="module")
def gear():
    """trt_gear5 and its first-order model, compiled once (the slow part: ~8 s)."""
    machine = load_machine(MACHINES / "trt_gear5.machine")
    return machine, FirstOrderModel(machine)


def compile_lookup(tmp_path, files: dict[str, str], float32: bool):
    gcc = require_tool("gcc")
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    source = next(n for n in files if n.endswith(".c"))
    obj = tmp_path / "buffer.o"
    extra = ["-Wdouble-promotion", "-Wfloat-conversion"] if float32 else []
    subprocess.run([gcc, *FLAGS, *extra, "-c", source, "-o", str(obj)], cwd=tmp_path, check=True)
    undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split()
    assert not [s for s in undefined if "malloc" in s or "free" in s or "calloc" in s]
    assert undefined == [], undefined  # needs nothing at all: no libc, no libm, no allocator
    lib = tmp_path / "buffer.so"
    subprocess.run([gcc, "-shared", str(obj), "-o", str(lib)], check=True)
    dll = ctypes.CDLL(str(lib))
    real = ctypes.c_float if float32 else ctypes.c_double
    fn = dll.trt_gear5_rt_lookup
    fn.argtypes = [real, real, real, ctypes.POINTER(real)]
    fn.restype = ctypes.c_int

    def lookup(x, y, z):
        out = (real * 4)()
        flag = fn(x, y, z, out)
        return flag, np.array(out[:])

    return lookup


@pytest.mark.parametrize("float32", [False, True])
def test_generated_lookup_matches_the_first_order_model_within_its_tolerance(tmp_path, float32, gear):
    machine, model = gear
    values = gear_values()
    options = RtBufferOptions(values=values, float32=float32, grid=(24, 20, 16))
    target = available_targets()["rt-buffer"]  # the plugin, found through its entry point
    buffer = build_buffer(machine, options, model)
    files = target.render_buffer(machine, buffer, options)
    assert set(files) == {"trt_gear5_rt_buffer.h", "trt_gear5_rt_buffer.c"}
    header = files["trt_gear5_rt_buffer.h"]
    assert buffer.size == 4 * 25 * 21 * 17  # seed 003: 4 × (Nx+1)(Ny+1)(Nz+1)
    assert f"#define TRT_GEAR5_RT_VALUES {buffer.size}" in header
    assert "malloc" not in files["trt_gear5_rt_buffer.c"] and "static const" in files["trt_gear5_rt_buffer.c"]
    lookup = compile_lookup(tmp_path, files, float32)

    rng = np.random.default_rng(7)
    points = np.column_stack([rng.uniform(-300, 300, 300), rng.uniform(-250, 250, 300), rng.uniform(-400, 0, 300)])
    c_out = np.array([lookup(*p)[1] for p in points])
    assert all(lookup(*p)[0] == 0 for p in points[:20])
    # the C code is the Python lookup (to float / double rounding)
    np.testing.assert_allclose(c_out, trilinear(buffer, points), atol=2e-4 if float32 else 1e-9)
    # and the table is the model: compensation = −(first-order position error), 4th = |orientation error|
    e = model.error({"X": points[:, 0], "Y": points[:, 1], "Z": points[:, 2], "A": 0.0, "C": 0.0,
                                        "dir_X": 0.0, "dir_Y": 0.0, "dir_Z": 0.0, "dir_A": 0.0, "dir_C": 0.0}, values)
    slack = 2e-4 if float32 else 0.0
    assert np.abs(c_out[:, :3] + e[:, :3]).max() <= buffer.tolerance + slack
    assert np.abs(c_out[:, 3] - np.linalg.norm(e[:, 3:], axis=1)).max() <= buffer.orientation_tolerance + slack
    assert np.abs(e[:, :3]).max() > 20 * buffer.tolerance  # the errors are far above the tolerance
    assert f"{buffer.tolerance:.3g}" in header
    # exactly the grid's nodes come back unchanged
    node = buffer.lo + buffer.step * np.array([3, 5, 2])
    np.testing.assert_allclose(lookup(*node)[1], buffer.values[3, 5, 2], atol=1e-4 if float32 else 1e-9)
    # outside the table: clamped to its edge, and flagged
    flag, out = lookup(400.0, 0.0, -100.0)
    assert flag == 1
    np.testing.assert_allclose(out, trilinear(buffer, np.array([[300.0, 0.0, -100.0]]))[0], atol=2e-4 if float32 else 1e-9)
    assert lookup(float("nan"), 0.0, -100.0)[0] == 1


def test_grid_is_chosen_for_the_requested_tolerance(gear):
    machine, model = gear
    coarse = build_buffer(machine, RtBufferOptions(values=gear_values(1), tol=2.0), model)
    fine = build_buffer(machine, RtBufferOptions(values=gear_values(1), tol=0.5), model)
    assert coarse.tolerance <= 2.0 and fine.tolerance <= 0.5
    assert np.prod(fine.intervals) > np.prod(coarse.intervals)


def test_render_through_the_plugin_interface_is_the_same_text(gear):
    machine, model = gear
    options = RtBufferOptions(values=gear_values(), grid=(6, 5, 4))
    target = available_targets()["rt-buffer"]
    assert target.render(machine, options) == target.render_buffer(machine, build_buffer(machine, options, model), options)


def test_a_machine_with_unfitted_parameters_is_refused(gear):
    machine, model = gear
    with pytest.raises(MachineDSLError, match="still to be fitted"):
        build_buffer(machine, RtBufferOptions(grid=(4, 4, 4)), model)
