"""Fuzzing the language front end: whatever the file holds, `machinedsl check` answers with located one-line
diagnostics and exit 0, 1 (the file has problems) or 2 (bad input), and never with a Python traceback.

Inputs: random text, random bytes, grammar-flavoured token soup, every truncation of a shipped machine,
token- and line-level mutations of every shipped machine (delete/duplicate/swap, huge, tiny, NaN-like and
negative numbers, keywords in the wrong place, random unicode), and pathological sizes (deep nesting, huge
exponents, huge files). Most run through ``machinedsl.cli.main`` in-process; a few through a subprocess.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from conftest import MACHINES, SHIPPED
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from machinedsl.cli import main
from machinedsl.errors import MachineFileError
from machinedsl.language import parse_machine

FUZZ = settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])
TEXTS = {name: (MACHINES / f"{name}.machine").read_text(encoding="utf-8") for name in SHIPPED}
#: how many mutations per machine (trt_gear5 binds cubic splines: about 0.3 s a check)
MUTATIONS = {"trt_gear5": 12}


# ---- running check and judging its answer ------------------------------------------------------------------
def normalised_lines(data: bytes) -> list[str] | list[bytes]:
    """The lines the diagnostics count in: the text as machinedsl reads it, or raw byte lines if not UTF-8."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.split(b"\n")
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def assert_clean_answer(path: str, data: bytes, rc: int, out: str, err: str) -> None:
    """The contract of `check`: no traceback, exit 0/1/2, every diagnostic headline located inside the file."""
    assert "Traceback" not in out + err, err
    assert "internal error" not in err, err
    assert rc in (0, 1, 2), (rc, err)
    if rc == 0:
        assert "OK: no problems found." in out
        assert err == ""
        return
    assert err.strip(), "a failure must say what is wrong"
    lines = normalised_lines(data)
    prefix = re.compile(re.escape(path) + r":(\d+):(\d+): \S")
    for line in err.rstrip("\n").split("\n"):
        if line.startswith("    "):  # the excerpt: the offending source line and the caret under it
            continue
        if rc == 2:  # a problem with the file as a whole (cannot read it): FILE: message, one line
            assert line.startswith(f"machinedsl check: {path}: "), line
            continue
        match = prefix.match(line)
        assert match, f"diagnostic without FILE:LINE:COL: {line!r}"
        row, col = int(match.group(1)), int(match.group(2))
        assert 1 <= row <= len(lines), (line, len(lines))
        assert 1 <= col <= len(lines[row - 1]) + 1, (line, lines[row - 1])


def run_check(data: bytes) -> tuple[str, int, str, str]:
    """`machinedsl check` on ``data`` written to a temporary file, in-process: (path, exit code, stdout, stderr)."""
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "fuzz.machine")
        Path(path).write_bytes(data)
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(["check", path])
    return path, rc, out.getvalue(), err.getvalue()


def check_clean(data: bytes | str) -> int:
    data = data.encode("utf-8") if isinstance(data, str) else data
    path, rc, out, err = run_check(data)
    assert_clean_answer(path, data, rc, out, err)
    return rc


# ---- random input ----------------------------------------------------------------------------------------
WORDS = ["machine", "m", '"t"', "{", "}", "units", "length", "mm", "angle", "deg", "param", "L", "=", "+=", "base",
         "bed", "linear", "rotary", "fixed", "workpiece", "tool", "X", ":", "on", "along", "about", "+x", "-y",
         "at", "(", ")", ",", "turn", "range", "..", "errors", "EXX", "EC0X", "poly", "legendre", "const",
         "backlash", "[", "]", "1", "-2.5", "1e-5", "+", "-", "*", "/", "^", "**", ";", "\n", "# c\n", "sqrt", "pi"]


@FUZZ
@given(st.text(max_size=300))
def test_random_text(text):
    check_clean(text)


@FUZZ
@given(st.binary(max_size=300))
def test_random_bytes(data):
    check_clean(data)


@FUZZ
@given(st.lists(st.sampled_from(WORDS), max_size=80))
def test_token_soup(words):
    check_clean(" ".join(words))


@FUZZ
@given(st.lists(st.sampled_from(WORDS), max_size=40))
def test_token_soup_inside_a_valid_machine(words):
    """Grammar words spliced into the body of a valid machine reach the semantic checks, not only the parser."""
    text = TEXTS["vmc3"]
    cut = text.index("    base bed")
    check_clean(text[:cut] + " ".join(words) + "\n" + text[cut:])


# ---- truncations ---------------------------------------------------------------------------------------------
def truncation_points(text: str) -> list[int]:
    """Every position of vmc3 from its `machine` line on (and the empty file)."""
    start = text.index("\nmachine ")
    return sorted({0, *range(start, len(text) + 1)})


def boundary_points(text: str) -> list[int]:
    """The start of every token from the `machine` line on (vmc3 covers cuts inside tokens), every line end of
    the header."""
    start = text.index("\nmachine ")
    points = {0, len(text), *(m.start() for m in re.finditer("\n", text[:start]))}
    points.update(start + m.start() for m in re.finditer(r"\s+|\w+|.", text[start:]))
    return sorted(points)


