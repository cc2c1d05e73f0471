"""Target ``python``: one numpy module ``<name>_error.py``, vectorised over any broadcastable inputs."""

from __future__ import annotations

from collections.abc import Mapping

from machinedsl.escape import python_comment
from machinedsl.model import Machine
from machinedsl.targets.code import CodeTarget, Printed, input_location, reads
from machinedsl.targets.identifiers import PYTHON_BUILTINS, PYTHON_RESERVED
from machinedsl.targets.lowering import IRFunction, Lowered
from machinedsl.targets.namer import Claim, Names, Rules, assign
from machinedsl.targets.options import CodeOptions
from machinedsl.targets.printers import NumpyPrinter, float_literal, printed_functions

#: points per block of the generated functions (``BLOCK``): 1024 doubles are 8 KiB an array, so the arrays alive
#: at once stay in the CPU cache; measured in benchmarks/python_target.py
BLOCK = 1024


def released(function: IRFunction) -> list[list[str]]:
    """For each statement, the temporaries it is the last to read: deleted right after it, so that few arrays are
    alive at once (the outputs and inputs are kept)."""
    temporaries = {st.name for st in function.temporaries}
    last: dict[str, int] = {}
    for i, st in enumerate(function.statements):
        for name in st.names_read:
            if name in temporaries:
                last[name] = i
    out: list[list[str]] = [[] for _ in function.statements]
    for name, i in last.items():
        out[i].append(name)
    return [sorted(names) for names in out]


#: what generated Python cannot name a variable: keywords, builtins, the module it imports
PYTHON_RULES = Rules("Python", reserved=PYTHON_RESERVED | PYTHON_BUILTINS | {"numpy"},
                     problem=lambda n: "is a Python special (dunder) name" if n.startswith("__") and n.endswith("__")
                     else None)
#: the template's own names that function bodies read (module globals and locals of compensate())
OWN_NAMES = ("AXES", "out", "name", "k")


def python_names(machine: Machine, low: Lowered) -> Names:
    """Every name of the module from one namer: the inputs (the functions' arguments: kept, or refused), the
    ``params`` argument, then the template's own names, the outputs and every statement's variable (renamed
    ``NAME_2`` … where an input took the name: a param ``cmd_X`` or ``AXES``)."""
    claims = [Claim(f"in:{n}", n, True, f"input '{n}'", input_location(machine, n)) for n in machine.inputs]
    if low.runtime_params:
        claims.append(Claim("own:params", "params", True, "the argument 'params' of the generated functions"))
    if low.lags:
        claims.append(Claim("own:lags", "lags", True, "the argument 'lags' of the generated functions"))
        claims.append(Claim("own:Lags", "Lags"))
    claims += [Claim(f"own:{n}", n) for n in OWN_NAMES]
    claims += [Claim(f"var:{lag.name}", lag.name.lstrip("_")) for lag in low.lags]
    functions = (low.error, low.nominal, low.compensate)
    claims += [Claim(f"out:{st.name}", st.name) for f in functions for st in f.outputs]
    claims += [Claim(f"var:{p}", p) for p in low.runtime_params]
    claims += [Claim(f"var:{st.name}", st.name) for f in functions for st in f.temporaries]
    return assign(PYTHON_RULES, claims, "python")


def variable_names(names: Names) -> dict[str, str]:
    """IR name of a symbol (an input, a runtime parameter, a temporary) -> its Python spelling, for the printer."""
    return {k.split(":", 1)[1]: v for k, v in names.spelling.items() if k.startswith(("in:", "var:"))}


def output_names(names: Names) -> dict[str, str]:
    """IR name of an output (``ex``, ``nominal_x``, ``cmd_X``) -> the variable it is assigned to."""
    return {k[4:]: v for k, v in names.spelling.items() if k.startswith("out:")}


