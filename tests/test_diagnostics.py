"""Every semantic error gets `FILE:LINE:COL: what is wrong — what would be right`, pointing at the token.

The expected line and column are found by searching the offending text in the test's own source,
not taken from the code under test.
"""

from __future__ import annotations

import pytest

from machinedsl import MachineFileError, parse_machine
from machinedsl.cli import main

BASE = """machine m "test" {
    param L = 100
    base bed
    linear Y: saddle on bed along -y range -250 .. 250
    linear X: table on saddle along -x range -400 .. 400
    linear Z: head on bed along +z at (0, 0, 450) range -350 .. 0
    rotary C: spindle on head about +z
    workpiece part on table at (0, 0, 80)
    tool tip on spindle at (0, 0, -L)
    errors X {
        EXX = legendre(3)
    }
}
"""


def replace(old: str, new: str, text: str = BASE) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def diagnostics(text: str):
    with pytest.raises(MachineFileError) as info:
        parse_machine(text, "m.machine")
    return info.value.diagnostics


def where(text: str, needle: str, occurrence: int = 1) -> tuple[int, int]:
    """1-based line and column of the n-th occurrence of ``needle``."""
    index = -1
    for _ in range(occurrence):
        index = text.index(needle, index + 1)
    line = text.count("\n", 0, index) + 1
    column = index - (text.rfind("\n", 0, index) + 1) + 1
    return line, column


def assert_one(text: str, needle: str, words: str, hint: str | None = None, occurrence: int = 1):
    found = diagnostics(text)
    line, column = where(text, needle, occurrence)
    match = [d for d in found if d.location.line == line and d.location.column == column]
    assert match, f"no diagnostic at {line}:{column}; got {[d.headline() for d in found]}"
    d = match[0]
    headline = d.headline()
    assert headline.startswith(f"m.machine:{line}:{column}: "), headline
    assert words in d.message, headline
    assert " — " in headline and d.hint, "every message says what would be right"
    if hint:
        assert hint in d.hint, headline
    assert d.source_line is not None and needle.strip() in d.source_line
    return d


def test_base_is_valid():
    assert parse_machine(BASE).axis_names == ("Y", "X", "Z", "C")


def test_unknown_parent_body():
    text = replace("table on saddle", "table on sadle")
    assert_one(text, "sadle", "unknown body 'sadle'", "did you mean 'saddle'")


def test_cycle():
    text = replace("base bed\n", "base bed\n    fixed a on b\n    fixed b on a\n")
    d = assert_one(text, "b\n", "cycle")
    assert "a on b on a" in d.message or "b on a on b" in d.message


def test_missing_base():
    text = replace("    base bed\n", "    fixed bed on ground\n")
    found = [d.headline() for d in diagnostics(text)]
    assert any("has no base" in h and "add `base BODY`" in h for h in found), found


def test_two_bases():
    text = replace("base bed\n", "base bed\n    base floor\n")
    assert_one(text, "floor", "a second base")


@pytest.mark.parametrize("kind", ["tool", "workpiece"])
def test_missing_and_duplicate_tool_and_workpiece(kind):
    line = {"tool": "    tool tip on spindle at (0, 0, -L)\n", "workpiece": "    workpiece part on table at (0, 0, 80)\n"}[kind]
    found = [d.headline() for d in diagnostics(replace(line, ""))]
    assert any(f"has no {kind}" in h for h in found), found
    text = replace(line, line + f"    {kind} extra on bed\n")
    assert_one(text, kind, f"a second {kind}", occurrence=BASE.count(kind + " ") + 1)


def test_axis_used_twice():
    text = replace("rotary C: spindle", "rotary X: spindle")
    assert_one(text, "X: spindle", "axis X is used twice")


def test_along_on_rotary_and_about_on_linear():
    assert_one(replace("spindle on head about", "spindle on head along"), "along +z", "a rotary axis moves about",
               "about", occurrence=2)
    assert_one(replace("saddle on bed along", "saddle on bed about"), "about -y", "a linear axis moves along",
               "along")


def test_iso_name_whose_axis_is_not_an_axis():
    text = replace("        EXX = legendre(3)\n", "        EXX = legendre(3)\n    }\n    errors {\n        EYW = poly(1)\n")
    assert_one(text, "EYW", "'W' is not an axis", "known: C, X, Y, Z")


def test_name_that_is_not_iso_shaped():
    for bad in ("DXX", "EQX", "EX", "exx"):
        text = replace("EXX = legendre(3)", f"{bad} = legendre(3)")
        assert_one(text, bad, "is not an ISO 230 error name", "E + direction")


def test_term_in_the_block_of_another_axis():
    assert_one(replace("EXX = legendre(3)", "EYY = legendre(3)"), "EYY", "is a term of axis Y, not X")


def test_unknown_model():
    assert_one(replace("legendre(3)", "legendr(3)"), "legendr", "unknown model 'legendr'", "did you mean 'legendre'")


def test_wrong_argument_count():
    assert_one(replace("legendre(3)", "legendre(3, 4)"), "legendre(3, 4)", "takes 1 positional argument, got 2",
               "legendre(n[, first=k])")
    assert_one(replace("legendre(3)", "poly"), "poly", "takes 1 positional argument, got 0")
    assert_one(replace("legendre(3)", "fourier(2)"), "fourier(2)", "needs period=", "fourier(n, period=P)")


