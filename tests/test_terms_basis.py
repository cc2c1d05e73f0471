"""The ``basis`` term model: a linear combination of expressions of several axes (``basis(cos(A2), cos(A2 + A3))``).

Data from tests/reference.py (plain numpy): the KR5 geometry with a joint-2 error c1 (cos A2 − 1) + c2 (cos(A2 + A3)
− 1) written out there as a function of every joint's position. The model is fitted, then generated as C (compiled
with gcc) and as Python, and both are compared with the reference at poses the fit never saw.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require_tool
from test_gen_common import STRICT, CModel, compile_shared, python_module, render, write

from machinedsl.errors import MachineFileError
from machinedsl.identify.fit import fit
from machinedsl.language import parse_machine
from machinedsl.language.format import format_machine
from machinedsl.measure import parse_measurements
from machinedsl.terms import available_models
from tests import reference as ref

JOINTS = ("A1", "A2", "A3", "A4", "A5", "A6")
GEOMETRY = """machine kr5b "KR5 with a joint-2 error of A2 and A3" {
    units length mm, angle deg, error um, tilt urad
    base base
    workpiece world on base
    rotary A1: link1 on base  about +z  at (0, 0, 225)            turn x 180  range -170 .. 170
    rotary A2: link2 on link1 about +z  at (180, 120, -175)       turn x 90   range -190 .. 45
    rotary A3: link3 on link2 about +z  at (600, 0, -15)          turn z -90  range -120 .. 156
    rotary A4: link4 on link3 about +z  at (120, 413.5, 135)      turn x 90   range -185 .. 185
    rotary A5: link5 on link4 about +z  at (0, 0, -206.5)         turn x -90  range -120 .. 120
    rotary A6: link6 on link5 about +z  at (0, 108.8, 0)          turn x 90   range -350 .. 350
    tool flange on link6 at (0, 0, -6.2) turn y 180
    errors A2 {
        EC0A2 = const
        ECA2 = basis(cos(A2), cos(A2 + A3))%VALUES%
    }
}
"""
TRUE = (120.0, -80.0)  # c1, c2, µrad
NOISE = 5.0  # µm


def _text(values: tuple[float, float] | None = None) -> str:
    return GEOMETRY.replace("%VALUES%", "" if values is None else f" [{values[0]!r}, {values[1]!r}]")


def _errors(c1: float, c2: float, zero: float = 0.0) -> ref.Errors:
    """The joint-2 error of the reference: a rotation about A2's own axis (z of its stationary frame), µrad."""
    def joint2(q):
        a2, a3 = np.radians(q["A2"]), np.radians(q["A3"])
        return ref.Small(ec=c1 * (np.cos(a2) - 1) + c2 * (np.cos(a2 + a3) - 1))

    return ref.Errors(location={"A2": ref.Small(ec=zero)}, coupled={"A2": joint2})


def _poses(n: int, seed: int) -> list[dict[str, float]]:
    rng = np.random.default_rng(seed)
    ranges = ref.kr5().ranges
    return [{j: float(rng.uniform(*ranges[j])) for j in JOINTS} for _ in range(n)]


def _csv(poses, e: np.ndarray) -> str:
    lines = [",".join(JOINTS + ("ex", "ey", "ez"))]
    lines += [",".join(repr(float(v)) for v in [q[j] for j in JOINTS] + list(row[:3])) for q, row in zip(poses, e)]
    return "\n".join(lines) + "\n"


def test_basis_declares_what_it_is():
    model = available_models()["basis"]
    assert model.axis_expressions
    m = parse_machine(_text(), "kr5b.machine")
    use = m.term("ECA2").models[0]
    assert use.basis.linear and use.basis.param_names == ("c1", "c2")
    assert use.basis.functions == {"cos"}
    # zero with every axis at 0, a function of A2 and A3 only
    assert use.basis.expression.xreplace({s: 0 for s in use.basis.expression.free_symbols
                                          if s.name in JOINTS}) == 0
    assert {s.name for s in use.basis.expression.free_symbols} == {"p0", "p1", "A2", "A3"}
    assert use.basis.axes == {"A2", "A3"} and not m.term("EC0A2").models[0].basis.axes
    # printed back as written, and read again to the same machine
    text = format_machine(_text(), "kr5b.machine")
    assert "= basis(cos(A2), cos(A2 + A3))" in text
    assert parse_machine(text, "again.machine") == m


