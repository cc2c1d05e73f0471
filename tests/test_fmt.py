"""`machinedsl fmt`: parse -> print -> parse gives the same Machine, the layout is canonical and idempotent,
every comment survives, and the command writes only through the safe writer."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import re

import pytest
import sympy as sp
from conftest import MACHINES, SHIPPED
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_fuzz_parser import mutated

from machinedsl.cli import main
from machinedsl.errors import MachineFileError
from machinedsl.language import parse_machine
from machinedsl.language.format import expr_text, format_machine, plain
from machinedsl.language.parse import parse_ast

TEXTS = {name: (MACHINES / f"{name}.machine").read_text(encoding="utf-8") for name in SHIPPED}

# The example of DESIGN.md §3, verbatim.
DESIGN_EXAMPLE = """\
# Three-axis vertical machining centre: the table carries X on Y, the head carries Z.
machine vmc3 "Three-axis vertical machining centre" {
    units length mm, angle deg, error um, tilt urad

    param L = 120                                  # tool length, mm

    base bed
    linear Y: saddle on bed    along -y  range -250 .. 250
    linear X: table  on saddle along -x  range -400 .. 400
    linear Z: head   on bed    along +z  at (0, 0, 450) range -350 .. 0
    workpiece part on table at (0, 0, 80)
    tool tip on head at (0, 0, -L)

    errors X {
        EXX = legendre(3)
        EYX = poly(2)
        EZX = poly(2)
        EAX = poly(1)
        EBX = poly(1)
        ECX = poly(1)
    }
    errors Y {
        EYY = legendre(3)
        EBY = poly(1)
    }
    errors {
        EC0X = const              # squareness of X to Y (X rides on the Y saddle), fitted
        EB0Z = 12.5               # a known value, not fitted (µrad)
        EZZ = poly(2) [0.004, -1e-5]  # a model with known parameter values
        EXX += backlash           # add a model to an existing term
    }
}
"""

# Hand-written: every layout rule at once (semicolons, a one-line block, odd spacing and tabs, `**`,
# redundant parentheses, several blank lines, comments in every position, `[]` and `()`).
MESSY = """\
# header comment

machine   demo    "A demo" {   # after the opening brace
units angle deg ,length mm
\tparam L=  (120)
param  H = 2**3 * -(L/2)  ;  param K = ((1 + 2) + 3) - (4 - 5)
base bed ; fixed frame on bed at (0,0,H)   # a frame
linear X:table on frame along (1, 0 ,0) range -10..10
rotary C:  turntable on table about +z   range 0 .. 360 turn x 90,z -90



  workpiece part on turntable
    # the tool
tool tip on frame at (0, 0, -L)
errors X { EXX = poly(2) ; EYX = legendre( 3 ) }   # one line
errors C {
ECC=fourier(2,period=360)[]+backlash   # positioning
    EX0C = -3
  EY0C = (L / 100)
    # closing the C block
}
errors { EC0X = const
EXX += poly(1, of=C) [0.5] }
;  # after a separator
}
# footer
"""

MESSY_CANONICAL = """\
# header comment

machine demo "A demo" {  # after the opening brace
    units angle deg, length mm
    param L = 120
    param H = 2^3 * -(L / 2)
    param K = 1 + 2 + 3 - (4 - 5)
    base bed
    fixed frame on bed at (0, 0, H)  # a frame
    linear X: table     on frame along (1, 0, 0) range -10 .. 10
    rotary C: turntable on table about +z        range 0 .. 360 turn x 90, z -90

    workpiece part on turntable
    # the tool
    tool tip on frame at (0, 0, -L)
    errors X {
        EXX = poly(2)
        EYX = legendre(3)  # one line
    }
    errors C {
        ECC  = fourier(2, period=360) + backlash  # positioning
        EX0C = -3
        EY0C = (L / 100)
        # closing the C block
    }
    errors {
        EC0X = const
        EXX  += poly(1, of=C) [0.5]
    }
    # after a separator
}
# footer
"""


# ---- comparing models -------------------------------------------------------------------------------------
def model_key(obj):
    """A Machine as nested tuples of everything that is its meaning: locations and display texts left out."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return (type(obj).__name__,) + tuple(
            (f.name, model_key(getattr(obj, f.name))) for f in dataclasses.fields(obj)
            if f.compare and f.name not in ("location", "text"))
    if isinstance(obj, (tuple, list)):
        return tuple(model_key(item) for item in obj)
    if isinstance(obj, sp.Basic):
        return sp.srepr(obj)
    return obj


