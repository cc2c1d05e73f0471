"""The linuxcnc target run in LinuxCNC's own interpreter (rs274 -g), against the python target."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest
from conftest import require_tool
from test_gen_common import machine, python_module, random_inputs, render, scaled_values, write

N = 50
EXPONENT = re.compile(r"\d[eE][-+]?\d")
MESSAGE = re.compile(r'MESSAGE\("\s*(\w+) (\S+)"\)')


def _program(m, inputs, n: int = N) -> str:
    """A test program: call both subs at every point and print the results scaled for DEBUG's 6 decimals."""
    lines = []
    for i in range(n):
        args = " ".join(f"[{float(inputs[n][i])!r}]" for n in m.inputs)
        lines.append(f"o<{m.name}_error> call {args}")
        for c in ("ex", "ey", "ez", "ea", "eb", "ec"):
            lines.append(f"#<_p> = [#<_{c}> * 1000]")  # 1e-9 um resolution
            lines.append(f"(DEBUG, {c} #<_p>)")
        lines.append(f"o<{m.name}_comp> call {args}")
        for a in m.axis_names:
            lines.append(f"#<_p> = [[#<_c_{a}> - {float(inputs[a][i])!r}] * 1000000000]")  # correction, 1e-9 um
            lines.append(f"(DEBUG, c{a} #<_p>)")
    return "\n".join(lines + ["M2", ""])


def _run(folder, program: str) -> dict[str, np.ndarray]:
    (folder / "test.ngc").write_text(program)
    result = subprocess.run(["rs274", "-g", "test.ngc"], cwd=folder, capture_output=True, text=True, timeout=300)
    found: dict[str, list[float]] = {}
    for name, value in MESSAGE.findall(result.stdout):
        found.setdefault(name, []).append(float(value))
    assert found, result.stdout[-2000:] + result.stderr[-2000:]
    return {k: np.array(v) for k, v in found.items()}


@pytest.mark.parametrize("name", ["vmc3", "ca_head5", "trt_gear5"])
def test_rs274_runs_the_subs_like_the_python_target(tmp_path, name):
    require_tool("rs274")
    m = machine(name)
    rng = np.random.default_rng(2)
    values = scaled_values(m, rng)
    inputs = random_inputs(m, rng, N)
    files = render(m, "linuxcnc", values=values)
    for text in files.values():
        assert max(len(line) for line in text.splitlines()) <= 255  # rs274ngc's line length
        code = [line for line in text.splitlines() if not line.startswith(";")]
        assert not any(EXPONENT.search(line) for line in code)  # rs274ngc reads no exponents
    write(files, tmp_path)
    got = _run(tmp_path, _program(m, inputs))
    py = python_module(m, values=values)
    error = py.error(**inputs)
    for k, c in enumerate(("ex", "ey", "ez", "ea", "eb", "ec")):
        assert got[c].shape == (N,), f"{c}: {len(got[c])} values"
        assert np.abs(got[c] / 1000 - error[:, k]).max() < 1e-5, c
    command = py.compensate(**inputs)
    for a in m.axis_names:
        correction_um = got[f"c{a}"] / 1e6  # printed in 1e-9 mm = 1e-6 um
        expected = (command[a] - inputs[a]) * 1000
        assert np.abs(correction_um - expected).max() < 1e-5, a
    assert any(np.abs(got[f"c{a}"]).max() > 1e6 for a in m.axis_names)  # the compensation does move something


def test_runtime_params_as_globals(tmp_path):
    require_tool("rs274")
    m = machine("vmc3")
    rng = np.random.default_rng(4)
    values = scaled_values(m, rng)
    inputs = random_inputs(m, rng, 3)
    files = render(m, "linuxcnc", runtime_params=True)
    assert "vmc3_params.ngc" in files
    write(files, tmp_path)
    sets = "\n".join(f"#<_vmc3_{s}> = {v!r}" for s, v in values.items())
    got = _run(tmp_path, f"o<vmc3_params> call\n{sets}\n" + _program(m, inputs, 3))
    error = python_module(m, values=values).error(**inputs)
    assert np.abs(got["ex"] / 1000 - error[:, 0]).max() < 1e-5


def test_more_than_thirty_inputs_is_a_located_refusal(tmp_path, capsys):
    """rs274ngc's o-call takes #1..#30: the 31st input is named, with its line, and gen exits 2 (no traceback)."""
    from machinedsl.cli import main

    params = "\n".join(f"    param P{k} = {k}" for k in range(30))
    path = tmp_path / "wide.machine"
    path.write_text(f"machine wide {{\n{params}\n    base bed\n    linear X: slide on bed along +x range 0 .. 1\n"
                    "    workpiece part on slide\n    tool tip on bed at (0, 0, P0 + P29)\n"
                    "    errors X { EXX = poly(1) [1] }\n}\n")
    assert main(["gen", str(path), "--target", "linuxcnc", "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.splitlines()[0] == (f"{path}:31:11: cannot generate linuxcnc code: rs274ngc takes at most 30 arguments, "
                                   "machine wide has 31 inputs (P29 is the first too many) — use the python or c target")
