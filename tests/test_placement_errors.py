"""Location errors of fixed placements (EX0tip, EC0robot, EY0part): parsed, derived first order through the adjoint,
and exact, checked against the independent reference (tests/reference.py); refusals; and check's notes on
translations along an axis (a machine tool's table vs a mid-chain robot joint)."""

from __future__ import annotations

import numpy as np
import pytest
import reference as ref

from machinedsl.cli import main
from machinedsl.errors import MachineFileError
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.kinematics.exact import ExactModel
from machinedsl.language import parse_machine

ARM = """machine arm "two rotary joints and a prismatic one, the tool point off the last axis" {{
    base world
    workpiece tracker on world
    fixed robot on world at (100, 0, 50) turn z 30
    rotary A1: l1 on robot about +z at (0, 0, 300)
    rotary A2: l2 on l1 about +y at (0, 0, 200) turn x 20
    linear T: l3 on l2 along +z at (0, 0, 100)
    tool tip on l3 at (68, 0, 50) turn y 10
    {errors}
}}
"""


def arm_reference() -> ref.Machine:
    return ref.Machine(
        tool=(ref.fixed(at=(100, 0, 50), turns=[("z", 30)], name="robot"),
              ref.rotary("A1", (0, 0, 1), at=(0, 0, 300)),
              ref.rotary("A2", (0, 1, 0), at=(0, 0, 200), turns=[("x", 20)]),
              ref.linear("T", (0, 0, 1), at=(0, 0, 100)),
              ref.fixed(at=(68, 0, 50), turns=[("y", 10)], name="tip")),
        workpiece=(),
        ranges={"A1": (-170, 170), "A2": (-120, 120), "T": (0, 300)},
    )


VMC = """machine vmc "the part's placement on the table" {{
    base bed
    linear Y: saddle on bed along -y
    linear X: table on saddle along -x
    rotary C: rt on table about +z at (0, 0, 40)
    linear Z: head on bed along +z at (0, 0, 450)
    workpiece part on rt at (30, -20, 80) turn x 5
    tool tip on head at (0, 0, -120)
    {errors}
}}
"""


def vmc_reference() -> ref.Machine:
    return ref.Machine(
        tool=(ref.linear("Z", (0, 0, 1), at=(0, 0, 450)), ref.fixed(at=(0, 0, -120), name="tip")),
        workpiece=(ref.linear("Y", (0, -1, 0)), ref.linear("X", (-1, 0, 0)),
                   ref.rotary("C", (0, 0, 1), at=(0, 0, 40)),
                   ref.fixed(at=(30, -20, 80), turns=[("x", 5)], name="part")),
        ranges={"X": (-400, 400), "Y": (-250, 250), "Z": (-350, 0), "C": (-180, 180)},
    )


def _rows(machine: ref.Machine, n: int, seed: int) -> list[dict[str, float]]:
    rng = np.random.default_rng(seed)
    return [{a: float(rng.uniform(*machine.ranges[a])) for a in machine.axes} for _ in range(n)]


CASES = [
    (ARM, arm_reference, "tip", ref.Small(ex=40.0)),
    (ARM, arm_reference, "tip", ref.Small(ey=-25.0)),
    (ARM, arm_reference, "tip", ref.Small(ez=30.0)),
    (ARM, arm_reference, "tip", ref.Small(ea=200.0)),
    (ARM, arm_reference, "tip", ref.Small(eb=-150.0)),
    (ARM, arm_reference, "robot", ref.Small(ey=50.0)),     # the robot's base placement (registration)
    (ARM, arm_reference, "robot", ref.Small(ec=300.0)),
    (ARM, arm_reference, "robot", ref.Small(ea=-120.0)),
    (VMC, vmc_reference, "part", ref.Small(ex=20.0)),      # the workpiece side: the inverse, functional sign
    (VMC, vmc_reference, "part", ref.Small(eb=80.0)),
    (VMC, vmc_reference, "tip", ref.Small(ez=-35.0)),
]