def comment_texts(text: str) -> list[str]:
    """Every `#` comment, found independently of the formatter: a `#` outside a "..." string to line end."""
    found = []
    for line in text.split("\n"):
        inside = False
        for i, char in enumerate(line):
            if char == '"':
                inside = not inside
            elif char == "#" and not inside:
                found.append(line[i:].rstrip())
                break
    return found


SOURCES = {**TEXTS, "design_example": DESIGN_EXAMPLE, "messy": MESSY}


@pytest.mark.parametrize("name", list(SOURCES))
def test_parse_format_parse_gives_the_same_machine(name):
    text = SOURCES[name]
    formatted = format_machine(text, f"{name}.machine")
    before, after = parse_machine(text, "a.machine"), parse_machine(formatted, "b.machine")
    assert model_key(after) == model_key(before)
    assert after.name == before.name and after.terms and [t.name for t in after.terms] == [t.name for t in before.terms]
    assert [p.symbol for p in after.parameters] == [p.symbol for p in before.parameters]
    assert [p.value for p in after.parameters] == [p.value for p in before.parameters]


@pytest.mark.parametrize("name", list(SOURCES))
def test_format_is_idempotent(name):
    once = format_machine(SOURCES[name])
    assert format_machine(once) == once


@pytest.mark.parametrize("name", list(SOURCES))
def test_every_comment_survives_in_order(name):
    text = SOURCES[name]
    assert comment_texts(format_machine(text)) == comment_texts(text)
    assert len(comment_texts(text)) > 0


def test_the_layout_rules():
    assert format_machine(MESSY) == MESSY_CANONICAL


def test_canonical_layout_of_vmc3_statements():
    formatted = format_machine(TEXTS["vmc3"]).split("\n")
    assert "    linear Y: saddle on bed    along -y range -250 .. 250" in formatted
    assert "    linear Z: head   on bed    along +z at (0, 0, 450) range -350 .. 0" in formatted
    assert "        EXX = legendre(3)  # positioning" in formatted
    assert all(line == "" or re.match(r"^( {4})*\S", line) for line in formatted)  # 4-space indentation


def test_a_title_with_a_hash_is_not_a_comment():
    text = 'machine m "a # b" {\n base b\n}\n'
    assert format_machine(text) == 'machine m "a # b" {\n    base b\n}\n'


def test_syntax_errors_are_reported_not_formatted():
    with pytest.raises(MachineFileError) as err:
        format_machine("machine m {\n base\n}\n", "bad.machine")
    assert str(err.value).startswith("bad.machine:2:")


# ---- properties ---------------------------------------------------------------------------------------------
NAMES = st.sampled_from(["L", "a", "b_1", "pi", "H2"])
NUMBERS = st.sampled_from(["0", "1", "2.5", "1e-5", "3E2", "120", "0.004"])


def expressions():
    from machinedsl.language import ast

    pos = ast.Pos(1, 1)
    leaves = st.one_of(NUMBERS.map(lambda t: ast.Num(t, pos)), NAMES.map(lambda n: ast.Ref(n, pos)))

    def extend(children):
        return st.one_of(
            children.map(lambda e: ast.Neg(e, pos)),
            st.tuples(st.sampled_from(["+", "-", "*", "/", "^"]), children, children).map(
                lambda t: ast.BinOp(t[0], t[1], t[2], pos)),
            st.tuples(st.sampled_from(["sqrt", "abs"]), children).map(lambda t: ast.Call(t[0], t[1], pos)),
        )

    return st.recursive(leaves, extend, max_leaves=12)


@settings(deadline=None, max_examples=150, suppress_health_check=[HealthCheck.too_slow])
@given(expressions())
def test_printed_expressions_parse_back_to_the_same_tree(expr):
    text = expr_text(expr)
    parsed = parse_ast(f"machine m {{\n    param P = {text}\n}}\n").statements[0].expr
    assert plain(parsed) == plain(expr), text


