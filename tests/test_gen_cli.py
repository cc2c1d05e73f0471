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
            runtime = ["--runtime-params"] if target != "linuxcnc-hal" else []  # the component always has them
            r = _gen([machine, "--target", target, *runtime, "-o", str(out / target)], env=env)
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
    """A tiny package with its own template folder, installed with pip, is listed and renders; its own options
    dataclass gives its command line (``--help`` lists it, a value set there reaches the output). A new target is
    its module and its template, plus the entry point: no file of machinedsl changes."""
    pkg = tmp_path / "src"
    (pkg / "mdsl_hello" / "templates").mkdir(parents=True)
    (pkg / "mdsl_hello" / "__init__.py").write_text(textwrap.dedent('''
        from dataclasses import dataclass
        from pathlib import Path
        from machinedsl.targets import CodeOptions, Target, banner_lines, option
        from machinedsl.targets.lowering import lower

        @dataclass(frozen=True)
        class HelloOptions(CodeOptions):
            greeting: str = option("hello", "the word the file starts with")
            repeat: int = option(1, "how often to say it")

        class Hello(Target):
            name = "hello"
            summary = "greets the machine (outside plugin)"
            template_folder = Path(__file__).parent / "templates"
            Options = HelloOptions
            files = ("{name}.txt",)

            def render(self, machine, options):
                low = lower(machine, options)
                return {f"{machine.name}.txt": self.environment().get_template("hello.txt.j2").render(
                    banner=banner_lines(machine), name=machine.name, inputs=low.inputs,
                    operations=low.error.operations, greeting=" ".join([options.greeting] * options.repeat))}
    '''))
    (pkg / "mdsl_hello" / "templates" / "hello.txt.j2").write_text(
        "{% for line in banner %}# {{ line }}\n{% endfor %}{{ greeting }} {{ name }}: {{ inputs | join(',') }}; "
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
    helped = _gen(["--target", "hello", "--help"], env=env)
    assert helped.returncode == 0, helped.stderr
    assert "--greeting TEXT" in helped.stdout and "the word the file starts with (default hello)" in helped.stdout
    assert "--repeat N" in helped.stdout and "--order" in helped.stdout and "files of target hello: {name}.txt" in helped.stdout
    r = _gen([str(ROOT / "machines" / "kr5.machine"), "--target", "hello", "--greeting", "hi", "--repeat", "2",
              "--order", "1", "-o", str(out), "--force"], env=env)
    assert r.returncode == 0, r.stderr
    first_order = (out / "kr5.txt").read_text()
    assert "hi hi kr5: A1,A2,A3,A4,A5,A6;" in first_order
    assert int(first_order.split(";")[-1].split()[0]) < int(text.split(";")[-1].split()[0])  # --order 1: fewer ops
    bad = _gen([str(ROOT / "machines" / "kr5.machine"), "--target", "hello", "--repeat", "two"], env=env)
    assert bad.returncode == 2 and "--repeat" in bad.stderr


def _target_section(capsys) -> str:
    """The help's group of target options and its line of files (not the examples)."""
    out = capsys.readouterr().out
    return out[out.index("options of target"):out.index("examples:")]


def test_target_help_lists_its_options_and_nothing_else(capsys):
    assert main(["gen", "--target", "fanuc", "--help"]) == 0
    out = _target_section(capsys)
    assert "--program N" in out and "(default 9100)" in out and "--runtime-params" in out
    assert "--float" not in out and "--tol" not in out and "files of target fanuc: O{program:04d}_{name}.nc" in out
    assert main(["gen", "--target", "rt-buffer", "--help"]) == 0
    out = _target_section(capsys)
    for flag in ("--grid N,N,..", "--at NAME=X,..", "--float", "--tol UM"):
        assert flag in out
    assert "--program" not in out
    for target, flag in (("linuxcnc-comp", "--comp-type"), ("siemens", "--max-points"), ("fanuc-pitch", "--unit-um"),
                         ("fanuc-pitch", "--unit-deg"), ("c", "--float"), ("python", "--order")):
        assert main(["gen", "--target", target, "--help"]) == 0
        assert flag in _target_section(capsys), (target, flag)


def test_target_options_from_the_command_line(tmp_path, capsys):
    """The options that were reachable only from Python (comp_type, grid, at, detection units, table size) are
    set on the command line and reach the files."""
    from machinedsl.compensate.values import random_values
    from machinedsl.identify.fitted_file import text_with_values
    from machinedsl.language import load_machine

    machine = load_machine(ROOT / "machines" / "vmc3.machine")
    fitted = tmp_path / "vmc3.fitted.machine"
    fitted.write_text(text_with_values(machine, random_values(machine, seed=1)))
    assert main(["gen", str(fitted), "--target", "linuxcnc-comp", "--comp-type", "1", "-o", str(tmp_path / "a")]) == 0
    assert "COMP_FILE_TYPE = 1" in (tmp_path / "a" / "comp.ini").read_text()
    with pytest.raises(SystemExit) as refused:  # argparse's usage error: exit 2, the choices named
        main(["gen", str(fitted), "--target", "linuxcnc-comp", "--comp-type", "2", "-o", str(tmp_path / "b")])
    assert refused.value.code == 2 and "--comp-type: invalid choice: 2" in capsys.readouterr().err
    assert main(["gen", str(fitted), "--target", "siemens", "--max-points", "5", "-o", str(tmp_path / "s")]) == 0
    assert main(["gen", str(fitted), "--target", "rt-buffer", "--grid", "3,4,5", "-o", str(tmp_path / "r")]) == 0
    header = (tmp_path / "r" / "vmc3_rt_buffer.h").read_text()
    assert "#define VMC3_RT_NX 3\n#define VMC3_RT_NY 4\n#define VMC3_RT_NZ 5\n" in header
    assert main(["gen", str(fitted), "--target", "rt-buffer", "--grid", "3,4", "-o", str(tmp_path / "r2")]) == 2
    assert "--grid" in capsys.readouterr().err
    for unit in ("0.1", "1"):
        assert main(["gen", str(fitted), "--target", "fanuc-pitch", "--unit-um", unit, "--tol", "2",
                     "-o", str(tmp_path / unit)]) == 0
    coarse, fine = ((tmp_path / u / "fanuc_pitch.txt").read_text() for u in ("1", "0.1"))
    assert "unit of the values: 0.001 mm" in coarse and "unit of the values: 0.001 mm" not in fine
