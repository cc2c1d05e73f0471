"""Compensation from sensors: the generated C (gcc) and the HAL component (halcompile + halrun) take the temperatures
as inputs and compute what the python target and an independent reference say, at several sensor values and poses.

The reference is tests/reference.py (plain numpy 4x4 transforms, no code shared with the package) with this file's
own thermal formulas: the Z slide grows 1.2 um per K of the spindle housing above 20 degC, and the X scale follows the
bed at 11.5 ppm/K (0.0115 um per mm of X and K), besides a pitch of X, a roll of Z and the X-Y squareness.
"""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest
import reference as ref
import rtapi_user
from conftest import require_tool
from test_gen_common import STRICT, render, write
from test_gen_hal import _halrun, _numbers

from machinedsl.errors import MachineFileError
from machinedsl.language import parse_machine
from machinedsl.targets import available_targets

SPINDLE_UM_PER_K = 1.2  # Z growth with the spindle housing's temperature
BED_PPM_PER_K = 11.5  # X scale with the bed's temperature
PITCH_X = 0.02  # urad per mm of X
ROLL_Z = -0.03  # urad per mm of Z
SQUARENESS = 15.0  # urad, X-Y

TEXT = f"""\
machine thermo3 "Three-axis machining centre with temperature sensors" {{
    units length mm, angle deg, error um, tilt urad
    param L = 120
    sensor T_spindle "spindle housing" unit degC range 15 .. 60
    sensor T_bed "machine bed" unit degC range 15 .. 35
    base bed
    linear Y: saddle on bed    along -y  range -250 .. 250
    linear X: table  on saddle along -x  range -400 .. 400
    linear Z: head   on bed    along +z  at (0, 0, 450) range -350 .. 0
    workpiece part on table at (0, 0, 80)
    tool tip on head at (0, 0, -L)
    errors X {{
        EXX = basis(X * (T_bed - 20)) [{BED_PPM_PER_K / 1000}]
        EBX = poly(1) [{PITCH_X}]
    }}
    errors Z {{
        EZZ = poly(1) of=T_spindle [{SPINDLE_UM_PER_K}]
        EAZ = poly(1) [{ROLL_Z}]
    }}
    errors {{
        EC0X = const [{SQUARENESS}]
    }}
}}
"""
NAME = "thermo3"
AXES = ("Y", "X", "Z")
SENSORS = ("T_spindle", "T_bed")
OUTPUTS = ("ex", "ey", "ez", "ea", "eb", "ec")


def truth(t_spindle: float, t_bed: float) -> ref.Errors:
    """This file's thermal model, written for the reference: error functions of the axis position at the given
    temperatures (degC)."""
    def x_motion(q, direction, t):
        return ref.Small(ex=BED_PPM_PER_K * 1e-6 * q * 1e3 * (t_bed - 20.0), eb=PITCH_X * q)

    def z_motion(q, direction, t):
        return ref.Small(ez=SPINDLE_UM_PER_K * (t_spindle - 20.0), ea=ROLL_Z * q)

    return ref.Errors(location={"X": ref.Small(ec=SQUARENESS)}, motion={"X": x_motion, "Z": z_motion})


def cases(n: int = 24, seed: int = 7) -> list[dict[str, float]]:
    """Poses over the axis ranges, each with its own temperatures over the sensors' ranges (the reference 20 degC
    and the ends among them); values rounded to 1e-4 so that every target reads them exactly as written."""
    rng = np.random.default_rng(seed)
    spindle = np.concatenate([[20.0, 15.0, 60.0], rng.uniform(15.0, 60.0, n - 3)])
    bed = np.concatenate([[20.0, 35.0, 15.0], rng.uniform(15.0, 35.0, n - 3)])
    out = []
    for k in range(n):
        row = {"Y": rng.uniform(-250, 250), "X": rng.uniform(-400, 400), "Z": rng.uniform(-350, 0),
               "T_spindle": spindle[k], "T_bed": bed[k]}
        out.append({key: round(float(v), 4) for key, v in row.items()})
    return out


def reference_error(case: dict[str, float]) -> np.ndarray:
    return ref.error(ref.vmc3(120.0), case, truth(case["T_spindle"], case["T_bed"]))


def reference_reached(case: dict[str, float], command: dict[str, float]) -> np.ndarray:
    """um between where the tool goes at ``command`` (at the case's temperatures) and where the nominal machine puts
    it at the case's pose: what compensation leaves."""
    m = ref.vmc3(120.0)
    actual = ref.pose(m, command, truth(case["T_spindle"], case["T_bed"]))
    nominal = ref.pose(m, case)
    return (actual[:3, 3] - nominal[:3, 3]) / ref.UM


@pytest.fixture(scope="module")
def machine():
    return parse_machine(TEXT, f"{NAME}.machine")


