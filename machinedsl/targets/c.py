"""Target ``c``: ``<name>_error.h`` and ``<name>_error.c``, C99 for controllers.

No dynamic memory, no mutable globals, no I/O, only ``<math.h>``; the caller owns every buffer. The scalar
type is the macro ``<NAME>_REAL`` (double, or float with ``--float``, which also selects ``sinf`` and ``F``
literals). The double build is written for any scalar type: constants are ``<NAME>_C(0.5)`` (a cast) and math
is ``<NAME>_MATH(sin)(x)`` (``sinf`` when ``<NAME>_REAL`` is float), so ``-D<NAME>_REAL=float`` compiles clean
under ``-Wdouble-promotion -Wconversion``. Every slot of ``in[]``, ``params[]``, ``out[]`` and ``cmd[]`` has an enum
name (``<NAME>_IN_X``, ``<NAME>_P_EXX_a1``, ``<NAME>_OUT_EX``, ``<NAME>_CMD_X``); every local is prefixed with the
machine's name, every macro with its upper-case name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from machinedsl.model import Machine
from machinedsl.targets.code import CodeTarget, Printed, input_location, reads
from machinedsl.targets.identifiers import C99_KEYWORDS, C_LATER_KEYWORDS, C_LIBRARY_NAMES
from machinedsl.targets.lowering import IRFunction, Lowered
from machinedsl.targets.namer import Claim, Names, Rules, assign
from machinedsl.targets.options import COptions
from machinedsl.targets.printers import CPrinter, float_literal, printed_functions


def print_function(function: IRFunction, runtime: tuple[str, ...], real: str, float32: bool,
                   outputs: dict[str, str], prefix: str = "", macro: str | None = None,
                   names: Mapping[str, str] | None = None, arrays: Mapping[str, str] | None = None,
                   sensors: Mapping[str, str] | None = None) -> Printed:
    """C statements: inputs read from ``in[]`` (and ``params[]``), temporaries ``const``, outputs by index.

    ``prefix`` goes before every local name, or ``names`` gives each local's name (the HAL component's namer:
    its pins are macros); ``arrays`` renames ``in`` and ``params``; ``macro`` (the C target: the machine's
    upper-case name) indexes by the enum names and prints for any scalar type (``CPrinter``). ``sensors``: the C
    expression each sensor is read from (the C target: ``sensors->T_spindle``), else sensors are slots of ``in[]``."""
    sensors = dict(sensors or {})
    used = reads(function, function.inputs)
    slots = tuple(n for n in function.inputs if n not in sensors)
    spell = (lambda n: names[n]) if names is not None else (lambda n: prefix + n)
    local = {n: spell(n) for n in used} | {st.name: spell(st.name) for st in function.temporaries}
    arrays = {"in": "in", "params": "params", **(arrays or {})}
    printer = CPrinter(local, float32_=float32, macro=None if float32 else macro)
    slot = (lambda kind, n, k: f"{macro}_{kind}_{n}") if macro else (lambda kind, n, k: str(k))
    lines = [f"const {real} {local[n]} = {sensors[n]};" if n in sensors else
             f"const {real} {local[n]} = {arrays['in']}[{slot('IN', n, slots.index(n))}];"
             for n in used if n not in runtime]
    lines += [f"const {real} {local[n]} = {arrays['params']}[{slot('P', n, runtime.index(n))}];"
              for n in used if n in runtime]
    lines += [f"const {real} {local[st.name]} = {printer.doprint(st.expr)};" for st in function.temporaries]
    lines += [f"{outputs[st.name]} = {printer.doprint(st.expr)};" for st in function.outputs]
    return Printed(function.name, used, tuple(lines), function.operations)


def c_functions(machine: Machine, low: Lowered, options: COptions, real: str, prefix: str = "",
                macro: str | None = None, names: Mapping[str, str] | None = None,
                arrays: Mapping[str, str] | None = None, sensors: Mapping[str, str] | None = None) -> dict[str, Printed]:
    """The three functions' bodies, keyed error / nominal / compensate (``macro``, ``names``, ``arrays``,
    ``sensors``: see ``print_function``; ``arrays`` also renames ``out`` and ``cmd``)."""
    runtime = low.runtime_params
    arrays = {"out": "out", "cmd": "cmd", **(arrays or {})}
    out, cmd = (f"{macro}_OUT_", f"{macro}_CMD_") if macro else ("", "")
    o, c_ = arrays["out"], arrays["cmd"]
    error_out = {name: f"{o}[{out + name.upper() if macro else k}]" for k, name in enumerate(COMPONENT_NAMES)}
    nominal_out = {f"nominal_{c}": f"{o}[{k}]" for k, c in enumerate("xyz")}
    command_out = {f"cmd_{a}": f"{c_}[{cmd + a if macro else k}]" for k, a in enumerate(machine.axis_names)}
    f32 = options.float32
    return {
        "error": print_function(low.error, runtime, real, f32, error_out, prefix, macro, names, arrays, sensors),
        "nominal": print_function(low.nominal, (), real, f32, nominal_out, prefix, macro, names, arrays, sensors),
        "compensate": print_function(low.compensate, runtime, real, f32, command_out, prefix, macro, names, arrays,
                                     sensors),
    }


COMPONENT_NAMES = ("ex", "ey", "ez", "ea", "eb", "ec")
#: the macros and types of the header other than the enum slots, after ``<NAME>_`` / ``<name>_``
HEADER_MACROS = ("ERROR_H", "REAL", "C", "MATH", "PASTE", "PASTE_", "IS_double", "IS_float", "INPUTS", "N_INPUTS",
                 "INPUTS_DEFAULT", "AXES", "N_AXES", "OUTPUTS", "PARAMS", "N_PARAMS", "PARAMS_DEFAULT", "SENSORS",
                 "N_SENSORS")
HEADER_NAMES = ("real", "input", "param", "output", "axis", "sensors", "state", "state_init", "state_update", "error",
                "nominal_position", "compensate")
#: the argument of error() and compensate() that holds the sensor values (``const struct <name>_sensors *sensors``)
SENSORS_ARGUMENT = "sensors"
#: the argument that holds the lags of sensors (``struct <name>_state``, kept by the caller through
#: ``<name>_state_init`` and ``<name>_state_update``)
STATE_ARGUMENT = "state"


def c_names(machine: Machine, low: Lowered, strict: bool = False) -> Names:
    """Every name of the C files from one namer: the header's macros, enum slots, types and functions first, then
    the functions' locals ``<name>_<input>`` and ``<name>_<temporary>`` (``_2`` … where a header name or another
    local took the spelling: an input ``real`` would make the local ``m_real`` hide the type ``m_real``)."""
    upper, name = machine.name.upper(), machine.name
    own = [f"{upper}_{m}" for m in HEADER_MACROS] + [f"{name}_{n}" for n in HEADER_NAMES]
    own += [f"{upper}_IN_{n}" for n in low.positional] + [f"{upper}_P_{n}" for n in low.runtime_params]
    own += [f"{upper}_OUT_{n.upper()}" for n in COMPONENT_NAMES] + [f"{upper}_CMD_{a}" for a in machine.axis_names]
    rules = Rules("C", reserved=C99_KEYWORDS | C_LATER_KEYWORDS | C_LIBRARY_NAMES | frozenset(own))
    functions = (low.error, low.nominal, low.compensate)
    statements = [n for f in functions for n in (*f.inputs, *(st.name for st in f.temporaries))]
    # the members of struct <name>_sensors are the sensors' names (the API): kept, or refused (a header macro of
    # that name would replace the member)
    claims = [Claim(f"member:{s}", s, True, f"sensor '{s}'", input_location(machine, s)) for s in low.sensors]
    claims += [Claim(f"local:{n}", f"{name}_{n}") for n in dict.fromkeys(statements)]
    return assign(rules, claims, "c")


@dataclass(frozen=True)
class StateMember:
    """A lag of a sensor in ``struct <name>_state``: the member holding it (``lag_T_spindle_2400``), the member holding
    the sensor's value at the last update (``last_T_spindle_2400``), the sensor and its unit, tau (s) as text and as
    a C constant."""

    lag: str
    last: str
    sensor: str
    unit: str
    tau: str
    tau_c: str


class CTarget(CodeTarget):
    name = "c"
    keeps_state = True  # a lag of a sensor: struct <name>_state, kept by the caller (<name>_state_update)
    identifier_language = "c"
    functions = printed_functions(CPrinter())
    summary = "C99 <name>_error.h/.c: error, nominal position, compensated command; no malloc, only <math.h>"
    template_folder = "c"
    Options = COptions
    files = ("{name}_error.h", "{name}_error.c")

    def c_context(self, machine: Machine, options: COptions, prefix: str = "", generic: bool = False,
                  naming: Callable[[Lowered], Names] | None = None, sensor_struct: bool = False) -> dict:
        """The template context; ``generic``: enum indices and code for any ``<NAME>_REAL`` (the C target);
        ``naming``: the namer of the locals (keys ``local:<name>``) and arrays (``array:in`` …) instead of
        ``prefix``, its result in the context as ``spelled``; ``sensor_struct``: the sensors are read from the
        argument ``sensors`` (``struct <name>_sensors``, one member per sensor) and ``in[]`` holds the other inputs
        (the C target), else they are slots of ``in[]`` (the HAL component, which fills ``in[]`` from its pins)."""
        low = self.lowered(machine, options)
        ctx = self.context(machine, options, low)
        sensors = {s: f"{SENSORS_ARGUMENT}->{s}" for s in low.sensors} if sensor_struct else {}
        if sensor_struct:
            sensors.update({lag.name: f"{STATE_ARGUMENT}->{lag.name.lstrip('_')}" for lag in low.lags})
        ctx["inputs"] = [n for n in ctx["inputs"] if n not in sensors]
        names = arrays = None
        if naming is not None:
            spelled = naming(low)
            ctx["spelled"] = spelled
            names = {k[len("local:"):]: v for k, v in spelled.spelling.items() if k.startswith("local:")}
            arrays = {k[len("array:"):]: v for k, v in spelled.spelling.items() if k.startswith("array:")}
        real = ctx["spelled"].get("own:real") or f"{machine.name}_real" if "spelled" in ctx else f"{machine.name}_real"
        macro = machine.name.upper() if generic and not options.float32 else None

        def literal(value: float) -> str:
            text = float_literal(value)
            return f"{macro}_C({text})" if macro else text + ("F" if options.float32 else "")

        ctx.update(
            banner=self.banner(machine, "/* ", " */"),
            real=real,
            scalar="float" if options.float32 else "double",
            functions=c_functions(machine, low, options, real, prefix, machine.name.upper() if generic else None,
                                  names, arrays, sensors),
            defaults=[literal(v) for v in low.param_defaults],
            input_default_list=[literal(low.input_defaults.get(n, 0.0)) for n in ctx["inputs"]],
            sensor_argument=SENSORS_ARGUMENT if low.sensors and sensor_struct else None,
            state_argument=STATE_ARGUMENT if low.lags and sensor_struct else None,
            struct_inputs=list(sensors),
            lag_names=[lag.name for lag in low.lags],
            math_exp="expf" if options.float32 else (f"{macro}_MATH(exp)" if macro else "exp"),
            state_members=[StateMember(lag.name.lstrip("_"), "last" + lag.name.lstrip("_")[3:], lag.sensor,
                                       machine.sensor(lag.sensor).unit, float_literal(lag.tau), literal(lag.tau))
                           for lag in low.lags],
            generic=macro is not None,
            output_slots=[n.upper() for n in COMPONENT_NAMES],
        )
        return ctx

    def render(self, machine: Machine, options: COptions) -> dict[str, str]:
        ctx = self.c_context(machine, options, generic=True, naming=lambda low: c_names(machine, low), sensor_struct=True)
        env = self.environment()
        return {f"{machine.name}_error.h": env.get_template("error.h.j2").render(ctx),
                f"{machine.name}_error.c": env.get_template("error.c.j2").render(ctx)}
