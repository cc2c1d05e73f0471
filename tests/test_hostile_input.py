"""Hostile and huge input (issue 17, items 5, 6 and 10): linear parameter evaluation with a hard size limit, no
non-finite number ever written, and output files that cannot be raced, redirected or turned into tracebacks."""

from __future__ import annotations

import contextlib
import io
import os
import re
import threading
from pathlib import Path

import pytest
from conftest import MACHINES

from machinedsl.cli import main
from machinedsl.errors import MachineDSLError, MachineFileError
from machinedsl.io import atomic_write
from machinedsl.language import parse_machine
from machinedsl.language.parse import MAX_CHARS

GEOMETRY = re.sub(r"\n\s*errors[^{]*\{[^}]*\}", "", (MACHINES / "vmc3.machine").read_text())


def with_lines(*lines: str) -> str:
    end = GEOMETRY.rstrip().rfind("}")
    return GEOMETRY[:end] + "".join(f"    {line}\n" for line in lines) + GEOMETRY[end:]


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


# --- item 5: many params ------------------------------------------------------------------------------------------

def test_ten_thousand_chained_params_evaluate_to_the_right_value():
    n = 10_000
    params = ["param p0 = 0.5"] + [f"param p{i} = p{i - 1} * 0.5 + 1.25" for i in range(1, n)]
    machine = parse_machine(with_lines(*params), "many.machine")
    # p_i = 0.5 p_{i-1} + 1.25 converges to 2.5; the last one equals it to rounding
    assert len(machine.params) == n + 1  # and L
    last = {p.name: p.value for p in machine.params}[f"p{n - 1}"]
    assert last == pytest.approx(2.5, abs=1e-12)


def test_a_machine_text_over_the_size_limit_is_refused_before_parsing():
    text = with_lines(*(f"param p{i} = {i}" for i in range(MAX_CHARS // 14)))
    assert len(text) > MAX_CHARS
    with pytest.raises(MachineFileError) as err:
        parse_machine(text, "huge.machine")
    assert re.fullmatch(r"huge\.machine:1:1: the machine text is \d+\.\d MiB, over the limit of 2 MiB — .+",
                        str(err.value))


# --- item 6: values that would overflow ---------------------------------------------------------------------------

@pytest.mark.parametrize("line, column, words", [
    ("param M = 1e300", 15, "value 1e+300 is beyond what any machine quantity can be"),
    ("errors { EC0X = 1e300 }", 21, "value 1e+300 is beyond"),
    ("errors X { EZX = poly(2) [1e150, 1e150] }", 31, "value 1e+150 is beyond"),
    ("errors X { EZX = poly(3) [1e5, 1e5, 1e5] }", 22, "EZX = poly(3) [1e5, 1e5, 1e5] reaches 6.38e+12 um at X = -400"),
    ("fixed probe on head at (0, 0, 1e200)", 35, "value 1e+200 is beyond"),
])
def test_values_that_would_overflow_are_refused_at_check(line, column, words):
    text = with_lines(line)
    with pytest.raises(MachineFileError) as err:
        parse_machine(text, "big.machine")
    first = err.value.diagnostics[0]
    assert (first.location.line, first.location.column) == (text.splitlines().index("    " + line) + 1, column)
    assert words in first.message


def test_plausible_large_and_small_values_still_pass():
    machine = parse_machine(with_lines("param M = 2.5e6", "errors X { EZX = poly(3) [1e-3, 1e-5, 1e-9] }",
                                       "errors { EC0X = 5e4 }"), "ok.machine")
    assert {t.name for t in machine.terms} == {"EZX", "EC0X"}


def test_compensate_points_refuses_a_non_finite_result_and_writes_nothing(tmp_path):
    machine = tmp_path / "m.machine"
    # q^40 is tiny over the range (1e-6 um at X = 400) and overflows float64 at X = 1e8, a number the reader takes
    machine.write_text(with_lines("errors X { EZX = poly(40, first=40) [1e-110] }"), encoding="utf-8")
    points = tmp_path / "pts.csv"
    points.write_text("X,Y,Z\n10,0,-10\n1e8,0,-10\n", encoding="utf-8")
    out = tmp_path / "out.csv"
    rc, stdout, err = run(["compensate", machine, "--points", points, "-o", out])
    assert rc == 2 and stdout == ""
    assert err.startswith(f"machinedsl compensate: {points}:3: the model's error is not a finite number at ")
    assert "X = 1e+08" in err and "not a finite number" in err and err.count("\n") == 1
    assert not out.exists()


# --- item 10: files -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("where", ["/proc/no-such-process/out.machine", "{tmp}/a_file/out.machine"])
def test_unwritable_outputs_are_one_line_messages(tmp_path, where):
    (tmp_path / "a_file").write_text("x")
    target = where.format(tmp=tmp_path)
    rc, out, err = run(["fmt", MACHINES / "vmc3.machine", "-o", target])
    assert rc == 2 and out == ""
    assert err.startswith(f"machinedsl fmt: {target}: ") and err.count("\n") == 1
    assert "internal error" not in err


def test_a_read_only_folder_is_a_one_line_message(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        if os.access(folder, os.W_OK):  # root writes anywhere: use a folder nobody can write, /proc
            folder = Path("/proc")
        rc, out, err = run(["fmt", MACHINES / "vmc3.machine", "-o", folder / "out.machine"])
    finally:
        (tmp_path / "ro").chmod(0o700)
    assert rc == 2 and "cannot write in" in err and err.count("\n") == 1


def test_a_dangling_symlink_is_not_overwritten_without_force(tmp_path):
    link = tmp_path / "out.machine"
    link.symlink_to(tmp_path / "nowhere.machine")
    rc, out, err = run(["fmt", MACHINES / "vmc3.machine", "-o", link])
    assert rc == 2 and "exists (a symbolic link" in err
    assert link.is_symlink() and not (tmp_path / "nowhere.machine").exists()
    rc, out, err = run(["fmt", MACHINES / "vmc3.machine", "-o", link, "--force"])
    assert rc == 0 and link.is_symlink() and (tmp_path / "nowhere.machine").read_text().startswith("#")


def test_fmt_in_place_on_a_symlink_rewrites_the_target_and_keeps_the_link(tmp_path):
    real = tmp_path / "real.machine"
    real.write_text((MACHINES / "vmc3.machine").read_text().replace("    base bed", "  base    bed"))
    link = tmp_path / "link.machine"
    link.symlink_to(real.name)
    rc, out, err = run(["fmt", link, "--in-place"])
    assert rc == 0, err
    assert link.is_symlink() and os.readlink(link) == real.name
    assert "    base bed" in real.read_text()


def _race(target: Path) -> list[str]:
    """Two threads write ``target`` at the same moment; what each got (its text, or "refused")."""
    start = threading.Barrier(2)
    results: list[str] = []

    def write(text: str) -> None:
        start.wait()
        try:
            atomic_write(target, text)
            results.append(text)
        except MachineDSLError:
            results.append("refused")

    threads = [threading.Thread(target=write, args=(t,)) for t in ("first\n", "second\n")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return results


def test_two_writers_racing_for_one_new_name_cannot_both_win(tmp_path):
    for attempt in range(30):
        target = tmp_path / f"out{attempt}.txt"
        results = _race(target)
        assert results.count("refused") == 1, results
        winner = next(r for r in results if r != "refused")
        assert target.read_text() == winner
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary file left
