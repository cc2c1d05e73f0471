"""Target ``c``: ``<name>_error.h`` and ``<name>_error.c``, C99 for controllers.

No dynamic memory, no mutable globals, no I/O, only ``<math.h>``; the caller owns every buffer. The scalar
type is the macro ``<NAME>_REAL`` (double, or float with ``--float``, which also selects ``sinf`` and ``F``
literals so that ``-Wdouble-promotion`` stays quiet).
"""

from __future__ import annotations

from machinedsl.model import Machine
from machinedsl.targets.code import CodeTarget, Printed, reads
from machinedsl.targets.lowering import IRFunction, Lowered
from machinedsl.targets.options import COptions
from machinedsl.targets.printers import CPrinter, float_literal


def print_function(function: IRFunction, runtime: tuple[str, ...], real: str, float32: bool,
                   outputs: dict[str, str], prefix: str = "") -> Printed:
    """C statements: inputs read from ``in[]`` (and ``params[]``), temporaries ``const``, outputs by index.

    ``prefix`` goes before every local name (the HAL component's pins are macros of the inputs' names)."""
    used = reads(function, function.inputs)
    local = {n: prefix + n for n in used} | {st.name: prefix + st.name for st in function.temporaries}
    printer = CPrinter(local, float32_=float32)
    lines = [f"const {real} {local[n]} = in[{function.inputs.index(n)}];" for n in used if n not in runtime]
    lines += [f"const {real} {local[n]} = params[{runtime.index(n)}];" for n in used if n in runtime]
    lines += [f"const {real} {local[st.name]} = {printer.doprint(st.expr)};" for st in function.temporaries]
    lines += [f"{outputs[st.name]} = {printer.doprint(st.expr)};" for st in function.outputs]
    return Printed(function.name, used, tuple(lines), function.operations)


def c_functions(machine: Machine, low: Lowered, options: COptions, real: str, prefix: str = "") -> dict[str, Printed]:
    """The three functions' bodies, keyed error / nominal / compensate."""
    runtime = low.runtime_params
    error_out = {name: f"out[{k}]" for k, name in enumerate(("ex", "ey", "ez", "ea", "eb", "ec"))}
    nominal_out = {f"nominal_{c}": f"out[{k}]" for k, c in enumerate("xyz")}
    command_out = {f"cmd_{a}": f"cmd[{k}]" for k, a in enumerate(machine.axis_names)}
    return {
        "error": print_function(low.error, runtime, real, options.float32, error_out, prefix),
        "nominal": print_function(low.nominal, (), real, options.float32, nominal_out, prefix),
        "compensate": print_function(low.compensate, runtime, real, options.float32, command_out, prefix),
    }


class CTarget(CodeTarget):
    name = "c"
    identifier_language = "c"
    summary = "C99 <name>_error.h/.c: error, nominal position, compensated command; no malloc, only <math.h>"
    template_folder = "c"
    Options = COptions
    files = ("{name}_error.h", "{name}_error.c")

    def c_context(self, machine: Machine, options: COptions, prefix: str = "") -> dict:
        low = self.lowered(machine, options)
        ctx = self.context(machine, options, low)
        real = f"{machine.name}_real"
        suffix = "F" if options.float32 else ""
        ctx.update(
            banner=self.banner(machine, "/* ", " */"),
            real=real,
            scalar="float" if options.float32 else "double",
            functions=c_functions(machine, low, options, real, prefix),
            defaults=[float_literal(v) + suffix for v in low.param_defaults],
            input_default_list=[float_literal(low.input_defaults.get(n, 0.0)) + suffix for n in low.inputs],
        )
        return ctx

    def render(self, machine: Machine, options: COptions) -> dict[str, str]:
        ctx = self.c_context(machine, options)
        env = self.environment()
        return {f"{machine.name}_error.h": env.get_template("error.h.j2").render(ctx),
                f"{machine.name}_error.c": env.get_template("error.c.j2").render(ctx)}
