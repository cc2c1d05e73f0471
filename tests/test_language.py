"""The language: every DESIGN.md §3 example parses unchanged and means what it says."""

from __future__ import annotations

from pathlib import Path

import pytest
import sympy as sp
from conftest import MACHINES, SHIPPED

from machinedsl import load_machine, parse_machine
from machinedsl.cli import main

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def example():
    return load_machine(DATA / "design_example.machine")


def test_design_example_is_verbatim_from_design_md():
    design = Path(__file__).resolve().parents[2] / "shared" / "DESIGN.md"
    if design.exists():  # the spec sits beside the repository in this workplace
        assert (DATA / "design_example.machine").read_text() in design.read_text()


def test_design_example_means_what_it_says(example):
    m = example
    assert (m.name, m.title) == ("vmc3", "Three-axis vertical machining centre")
    assert (m.units.length, m.units.angle, m.units.error, m.units.tilt) == ("mm", "deg", "um", "urad")
    assert [(p.name, p.value) for p in m.params] == [("L", 120.0)]
    assert m.axis_names == ("Y", "X", "Z")
    y, x, z = (m.axis(a) for a in "YXZ")
    assert (y.body, y.parent, y.kind, y.direction, y.range) == ("saddle", "bed", "linear", (0, -1, 0), (-250, 250))
    assert (x.body, x.parent, x.direction, x.range) == ("table", "saddle", (-1, 0, 0), (-400, 400))
    assert (z.parent, z.direction, z.at, z.range) == ("bed", (0, 0, 1), (0, 0, 450), (-350, 0))
    assert m.joint("part").parent == "table" and m.joint("part").at == (0, 0, 80)
    assert m.joint("tip").at == (0, 0, -sp.Symbol("L", real=True))
    assert (m.base, m.tool, m.workpiece) == ("bed", "tip", "part")
    assert m.side("table") == "workpiece" and m.side("head") == "tool"
    exx = m.term("EXX")
    assert [u.model for u in exx.models] == ["legendre", "backlash"]  # `EXX += backlash` adds to the term
    assert m.term("EB0Z").models[0].values == (12.5,) and m.term("EB0Z").is_location
    assert m.term("EZZ").models[0].values == (0.004, -1e-5)
    assert m.term("EC0X").models[0].values is None  # fitted
    assert m.inputs == ("Y", "X", "Z", "dir_X", "L")


def test_every_shipped_machine_passes_check(capsys):
    assert set(SHIPPED) >= {"vmc3", "b2k3032_grinder", "kr5", "ca_head5", "trt_gear5"}
    for name in SHIPPED:
        assert main(["check", str(MACHINES / f"{name}.machine")]) == 0, name
        out = capsys.readouterr().out
        assert "OK: no problems found." in out
        assert load_machine(MACHINES / f"{name}.machine").name == name


def test_every_shipped_machine_says_where_its_numbers_come_from():
    for name in SHIPPED:
        text = (MACHINES / f"{name}.machine").read_text()
        header = text[: text.index("\nmachine ")]
        assert header.count("#") >= 3, f"{name}: needs a comment header naming its sources"


def _with(statement: str) -> str:
    text = (DATA / "design_example.machine").read_text()
    head, _, _ = text.rpartition("}")
    return head + statement + "\n}\n"


@pytest.mark.parametrize("snippet", [
    "errors { EXX += backlash }",
    "errors { EYY += fourier(2, period=5); EXY = poly(2) }",
    "errors Y { EZY = legendre(2) [0.5, -0.25] }",
    "errors { EAX += poly(2, of=Y) }",
])
def test_one_line_blocks_paste_before_the_closing_brace(snippet):
    m = parse_machine(_with(snippet))
    assert m.name == "vmc3"


def test_range_reads_with_or_without_spaces():
    for text in ("-250..250", "-250 .. 250", "-250 ..250", "- 250 .. 250"):
        src = _with("").replace("range -250 .. 250", f"range {text}")
        assert parse_machine(src).axis("Y").range == (-250.0, 250.0)


def test_statement_order_is_free():
    text = """machine m {
        tool t on head at (0, 0, -L)
        errors X { EXX = poly(1) }
        linear X: table on bed along -x range -10 .. 10
        workpiece w on table
        linear Z: head on bed along +z
        param L = 10
        base bed
    }"""
    m = parse_machine(text)
    assert m.axis_names == ("X", "Z") and m.tool == "t"


def test_params_stay_symbols_and_arithmetic_works():
    m = parse_machine("""machine m {
        param H = 2 * 100 + 50
        param L = H / 2 - 5
        base bed
        linear X: s on bed along (1, 1, 0) range -L .. L
        workpiece w on bed at (0, 0, 10.5)
        tool t on s at (0, 0, -L) turn x 90, z -90
    }""")
    assert m.param_values == {"H": 250.0, "L": 120.0}
    x = m.axis("X")
    assert x.range == (-120.0, 120.0)
    assert x.direction == (sp.sqrt(2) / 2, sp.sqrt(2) / 2, 0)
    assert m.joint("w").at == (0, 0, sp.Rational(21, 2))
    assert m.joint("t").turn == (("x", 90), ("z", -90))


def test_every_listed_model_parses_with_known_values():
    m = parse_machine(_with("""errors {
        EXY = const [1.5]
        EZY = poly(2) [1, 2]
        EAY = legendre(2) [1, 2]
        ECY = fourier(1, period=5) [1, 2]
        EAX += sines(1) [1, 0.1, 0.2]
        EZX += spline(step=200) [1, 2, 3, 4]
        EYY += backlash [3]
        EBY += drift [0.1]
        EXZ = drift(tau=600) [2]
        EYZ = thermal(tau=900) [0.01]
    }"""))
    counts = {t.name: sum(u.basis.n_params for u in t.models) for t in m.terms}
    assert counts["EZX"] == 2 + 4  # poly(2) + spline knots -400, -200, 200, 400 (0 is held)
    assert m.uses_time and "dir_Y" in m.inputs and m.inputs[-2:] == ("t", "L")


def test_location_errors_that_only_shift_a_placement_are_recognised():
    kr5 = load_machine(MACHINES / "kr5.machine")
    assert kr5.is_placement_offset("EZ0A2")  # along the joint's own axis
    assert not kr5.is_placement_offset("EX0A2") and not kr5.is_placement_offset("EB0A2")
    vmc = load_machine(MACHINES / "vmc3.machine")
    assert vmc.is_placement_offset("EX0X") and vmc.is_placement_offset("EY0Z")  # translations of linear axes
    assert not vmc.is_placement_offset("EC0X") and not vmc.is_placement_offset("EXX")