def python_module(m):
    import types
    module = types.ModuleType(f"{m.name}_error")
    exec(compile(render(m, "python")[f"{m.name}_error.py"], f"{m.name}_error.py", "exec"), module.__dict__)
    return module


def python_rows(py, rows: list[dict[str, float]]) -> np.ndarray:
    """Per case: the six error components, then the compensated commands in axis order."""
    out = []
    for case in rows:
        e = py.error(**case)
        c = py.compensate(**case)
        out.append(list(e) + [float(c[a]) for a in AXES])
    return np.array(out)


def test_python_target_takes_the_sensors_and_matches_the_reference(machine):
    assert machine.inputs == ("Y", "X", "Z", "T_spindle", "T_bed", "L")
    py = python_module(machine)
    assert py.SENSORS == (("T_spindle", "degC"), ("T_bed", "degC"))
    rows = cases()
    got = python_rows(py, rows)
    want = np.array([reference_error(c) for c in rows])
    assert np.abs(want[:, 2]).max() > 40 and np.abs(want[:, 0]).max() > 50  # the thermal terms are large here
    error_gap = np.abs(got[:, :6] - want).max()
    left = np.array([np.linalg.norm(reference_reached(c, dict(zip(AXES, got[k, 6:])))) for k, c in enumerate(rows)])
    before = np.array([np.linalg.norm(reference_reached(c, c)) for c in rows])
    print(f"python target vs reference: max |error diff| {error_gap:.2e} um/urad; compensation {before.max():.1f} um "
          f"-> {left.max():.2e} um")
    assert error_gap < 1e-3
    assert before.max() > 50 and left.max() < 0.01
    # the formulas as rates: 1.2 um/K of the spindle housing in z, 11.5 ppm/K of the bed along X
    case = rows[5]
    warmer = {**case, "T_spindle": case["T_spindle"] + 1.0}
    assert py.error(**warmer)[2] - py.error(**case)[2] == pytest.approx(SPINDLE_UM_PER_K, abs=1e-6)
    bed = {**case, "T_bed": case["T_bed"] + 1.0}
    assert abs(py.error(**bed)[0] - py.error(**case)[0]) == pytest.approx(BED_PPM_PER_K * 1e-3 * abs(case["X"]),
                                                                           rel=1e-6)
    # a sensor is required: no silent default
    with pytest.raises(TypeError, match="T_spindle"):
        py.error(Y=0.0, X=0.0, Z=0.0, T_bed=20.0)
    assert py.nominal_position(Y=1.0, X=2.0, Z=-3.0).shape == (3,)  # the nominal machine has no temperature


DRIVER = r"""
#include <stdio.h>
#include "thermo3_error.h"

int main(void)
{
    double y, x, z, spindle, bed;
    while (scanf("%lf %lf %lf %lf %lf", &y, &x, &z, &spindle, &bed) == 5) {
        thermo3_real in[THERMO3_N_INPUTS] = THERMO3_INPUTS_DEFAULT;
        const struct thermo3_sensors sensors = { .T_spindle = spindle, .T_bed = bed };
        thermo3_real out[6], cmd[THERMO3_N_AXES];
        int k;
        in[THERMO3_IN_Y] = y;
        in[THERMO3_IN_X] = x;
        in[THERMO3_IN_Z] = z;
        thermo3_error(in, &sensors, out);
        thermo3_compensate(in, &sensors, cmd);
        for (k = 0; k < 6; k++) printf("%.17g ", out[k]);
        for (k = 0; k < THERMO3_N_AXES; k++) printf("%.17g ", cmd[k]);
        printf("\n");
    }
    return 0;
}
"""

FORGETS_THE_SENSORS = r"""
#include "thermo3_error.h"
void call(const thermo3_real in[], thermo3_real out[6]) { thermo3_error(in, out); }
"""


