"""No Python traceback reaches a user; `--debug` shows it to a developer."""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import MACHINES

import machinedsl.cli.check
from machinedsl.cli import main
from machinedsl.errors import MachineDSLError

VMC3 = str(MACHINES / "vmc3.machine")


def broken(*args, **kwargs):
    raise RuntimeError("a bug deep inside")


def test_an_internal_error_is_one_line_without_traceback(monkeypatch, capsys):
    monkeypatch.setattr(machinedsl.cli.check, "run", broken)
    rc = main(["check", VMC3])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    assert err.strip().split("\n") == [
        "machinedsl check: internal error: RuntimeError: a bug deep inside (please report it; --debug shows the traceback)"]


def test_debug_lets_the_internal_error_through(monkeypatch):
    monkeypatch.setattr(machinedsl.cli.check, "run", broken)
    with pytest.raises(RuntimeError, match="a bug deep inside"):
        main(["--debug", "check", VMC3])


def test_debug_prints_the_traceback_of_a_file_error(tmp_path, capsys):
    bad = tmp_path / "bad.machine"
    bad.write_text("machine m {\n    base\n}\n", encoding="utf-8")
    assert main(["check", str(bad)]) == 1
    assert "Traceback" not in capsys.readouterr().err
    assert main(["--debug", "check", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "MachineFileError" in err
    assert f"{bad}:2:" in err  # and still the message


def test_a_usage_error_is_one_line(monkeypatch, capsys):
    def refuses(args):
        raise MachineDSLError("--tol must be positive")

    monkeypatch.setattr(machinedsl.cli.check, "run", refuses)
    assert main(["check", VMC3]) == 2
    assert capsys.readouterr().err == "machinedsl check: --tol must be positive\n"


def test_interrupt_is_a_message_and_exit_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(machinedsl.cli.check, "run", interrupted)
    assert main(["check", VMC3]) == 130
    assert capsys.readouterr().err == "machinedsl: interrupted\n"


BREAK_CHECK = ("import sys, machinedsl.cli.check as c\n"
               "def run(args): raise ZeroDivisionError('inside a command')\n"
               "c.run = run\n"
               "from machinedsl.cli import main\n"
               "raise SystemExit(main(sys.argv[1:]))\n")


def test_internal_error_in_a_real_process():
    plain = subprocess.run([sys.executable, "-c", BREAK_CHECK, "check", VMC3], capture_output=True, text=True)
    assert plain.returncode == 2 and "Traceback" not in plain.stderr
    assert "internal error: ZeroDivisionError: inside a command" in plain.stderr
    debug = subprocess.run([sys.executable, "-c", BREAK_CHECK, "--debug", "check", VMC3], capture_output=True, text=True)
    assert debug.returncode == 1 and "Traceback (most recent call last)" in debug.stderr
    assert "ZeroDivisionError: inside a command" in debug.stderr


def test_the_entry_point_with_a_file_error():
    result = subprocess.run([sys.executable, "-m", "machinedsl", "check", "/nonexistent/x.machine"],
                            capture_output=True, text=True)
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr == "machinedsl check: /nonexistent/x.machine: no such file\n"