@pytest.mark.parametrize("text, reference, body, small", CASES)
def test_placement_errors_agree_with_the_reference(text, reference, body, small):
    k = int(np.flatnonzero(small.vector)[0])
    name = f"E{'XYZABC'[k]}0{body}"
    machine = parse_machine(text.format(errors=f"errors {{ {name} = {float(small.vector[k])!r} }}"), "m.machine")
    assert machine.term(name).placement
    rows = _rows(reference(), 25, 3)
    inputs = {a: np.array([r[a] for r in rows]) for a in machine.axis_names}
    expected = ref.errors_at(reference(), rows, ref.Errors(location={body: small}))
    np.testing.assert_allclose(ExactModel(machine).error(inputs), expected, atol=1e-6)
    # first order through the adjoint: agrees to the second-order remainder, |ε| ≤ 3e-4 of the error itself
    np.testing.assert_allclose(FirstOrderModel(machine).error(inputs), expected, atol=1e-3 * np.abs(expected).max())


def test_a_fitted_placement_error_is_a_parameter_of_the_design():
    machine = parse_machine(ARM.format(errors="errors tip { EX0tip = const; EY0tip = const; EZ0tip = const }"),
                            "m.machine")
    assert [p.symbol for p in machine.parameters] == ["EX0tip_v", "EY0tip_v", "EZ0tip_v"]
    rows = _rows(arm_reference(), 5, 4)
    inputs = {a: np.array([r[a] for r in rows]) for a in machine.axis_names}
    design = FirstOrderModel(machine).design_matrix(inputs)
    for j, small in enumerate([ref.Small(ex=1.0), ref.Small(ey=1.0), ref.Small(ez=1.0)]):
        expected = ref.errors_at(arm_reference(), rows, ref.Errors(location={"tip": small}))
        np.testing.assert_allclose(design[..., j], expected, atol=1e-6)


@pytest.mark.parametrize("errors, message", [
    ("errors { EXtip = const }", "'tip' is a fixed placement; it has no motion errors"),
    ("errors { EX0tip = poly(1) }", "EX0tip is the location error of a fixed placement: a constant, not 'poly(1)'"),
    ("errors tip { EX0A1 = const }", "EX0A1 is a term of axis A1, not tip"),
    ("errors hand { EX0hand = const }", "errors block for 'hand', which is not an axis or a placed body"),
])
def test_placement_errors_refused_with_a_location(errors, message):
    with pytest.raises(MachineFileError) as info:
        parse_machine(ARM.format(errors=errors), "m.machine")
    text = info.value.format()
    assert message in text
    assert text.startswith("m.machine:9:")


def test_the_base_has_no_effect_and_check_says_so(tmp_path, capsys):
    path = tmp_path / "m.machine"
    path.write_text(ARM.format(errors="errors { EX0world = const; EX0tip = const }"))
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.strip().startswith("EX0world"))
    assert "placement of world in x" in line and "(no effect: placement on common chain)" in line
    line = next(x for x in out.splitlines() if x.strip().startswith("EX0tip"))
    assert "placement of tip in x" in line and "no effect" not in line


def test_check_notes_tell_a_table_offset_from_a_mid_chain_joint(tmp_path, capsys):
    """A translation along an axis is a constant offset of tool relative to workpiece only when no axis between it
    and the workpiece turns it (a machine tool's table; the first joint of a robot); a mid-chain robot joint's
    (EZ0T here, EZ0A7 of a 7-joint arm) is turned by the joints above it: physical and observable."""
    path = tmp_path / "arm.machine"
    path.write_text(ARM.format(errors="errors { EZ0A1 = const; EZ0T = const; EX0T = const; EX0A1 = const }"))
    assert main(["check", str(path)]) == 0
    lines = {x.split()[0]: x for x in capsys.readouterr().out.splitlines() if x.startswith("  E")}
    assert "a constant offset of tool relative to workpiece" in lines["EZ0A1"]
    for name in ("EZ0T", "EX0T"):
        assert "a physical offset, observable" in lines[name] and "not a physical effect" not in lines[name]
    assert "offset" not in lines["EX0A1"]  # across a rotary axis: a meaningful location error, no note
    path = tmp_path / "vmc.machine"
    path.write_text(VMC.format(errors="errors { EX0X = const; EZ0Z = const; EZ0C = const }"))
    assert main(["check", str(path)]) == 0
    lines = {x.split()[0]: x for x in capsys.readouterr().out.splitlines() if x.startswith("  E")}
    for name in ("EZ0Z", "EZ0C"):  # the head, and along the rotary table's own axis
        assert "a constant offset of tool relative to workpiece" in lines[name]
    # X carries the rotary table C: its x translation turns with the part (it is EX0C's position error)
    assert "a physical offset, observable" in lines["EX0X"]