def test_c_takes_the_sensors_and_matches_python_and_the_reference(machine, tmp_path):
    require_tool("gcc")
    files = render(machine, "c")
    header = files[f"{NAME}_error.h"]
    assert "struct thermo3_sensors {" in header
    assert re.search(r"thermo3_real T_spindle;\s+/\* spindle housing, degC \*/", header)
    assert '#define THERMO3_INPUTS "Y,X,Z,L"' in header  # the sensors are not slots of in[], no default for them
    folder = write(files, tmp_path / "c")
    (folder / "driver.c").write_text(DRIVER)
    exe = folder / "driver"
    built = subprocess.run(["gcc", *STRICT, "driver.c", f"{NAME}_error.c", "-o", str(exe), "-lm"], cwd=folder,
                           capture_output=True, text=True)
    assert built.returncode == 0, built.stdout + built.stderr
    rows = cases()
    text = "".join(" ".join(repr(c[k]) for k in (*AXES, *SENSORS)) + "\n" for c in rows)
    ran = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True)
    got = np.array([[float(v) for v in line.split()] for line in ran.stdout.splitlines()])
    assert got.shape == (len(rows), 9)
    py = python_rows(python_module(machine), rows)
    want = np.array([reference_error(c) for c in rows])
    left = np.array([np.linalg.norm(reference_reached(c, dict(zip(AXES, got[k, 6:])))) for k, c in enumerate(rows)])
    print(f"C vs python: {np.abs(got - py).max():.2e}; C vs reference: {np.abs(got[:, :6] - want).max():.2e} um/urad; "
          f"compensation leaves {left.max():.2e} um")
    assert np.abs(got - py).max() < 1e-9
    assert np.abs(got[:, :6] - want).max() < 1e-3
    assert left.max() < 0.01
    # a call that forgets the sensors does not compile: there is no default temperature
    (folder / "forgets.c").write_text(FORGETS_THE_SENSORS)
    refused = subprocess.run(["gcc", *STRICT, "-c", "forgets.c", "-o", "forgets.o"], cwd=folder, capture_output=True,
                             text=True)
    assert refused.returncode != 0 and "thermo3_error" in refused.stderr


def test_hal_component_reads_sensor_pins_in_halrun(machine):
    """The component built with halcompile, its sensor pins netted exactly as the generated <name>_comp.hal nets
    them, the signals set with ``sets`` at every case; outputs minus the python target's values inside HAL (sum2)."""
    require_tool("halcompile")
    require_tool("halrun")
    rtapi_user.require_root()
    files = render(machine, "linuxcnc-hal")
    comp = files[f"{NAME}_comp.comp"]
    assert 'pin in float t_spindle "sensor T_spindle, degC";' in comp  # no start value, like an axis
    assert 'pin in float t_bed "sensor T_bed, degC";' in comp
    nets = [line for line in files[f"{NAME}_comp.hal"].splitlines()
            if line.startswith("net thermo3-comp-t-")]
    assert nets == ["net thermo3-comp-t-spindle => thermo3-comp.0.t-spindle",
                    "net thermo3-comp-t-bed => thermo3-comp.0.t-bed"]
    rows = cases()
    py = python_rows(python_module(machine), rows)
    want = np.array([reference_error(c) for c in rows])
    assert np.abs(py[:, :6] - want).max() < 1e-3  # the python target is the reference's (tested above)
    inst = "thermo3-comp.0"
    outs = [*OUTPUTS, "cmd-y", "cmd-x", "cmd-z"]
    with rtapi_user.user_folder() as folder, rtapi_user.realtime_lock():
        write(files, folder)
        built = subprocess.run(["halcompile", "--install", f"{NAME}_comp.comp"], cwd=folder, capture_output=True,
                               text=True)
        assert built.returncode == 0, built.stdout + built.stderr
        lines = ["loadrt threads name1=servo-thread period1=1000000", f"loadrt {NAME}_comp",
                 f"loadrt sum2 count={len(outs)}", f"addf {inst} servo-thread"]
        lines += [f"addf sum2.{k} servo-thread" for k in range(len(outs))]
        lines += nets + [f"net n{k} {inst}.{o} => sum2.{k}.in0" for k, o in enumerate(outs)] + ["start"]
        for case, row in zip(rows, py):
            lines += [f"setp {inst}.{a.lower()} {case[a]!r}" for a in AXES]
            lines += [f"sets thermo3-comp-t-spindle {case['T_spindle']!r}", f"sets thermo3-comp-t-bed {case['T_bed']!r}"]
            lines += [f"setp sum2.{k}.in1 {-float(v)!r}" for k, v in enumerate(row)]
            lines += ["loadusr -w sleep 0.01"] + [f"getp sum2.{k}.out" for k in range(len(outs))]
        lines.append("stop")
        result = _halrun(folder, lines)
    numbers = _numbers(result.stdout)
    assert len(numbers) == len(rows) * len(outs), result.stdout[-3000:] + result.stderr[-3000:]
    residual = np.array(numbers).reshape(len(rows), len(outs))
    residual[:, 6:] *= 1000  # commands: mm -> um
    print(f"HAL vs python: max {np.abs(residual).max():.2e} um/urad over {len(rows)} cases")
    assert np.abs(residual).max() < 1e-6