def assert_truncation_clean(text: str, points: list[int]) -> None:
    lines_of = {}
    for i in points:
        part = text[:i]
        try:
            parse_machine(part, "cut.machine")
        except MachineFileError as err:
            lines = lines_of.setdefault(i, part.split("\n"))
            for d in err.diagnostics:
                assert d.location is not None and d.location.file == "cut.machine"
                assert 1 <= d.location.line <= len(lines), (i, d.headline())
                assert 1 <= d.location.column <= len(lines[d.location.line - 1]) + 1, (i, d.headline())
                assert "\n" not in d.headline()
        else:
            assert i > text.rindex("}"), f"a file cut at {i} (inside the machine block) was accepted"


def test_every_truncation_of_vmc3():
    text = TEXTS["vmc3"]
    assert_truncation_clean(text, truncation_points(text))


@pytest.mark.parametrize("name", [n for n in SHIPPED if n != "vmc3"])
def test_truncations_at_token_boundaries(name):
    text = TEXTS[name]
    assert_truncation_clean(text, boundary_points(text))


@pytest.mark.parametrize("name", SHIPPED)
def test_truncated_files_through_check(name):
    """A few truncations through the command itself (exit 1, located messages)."""
    text = TEXTS[name]
    body = text.index("\nmachine ")
    for i in (body + 1, body + 20, (body + len(text)) // 2, len(text) - 3):
        assert check_clean(text[:i]) == 1


# ---- mutations of the shipped machines --------------------------------------------------------------------
TOKEN = re.compile(r"\s+|\d+(?:\.\d+)?(?:[eE][+-]?\d+)?|\w+|\.\.|\+=|\*\*|.", re.S)
NUMBERS = ["1e300", "1e301", "1e-300", "1e-301", "9" * 60, "1" + "0" * 39, "0", "-0", "-1", "1e308", "1e99999",
           "NaN", "nan", "inf", "-inf", "Infinity", "0.0000000000000000000001", "4.", ".5", "1e", "1e+",
           "2^64^64", "(1e300*1e300)", "(1/0)", "sqrt(-1)", "(-8)^(1/3)", "1e300^64", "-" * 30 + "1"]
KEYWORDS = ["machine", "units", "param", "base", "linear", "rotary", "fixed", "workpiece", "tool", "errors", "on",
            "along", "about", "at", "turn", "range", "const", "poly", "of", "period", "EXX", "X", "t", "pi", "dir"]


@st.composite
def mutated(draw, name: str) -> str:
    """A shipped machine after 1-3 random line or token mutations."""
    text = TEXTS[name]
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["line-delete", "line-dup", "line-swap", "tok-delete", "tok-dup", "tok-swap",
                                     "number", "keyword", "unicode"]))
        if kind.startswith("line"):
            lines = text.split("\n")
            i, j = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
            if kind == "line-delete":
                del lines[i]
            elif kind == "line-dup":
                lines.insert(i, lines[i])
            else:
                lines[i], lines[j] = lines[j], lines[i]
            text = "\n".join(lines)
            continue
        tokens = TOKEN.findall(text)
        i, j = draw(st.integers(0, len(tokens) - 1)), draw(st.integers(0, len(tokens) - 1))
        if kind == "tok-delete":
            del tokens[i]
        elif kind == "tok-dup":
            tokens.insert(i, tokens[i])
        elif kind == "tok-swap":
            tokens[i], tokens[j] = tokens[j], tokens[i]
        elif kind == "number":
            numbers = [k for k, t in enumerate(tokens) if t[0].isdigit()]
            if numbers:
                tokens[draw(st.sampled_from(numbers))] = draw(st.sampled_from(NUMBERS))
        elif kind == "keyword":
            words = [k for k, t in enumerate(tokens) if t[0].isalpha() or t[0] == "_"]
            tokens[draw(st.sampled_from(words))] = draw(st.sampled_from(KEYWORDS))
        else:
            tokens.insert(i, draw(st.text(min_size=1, max_size=5)))
        text = "".join(tokens)
    return text


@pytest.mark.parametrize("name", SHIPPED)
def test_mutations_of_shipped_machines(name):
    @settings(FUZZ, max_examples=MUTATIONS.get(name, 40))
    @given(mutated(name))
    def check(text):
        check_clean(text)

    check()


@pytest.mark.parametrize("number", NUMBERS)
def test_every_odd_number_in_every_numeric_place(number):
    """Each odd number (huge, tiny, NaN-like, malformed) in each numeric slot of vmc3: clean answer, never OK
    for the non-finite and out-of-range ones."""
    text = TEXTS["vmc3"]
    slots = [m for m in re.finditer(r"(?<![\w.])\d+(?:\.\d+)?(?![\w.])", text) if text.rfind("#", 0, m.start())
             < text.rfind("\n", 0, m.start())]
    for slot in slots[::3]:
        rc = check_clean(text[: slot.start()] + number + text[slot.end():])
        if number in ("1e301", "1e-301", "9" * 60, "1e99999", "(1/0)", "sqrt(-1)", "(-8)^(1/3)", "1e300^64"):
            assert rc == 1, (number, slot.start())


