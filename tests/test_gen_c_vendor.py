"""C a vendor accepts: an enum name for every slot of in[], params[], out[], cmd[]; every local and macro prefixed
with the machine's name; -D<MACHINE>_REAL=float compiles clean under -Wdouble-promotion -Wconversion -Werror, does
no double operation (no double math function is linked) and agrees with the double build."""

from __future__ import annotations

import ctypes
import re
import subprocess

import numpy as np
import pytest
from conftest import require_tool
from test_gen_common import STRICT, CModel, compile_shared, machine, random_inputs, render, scaled_values, write

VENDOR = [*STRICT, "-Wdouble-promotion", "-Wconversion"]
DOUBLE_MATH = {"sin", "cos", "tan", "exp", "log", "pow", "sqrt", "tanh", "atan2", "fabs", "floor"}
CASES = [("vmc3", False), ("ca_head5", True), ("trt_gear5", True)]


def _files(tmp_path, name: str, runtime: bool):
    m = machine(name)
    values = None if runtime else scaled_values(m, np.random.default_rng(5))
    options = {"runtime_params": True} if runtime else {"values": values}
    return m, write(render(m, "c", **options), tmp_path)


@pytest.mark.parametrize("name,runtime", CASES)
def test_every_slot_has_an_enum_name_the_compiler_agrees_with(tmp_path, name, runtime):
    gcc = require_tool("gcc")
    m, folder = _files(tmp_path, name, runtime)
    N = name.upper()
    checks = [f"{N}_IN_{n} == {k}" for k, n in enumerate(m.inputs)]
    checks += [f"{N}_OUT_{c} == {k}" for k, c in enumerate(("EX", "EY", "EZ", "EA", "EB", "EC"))]
    checks += [f"{N}_CMD_{a} == {k}" for k, a in enumerate(m.axis_names)]
    if runtime:
        checks += [f"{N}_P_{p.symbol} == {k}" for k, p in enumerate(m.parameters)]
        checks.append(f"sizeof(((const {name}_real[]){N}_PARAMS_DEFAULT)) == {len(m.parameters)} * sizeof({name}_real)")
    program = folder / "slots.c"
    program.write_text(f'#include "{name}_error.h"\nint main(void)\n{{\n    return !(' + "\n        && ".join(checks)
                       + ");\n}\n")
    subprocess.run([gcc, *VENDOR, str(program), "-o", str(folder / "slots")], check=True, capture_output=True)
    assert subprocess.run([str(folder / "slots")]).returncode == 0
    source = (folder / f"{name}_error.c").read_text()
    assert f"in[{N}_IN_{m.axis_names[0]}]" in source  # the code reads its inputs by those names


@pytest.mark.parametrize("name,runtime", CASES)
def test_every_local_and_macro_carries_the_machine_name(tmp_path, name, runtime):
    m, folder = _files(tmp_path, name, runtime)
    text = "\n".join((folder / f).read_text() for f in (f"{name}_error.h", f"{name}_error.c"))
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)  # comments out
    locals_ = re.findall(rf"const {name}_real (\w+) =", code)
    assert len(locals_) > 20 and all(n.startswith(f"{name}_") for n in locals_)
    macros = re.findall(r"#\s*(?:define|ifndef|ifdef)\s+(\w+)", code)
    assert macros and all(n.startswith(f"{name.upper()}_") for n in macros), macros
    enums = re.findall(r"^\s+(\w+) = \d+,?$", code, flags=re.M)
    assert enums and all(n.startswith(f"{name.upper()}_") for n in enums)
    types = re.findall(r"\b(?:typedef [^;]* (\w+);|enum (\w+) \{)", code)
    assert types and all(t.startswith(f"{name}_") for pair in types for t in pair if t)
    functions = re.findall(r"^void (\w+)\(", code, flags=re.M)
    assert len(functions) == 6 and all(f.startswith(f"{name}_") for f in functions)


@pytest.mark.parametrize("name,runtime", CASES)
def test_float_build_is_clean_single_precision_and_agrees_with_double(tmp_path, name, runtime):
    require_tool("gcc")
    m, folder = _files(tmp_path, name, runtime)
    source = folder / f"{name}_error.c"
    single = compile_shared(source, [*VENDOR, f"-D{name.upper()}_REAL=float"], tmp_path / "libsingle.so")
    double = compile_shared(source, VENDOR, tmp_path / "libdouble.so")  # the default build is as clean
    obj = tmp_path / "single.o"
    subprocess.run(["gcc", *VENDOR, f"-D{name.upper()}_REAL=float", "-c", str(source), "-o", str(obj)], check=True)
    undefined = set(subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split())
    assert not undefined & DOUBLE_MATH, undefined  # sinf, cosf, ... only
    rng = np.random.default_rng(11)
    inputs = random_inputs(m, rng, 200)
    params = None
    if runtime:  # the calibration as the caller passes it, every term within 50 um / 50 urad
        values = scaled_values(m, rng)
        params = tuple(values[p.symbol] for p in m.parameters)
    reference = CModel(double, m, params)
    lib = ctypes.CDLL(str(single))
    pf = ctypes.POINTER(ctypes.c_float)
    rows = np.ascontiguousarray(np.stack([inputs[n] for n in m.inputs], -1), dtype=np.float32)
    p32 = None if params is None else np.ascontiguousarray(params, dtype=np.float32)
    out = np.zeros((len(rows), 6), dtype=np.float32)
    for i in range(len(rows)):
        args = [rows[i].ctypes.data_as(pf)] + ([p32.ctypes.data_as(pf)] if p32 is not None else [])
        getattr(lib, f"{name}_error")(*args, out[i].ctypes.data_as(pf))
    expected = reference.error({n: rows[:, k].astype(float) for k, n in enumerate(m.inputs)})
    scale = max(float(np.abs(expected).max()), 1.0)
    assert np.abs(out - expected).max() < 1e-4 * scale, np.abs(out - expected).max()
    assert np.abs(expected).max() > 0.1  # a real error is compared, not zeros