def test_configuration_simulates_the_sensors_in_halrun(machine):
    """linuxcnc-config's <name>_sensors.hal (a siggen per sensor) drives the component's sensor pins through the
    signals <name>_comp.hal nets them to: in halrun, the component's errors follow the simulated temperatures."""
    require_tool("halcompile")
    require_tool("halrun")
    rtapi_user.require_root()
    files = render(machine, "linuxcnc-config")
    assert f"HALFILE = {NAME}_sensors.hal" in files[f"{NAME}.ini"]
    sensors_hal = files[f"{NAME}_sensors.hal"]
    nets = [line for line in files[f"{NAME}_comp.hal"].splitlines() if line.startswith("net thermo3-comp-t-")]
    inst = "thermo3-comp.0"
    pose = {"Y": 120.0, "X": -310.0, "Z": -200.0}
    with rtapi_user.user_folder() as folder, rtapi_user.realtime_lock():
        write(files, folder)
        built = subprocess.run(["halcompile", "--install", f"{NAME}_comp.comp"], cwd=folder, capture_output=True,
                               text=True)
        assert built.returncode == 0, built.stdout + built.stderr
        lines = ["loadrt threads name1=servo-thread period1=1000000", f"loadrt {NAME}_comp",
                 f"addf {inst} servo-thread", *nets, f"source {folder / (NAME + '_sensors.hal')}"]
        lines += [f"setp {inst}.{a.lower()} {v!r}" for a, v in pose.items()]
        for _ in range(3):  # each reading with the thread stopped: the temperatures and errors of one period
            lines += ["start", "loadusr -w sleep 0.3", "stop", "getp thermo3-comp-sim-t-spindle.sine",
                      "getp thermo3-comp-sim-t-bed.sine", f"getp {inst}.ex", f"getp {inst}.ez"]
        result = _halrun(folder, lines)
    numbers = _numbers(result.stdout)
    assert len(numbers) == 12, sensors_hal + result.stdout[-3000:] + result.stderr[-3000:]
    py = python_module(machine)
    for spindle, bed, ex, ez in np.array(numbers).reshape(3, 4):
        assert 15.0 <= spindle <= 60.0 and 15.0 <= bed <= 35.0  # a sine inside each sensor's range
        e = py.error(**pose, T_spindle=spindle, T_bed=bed)
        assert ex == pytest.approx(e[0], abs=2e-3) and ez == pytest.approx(e[2], abs=2e-3)
        assert abs(ez) > 1.0  # the spindle's sine is about 37.5 degC: Z has grown


@pytest.mark.parametrize("target", ["linuxcnc-comp", "isg", "siemens", "fanuc-pitch", "fanuc-grid", "rt-buffer"])
def test_table_targets_refuse_a_sensor_term_naming_it(machine, target):
    t = available_targets()[target]
    with pytest.raises(MachineFileError) as caught:
        t.render(machine, t.Options())
    lines = [d.headline() for d in caught.value.diagnostics]
    assert len(lines) == 2
    assert any(line.startswith(f"{NAME}.machine:13:") and "term EXX depends on sensor T_bed" in line for line in lines)
    assert any(line.startswith(f"{NAME}.machine:17:") and "term EZZ depends on sensor T_spindle" in line
               for line in lines)
    assert all(target in line for line in lines if "depends on sensor" in line)


MESSAGE = re.compile(r'MESSAGE\("\s*(\w+) (\S+)"\)')


def _rs274(folder, rows: list[dict[str, float]], set_sensors: bool = True) -> tuple[dict[str, list[float]], str]:
    """Call o<thermo3_error> at every case in rs274, the sensors set in #3100, #3101 first (or not)."""
    program = []
    for c in rows:
        args = " ".join(f"[{c[a]!r}]" for a in AXES) + " [120.0]"
        if set_sensors:
            program += [f"#3100 = {c['T_spindle']!r}", f"#3101 = {c['T_bed']!r}"]
        program.append(f"o<{NAME}_error> call {args}")
        for name in OUTPUTS:
            program += [f"#<_p> = [#<_{name}> * 1000]", f"(DEBUG, {name} #<_p>)"]
    (folder / "test.ngc").write_text("\n".join(program + ["M2", ""]))
    ran = subprocess.run(["rs274", "-g", "test.ngc"], cwd=folder, capture_output=True, text=True, timeout=300)
    found: dict[str, list[float]] = {}
    for name, value in MESSAGE.findall(ran.stdout):
        found.setdefault(name, []).append(float(value) / 1000)
    return found, ran.stdout + ran.stderr