def test_second_order_with_placement_errors_follows_the_exact_chain():
    """The staged second-order form orders a placement's insertion along the chain: its remainder against the
    reference is third order (much below the first order's)."""
    import sympy as sp

    from machinedsl.kinematics.derive import derive, second_order_error, term_symbol

    errors = "errors { EA0robot = 3000; EC0robot = -2500; EB0tip = 4000; EX0tip = 900; EB0A2 = 2000 }"
    machine = parse_machine(ARM.format(errors=errors), "m.machine")
    d = derive(machine)
    rows = _rows(arm_reference(), 10, 5)
    values = {term_symbol(t.name): sp.Float(t.models[0].values[0]) for t in machine.terms}
    symbols = [sp.Symbol(a, real=True) for a in machine.axis_names]
    stages, staged = second_order_error(d)
    names = {sp.Symbol(k, real=True): v for k, v in stages.items()}
    full = list(staged)
    while any(e.free_symbols & set(names) for e in full):  # the stages refer to earlier stages
        full = [e.xreplace(names) for e in full]
    second = sp.lambdify(symbols, [e.xreplace(values) for e in full])
    first = sp.lambdify(symbols, [e.xreplace(values) for e in d.error])
    expected = ref.errors_at(arm_reference(), rows, ref.Errors(location={
        "robot": ref.Small(ea=3000, ec=-2500), "tip": ref.Small(ex=900, eb=4000), "A2": ref.Small(eb=2000)}))
    got2 = np.array([np.array(second(*[r[a] for a in machine.axis_names]), dtype=float) for r in rows])
    got1 = np.array([np.array(first(*[r[a] for a in machine.axis_names]), dtype=float) for r in rows])
    miss1 = np.abs(got1 - expected).max()
    miss2 = np.abs(got2 - expected).max()
    assert miss1 > 1.0  # rad-level 4e-3 errors over 0.5 m: the first order misses by µm
    assert miss2 < miss1 / 50


def test_generated_python_and_c_carry_placement_errors(tmp_path):
    """gen: the python and C targets of a machine with fitted placement errors agree with each other and with the
    independent reference (to the third order the generated second-order form leaves)."""
    from conftest import require_tool
    from test_gen_common import STRICT, CModel, compile_shared, python_module, render, write

    require_tool("gcc")
    errors = "errors { EX0tip = const; EB0tip = const; EY0robot = const; EC0robot = const; EB0A2 = 40 }"
    machine = parse_machine(ARM.format(errors=errors), "arm.machine")
    values = {"EX0tip_v": 35.0, "EB0tip_v": -45.0, "EY0robot_v": 20.0, "EC0robot_v": 30.0}
    rows = _rows(arm_reference(), 200, 6)
    inputs = {a: np.array([r[a] for r in rows]) for a in machine.axis_names}
    expected = ref.errors_at(arm_reference(), rows, ref.Errors(location={
        "tip": ref.Small(ex=35.0, eb=-45.0), "robot": ref.Small(ey=20.0, ec=30.0), "A2": ref.Small(eb=40.0)}))
    py = python_module(machine, values=values).error(**inputs)
    folder = write(render(machine, "c", values=values), tmp_path / "c")
    c = CModel(compile_shared(folder / "arm_error.c", STRICT, tmp_path / "libarm.so"), machine).error(inputs)
    assert np.abs(c - py).max() < 1e-9
    assert np.abs(py - expected).max() < 1e-4  # µm / µrad
    assert np.abs(expected).max() > 10.0
