"""machinedsl gen: the command, byte-identical output under different hash seeds, an outside target plugin."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest
from test_gen_common import ROOT

from machinedsl.cli import main

TARGETS = ("python", "c", "linuxcnc", "fanuc", "linuxcnc-hal")


def _gen(args, env=None, cwd=None):
    return subprocess.run([sys.executable, "-m", "machinedsl", "gen", *args], capture_output=True, text=True,
                          env=env, cwd=cwd)


def test_list_targets(capsys):
    assert main(["gen", "--list-targets"]) == 0
    out = capsys.readouterr().out
    for name in TARGETS:
        assert any(line.split()[0] == name for line in out.splitlines() if line.strip())


def test_output_is_byte_identical_under_two_hash_seeds(tmp_path):
    machine = str(ROOT / "machines" / "ca_head5.machine")
    trees = []
    for seed in ("1", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        out = tmp_path / seed
        for target in ("python", "c", "linuxcnc", "fanuc", "linuxcnc-hal"):
            r = _gen([machine, "--target", target, "--runtime-params", "-o", str(out / target)], env=env)
            assert r.returncode == 0, r.stderr
        trees.append({p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()})
    assert trees[0] == trees[1]
    assert len(trees[0]) == 10  # python 1, c 2, linuxcnc 3 (with params), fanuc 1, linuxcnc-hal 3
    for text in trees[0].values():  # the banner opens every file (after Fanuc's leading % and O-number)
        assert b"sha256 " in b"".join(text.lower().splitlines()[:3])


def test_missing_values_force_and_errors(tmp_path, capsys):
    vmc3 = str(ROOT / "machines" / "vmc3.machine")
    assert main(["gen", vmc3, "--target", "c", "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "have no value" in err and "--runtime-params" in err
    assert main(["gen", vmc3, "--target", "c", "--runtime-params", "-o", str(tmp_path)]) == 0
    assert main(["gen", vmc3, "--target", "c", "--runtime-params", "-o", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["gen", vmc3, "--target", "c", "--runtime-params", "--force", "-o", str(tmp_path)]) == 0
    assert main(["gen", vmc3, "--target", "nope"]) == 2
    header = (tmp_path / "vmc3_error.h").read_text()
    assert '#define VMC3_INPUTS "Y,X,Z,L"' in header
    kr5 = str(ROOT / "machines" / "kr5.machine")  # a fully known file needs no --runtime-params
    assert main(["gen", kr5, "--target", "fanuc", "--program", "9200", "-o", str(tmp_path)]) == 0
    assert (tmp_path / "O9200_kr5.nc").read_text().splitlines()[1].startswith("O9200 ")


def test_outside_target_plugin(tmp_path):
    """A tiny package with its own template folder, installed with pip, is listed and renders."""
    pkg = tmp_path / "src"
    (pkg / "mdsl_hello" / "templates").mkdir(parents=True)
    (pkg / "mdsl_hello" / "__init__.py").write_text(textwrap.dedent('''
        from pathlib import Path
        from machinedsl.targets import Target, banner_lines
        from machinedsl.targets.lowering import lower

        class Hello(Target):
            name = "hello"
            summary = "greets the machine (outside plugin)"
            template_folder = Path(__file__).parent / "templates"

            def render(self, machine, options):
                low = lower(machine, options)
                return {f"{machine.name}.txt": self.environment().get_template("hello.txt.j2").render(
                    banner=banner_lines(machine), name=machine.name, inputs=low.inputs,
                    operations=low.error.operations)}
    '''))
    (pkg / "mdsl_hello" / "templates" / "hello.txt.j2").write_text(
        "{% for line in banner %}# {{ line }}\n{% endfor %}hello {{ name }}: {{ inputs | join(',') }}; "
        "{{ operations }} operations\n")
    (pkg / "pyproject.toml").write_text(textwrap.dedent('''
        [build-system]
        requires = ["setuptools"]
        build-backend = "setuptools.build_meta"
        [project]
        name = "mdsl-hello"
        version = "0.1"
        [project.entry-points."machinedsl.targets"]
        hello = "mdsl_hello:Hello"
        [tool.setuptools.package-data]
        mdsl_hello = ["templates/*.j2"]
    '''))
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-build-isolation", "--no-deps",
                        "--target", str(site), str(pkg)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.fail(r.stdout + r.stderr)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    listed = _gen(["--list-targets"], env=env)
    assert listed.returncode == 0, listed.stderr
    assert "hello" in listed.stdout and "greets the machine" in listed.stdout
    out = tmp_path / "out"
    r = _gen([str(ROOT / "machines" / "kr5.machine"), "--target", "hello", "-o", str(out)], env=env)
    assert r.returncode == 0, r.stderr
    text = (out / "kr5.txt").read_text()
    assert text.startswith("# generated by machinedsl") and "hello kr5: A1,A2,A3,A4,A5,A6;" in text