LAYOUT_TOKEN = re.compile(r"#[^\n]*|\"[^\"\n]*\"|\d+(?:\.\d+)?(?:[eE][+-]?\d+)?|\w+|\.\.|\+=|\*\*|\n|[ \t]+|.")


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(SOURCES)), st.data())
def test_the_layout_does_not_depend_on_inline_spacing(name, data):
    """Any spacing between tokens gives the same canonical text."""
    tokens = LAYOUT_TOKEN.findall(SOURCES[name])
    spaced = []
    for token in tokens:
        if token.strip(" \t") == "":
            token = data.draw(st.sampled_from([" ", "  ", "\t", " \t "]))
        elif token != "\n" and data.draw(st.booleans()):
            token = data.draw(st.sampled_from([" ", "\t", "   "])) + token
        spaced.append(token)
    assert format_machine("".join(spaced)) == format_machine(SOURCES[name])


# ---- the command ------------------------------------------------------------------------------------------
def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def test_fmt_prints_the_canonical_layout(tmp_path):
    path = tmp_path / "messy.machine"
    path.write_text(MESSY, encoding="utf-8")
    rc, out, err = run(["fmt", str(path)])
    assert (rc, out, err) == (0, MESSY_CANONICAL, "")
    assert path.read_text(encoding="utf-8") == MESSY  # printing writes nothing


def test_fmt_check(tmp_path):
    messy, tidy, crlf = tmp_path / "messy.machine", tmp_path / "tidy.machine", tmp_path / "crlf.machine"
    messy.write_text(MESSY, encoding="utf-8")
    tidy.write_text(MESSY_CANONICAL, encoding="utf-8")
    crlf.write_bytes(MESSY_CANONICAL.replace("\n", "\r\n").encode("utf-8"))
    assert run(["fmt", "--check", str(tidy)])[0] == 0
    rc, out, err = run(["fmt", "--check", str(tidy), str(messy), str(crlf)])
    assert rc == 1 and out == ""
    assert f"{messy}: not in canonical layout" in err and f"{crlf}: not in canonical layout" in err
    assert str(tidy) not in err
    assert messy.read_text(encoding="utf-8") == MESSY  # --check writes nothing


def test_fmt_in_place_rewrites_only_what_changes(tmp_path):
    messy, tidy = tmp_path / "messy.machine", tmp_path / "tidy.machine"
    messy.write_text(MESSY, encoding="utf-8")
    messy.chmod(0o640)
    tidy.write_text(MESSY_CANONICAL, encoding="utf-8")
    before = tidy.stat().st_mtime_ns
    rc, _, err = run(["fmt", "--in-place", str(messy), str(tidy)])
    assert rc == 0 and messy.read_text(encoding="utf-8") == MESSY_CANONICAL
    assert messy.stat().st_mode & 0o777 == 0o640  # the rewritten file keeps its permissions
    assert f"reformatted {messy}" in err and str(tidy) not in err
    assert tidy.stat().st_mtime_ns == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_fmt_output_file(tmp_path):
    src, out = tmp_path / "messy.machine", tmp_path / "out.machine"
    src.write_text(MESSY, encoding="utf-8")
    assert run(["fmt", str(src), "-o", str(out)])[0] == 0
    assert out.read_text(encoding="utf-8") == MESSY_CANONICAL


def test_fmt_refuses_a_broken_file_with_its_location(tmp_path):
    path = tmp_path / "bad.machine"
    path.write_text("machine m {\n    base bed\n    linear X: t on bed along\n}\n", encoding="utf-8")
    rc, out, err = run(["fmt", "--in-place", str(path)])
    assert rc == 2 and out == "" and err.startswith(f"{path}:3:")
    assert "Traceback" not in err


def test_fmt_o_with_several_files_is_a_usage_error(tmp_path):
    a = tmp_path / "a.machine"
    a.write_text(MESSY, encoding="utf-8")
    rc, _, err = run(["fmt", str(a), str(a), "-o", str(tmp_path / "o.machine")])
    assert rc == 2 and "exactly one input file" in err


@settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(TEXTS)).flatmap(lambda name: mutated(name)))
def test_any_syntactically_valid_mutation_formats_safely(text):
    """Random line/token mutations of the shipped machines: whatever still parses is formatted without loss,
    to a fixed point, with the same tree (format_machine checks tree and comments itself)."""
    try:
        parse_ast(text)
    except MachineFileError:
        return
    once = format_machine(text)
    assert format_machine(once) == once
    assert comment_texts(once) == comment_texts(text)