def print_function(function: IRFunction, runtime: tuple[str, ...], printed: dict | None = None,
                   names: Mapping[str, str] | None = None, params: str = "params",
                   outputs: Mapping[str, str] | None = None) -> Printed:
    """Statements ``name = expr`` (numpy), runtime parameters unpacked from ``params`` first; each temporary is
    deleted after its last use. ``printed`` (expression -> text) may be shared between the functions of a
    module: the same statement (a spline term's value in error() and compensate()) is printed once (the
    functions share one ``names``: IR name -> spelling, from ``python_names``; ``outputs``: the outputs')."""
    names = dict(names or {})
    spell = lambda n: names.get(n, n)  # noqa: E731
    target = {st.name: (outputs or {}).get(st.name, st.name) for st in function.outputs}
    printer = NumpyPrinter(names)
    printed = {} if printed is None else printed
    lines = [f"{spell(p)} = {params}[{runtime.index(p)}]" for p in reads(function, runtime)]
    for st, done in zip(function.statements, released(function)):
        text = printed.get(st.expr)
        if text is None:
            text = printed[st.expr] = printer.doprint(st.expr)
        lines.append(f"{target[st.name] if st.name in target else spell(st.name)} = {text}")
        if done:
            lines.append(f"del {', '.join(sorted(spell(n) for n in done))}")
    return Printed(function.name, reads(function, function.inputs), tuple(lines), function.operations)


def signature(inputs: tuple[str, ...], defaults: dict[str, float], runtime: bool, sensors: tuple[str, ...] = (),
              with_params: bool = True, required: tuple[str, ...] = ()) -> str:
    """``X, Y, Z, dir_Y=1.0, L=120.0[, params=PARAMS_DEFAULT]``: axes required, the rest with defaults; from the first
    sensor on the arguments are keyword-only (``*, T_spindle, L=120.0``): a sensor is required, it has no default;
    ``required``: more keyword-only arguments without a default (``lags``)."""
    args = [n if n not in defaults else f"{n}={float_literal(defaults[n])}" for n in inputs]
    if sensors:
        first = min(inputs.index(s) for s in sensors)
        args.insert(first, "*")
    args += list(required)
    if runtime and with_params:
        args.append("params=PARAMS_DEFAULT")
    return ", ".join(args)


class PythonTarget(CodeTarget):
    name = "python"
    keeps_state = True  # a lag of a sensor: the class Lags, kept by the caller
    identifier_language = "python"
    functions = printed_functions(NumpyPrinter())
    summary = "numpy module <name>_error.py: error(), nominal_position(), compensate(), vectorised"
    template_folder = "python"
    files = ("{name}_error.py",)

    def render(self, machine: Machine, options: CodeOptions) -> dict[str, str]:
        low = self.lowered(machine, options)
        runtime = low.runtime_params
        ctx = self.context(machine, options, low)
        printed: dict = {}
        spelled = python_names(machine, low)
        names = variable_names(spelled)
        outs = output_names(spelled)
        params = spelled.get("own:params", "params")
        lags = spelled.get("own:lags", "lags")
        members = [lag.name.lstrip("_") for lag in low.lags]
        lag_sensors = list(dict.fromkeys(lag.sensor for lag in low.lags))
        ctx.update(
            lag_argument=lags if low.lags else None,
            lag_class=spelled.get("own:Lags", "Lags"),
            lag_states=[(member, lag.sensor, float_literal(lag.tau), machine.sensor(lag.sensor).unit)
                        for member, lag in zip(members, low.lags)],
            lag_sensors=lag_sensors,
            banner=self.banner(machine, "# ", escape=python_comment),
            error=print_function(low.error, runtime, printed, names, params, outs),
            nominal=print_function(low.nominal, (), printed, names, params, outs),
            compensate=print_function(low.compensate, runtime, printed, names, params, outs),
            own={n: spelled[f"own:{n}"] for n in OWN_NAMES},
            returns={f.name: [outs[st.name] for st in f.outputs] for f in (low.error, low.nominal, low.compensate)},
            signature=signature(tuple(machine.inputs), low.input_defaults, bool(runtime), low.sensors,
                                required=(lags,) if low.lags else ()),
            nominal_signature=signature(low.nominal.inputs, low.input_defaults, bool(runtime), with_params=False),
            defaults=[float_literal(v) for v in low.param_defaults],
            block=BLOCK,
            arguments="".join(f"{n}, " for n in machine.inputs) + "".join(f"{lags}.{m}, " for m in members),
            params_argument=", params" if runtime else "",
            block_signature=", ".join(list(machine.inputs) + [names.get(lag.name, lag.name) for lag in low.lags]
                                      + (["params"] if runtime else [])),
            nominal_arguments="".join(f"{n}, " for n in low.nominal.inputs),
            nominal_block_signature=", ".join(low.nominal.inputs),
        )
        text = self.environment().get_template("error.py.j2").render(ctx)
        return {f"{machine.name}_error.py": text}