def test_known_values_of_the_wrong_length():
    assert_one(replace("legendre(3)", "legendre(3) [1, 2]"), "legendre(3) [1, 2]",
               "legendre has 3 parameters (a1, a2, a3), got 2 values")


def test_zero_direction_vector():
    assert_one(replace("along -x", "along (0, 0, 0)"), "(0, 0, 0)", "direction vector is zero")


def test_range_low_above_high():
    assert_one(replace("range -400 .. 400", "range 400 .. -400"), "range 400", "range low (400) is not below high",
               "range -400 .. 400")


def test_more_semantic_errors():
    assert_one(replace("param L = 100", "param L = 100\n    param L = 3"), "L = 3", "defined twice")
    assert_one(replace("along -y", "along -w"), "w range", "unknown direction '-w'")
    assert_one(replace("    base bed\n", "    units length furlong\n    base bed\n"), "furlong", "unknown length unit",
               "mm | m | in")
    assert_one(replace("at (0, 0, -L)", "at (0, 0, -K)"), "K)", "unknown name 'K'", "params defined so far: L")
    assert_one(replace("at (0, 0, 80)", "at (0, 0, 80) range 0 .. 1"), "range 0", "only an axis has a range")
    assert_one(replace("about +z", "about +z\n    errors C { ECC = legendre(2) }"), "legendre(2) }",
               "over the axis range", "give the axis a range")
    assert_one(replace("EXX = legendre(3)", "EXX = legendre(3)\n        EXX = poly(2)"), "EXX = poly", "assigned twice",
               "+=")
    assert_one(replace("legendre(3)", "poly(2, of=Q)"), "of=Q", "of= must name an axis")


def test_all_problems_are_reported_at_once():
    text = replace("legendre(3)", "legendr(3)")
    text = replace("table on saddle", "table on sadle", text)
    found = [(d.location.line, d.location.column, d.message) for d in diagnostics(text)]
    # both problems, each at its token, in file order (the body's line comes before the errors block)
    assert found == [(*where(text, "sadle"), "unknown body 'sadle'"),
                     (*where(text, "legendr("), "unknown model 'legendr'")]


@pytest.mark.parametrize("text,needle,words", [
    ("machine m {\n    base bed\n    linear X: a on bed alng +x\n}\n", "alng", "unexpected 'alng'"),
    ("machine m {\n    base bed\n    linear X: a on bed along x\n}\n", "x\n", "unexpected 'x'"),
    ("machine m {\n    base bed\n    linear X a on bed along +x\n}\n", "a on", "unexpected 'a'"),
    ("machine m {\n    base bed $\n}\n", "$", "unexpected character '$'"),
])
def test_syntax_errors_are_located_with_a_hint(text, needle, words):
    assert_one(text, needle, words)


def test_truncated_file_says_the_brace_is_missing():
    found = diagnostics(BASE[: BASE.rindex("}")])
    assert "ends too early" in found[0].message and "}" in found[0].hint


def test_check_prints_the_diagnostics_with_a_caret_and_exits_1(tmp_path, capsys):
    path = tmp_path / "bad.machine"
    path.write_text(replace("table on saddle", "table on sadle"))
    assert main(["check", str(path)]) == 1
    err = capsys.readouterr().err
    line, column = where(path.read_text(), "sadle")
    assert err.startswith(f"{path}:{line}:{column}: unknown body 'sadle' — did you mean 'saddle'")
    assert "\n    " + " " * (column - 1) + "^^^^^" in err
    assert "Traceback" not in err


def test_missing_file_is_bad_input_exit_2(tmp_path, capsys):
    assert main(["check", str(tmp_path / "nope.machine")]) == 2
    assert "no such file" in capsys.readouterr().err


@pytest.mark.parametrize("name, why", [
    ("ex", "measured-deviation column"), ("ec", "measured-deviation column"), ("line", "line-id column"),
    ("run", "run-id column"), ("station", "station-id column"), ("sigma", "uncertainty column"),
    ("x", "measured tool point"), ("qw", "orientation"), ("ux", "directional reading"), ("e", "directional reading"),
])
def test_a_param_or_axis_named_like_a_measurement_column_is_refused_with_the_reason(name, why):
    d = assert_one(replace("param L = 100", f"param L = 100\n    param {name} = 180"), f"{name} = 180",
                   f"'{name}' cannot be a param name")
    assert why in d.message
    d = assert_one(replace("rotary C: spindle", f"rotary {name}: spindle"), f"{name}: spindle",
                   f"'{name}' cannot be an axis name")
    assert why in d.message


def test_reserved_time_and_direction_names_say_why():
    assert_one(replace("param L = 100", "param L = 100\n    param t = 1"), "t = 1", "cannot be a param name", "t,")
    assert_one(replace("rotary C: spindle", "rotary dir_X: spindle"), "dir_X: spindle", "approach-direction column")
    assert_one(replace("rotary C: spindle", "rotary t: spindle"), "t: spindle", "time column")


def test_fit_refuses_a_machine_with_a_reserved_param_exit_2(tmp_path, capsys):
    path = tmp_path / "m.machine"
    path.write_text(replace("param L = 100", "param L = 100\n    param ex = 180"))
    data = tmp_path / "d.csv"
    data.write_text("X,Y,Z,C,ex\n1,2,-3,0,4\n")
    assert main(["fit", str(path), str(data)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:3:11: 'ex' cannot be a param name" in err.splitlines()[0]