def test_rs274ngc_subs_read_the_sensors_from_numbered_parameters(machine, tmp_path):
    require_tool("rs274")
    files = render(machine, "linuxcnc", sensor_params=3100)
    error = files[f"{NAME}_error.ngc"]
    assert "; call: o<thermo3_error> call [Y] [X] [Z] [L]" in error
    assert "; reads #3100 = sensor T_spindle (spindle housing), degC" in error
    assert "; reads #3101 = sensor T_bed (machine bed), degC" in error
    write(files, tmp_path)
    rows = cases(8)
    found, log = _rs274(tmp_path, rows)
    assert all(len(found.get(n, [])) == len(rows) for n in OUTPUTS), log[-3000:]
    got = np.stack([found[n] for n in OUTPUTS], axis=-1)
    want = np.array([reference_error(c) for c in rows])
    assert np.abs(got - want).max() < 1e-3
    # parameters never set read 0: outside the sensors' ranges, the sub aborts the program and says why
    found, log = _rs274(tmp_path, rows[:1], set_sensors=False)
    assert not found
    assert "sensor T_spindle reads 0.000000 degC, outside its range 15.0 .. 60.0" in log


def _macro_guards(program: str, retained: dict[int, float | None]) -> list[int]:
    """The macro alarms (#3000=n) the program's guard lines raise for these variables (None: vacant, #0)."""
    raised = []
    for var, op, limit, n in re.findall(r"IF \[#(\d+) (EQ|LT|GT) (#0|[-\d.]+)\] THEN #3000=(\d+) \(", program):
        value = retained.get(int(var))
        if op == "EQ":
            hit = value is None and limit == "#0"
        else:
            hit = value is not None and (value < float(limit) if op == "LT" else value > float(limit))
        if hit:
            raised.append(int(n))
    return raised


def test_fanuc_program_reads_the_sensors_from_retained_variables(machine):
    from test_gen_fanuc import run_macro

    text = render(machine, "fanuc")["O9100_thermo3.nc"]
    assert "(CALL: G65 P9100 Y.. X.. Z.. I..)" in text  # no letter for a sensor
    assert "(#990 = SENSOR T_SPINDLE, SPINDLE HOUSING, DEGC, NO DEFAULT)" in text
    assert "(#991 = SENSOR T_BED, MACHINE BED, DEGC, NO DEFAULT)" in text
    code = [line for line in text.splitlines() if not line.startswith("(")]
    assert not any(line.startswith(("#990=", "#991=")) for line in code)  # read, never written
    # evaluated by the Macro B evaluator of tests/test_gen_fanuc.py (the alarm lines are checked apart)
    computed = "\n".join(line for line in text.splitlines() if "#3000=" not in line)
    for case in cases(6):
        retained = {990: case["T_spindle"], 991: case["T_bed"]}
        assert _macro_guards(text, retained) == []
        variables = run_macro(computed, {"Y": case["Y"], "X": case["X"], "Z": case["Z"], "I": 120.0}, retained)
        got = np.array([variables[100 + k] for k in range(6)])
        assert np.abs(got - reference_error(case)).max() < 1e-3
    assert _macro_guards(text, {990: None, 991: 20.0}) == [1]  # never written: alarm 3001
    assert _macro_guards(text, {990: 30.0, 991: 0.0}) == [2]  # outside T_bed's 15 .. 35 degC: alarm 3002
    moved = render(machine, "fanuc", sensor_vars=700)["O9100_thermo3.nc"]
    assert "(#700 = SENSOR T_SPINDLE" in moved and "#990" not in moved


@pytest.mark.parametrize("name", ["sensors", "thermo3_X", "AXES", "k_", "period", "in_"])
def test_sensor_names_like_the_generated_codes_own_work(name, tmp_path):
    """A sensor named like a template's own name (the C argument, a C local, the Python tuple, HAL helpers,
    halcompile's period): the API keeps the sensor's spelling, the generated names give way; C and Python agree."""
    require_tool("gcc")
    m = parse_machine(TEXT.replace("T_spindle", name), f"{NAME}.machine")
    py = python_module(m)
    case = {**cases(4)[3], name: 33.25}
    del case["T_spindle"]
    e = py.error(**case)
    c = py.compensate(**case)
    want = reference_error({**case, "T_spindle": 33.25})
    assert np.abs(e - want).max() < 1e-3
    folder = write(render(m, "c"), tmp_path / "c")
    (folder / "driver.c").write_text(DRIVER.replace(".T_spindle", f".{name}"))
    built = subprocess.run(["gcc", *STRICT, "driver.c", f"{NAME}_error.c", "-o", "driver", "-lm"], cwd=folder,
                           capture_output=True, text=True)
    assert built.returncode == 0, built.stdout + built.stderr
    line = " ".join(repr(case[k]) for k in (*AXES, name, "T_bed"))
    ran = subprocess.run([str(folder / "driver")], input=line + "\n", capture_output=True, text=True, check=True)
    got = np.array([float(v) for v in ran.stdout.split()])
    assert np.abs(got - np.concatenate([e, [c[a] for a in AXES]])).max() < 1e-9


@pytest.mark.parametrize(("name", "why"), [("int", "is a C99 keyword"), ("sin", "is declared by a C standard header"),
                                           ("THERMO3_N_INPUTS", "is a name C code uses itself")])