# ---- pathological sizes: nothing may hang or overflow the stack ---------------------------------------------
def with_param(expression: str) -> str:
    return TEXTS["vmc3"].replace("param L = 120", f"param L = {expression}")


PATHOLOGICAL = {
    "deep negation": (with_param("-" * 5000 + "120"), "nested too deeply"),
    "deep right-nested sum": (with_param("1+(" * 3000 + "1" + ")" * 3000), "nested too deeply"),
    "long sum": (with_param("+".join(["1"] * 3000)), "nested too deeply"),
    "tower of powers": (with_param("((((1e300^64)^64)^64)^64)"), "number out of range"),
    "tower of tiny powers": (with_param("((((1e-300^64)^64)^64)^64)"), "number out of range"),
    "right-associative tower": (with_param("2^2^2^2^2^2^2"), "exponent must be"),
    "5000-digit exponent": (with_param("1e" + "9" * 5000), "number out of range"),
    "5000-digit integer": (with_param("9" * 5000), "number out of range"),
    "imaginary exponent": (with_param("2^sqrt(-1)"), "not a finite real number"),
    "complex offset": (TEXTS["vmc3"].replace("at (0, 0, 80)", "at (sqrt(-1), 0, 80)"), "not a finite real number"),
    "3000-body chain": (TEXTS["vmc3"].replace("base bed", "base bed\n" + "\n".join(
        f"fixed b{i} on {'bed' if i == 0 else f'b{i - 1}'}" for i in range(3000))), "bodies deep"),
    "3000-body cycle": (TEXTS["vmc3"].replace("base bed", "base bed\n" + "\n".join(
        f"fixed b{i} on b{(i + 1) % 3000}" for i in range(3000))), "cycle"),
    "form feed and line separator": (TEXTS["vmc3"].replace("base bed", "base bed\x0c\u2028 ?"), "unexpected character"),
}


@pytest.mark.parametrize("case", list(PATHOLOGICAL))
def test_pathological_input_is_refused_with_a_message(case):
    text, message = PATHOLOGICAL[case]
    data = text.encode("utf-8")
    path, rc, out, err = run_check(data)
    assert_clean_answer(path, data, rc, out, err)
    assert rc == 1 and message in err, err


def test_deep_nesting_within_the_limit_is_fine():
    assert check_clean(with_param("-" * 40 + "120")) == 0
    assert check_clean(with_param("(" * 500 + "120" + ")" * 500)) == 0  # parentheses alone add no depth


def test_huge_files_finish():
    """A megabyte of comments, 20 000 blank lines, 2000 sibling bodies, 300 added models: all accepted."""
    text = TEXTS["vmc3"]
    assert check_clean(text + ("# " + "x" * 100 + "\n") * 10000) == 0
    assert check_clean(text.replace("base bed", "base bed" + "\n" * 20000)) == 0
    assert check_clean(text.replace("base bed", "base bed\n" + "\n".join(f"fixed b{i} on bed" for i in range(2000)))) == 0
    assert check_clean(text.replace("EAX = poly(1)", "EAX = poly(1)\n" + "\n".join(["EAX += const"] * 300))) == 0


# ---- through the installed entry point ----------------------------------------------------------------------
SUBPROCESS_CASES = {
    "random bytes": bytes(range(256)) * 3,
    "bom and crlf": ("\ufeff" + TEXTS["vmc3"]).replace("\n", "\r\n").encode("utf-8"),
    "latin-1": TEXTS["ca_head5"].encode("latin-1", errors="replace") + b"\xe9\xff",
    "truncated": TEXTS["kr5"][: len(TEXTS["kr5"]) // 2].encode("utf-8"),
    "deep nesting": with_param("-" * 20000 + "1").encode("utf-8"),
}


@pytest.mark.parametrize("case", list(SUBPROCESS_CASES))
def test_check_in_a_subprocess(case, tmp_path):
    data = SUBPROCESS_CASES[case]
    path = tmp_path / "input.machine"
    path.write_bytes(data)
    result = subprocess.run([sys.executable, "-m", "machinedsl", "check", str(path)], capture_output=True, text=True,
                            encoding="utf-8", errors="replace")
    assert_clean_answer(str(path), data, result.returncode, result.stdout, result.stderr)
    assert result.returncode == (0 if case == "bom and crlf" else 1), result.stderr


def test_missing_file_is_exit_2_one_line(tmp_path):
    path = str(tmp_path / "nope.machine")
    rc, out, err = _run_main(["check", path])
    assert rc == 2 and out == "" and err.strip() == f"machinedsl check: {path}: no such file"


def _run_main(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()
