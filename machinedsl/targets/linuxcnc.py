"""Target ``linuxcnc``: rs274ngc subroutines for LinuxCNC's interpreter.

``<name>_error.ngc``: ``o<<name>_error> call [in1] [in2] ...`` (the inputs as positional arguments, #1, #2, ...
in ``INPUTS`` order) sets ``#<_ex> #<_ey> #<_ez>`` (µm) and ``#<_ea> #<_eb> #<_ec>`` (µrad).
``<name>_comp.ngc``: ``o<<name>_comp> call [...]`` sets the compensated commands ``#<_c_X>`` ... (file units).
With ``--runtime-params`` the error parameters are the global parameters ``#<_<name>_<SYMBOL>>``, set to the
file's values by ``o<<name>_params> call`` (``<name>_params.ngc``); change them there or in MDI.
Sensors are not arguments: each sub reads a sensor's value (its declared unit) from a numbered parameter,
``#3000``, ``#3001``, ... in the machine's order (``--sensor-params N`` moves the first), which the program sets
before the call (e.g. from ``M66 E.. L0``: ``#3000 = #5399``); each file's header says which holds which. A sensor
with a declared range is checked first: outside it (an unset parameter reads 0) the sub aborts the program, saying so.

rs274ngc specifics handled in the lowering: SIN/COS take degrees (the deg -> rad factors cancel exactly),
numbers carry no exponent, a line stays within 255 characters (long statements are split into temporaries),
piecewise models (splines) become ``o<n> if / elseif / else / endif`` blocks. Locals are ``#<m_...>``.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from machinedsl.errors import Diagnostic, Location, MachineDSLError, MachineFileError
from machinedsl.escape import ngc_comment
from machinedsl.model import Machine
from machinedsl.targets.code import CodeTarget, input_location, reads, refuse_input
from machinedsl.targets.lowering import IRFunction, degree_functions, hoist_piecewise, limit_size
from machinedsl.targets.namer import Claim, Names, Rules, assign
from machinedsl.targets.options import CodeOptions, option
from machinedsl.targets.printers import NgcPrinter, deeper_than, fixed_literal

MAX_ARGUMENTS = 30  # o<sub> call takes #1..#30
LINE_LIMIT = 255  # rs274ngc: 'Command too long' beyond
MAX_LINE = 200  # rs274ngc reads lines of up to 255 characters; keep a margin for the assignment
#: rs274ngc's functions, by the sympy function they print (the lowering writes sin / cos as sind / cosd)
FUNCTIONS = {"sind": "SIN", "cosd": "COS", "exp": "EXP", "log": "LN", "Abs": "ABS", "sqrt": "SQRT"}


#: rs274ngc's numbered parameters free for a program (#1..#30 are a sub's arguments, #5000 up the interpreter's)
FREE_PARAMETERS = (31, 5000)


@dataclass(frozen=True)
class NgcOptions(CodeOptions):
    """rs274ngc: where the sensor values are read from as well."""

    sensor_params: int = option(3000, "first numbered parameter holding a sensor's value (#N, #N+1, ... in the "
                                      f"machine's sensor order, each in its declared unit), {FREE_PARAMETERS[0]} .. "
                                      f"{FREE_PARAMETERS[1]}; e.g. --sensor-params 3100: the first sensor in #3100",
                                metavar="N")

    def check(self) -> None:
        super().check()
        low, high = FREE_PARAMETERS
        if not low <= self.sensor_params <= high:
            raise MachineDSLError(f"--sensor-params {self.sensor_params}: the sensors need free numbered parameters, "
                                  f"#{low} .. #{high}")


def sensor_parameters(sensors: tuple[str, ...], first: int) -> dict[str, str]:
    """Sensor -> the numbered parameter a sub reads it from (``#3000`` ...); refused past the free ones."""
    last = first + len(sensors) - 1
    if sensors and last > FREE_PARAMETERS[1]:
        raise MachineDSLError(f"--sensor-params {first}: {len(sensors)} sensors need #{first} .. #{last}, past the "
                              f"free numbered parameters (#{FREE_PARAMETERS[0]} .. #{FREE_PARAMETERS[1]})")
    return {name: f"#{first + k}" for k, name in enumerate(sensors)}


def sensor_guards(machine: Machine, params: dict[str, str], first_label: int) -> list[str]:
    """For every sensor with a declared range: abort the program when its parameter is outside it (an unset
    parameter reads 0, which would compensate as if at 0 degC): ``o100 if [[#3000 LT 15.0] OR [#3000 GT 60.0]]``,
    ``(abort, ...)``, ``o100 endif``. Labels from ``first_label``, one per guard."""
    lines: list[str] = []
    for name, param in params.items():
        sensor = machine.sensor(name)
        if sensor.range is None:
            continue
        low, high = (fixed_literal(float(v)) for v in sensor.range)
        label = first_label + len(lines) // 3
        lines += [f"o{label} if [[{param} LT {low}] OR [{param} GT {high}]]",
                  f"  (abort, sensor {name} reads {param} {sensor.unit}, outside its range {low} .. {high}: set it "
                  "before the call)",
                  f"o{label} endif"]
    return lines


#: rs274ngc's named parameters ``#<name>`` ignore case: ``#<m_EXU>`` and ``#<m_EXu>`` are one variable
NGC_RULES = Rules("rs274ngc", fold=str.lower)


def local_name(name: str) -> str:
    """The wanted spelling of a statement's local parameter (``_t0`` -> ``m_t0``, ``EXX`` -> ``m_EXX``)."""
    return f"m{name if name.startswith('_') else '_' + name}"


def ngc_names(machine: Machine, low, functions: tuple[IRFunction, ...], components) -> Names:
    """Every named parameter the subs use, from one namer (case folded): the error globals ``_ex`` …, the
    commands ``_c_<AXIS>``, the runtime parameters ``_<name>_<SYMBOL>`` and the locals ``m_…`` of the statements."""
    claims = [Claim(f"out:{c}", f"_{c}") for c, _ in components]
    claims += [Claim(f"out:cmd_{a}", f"_c_{a}") for a in machine.axis_names]
    claims += [Claim(f"param:{p}", f"_{machine.name}_{p}") for p in low.runtime_params]
    claims += [Claim(f"local:{st.name}", local_name(st.name)) for f in functions for st in f.temporaries]
    return assign(NGC_RULES, claims, "linuxcnc")


def ngc_lines(function: IRFunction, names: dict[str, str], outputs: dict[str, str], first_label: int,
              locals_: Names | None = None) -> list[str]:
    """rs274ngc statements of a lowered function (after hoist_piecewise / limit_size): ``names`` the inputs'
    parameters, ``outputs`` the outputs', ``locals_`` the temporaries' (from ``ngc_names``)."""
    def name_of(st_name: str) -> str:
        if locals_ is not None:
            return f"#<{locals_[f'local:{st_name}']}>"
        return f"#<{local_name(st_name)}>"

    temporaries = {st.name: name_of(st.name) for st in function.temporaries}
    printer = NgcPrinter({**names, **temporaries}, functions=FUNCTIONS)
    targets = {**temporaries, **{st.name: outputs[st.name] for st in function.outputs}}
    lines: list[str] = []
    label = first_label
    for st in function.statements:
        target = targets[st.name]
        if isinstance(st.expr, sp.Piecewise):
            for k, (e, c) in enumerate(st.expr.args):
                if c == sp.true:
                    lines.append(f"o{label} else" if k else "")
                else:
                    lines.append(f"o{label} {'elseif' if k else 'if'} {printer.doprint(c)}")
                lines.append(f"  {target} = {printer.doprint(e)}")
            lines.append(f"o{label} endif")
            label += 1
        else:
            lines.append(f"{target} = {printer.doprint(st.expr)}")
    return [line for line in lines if line]


def _fits(expr: sp.Expr) -> bool:
    if deeper_than(expr, 40):
        return False
    return len(NgcPrinter(functions=FUNCTIONS).doprint(expr)) <= MAX_LINE


def check_line_length(machine: Machine, files: dict[str, str]) -> None:
    """Refuse, at the longest name in it, a line over rs274ngc's limit: comments are wrapped and expressions
    split, so only a very long name (an axis, param or term of ~100 characters) can make one."""
    for fname, text in files.items():
        for number, line in enumerate(text.splitlines(), start=1):
            if len(line.encode("utf-8")) > LINE_LIMIT:
                names = [n for n in (*machine.inputs, *(t.name for t in machine.terms)) if n in line]
                name = max(names, key=len, default=machine.name)
                term = next((t for t in machine.terms if t.name == name), None)
                where = term.location if term is not None else input_location(machine, name)
                raise MachineFileError([Diagnostic(where or Location(machine.path, 1, 1),
                                                   f"cannot generate linuxcnc code: the name {name[:40]}... "
                                                   f"({len(name)} characters) makes line {number} of {fname} longer "
                                                   f"than the {LINE_LIMIT} characters rs274ngc reads — shorten it")])


class LinuxCNCTarget(CodeTarget):
    name = "linuxcnc"
    summary = "rs274ngc subroutines <name>_error.ngc (#<_ex>..) and <name>_comp.ngc (#<_c_X>..) for LinuxCNC"
    template_folder = "linuxcnc"
    files = ("{name}_error.ngc", "{name}_comp.ngc", "{name}_params.ngc")  # params only with --runtime-params
    degrees = True
    functions = degree_functions(FUNCTIONS)
    Options = NgcOptions

    def render(self, machine: Machine, options: NgcOptions) -> dict[str, str]:
        low = self.lowered(machine, options)
        ctx = self.context(machine, options, low)
        arguments = low.positional
        names = {n: f"#{k + 1}" for k, n in enumerate(arguments)}
        sensor_params = sensor_parameters(low.sensors, options.sensor_params)
        names.update(sensor_params)
        if len(arguments) > MAX_ARGUMENTS:
            raise refuse_input(machine, arguments[MAX_ARGUMENTS],
                               f"cannot generate linuxcnc code: rs274ngc takes at most {MAX_ARGUMENTS} arguments, "
                               f"machine {machine.name} has {len(arguments)} inputs ({arguments[MAX_ARGUMENTS]} "
                               "is the first too many) — use the python or c target")
        def prepare(function: IRFunction) -> IRFunction:
            return limit_size(hoist_piecewise(function), _fits)

        error = prepare(low.error)
        compensate = prepare(low.compensate)
        spelled = ngc_names(machine, low, (error, compensate), ctx["components"])
        params = {p: f"#<{spelled[f'param:{p}']}>" for p in low.runtime_params}
        names.update(params)
        error_out = {c: f"#<{spelled[f'out:{c}']}>" for c, _ in ctx["components"]}
        command_out = {f"cmd_{a}": f"#<{spelled[f'out:cmd_{a}']}>" for a in machine.axis_names}
        guards = sensor_guards(machine, sensor_params, 100)
        first = 100 + len(guards) // 3
        ctx.update(
            banner=self.banner(machine, "; ", escape=ngc_comment),
            error_lines=guards + ngc_lines(error, names, error_out, first, spelled),
            comp_lines=guards + ngc_lines(compensate, names, command_out, first, spelled),
            error_globals=list(error_out.values()),
            command_globals=[command_out[f"cmd_{a}"] for a in machine.axis_names],
            error_reads=reads(error, low.inputs),
            params=[(params[p], fixed_literal(v)) for p, v in zip(low.runtime_params, low.param_defaults)],
            args=" ".join(f"[{n}]" for n in arguments),
            sensor_params=[(sensor_params[s.name], s) for s in ctx["sensors"]],
        )
        env = self.environment()
        files = {f"{machine.name}_error.ngc": env.get_template("error.ngc.j2").render(ctx),
                 f"{machine.name}_comp.ngc": env.get_template("comp.ngc.j2").render(ctx)}
        if low.runtime_params:
            files[f"{machine.name}_params.ngc"] = env.get_template("params.ngc.j2").render(ctx)
        check_line_length(machine, files)
        return files