def test_sensor_names_c_cannot_take_are_refused_at_the_sensor(name, why):
    m = parse_machine(TEXT.replace("T_spindle", name), f"{NAME}.machine")
    with pytest.raises(MachineFileError) as caught:
        render(m, "c")
    headline = caught.value.diagnostics[0].headline()
    assert headline.startswith(f"{NAME}.machine:4:12: cannot generate c code: sensor '{name}' {why}")


def test_linuxcnc_runs_the_compensation_from_simulated_sensors():
    """The linuxcnc-config target run for real (LinuxCNC headless, as tests/test_linuxcnc_run.py does): the simulated
    sensors held at 30 and 24 degC (--sim-sensors), at home and at every dwell the joints are the python target's
    compensated commands at those temperatures, and by the reference the tool is where the nominal machine puts it;
    then the simulated spindle housing is set to 50 degC while LinuxCNC runs, and the joints move by the predicted
    amount (Z: 1.2 um/K), no commit needed."""
    from pathlib import Path

    from test_linuxcnc_run import DISPLAY, TOL_MM, _dwells, _program, run_headless

    for tool in ("linuxcnc", "halcompile", "halcmd", "script"):
        require_tool(tool)
    if not Path("/usr/bin/python3").exists() or subprocess.run(
            ["/usr/bin/python3", "-c", "import linuxcnc"], capture_output=True).returncode != 0:
        pytest.fail("/usr/bin/python3 cannot import linuxcnc: .ci/run must install linuxcnc-uspace")
    rtapi_user.require_root()
    text = TEXT.replace(f"machine {NAME} ", "machine lcnc_thermo3 ", 1)
    m = parse_machine(text, "lcnc_thermo3.machine")
    held = {"T_spindle": 30.0, "T_bed": 24.0}
    warm = 50.0
    points = [{"X": 120.0, "Y": -80.0, "Z": -60.0}, {"X": -350.0, "Y": 150.0, "Z": -280.0},
              {"X": 310.0, "Y": 200.0, "Z": -150.0}]
    hal = "lcnc-thermo3-comp.0"
    with rtapi_user.user_folder() as folder:
        write(render(m, "linuxcnc-config", sim_sensors=held), folder)
        built = subprocess.run(["halcompile", "--install", f"{m.name}_comp.comp"], cwd=folder, capture_output=True,
                               text=True)
        assert built.returncode == 0, built.stdout + built.stderr
        ini = folder / f"{m.name}.ini"
        ini.write_text(ini.read_text().replace("\nDISPLAY = axis\n", f"\nDISPLAY = {DISPLAY}\n"))
        (folder / "prog.ngc").write_text(_program(points))
        job = {"joints": 3, "program": str(folder / "prog.ngc"), "settle": 0.6, "timeout": 120,
               "setp": [["lcnc-thermo3-comp-sim-t-spindle.offset", warm]], "commit": f"{hal}.load"}
        run, log = run_headless(folder, ini, job)
    py = python_module(m)
    letters = "XYZ"  # trivkins joints in XYZ order

    def joints(point, temperatures):
        q = {a: point.get(a, 0.0) for a in AXES}
        cmd = py.compensate(**q, **temperatures)
        return np.array([float(cmd[a]) for a in letters])

    dwells = _dwells(run["samples"])
    assert len(dwells) == len(points), log[-2000:]
    rows = [({}, np.array(run["home"]))] + list(zip(points, dwells))
    residual = max(float(np.abs(measured - joints(p, held)).max()) for p, measured in rows) * 1000
    gaps = [float(np.linalg.norm(reference_reached({**{a: p.get(a, 0.0) for a in AXES}, **held},
                                                   dict(zip(letters, measured))))) for p, measured in rows]
    before, staged = np.array(run["before"]), np.array(run["staged"])
    moved = (staged - before) * 1000
    predicted = (joints(points[-1], {**held, "T_spindle": warm}) - joints(points[-1], held)) * 1000
    print(f"LinuxCNC with sensors held at {held}: joints - python {residual:.2e} um, tool - nominal (reference) "
          f"{max(gaps):.2e} um; T_spindle -> {warm}: moved {np.array2string(moved, precision=4)} um, "
          f"predicted {np.array2string(predicted, precision=4)} um")
    assert residual < TOL_MM * 1000
    assert max(gaps) < TOL_MM * 1000
    assert abs(predicted[2]) > 20.0  # 20 K more of the spindle housing: about 24 um in Z
    assert np.abs(moved - predicted).max() < TOL_MM * 1000


