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

from machinedsl.model import Machine
from machinedsl.targets.code import CodeTarget, Printed, reads
from machinedsl.targets.lowering import IRFunction, Lowered
from machinedsl.targets.options import COptions
from machinedsl.targets.printers import CPrinter, float_literal, printed_functions


def print_function(function: IRFunction, runtime: tuple[str, ...], real: str, float32: bool,
                   outputs: dict[str, str], prefix: str = "", macro: str | None = None) -> Printed:
    """C statements: inputs read from ``in[]`` (and ``params[]``), temporaries ``const``, outputs by index.

    ``prefix`` goes before every local name (the HAL component's pins are macros of the inputs' names);
    ``macro`` (the C target: the machine's upper-case name) indexes by the enum names and prints for any scalar
    type (``CPrinter``)."""
    used = reads(function, function.inputs)
    local = {n: prefix + n for n in used} | {st.name: prefix + st.name for st in function.temporaries}
    printer = CPrinter(local, float32_=float32, macro=None if float32 else macro)
    slot = (lambda kind, n, k: f"{macro}_{kind}_{n}") if macro else (lambda kind, n, k: str(k))
    lines = [f"const {real} {local[n]} = in[{slot('IN', n, function.inputs.index(n))}];" for n in used if n not in runtime]
    lines += [f"const {real} {local[n]} = params[{slot('P', n, runtime.index(n))}];" for n in used if n in runtime]
    lines += [f"const {real} {local[st.name]} = {printer.doprint(st.expr)};" for st in function.temporaries]
    lines += [f"{outputs[st.name]} = {printer.doprint(st.expr)};" for st in function.outputs]
    return Printed(function.name, used, tuple(lines), function.operations)


def c_functions(machine: Machine, low: Lowered, options: COptions, real: str, prefix: str = "",
                macro: str | None = None) -> dict[str, Printed]:
    """The three functions' bodies, keyed error / nominal / compensate (``macro``: see ``print_function``)."""
    runtime = low.runtime_params
    out, cmd = (f"{macro}_OUT_", f"{macro}_CMD_") if macro else ("", "")
    error_out = {name: f"out[{out + name.upper() if macro else k}]" for k, name in enumerate(COMPONENT_NAMES)}
    nominal_out = {f"nominal_{c}": f"out[{k}]" for k, c in enumerate("xyz")}
    command_out = {f"cmd_{a}": f"cmd[{cmd + a if macro else k}]" for k, a in enumerate(machine.axis_names)}
    return {
        "error": print_function(low.error, runtime, real, options.float32, error_out, prefix, macro),
        "nominal": print_function(low.nominal, (), real, options.float32, nominal_out, prefix, macro),
        "compensate": print_function(low.compensate, runtime, real, options.float32, command_out, prefix, macro),
    }


COMPONENT_NAMES = ("ex", "ey", "ez", "ea", "eb", "ec")


class CTarget(CodeTarget):
    name = "c"
    identifier_language = "c"
    functions = printed_functions(CPrinter())
    summary = "C99 <name>_error.h/.c: error, nominal position, compensated command; no malloc, only <math.h>"
    template_folder = "c"
    Options = COptions
    files = ("{name}_error.h", "{name}_error.c")

    def c_context(self, machine: Machine, options: COptions, prefix: str = "", generic: bool = False) -> dict:
        """The template context; ``generic``: enum indices and code for any ``<NAME>_REAL`` (the C target)."""
        low = self.lowered(machine, options)
        ctx = self.context(machine, options, low)
        real = f"{machine.name}_real"
        macro = machine.name.upper() if generic and not options.float32 else None

        def literal(value: float) -> str:
            text = float_literal(value)
            return f"{macro}_C({text})" if macro else text + ("F" if options.float32 else "")

        ctx.update(
            banner=self.banner(machine, "/* ", " */"),
            real=real,
            scalar="float" if options.float32 else "double",
            functions=c_functions(machine, low, options, real, prefix, machine.name.upper() if generic else None),
            defaults=[literal(v) for v in low.param_defaults],
            input_default_list=[literal(low.input_defaults.get(n, 0.0)) for n in low.inputs],
            generic=macro is not None,
            output_slots=[n.upper() for n in COMPONENT_NAMES],
        )
        return ctx

    def render(self, machine: Machine, options: COptions) -> dict[str, str]:
        ctx = self.c_context(machine, options, prefix=f"{machine.name}_", generic=True)
        env = self.environment()
        return {f"{machine.name}_error.h": env.get_template("error.h.j2").render(ctx),
                f"{machine.name}_error.c": env.get_template("error.c.j2").render(ctx)}
