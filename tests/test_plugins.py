"""An outside term-model plugin, installed from a tiny package of its own, works end to end."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

PLUGIN = '''
import sympy as sp
from machinedsl.terms import Q, Basis, TermModel, param_symbol


class Ramp(TermModel):
    """A saturating error a·tanh(q/w): zero at the reference, linear in a."""

    name = "ramp"
    signature = "ramp(width=W)"
    summary = "saturating ramp a tanh(q/W) (an outside plugin)"
    meaning = "ramp(width=W) [a] = a tanh(q/W)"
    keywords = ("width",)

    def bind(self, args, kwargs, axis):
        self.expect(args, kwargs, 0, required=("width",))
        width = sp.Rational(repr(float(kwargs["width"])))
        return Basis(self.name, ("a",), (axis.term_unit,), param_symbol(0) * sp.tanh(Q / width))
'''

PYPROJECT = '''
[build-system]
requires = ["setuptools>=61"]
build-backend = "setuptools.build_meta"

[project]
name = "mdsl-ramp"
version = "0.1"

[project.entry-points."machinedsl.terms"]
ramp = "mdsl_ramp:Ramp"
'''

MACHINE = """machine ramped {
    base bed
    linear X: table on bed along -x range -100 .. 100
    workpiece part on table
    tool tip on bed at (0, 0, 50)
    errors X { EXX = poly(1) + ramp(width=20) [3.5] }
}
"""


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory):
    root = tmp_path_factory.mktemp("plugin")
    src = root / "src"
    src.mkdir()
    (src / "pyproject.toml").write_text(PYPROJECT)
    (src / "mdsl_ramp.py").write_text(textwrap.dedent(PLUGIN))
    target = root / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-build-isolation", "--no-deps",
                    "--target", str(target), str(src)], check=True)
    env = dict(os.environ, PYTHONPATH=str(target) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return env, root


def run(env, *args):
    return subprocess.run([sys.executable, "-m", "machinedsl", *args], env=env, capture_output=True, text=True)


def test_outside_plugin_is_listed_by_models(plugin_env):
    env, _ = plugin_env
    out = run(env, "models")
    assert out.returncode == 0, out.stderr
    assert "ramp(width=W)" in out.stdout and "mdsl_ramp:Ramp" in out.stdout
    assert "legendre(n[, first=k])" in out.stdout  # the built-ins are still there


def test_outside_plugin_is_usable_in_a_machine_file(plugin_env):
    env, root = plugin_env
    path = root / "ramped.machine"
    path.write_text(MACHINE)
    out = run(env, "check", str(path))
    assert out.returncode == 0, out.stderr
    assert "poly(1) + ramp(width=20) [3.5]" in out.stdout
    derived = run(env, "derive", str(path), "--expand")
    assert derived.returncode == 0, derived.stderr
    assert "3.5*tanh(X/20)" in derived.stdout.replace(" ", "") or "tanh(X/20)" in derived.stdout
    bad = path.with_name("bad.machine")
    bad.write_text(MACHINE.replace("ramp(width=20)", "ramp(20)"))
    out = run(env, "check", str(bad))
    assert out.returncode == 1 and "ramp takes 0 positional arguments" in out.stderr


def test_without_the_plugin_the_model_is_unknown(tmp_path):
    path = tmp_path / "ramped.machine"
    path.write_text(MACHINE)
    out = subprocess.run([sys.executable, "-m", "machinedsl", "check", str(path)], capture_output=True, text=True)
    assert out.returncode == 1 and "unknown model 'ramp'" in out.stderr
