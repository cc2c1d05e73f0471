"""Sensors in the language (docs/thermal.md): ``sensor NAME "label" unit degC|K [range A .. B]``, models of a sensor
with ``of=``, ``basis`` of axes and sensors; every refusal located; the derived error against a hand formula on
plain numpy transforms (tests/reference.py)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from machinedsl import api
from machinedsl.errors import MachineDSLError, MachineFileError
from machinedsl.kinematics.context import Context
from machinedsl.language import parse_machine
from machinedsl.language.edit import with_values
from machinedsl.language.format import canonical_text, format_machine
from machinedsl.language.provenance import source_hash
from tests import reference as ref

HEAD = """machine vmc3t "vmc3 with temperatures" {
    units length mm, angle deg, error um, tilt urad
    param L = 120
    sensor T_spindle "spindle housing" unit degC range 15 .. 60
    sensor T_bed "bed" unit degC
    base bed
    linear Y: saddle on bed    along -y  range -250 .. 250
    linear X: table  on saddle along -x  range -400 .. 400
    linear Z: head   on bed    along +z  at (0, 0, 450) range -350 .. 0
    workpiece part on table at (0, 0, 80)
    tool tip on head at (0, 0, -L)
"""
THERMAL = HEAD + """    errors {
        EZZ += poly(1) of=T_spindle
        EXX += basis(X * (T_bed - 20))
    }
}
"""


def machine(text: str = THERMAL):
    return parse_machine(text, "t.machine")


def refusals(text: str) -> list[str]:
    with pytest.raises(MachineFileError) as info:
        parse_machine(text, "t.machine")
    return [d.headline() for d in info.value.diagnostics]


def test_sensors_are_declared_inputs_that_terms_use():
    m = machine()
    assert m.sensor_names == ("T_spindle", "T_bed")
    spindle = m.sensor("T_spindle")
    assert (spindle.label, spindle.unit, spindle.range, spindle.reference) == ("spindle housing", "degC",
                                                                                (15.0, 60.0), 20.0)
    assert m.sensor("T_bed").range is None
    assert m.used_sensors == ("T_spindle", "T_bed")
    assert m.inputs == ("Y", "X", "Z", "T_spindle", "T_bed", "L")
    assert m.term("EZZ").models[0].variable == "T_spindle"
    # the coefficients are per kelvin of the deviation from 20 degC
    units = {p.symbol: p.unit for p in m.parameters}
    assert units["EZZ_c1"] == "um/K"


def test_sensor_symbols_reach_the_derived_error_as_free_symbols():
    m = machine()
    error = Context(m).derivation().error_in_parameters()
    names = {s.name for e in error for s in e.free_symbols}
    assert {"T_spindle", "T_bed", "EZZ_c1", "EXX_c1"} <= names
    # the term values: exact deviations from the reference 20 degC
    values = Context(m).term_values
    t_s, t_b, x = sp.Symbol("T_spindle", real=True), sp.Symbol("T_bed", real=True), sp.Symbol("X", real=True)
    assert sp.simplify(values["EZZ"] - sp.Symbol("EZZ_c1", real=True) * (t_s - 20)) == 0
    assert sp.simplify(values["EXX"] - sp.Symbol("EXX_c1", real=True) * x * (t_b - 20)) == 0


def test_kelvin_sensor_is_a_deviation_from_293_15_K():
    text = THERMAL.replace('sensor T_bed "bed" unit degC', 'sensor T_bed "bed" unit K').replace("T_bed - 20",
                                                                                             "T_bed - 293.15")
    m = machine(text)
    assert m.sensor("T_bed").reference == 293.15
    value = Context(m).term_values["EXX"]
    t_b, x = sp.Symbol("T_bed", real=True), sp.Symbol("X", real=True)
    assert sp.simplify(value - sp.Symbol("EXX_c1", real=True) * x * (t_b - sp.Rational(29315, 100))) == 0
    # basis vanishes with every sensor at its reference: basis(T_bed) is T_bed - 293.15 K
    m2 = machine(text.replace("basis(X * (T_bed - 293.15))", "basis(T_bed)"))
    assert sp.simplify(Context(m2).term_values["EXX"]
                       - sp.Symbol("EXX_c1", real=True) * (t_b - sp.Rational(29315, 100))) == 0


def test_derived_error_matches_numpy_transforms_and_a_hand_thermal_formula():
    """Z grows 1.2 um/K with the spindle housing, X's scale follows the bed at 11.5 ppm/K: the package's first-order
    and exact errors against plain 4x4 transforms with the thermal formula written out here."""
    known = THERMAL.replace("poly(1) of=T_spindle", "poly(1) of=T_spindle [1.2]").replace(
        "basis(X * (T_bed - 20))", "basis(X * (T_bed - 20)) [0.0115]")
    m = machine(known)
    rng = np.random.default_rng(7)
    n = 40
    rows = {"X": rng.uniform(-400, 400, n), "Y": rng.uniform(-250, 250, n), "Z": rng.uniform(-350, 0, n),
            "T_spindle": rng.uniform(15, 45, n), "T_bed": rng.uniform(17, 26, n)}
    ctx = Context(m)
    first = ctx.first_order().error(rows)
    exact = ctx.exact.error(rows)
    geometry = ref.vmc3()
    expected = []
    for k in range(n):
        spindle, bed = rows["T_spindle"][k], rows["T_bed"][k]
        motion = {"Z": lambda q, d, t, s=spindle: ref.Small(ez=1.2 * (s - 20.0)),  # um
                  "X": lambda q, d, t, b=bed: ref.Small(ex=11.5e-6 * q * 1e3 * (b - 20.0))}  # 11.5 ppm/K of q mm
        expected.append(ref.error(geometry, {a: rows[a][k] for a in "XYZ"}, ref.Errors(motion=motion)))
    expected = np.array(expected)
    assert np.max(np.abs(expected[:, 0])) > 20 and np.max(np.abs(expected[:, 2])) > 20  # both effects seen (um)
    assert np.allclose(exact, expected, atol=1e-6)
    assert np.allclose(first[:, :3], expected[:, :3], atol=1e-3)


def test_a_missing_sensor_value_is_refused_naming_the_sensor():
    m = machine()
    with pytest.raises(MachineDSLError, match=r"missing sensor values: T_bed \(degC\)"):
        Context(m).first_order().error({"X": 1.0, "Y": 0.0, "Z": 0.0, "T_spindle": 25.0})
    # a declared sensor that no term uses is not required
    m2 = machine(HEAD + "    errors {\n        EZZ += poly(1) of=T_spindle\n    }\n}\n")
    assert m2.used_sensors == ("T_spindle",)
    out = Context(m2).first_order().error({"X": 1.0, "Y": 0.0, "Z": 0.0, "T_spindle": 25.0})
    assert np.isfinite(out).all()


def test_fmt_round_trip_keeps_sensors_and_of_after_the_arguments():
    messy = THERMAL.replace('sensor T_spindle "spindle housing" unit degC range 15 .. 60',
                            'sensor   T_spindle  "spindle housing"   unit degC   range 15..60   # housing')
    out = format_machine(messy)
    assert '    sensor T_spindle "spindle housing" unit degC range 15 .. 60  # housing\n' in out
    assert "EZZ += poly(1) of=T_spindle\n" in out
    assert format_machine(out) == out
    assert machine(out) == machine(THERMAL)
    # the canonical text (what an edited machine's provenance hashes) states the sensors
    text = canonical_text(machine().syntax)
    assert 'sensor T_bed "bed" unit degC' in text
    other = machine(THERMAL.replace("range 15 .. 60", "range 15 .. 61"))
    assert source_hash(with_values(other, {})) != source_hash(with_values(machine(), {}))


def test_values_written_after_of_and_kept_by_edits():
    m = machine()
    fitted = with_values(m, {"EZZ_c1": 1.25, "EXX_c1": 0.0115})
    text = canonical_text(fitted.syntax)
    assert "EZZ += poly(1) of=T_spindle [1.25]" in text
    assert fitted.sensors == m.sensors
    again = machine(text)
    assert again.term("EZZ").models[0].values == (1.25,)
    assert again.term("EZZ").models[0].variable == "T_spindle"


def test_of_inside_the_parentheses_is_the_same_model():
    a = machine()
    b = machine(THERMAL.replace("poly(1) of=T_spindle", "poly(1, of=T_spindle)"))
    ua, ub = a.term("EZZ").models[0], b.term("EZZ").models[0]
    assert (ua.basis, ua.variable, a.parameters) == (ub.basis, ub.variable, b.parameters)


def test_unused_sensor_is_a_located_note_at_check():
    m = machine(HEAD + "    errors {\n        EZZ += poly(1) of=T_spindle\n    }\n}\n")
    lines = api.check(m).lines("t.machine")
    notes = [ln for ln in lines if ln.startswith("note:")]
    assert len(notes) == 1
    assert notes[0].startswith("note: t.machine:5:12: sensor T_bed is used by no term")
    assert any("T_spindle" in ln and "EZZ" in ln for ln in lines)
    assert not [ln for ln in api.check(machine()).lines() if ln.startswith("note:")]


def _with(sensor_lines: str = "", terms: str = "", params: str = "") -> str:
    body = HEAD.replace('    sensor T_spindle "spindle housing" unit degC range 15 .. 60\n    sensor T_bed "bed" unit degC\n',
                        sensor_lines).replace("    param L = 120\n", "    param L = 120\n" + params)
    return body + "    errors {\n" + terms + "    }\n}\n"


@pytest.mark.parametrize("sensors, terms, params, expected", [
    ('    sensor T1 unit degC\n    sensor T1 unit K\n', "", "",
     "t.machine:5:12: sensor 'T1' is declared twice (first at line 4)"),
    ('    sensor T1 unit C\n', "", "", "t.machine:4:20: unknown sensor unit 'C' — a sensor is a temperature: unit degC or K"),
    ('    sensor T1 unit degF\n', "", "", "t.machine:4:20: unknown sensor unit 'degF'"),
    ('    sensor X unit degC\n', "", "", "t.machine:4:12: 'X' cannot be a sensor name: it is an axis of this machine"),
    ('    sensor L unit degC\n', "", "", "t.machine:4:12: 'L' cannot be a sensor name: it is a param of this machine"),
    ('    sensor ex unit degC\n', "", "", "t.machine:4:12: 'ex' cannot be a sensor name: 'ex' is the measured-deviation"),
    ('    sensor t unit degC\n', "", "", "t.machine:4:12: 't' cannot be a sensor name: it is a reserved input"),
    ('    sensor dir_X unit degC\n', "", "", "t.machine:4:12: 'dir_X' cannot be a sensor name: it is a reserved input"),
    ('    sensor _T unit degC\n', "", "", "t.machine:4:12: '_T' cannot be a sensor name: names that start with _"),
    ('    sensor EZZ unit degC\n', "        EZZ += poly(1) of=EZZ\n", "",
     "t.machine:4:12: 'EZZ' cannot be a sensor name: it is an error term of this machine"),
    ('    sensor EZZ_c1 unit degC\n', "        EZZ += poly(1) of=EZZ_c1\n", "",
     "t.machine:4:12: 'EZZ_c1' cannot be a sensor name: it is parameter c1 of error term EZZ"),
    ('    sensor T1 unit degC range 40 .. 20\n', "", "",
     "t.machine:4:25: range low (40) is not below high (20) — write `range 20 .. 40`"),
    ('    sensor T1 unit degC range 20 .. 20\n', "", "", "t.machine:4:25: range low (20) is not below high (20)"),
    ('    sensor T1 unit degC range 20 .. 30 range 20 .. 40\n', "", "", "t.machine:4:40: `range` given twice"),
    ('    sensor T1 unit degC at (0, 0, 1)\n', "", "", "t.machine:4:25: a sensor has no place: `at` does not apply"),
    ('    sensor T1 unit degC\n', "        EZZ += poly(1) of=T2\n", "",
     "t.machine:12:27: of= must name an axis or a sensor, got 'T2' — known: T1, X, Y, Z"),
    ('    sensor T_spindle unit degC\n', "        EZZ += poly(1) of=T_spindel\n", "",
     "t.machine:12:27: of= must name an axis or a sensor, got 'T_spindel' — did you mean 'T_spindle'?"),
    ('    sensor T1 unit degC\n', "        EZZ += poly(1, of=T1) of=T1\n", "", "t.machine:12:34: of= given twice"),
    ('    sensor T1 unit degC\n', "        EZZ += backlash of=T1\n", "",
     "t.machine:12:16: backlash uses the approach direction of its variable, and sensor T1 has none"),
    ('    sensor T1 unit degC\n', "        EZZ += legendre(2) of=T1\n", "",
     "t.machine:12:16: legendre is defined over the range of its variable, and sensor T1 has none — give the "
     "sensor a range"),
    ('    sensor T1 unit degC\n', "        EZZ += basis(X * (T3 - 20))\n", "", "t.machine:12:27: unknown name 'T3'"),
    ('    sensor T1 unit degC range 15 .. 45\n', "        EZZ += poly(1) of=T1 [1e12]\n", "",
     "t.machine:12:16: EZZ = poly(1) of=T1 [1e12] reaches"),
])
def test_every_refusal_is_located(sensors, terms, params, expected):
    found = refusals(_with(sensors, terms, params))
    assert any(line.startswith(expected) for line in found), found


def test_a_sensor_without_unit_is_a_located_syntax_error():
    found = refusals(_with('    sensor T1 "housing"\n'))
    assert found[0].startswith("t.machine:4:24:"), found
    assert "unit" in found[0]