@pytest.mark.parametrize("target", ["linuxcnc", "fanuc", "isg", "rt-buffer"])
def test_a_lag_is_refused_by_each_target_that_keeps_no_state(target):
    """A lag's value needs the sensor's history: every target but python, C and the HAL component (below) refuses it itself (also
    called from Python, ``target.render``), at the model, naming the target; a table target as a sensor-driven
    term."""
    text = TEXT.replace(f"EZZ = poly(1) of=T_spindle [{SPINDLE_UM_PER_K}]",
                        f"EZZ = lag(tau=2400) of=T_spindle [{SPINDLE_UM_PER_K}]")
    m = parse_machine(text, f"{NAME}.machine")
    t = available_targets()[target]
    with pytest.raises(MachineFileError) as caught:
        t.render(m, t.Options())
    found = [d.headline() for d in caught.value.diagnostics]
    assert any(h.startswith(f"{NAME}.machine:17:15: cannot generate {target}") and "EZZ" in h and "T_spindle" in h
               for h in found), found


LAG_TAU = 0.25  # s: short, so that halrun sees the whole response in seconds


def test_hal_component_keeps_a_lag_per_servo_period():
    """``lag(tau=T) of=T_spindle`` in the HAL component: the lagged temperature is the component's state, updated every
    servo period from the sensor pin. In halrun: it starts in equilibrium with the sensor, after a 10 K step it lies
    strictly between and rises, after 20 time constants it has arrived; at every reading the errors are the
    reference's with the Z growth following the lagged temperature (1.2 um/K)."""
    require_tool("halcompile")
    require_tool("halrun")
    rtapi_user.require_root()
    text = TEXT.replace(f"machine {NAME} ", "machine lagged3 ", 1).replace(
        f"EZZ = poly(1) of=T_spindle [{SPINDLE_UM_PER_K}]", f"EZZ = lag(tau={LAG_TAU}) of=T_spindle [{SPINDLE_UM_PER_K}]")
    m = parse_machine(text, "lagged3.machine")
    files = render(m, "linuxcnc-hal")
    comp = files["lagged3_comp.comp"]
    assert 'pin out float lag_t_spindle_0p25 "T_spindle lagged by 0.25 s, degC";' in comp
    nets = [line for line in files["lagged3_comp.hal"].splitlines() if line.startswith("net lagged3-comp-t-")]
    assert len(nets) == 2
    inst = "lagged3-comp.0"
    pose = {"Y": 120.0, "X": -310.0, "Z": -200.0}
    cold, hot, bed = 20.0, 30.0, 24.0
    read = [f"getp {inst}.lag-t-spindle-0p25", f"getp {inst}.ex", f"getp {inst}.ez"]
    with rtapi_user.user_folder() as folder, rtapi_user.realtime_lock():
        write(files, folder)
        built = subprocess.run(["halcompile", "--install", "lagged3_comp.comp"], cwd=folder, capture_output=True,
                               text=True)
        assert built.returncode == 0, built.stdout + built.stderr
        lines = ["loadrt threads name1=servo-thread period1=1000000", "loadrt lagged3_comp",
                 f"addf {inst} servo-thread", *nets, f"sets lagged3-comp-t-spindle {cold!r}",
                 f"sets lagged3-comp-t-bed {bed!r}"]
        lines += [f"setp {inst}.{a.lower()} {v!r}" for a, v in pose.items()]
        # each reading with the thread stopped, so that the lag and the errors are of one period
        lines += ["start", "loadusr -w sleep 0.3", "stop", *read, f"sets lagged3-comp-t-spindle {hot!r}"]
        for wait in (0.1, 0.1, 5):
            lines += ["start", f"loadusr -w sleep {wait}", "stop", *read]
        result = _halrun(folder, lines)
    numbers = _numbers(result.stdout)
    assert len(numbers) == 12, result.stdout[-3000:] + result.stderr[-3000:]
    rows = np.array(numbers).reshape(4, 3)
    lagged = rows[:, 0]
    print(f"lag of T_spindle in HAL after a {cold} -> {hot} degC step: {np.array2string(lagged, precision=5)}")
    assert lagged[0] == pytest.approx(cold, abs=1e-5)  # in equilibrium at the start
    assert cold < lagged[1] < lagged[2] < hot  # on its way
    assert lagged[3] == pytest.approx(hot, abs=1e-3)  # arrived
    for value, ex, ez in rows:
        want = ref.error(ref.vmc3(120.0), pose, truth(value, bed))
        assert ex == pytest.approx(want[0], abs=1e-4) and ez == pytest.approx(want[2], abs=1e-4)


