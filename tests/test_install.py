"""A plain `pip install .` (a wheel) finds grammars/, templates/ and machines/ without the checkout."""

from __future__ import annotations

import subprocess
import sys
import sysconfig
from pathlib import Path

from conftest import ROOT


def test_wheel_install_in_a_fresh_venv_finds_its_resources(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(dist),
                    str(ROOT)], check=True)
    wheel = next(dist.glob("machinedsl-*.whl"))
    import zipfile

    names = zipfile.ZipFile(wheel).namelist()
    assert "machinedsl/grammars/machine.lark" in names
    assert any(n.startswith("machinedsl/machines/") and n.endswith("vmc3.machine") for n in names)
    assert any(n.startswith("machinedsl/templates/") for n in names)
    venv = tmp_path / "venv"
    # a fresh venv that borrows this interpreter's site-packages for the dependencies (appended after its own),
    # and installs the wheel itself
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    own = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                         capture_output=True, text=True, check=True).stdout.strip()
    (Path(own) / "borrowed-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", own, str(wheel)],
                   check=True)
    (venv / "bin" / "machinedsl").write_text(f"#!{python}\nfrom machinedsl.cli import main\nraise SystemExit(main())\n")
    (venv / "bin" / "machinedsl").chmod(0o755)
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    code = ("import machinedsl, machinedsl.resources as r; print(machinedsl.__file__); "
            "print(r.resource_dir('grammars')); print(r.machine_path('vmc3'))")
    out = subprocess.run([str(python), "-c", code], cwd=outside, capture_output=True, text=True, check=True)
    package, grammars, machine = out.stdout.split()
    assert str(venv) in package and str(venv) in grammars and Path(machine).is_file()
    check = subprocess.run([str(venv / "bin" / "machinedsl"), "check", machine], cwd=outside, capture_output=True,
                           text=True)
    assert check.returncode == 0, check.stderr
