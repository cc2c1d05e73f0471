"""Target ``fanuc``: a Custom Macro B program ``O<N>`` (``--program N``, default 9100).

Call ``G65 P9100 X.. Y.. Z.. A.. C..``: every input is an argument letter (argument specification I: A #1,
B #2, C #3, I #4, J #5, K #6, D #7, E #8, F #9, H #11, M #13, Q #17, R #18, S #19, T #20, U #21, V #22,
W #23, X #24, Y #25, Z #26). An axis named by a usable letter keeps it; other inputs (dir_X, t, params like L)
take the next free letter, listed in the program's header. Results: #100..#105 = ex, ey, ez (µm), ea, eb, ec
(µrad); #106.. = the compensated commands in axis order. Temporaries use the free locals (#1..#33 not taken
by arguments), then #120..#199 (re-used when dead), and only for very large models (a six-axis robot) the
retained #600..#999 (above the calibration). With ``--runtime-params`` the error parameters are read
from the retained variables #500.. (the calibration, set once). Sensors are not arguments: the program reads each
sensor's value (its declared unit) from a retained variable, #990, #991, ... in the machine's order (``--sensor-vars
N`` moves the first), which the PMC or the calling program writes before the call; the header says which holds which.
A sensor's variable left vacant (``#0``) or outside the sensor's declared range raises macro alarm 3000+k (k its
place, from 1) before anything is computed.
Rules kept (and checked by the tests):
brackets nested at most 5 deep, lines of at most 120 characters, constants of at most 8 significant digits,
SIN/COS in degrees, piecewise models as ``IF [..] THEN`` lines, ``M99`` at the end.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp

from machinedsl.errors import MachineDSLError
from machinedsl.escape import macro_b_comment
from machinedsl.model import Machine
from machinedsl.targets.base import banner_lines
from machinedsl.targets.code import CodeTarget
from machinedsl.targets.identifiers import MACRO_B_RANGES
from machinedsl.targets.lowering import IRFunction, Statement, degree_functions, hoist_piecewise, limit_size
from machinedsl.targets.options import CodeOptions, option
from machinedsl.targets.printers import MacroBPrinter, bracket_depth, deeper_than, fixed_literal

ARGUMENTS = {"A": 1, "B": 2, "C": 3, "I": 4, "J": 5, "K": 6, "D": 7, "E": 8, "F": 9, "H": 11, "M": 13, "Q": 17,
             "R": 18, "S": 19, "T": 20, "U": 21, "V": 22, "W": 23, "X": 24, "Y": 25, "Z": 26}
SPARE_LETTERS = "IJKDEFHMQRSTUVWABCXYZ"
MAX_LINE = 120
MAX_DEPTH = 5
RESULTS = 100  # #100..#105 errors, #106.. commands
COMMON_TEMPS = range(120, 200)
RETAINED = 500
#: Custom Macro B's functions, by the sympy function they print (the lowering writes sin / cos as sind / cosd)
FUNCTIONS = {"sind": "SIN", "cosd": "COS", "exp": "EXP", "log": "LN", "Abs": "ABS", "sqrt": "SQRT"}


@dataclass(frozen=True)
class FanucOptions(CodeOptions):
    """Macro B: the program number as well."""

    program: int = option(9100, "Fanuc program number O<N> (the G65 P<N> call), 1 .. 9999")
    sensor_vars: int = option(990, "first retained variable holding a sensor's value (#N, #N+1, ... in the machine's "
                                   "sensor order, each in its declared unit), 500 .. 999; e.g. --sensor-vars 700: "
                                   "the first sensor in #700", metavar="N")

    def check(self) -> None:
        super().check()
        if not 1 <= self.program <= 9999:
            raise MachineDSLError(f"--program {self.program}: a Fanuc program number is 1 .. 9999")
        low, high = MACRO_B_RANGES["retained"]
        if not low <= self.sensor_vars <= high:
            raise MachineDSLError(f"--sensor-vars {self.sensor_vars}: the sensors are read from retained variables, "
                                  f"#{low} .. #{high}")


def sensor_variables(sensors: tuple[str, ...], first: int, calibration: int) -> dict[str, int]:
    """Sensor -> the retained variable the program reads it from; refused past #999 or over the calibration
    (``calibration`` variables from #500 with ``--runtime-params``)."""
    last = first + len(sensors) - 1
    high = MACRO_B_RANGES["retained"][1]
    if sensors and last > high:
        raise MachineDSLError(f"--sensor-vars {first}: {len(sensors)} sensors need #{first} .. #{last}, past "
                              f"#{high}, the last retained variable")
    if sensors and first < RETAINED + calibration:
        raise MachineDSLError(f"--sensor-vars {first}: the calibration (--runtime-params) takes #{RETAINED} .. "
                              f"#{RETAINED + calibration - 1}; give a first variable from #{RETAINED + calibration}")
    return {name: first + k for k, name in enumerate(sensors)}


def argument_letters(inputs: tuple[str, ...]) -> dict[str, str]:
    """Input name -> argument letter: a usable single-letter axis name keeps it, the rest take free letters."""
    out: dict[str, str] = {}
    for name in inputs:
        if name in ARGUMENTS and name not in out.values():
            out[name] = name
    spare = [c for c in SPARE_LETTERS if c not in out.values()]
    for name in inputs:
        if name not in out:
            if not spare:
                raise MachineDSLError(f"too many inputs for a G65 call ({len(inputs)}; at most {len(ARGUMENTS)})")
            out[name] = spare.pop(0)
    return out


def _fits(expr: sp.Expr, names: dict[str, str], budget: int) -> bool:
    if deeper_than(expr, 2 * MAX_DEPTH + 2):
        return False
    printer = MacroBPrinter(_AnyName(names), FUNCTIONS)
    text = printer.doprint(expr)
    return len(text) <= budget and bracket_depth(text) <= MAX_DEPTH - 1  # an IF line adds one level


class _AnyName(dict):
    """Names for measuring: every unknown symbol prints like a three-digit variable."""

    def __missing__(self, key):
        return "#199"


def allocate(function: IRFunction, free_locals: list[int], fixed: dict[str, str],
             spill: Sequence[int] = ()) -> dict[str, str]:
    """Variables for the temporaries: linear scan, a variable re-used once its value is dead."""
    last_use: dict[str, int] = {}
    for i, st in enumerate(function.statements):
        for s in st.expr.free_symbols:
            last_use[s.name] = i
    pool = [f"#{n}" for n in free_locals] + [f"#{n}" for n in COMMON_TEMPS] + [f"#{n}" for n in spill]
    names = dict(fixed)
    live: dict[str, str] = {}
    for i, st in enumerate(function.statements):
        if st.name not in names:
            if not pool:
                raise MachineDSLError(f"{function.name}: more live temporaries than Macro B variables")
            names[st.name] = pool.pop(0)
            live[st.name] = names[st.name]
        for name in [n for n in live if last_use.get(n, -1) <= i]:
            pool.insert(0, live.pop(name))
            pool.sort(key=lambda v: int(v[1:]))
    return names


def sensor_guards(machine: Machine, variables: dict[str, int]) -> list[str]:
    """Macro alarms (``#3000=n (MESSAGE)``: alarm 3000+n, n the sensor's place from 1) before any computation: a
    sensor's variable that is vacant (never written: ``EQ #0``), or outside the sensor's declared range."""
    lines: list[str] = []
    for k, (name, var) in enumerate(variables.items(), start=1):
        sensor = machine.sensor(name)
        lines.append(f"IF [#{var} EQ #0] THEN #3000={k} ({macro_b_comment(f'{name} NOT SET')[0]})")
        if sensor.range is not None:
            for op, word, value in (("LT", "BELOW", sensor.range[0]), ("GT", "ABOVE", sensor.range[1])):
                limit = fixed_literal(float(value), 8)
                message = macro_b_comment(f"{name} {word} {limit} {sensor.unit}")[0]
                lines.append(f"IF [#{var} {op} {limit}] THEN #3000={k} ({message})")
    return lines


def macro_lines(function: IRFunction, names: dict[str, str]) -> list[str]:
    printer = MacroBPrinter(names, FUNCTIONS)
    lines = []
    for st in function.statements:
        target = names[st.name]
        if isinstance(st.expr, sp.Piecewise):
            *branches, (default, _) = st.expr.args
            lines.append(f"{target}={printer.doprint(default)}")
            for e, c in reversed(branches):
                lines.append(f"IF {printer.doprint(c)} THEN {target}={printer.doprint(e)}")
        else:
            lines.append(f"{target}={printer.doprint(st.expr)}")
    return lines


class FanucTarget(CodeTarget):
    name = "fanuc"
    summary = "Fanuc Custom Macro B program O9100 (G65 P9100 X.. Y..): errors in #100-#105, commands in #106.."
    template_folder = "fanuc"
    Options = FanucOptions
    files = ("O{program:04d}_{name}.nc",)
    degrees = True
    functions = degree_functions(FUNCTIONS)

    def render(self, machine: Machine, options: FanucOptions) -> dict[str, str]:
        low = self.lowered(machine, options)
        arguments = low.positional
        letters = argument_letters(arguments)
        fixed = {n: f"#{ARGUMENTS[letters[n]]}" for n in arguments}
        fixed.update({p: f"#{RETAINED + k}" for k, p in enumerate(low.runtime_params)})
        sensors = sensor_variables(low.sensors, options.sensor_vars, len(low.runtime_params))
        fixed.update({s: f"#{v}" for s, v in sensors.items()})
        outputs = {c: f"#{RESULTS + k}" for k, c in enumerate(("ex", "ey", "ez", "ea", "eb", "ec"))}
        outputs.update({f"cmd_{a}": f"#{RESULTS + 6 + k}" for k, a in enumerate(machine.axis_names)})
        free_locals = [n for n in range(1, 34) if n not in {ARGUMENTS[v] for v in letters.values()}]
        budget = MAX_LINE - len("IF [#199 LT -123.45678] THEN #199=")
        lines = sensor_guards(machine, sensors)
        for function in (low.error, low.compensate):
            f = limit_size(hoist_piecewise(function), lambda e: _fits(e, fixed, budget))
            f = _rename_outputs(f, outputs)
            spill = [v for v in range(max(600, RETAINED + len(low.runtime_params)), 1000) if v not in sensors.values()]
            names = allocate(f, free_locals, {**fixed, **{v: v for v in outputs.values()}}, spill)
            lines += macro_lines(f, names)
        ctx = self.context(machine, options, low)
        ctx.update(
            banner=[piece for line in banner_lines(machine) for piece in macro_b_comment(line)],
            title_comment=macro_b_comment(machine.title),
            program=f"O{options.program:04d}",
            letters=[(letters[n], n) for n in arguments],
            call=f"G65 P{options.program} " + " ".join(f"{letters[n]}.." for n in arguments),
            sensor_lines=[piece for s in ctx["sensors"] for piece in
                          macro_b_comment(f"#{sensors[s.name]} = SENSOR {s.name}, {s.label}, {s.unit}, NO DEFAULT")],
            lines=lines,
            command_vars=[(f"#{RESULTS + 6 + k}", a) for k, a in enumerate(machine.axis_names)],
            retained=[(f"#{RETAINED + k}", p) for k, p in enumerate(low.runtime_params)],
        )
        text = self.environment().get_template("program.nc.j2").render(ctx)
        return {f"O{options.program:04d}_{machine.name}.nc": text}


def _rename_outputs(function: IRFunction, outputs: dict[str, str]) -> IRFunction:
    outs = tuple(Statement(outputs[st.name], st.expr) for st in function.outputs)
    return IRFunction(function.name, function.inputs, function.temporaries, outs, function.operations)