LAG_DRIVER = r"""
#include <stdio.h>
#include "lagc3_error.h"

int main(void)
{
    double t, y, x, z, spindle, bed, last = 0.0;
    struct lagc3_state state;
    int first = 1;
    while (scanf("%lf %lf %lf %lf %lf %lf", &t, &y, &x, &z, &spindle, &bed) == 6) {
        lagc3_real in[LAGC3_N_INPUTS] = LAGC3_INPUTS_DEFAULT;
        const struct lagc3_sensors sensors = { .T_spindle = spindle, .T_bed = bed };
        lagc3_real out[6];
        int k;
        if (first) {
            lagc3_state_init(&state, &sensors);
            first = 0;
        } else {
            lagc3_state_update(&state, &sensors, t - last);
        }
        last = t;
        in[LAGC3_IN_Y] = y;
        in[LAGC3_IN_X] = x;
        in[LAGC3_IN_Z] = z;
        lagc3_error(in, &sensors, &state, out);
        printf("%.17g ", state.lag_T_spindle_2400);
        for (k = 0; k < 6; k++) printf("%.17g ", out[k]);
        printf("\n");
    }
    return 0;
}
"""


def test_c_and_python_keep_a_lag_as_a_state(tmp_path):
    """``lag(tau=2400) of=T_spindle`` in C (``struct lagc3_state``, ``lagc3_state_init``, ``lagc3_state_update``) and in
    Python (the class ``Lags``, ``update(dt, ...)``, the functions' ``lags=`` argument),
    driven by a spindle warm-up and cool-down read every 10 s over 8 h (tests/reference_thermal.py's lag day, the bed
    drifting); the lagged temperature against that file's own integration of the lag (Runge-Kutta on the continuous
    profile), the errors against the reference with Z following the lagged housing."""
    from tests import reference_thermal as rt

    require_tool("gcc")
    tau = 2400.0
    text = TEXT.replace(f"machine {NAME} ", "machine lagc3 ", 1).replace(
        f"EZZ = poly(1) of=T_spindle [{SPINDLE_UM_PER_K}]", f"EZZ = lag(tau={tau:g}) of=T_spindle [{SPINDLE_UM_PER_K}]")
    m = parse_machine(text, "lagc3.machine")
    files = render(m, "c")
    assert "struct lagc3_state {" in files["lagc3_error.h"]
    folder = write(files, tmp_path / "c")
    (folder / "driver.c").write_text(LAG_DRIVER)
    built = subprocess.run(["gcc", *STRICT, "driver.c", "lagc3_error.c", "-o", "driver", "-lm"], cwd=folder,
                           capture_output=True, text=True)
    assert built.returncode == 0, built.stdout + built.stderr
    day = rt.LAG_DAY_ONE
    times = np.arange(0.0, 8 * 3600 + 1, 10.0)
    spindle, bed = day.spindle(times), day.bed(times)
    poses = [dict(zip(("X", "Y", "Z"), p)) for p in rt.POSES]
    rows = [(float(t), poses[k % len(poses)], float(s), float(b)) for k, (t, s, b) in enumerate(zip(times, spindle, bed))]
    text_in = "".join(f"{t!r} {p['Y']!r} {p['X']!r} {p['Z']!r} {s!r} {b!r}\n" for t, p, s, b in rows)
    ran = subprocess.run([str(folder / "driver")], input=text_in, capture_output=True, text=True, check=True)
    got = np.array([[float(v) for v in line.split()] for line in ran.stdout.splitlines()])
    assert got.shape == (len(rows), 7)
    housing = rt.lagged(day.spindle, tau, float(times[-1]))(times)
    lag_gap = np.abs(got[:, 0] - housing).max()
    check = range(0, len(rows), 37)
    want = np.array([ref.error(ref.vmc3(120.0), rows[k][1], truth(float(housing[k]), rows[k][3])) for k in check])
    error_gap = np.abs(got[list(check), 1:] - want).max()
    behind = np.abs(spindle - housing).max()
    # the python target's Lags over the same readings: the same lag and errors as the C
    py = python_module(m)
    lags = None
    py_rows = []
    for k, (t, pose, s, b) in enumerate(rows):
        if lags is None:
            lags = py.Lags(T_spindle=s)
        else:
            lags.update(t - rows[k - 1][0], T_spindle=s)
        if k in check:
            py_rows.append([float(lags.lag_T_spindle_2400), *py.error(**pose, T_spindle=s, T_bed=b, lags=lags)])
    py_gap = np.abs(np.array(py_rows) - got[list(check)]).max()
    with pytest.raises(TypeError, match="lags"):
        py.error(**rows[0][1], T_spindle=20.0, T_bed=20.0)
    print(f"C lag over 8 h every 10 s: |L - reference lag| max {lag_gap:.2e} K (the housing up to {behind:.1f} K behind "
          f"the spindle's sensor); errors vs reference {error_gap:.2e} um/urad; python vs C {py_gap:.2e}")
    assert py_gap < 1e-9
    assert behind > 3.0  # the lag matters here
    assert lag_gap < 2e-3
    assert error_gap < 3e-3
