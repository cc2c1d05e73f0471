"""Helpers shared by the code-generation tests (no tests here): random machines' values, inputs, rendering,
compiling C and loading it with ctypes."""

from __future__ import annotations

import ctypes
import subprocess
import types
from pathlib import Path

import numpy as np

from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.language import load_machine
from machinedsl.model import Machine
from machinedsl.targets import available_targets

ROOT = Path(__file__).resolve().parent.parent
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]


def machine(name: str) -> Machine:
    return load_machine(ROOT / "machines" / f"{name}.machine")


def axis_range(m: Machine, axis: str) -> tuple[float, float]:
    joint = m.axis(axis)
    if joint.range is not None:
        return float(joint.range[0]), float(joint.range[1])
    return (-180.0, 180.0) if joint.kind == "rotary" else (-100.0, 100.0)


def random_inputs(m: Machine, rng: np.random.Generator, n: int, vary_params: bool = True) -> dict[str, np.ndarray]:
    """n random inputs: axes uniform over their ranges, directions ±1, t in 0..3600 s, params within ±20 %."""
    out: dict[str, np.ndarray] = {}
    for name in m.inputs:
        if name in m.axis_names:
            lo, hi = axis_range(m, name)
            out[name] = rng.uniform(lo, hi, n)
        elif name.startswith("dir_"):
            out[name] = rng.choice([-1.0, 1.0], n)
        elif name == "t":
            out[name] = rng.uniform(0.0, 3600.0, n)
        else:
            value = m.param_values[name]
            out[name] = value * rng.uniform(0.8, 1.2, n) if vary_params else np.full(n, value)
    return out


def scaled_values(m: Machine, rng: np.random.Generator, limit: float = 50.0) -> dict[str, float]:
    """Random values of every error parameter, scaled per term so that the term's value stays within
    ``limit`` (µm or µrad) over the axis ranges (every model here is linear in its parameters)."""
    raw = {p.symbol: float(rng.uniform(-1.0, 1.0)) for p in m.parameters}
    probe = random_inputs(m, np.random.default_rng(12345), 400, vary_params=False)
    for name in m.axis_names:  # include the range ends
        lo, hi = axis_range(m, name)
        probe[name][:2] = (lo, hi)
    values = FirstOrderModel(m).term_values(probe, raw)  # (n, K)
    out = {}
    for k, term in enumerate(m.terms):
        peak = float(np.abs(values[:, k]).max())
        target = float(rng.uniform(0.2, 1.0)) * limit
        scale = target / peak if peak > 0 else 0.0
        for p in m.parameters:
            if p.term == term.name:
                out[p.symbol] = raw[p.symbol] * scale
    return out


def render(m: Machine, target: str, **options) -> dict[str, str]:
    t = available_targets()[target]
    return t.render(m, t.Options(**options))


def python_module(m: Machine, **options) -> types.ModuleType:
    files = render(m, "python", **options)
    module = types.ModuleType(f"{m.name}_error")
    exec(compile(files[f"{m.name}_error.py"], f"{m.name}_error.py", "exec"), module.__dict__)
    return module


def write(files: dict[str, str], folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


def compile_shared(source: Path, flags: list[str], out: Path) -> Path:
    cmd = ["gcc", *flags, "-fPIC", "-shared", str(source), "-o", str(out), "-lm"]
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0, f"{' '.join(cmd)}\n{result.stdout}{result.stderr}"
    return out


class CModel:
    """The generated C, loaded with ctypes: batched calls over numpy arrays (double build)."""

    def __init__(self, library: Path, m: Machine, params: tuple[float, ...] | None = None):
        self.lib = ctypes.CDLL(str(library))
        self.m = m
        self.params = None if params is None else np.ascontiguousarray(params, dtype=float)

    def _inputs(self, inputs: dict[str, np.ndarray]) -> np.ndarray:
        return np.ascontiguousarray(np.stack([inputs[n] for n in self.m.inputs], axis=-1), dtype=float)

    def _call(self, fn: str, inputs, width: int, with_params: bool) -> np.ndarray:
        rows = self._inputs(inputs)
        out = np.zeros((rows.shape[0], width))
        f = getattr(self.lib, f"{self.m.name}_{fn}")
        pd = ctypes.POINTER(ctypes.c_double)
        for i in range(rows.shape[0]):
            args = [rows[i].ctypes.data_as(pd)]
            if with_params and self.params is not None:
                args.append(self.params.ctypes.data_as(pd))
            args.append(out[i].ctypes.data_as(pd))
            f(*args)
        return out

    def error(self, inputs):
        return self._call("error", inputs, 6, True)

    def nominal_position(self, inputs):
        return self._call("nominal_position", inputs, 3, False)

    def compensate(self, inputs):
        return self._call("compensate", inputs, len(self.m.axis_names), True)