def test_basis_states_the_unit_of_each_coefficient():
    """The term's unit per the function's: a sensor counted by its deviation in K, a variable inside cos a number,
    functions whose terms' units differ left in the term's unit."""
    m = parse_machine("""machine bu {
        units length mm, angle deg, error um, tilt urad
        sensor T_bed "bed" unit degC
        sensor T_k unit K
        base b
        linear X: x on b along +x range -400 .. 400
        linear Y: y on x along +y range -400 .. 400
        rotary A2: a on y about +x range -90 .. 90
        tool t on a at (0, 0, -100)
        workpiece w on b
        errors {
            EXX += basis(X * (T_bed - 20), X * Y / 1000, cos(A2), T_k - 293.15, X + T_bed, A2^2)
            EAA2 += basis(cos(A2), Y * (T_bed - 20))
        }
    }""", "bu.machine")
    assert [p.unit for p in m.parameters] == ["um/mm/K", "um/mm^2", "um", "um/K", "um", "um/deg^2",
                                              "urad", "urad/mm/K"]
    kr5 = parse_machine(_text(), "kr5b.machine")
    assert [p.unit for p in kr5.parameters if p.term == "ECA2"] == ["urad"] * 2


@pytest.mark.parametrize(("statement", "message"), [
    ("ECA2 = basis(3)", "function 1 depends on no axis"),
    ("ECA2 = basis(cos(A2), A9)", "unknown name 'A9'"),
    ("ECA2 = basis(exp(A2))", "unknown function 'exp'"),
    ("ECA2 = basis", "at least one function"),
    ("ECA2 = basis(cos(A2)) [1, 2]", "basis has 1 parameter (c1), got 2 values"),
])
def test_basis_refuses_with_a_located_message(statement, message):
    text = GEOMETRY.replace("ECA2 = basis(cos(A2), cos(A2 + A3))%VALUES%", statement)
    with pytest.raises(MachineFileError) as err:
        parse_machine(text, "bad.machine")
    assert message in str(err.value) and "bad.machine:14:" in str(err.value), str(err.value)


def test_basis_fitted_and_generated_in_c_and_python_match_the_reference(tmp_path):
    require_tool("gcc")
    rng = np.random.default_rng(4)
    training, held_out = _poses(300, 1), _poses(200, 2)
    truth = _errors(*TRUE, zero=30.0)
    e = ref.errors_at(ref.kr5(), training, truth) + rng.normal(0.0, NOISE, (300, 6))
    m = parse_machine(_text(), "kr5b.machine")
    result = fit(m, parse_measurements(_csv(training, e), m, "train.csv"))
    fitted = {(p["term"], p["name"]): p for p in result.to_json()["parameters"]}
    for name, true in zip(("c1", "c2"), TRUE):
        p = fitted[("ECA2", name)]
        assert abs(p["value"] - true) < 4 * p["std"], (name, p)
    assert result.rms_after <= 1.25 * NOISE

    # the fitted values, written into the file, generated as C and as Python
    values = result.values()
    c1, c2, zero = values["ECA2_c1"], values["ECA2_c2"], values["EC0A2_v"]
    fitted_machine = parse_machine(_text((c1, c2)).replace("EC0A2 = const", f"EC0A2 = {zero!r}"), "fitted.machine")
    folder = write(render(fitted_machine, "c"), tmp_path / "c")
    c = CModel(compile_shared(folder / "kr5b_error.c", STRICT, tmp_path / "libkr5b.so"), fitted_machine)
    py = python_module(fitted_machine)
    inputs = {j: np.array([q[j] for q in held_out]) for j in JOINTS}
    expected = ref.errors_at(ref.kr5(), held_out, _errors(c1, c2, zero))
    e_c, e_py = c.error(inputs), py.error(**inputs)
    print(f"|C - reference| = {np.abs(e_c - expected).max():.2e}, |python - reference| = "
          f"{np.abs(e_py - expected).max():.2e} (errors up to {np.abs(expected).max():.0f} um/urad)")
    assert np.abs(expected[:, :3]).max() > 100
    assert np.abs(e_c - expected).max() < 1e-3
    assert np.abs(e_py - expected).max() < 1e-3


def test_a_per_axis_table_never_holds_a_term_of_several_axes():
    """A basis of X and Y cannot be tabulated along X with Y at 0 (the ISG per-axis tables): it is left out."""
    from machinedsl.language import load_machine
    from machinedsl.targets.tables_isg import tabulated_terms
    from tests.conftest import MACHINES

    text = (MACHINES / "vmc3.machine").read_text()
    text = text[:text.rindex("}")] + "    errors X { EZX += basis(X * Y / 1000) }\n}\n"
    m = parse_machine(text, "vmc3b.machine")
    per_axis, _, skipped = tabulated_terms(m)
    assert "EZX" in {t.name for t in skipped} and "EZX" not in {t.name for t in per_axis["X"]}
    # without it, EZX is tabulated along X as before
    per_axis, _, skipped = tabulated_terms(load_machine(MACHINES / "vmc3.machine"))
    assert "EZX" in {t.name for t in per_axis["X"]}
