"""Lowering: from a machine's derivation to straight-line functions every code target prints.

The pipeline (shared by all code targets):

1. ``model_expressions`` builds, as sympy expressions of the generated functions' inputs, the first-order
   error (ex, ey, ez in µm; ea, eb, ec in µrad; docs/conventions.md), the nominal tool position in the workpiece
   frame (file length unit) and the compensated command of every axis.
2. ``lower_function`` flattens the outputs of one function to scalars (optionally turns trigonometry into
   degree functions for rs274ngc / Fanuc; numbers stay exact, the printers write them as floating-point
   literals) and runs ONE ``sympy.cse`` over all outputs
   together, giving an ``IRFunction``: inputs, temporaries in evaluation order, outputs, operation count.
3. A target prints each statement with a sympy code printer (``machinedsl.targets.printers``) and lays the
   text out with its Jinja templates.

Compensated command (``compensate``): the axis positions q' that put the tool where the nominal machine puts
it at the commanded q. Position is corrected through the linear axes: with the rotary axes held, the
nominal position is affine in the linear axes, with Jacobian J (3 × n_linear, exact). First order
q₁ = q − J⁺ e(q), then one fixed-point iteration q' = q − J⁺ e(q₁), J⁺ = (JᵀJ)⁻¹Jᵀ (the inverse for three
linear axes; least squares for fewer, e.g. a two-axis grinder cannot correct ey). Orientation is left
alone: no shipped machine has three rotary axes that could fix it, and correcting only two of three
components would trade orientation for position. A machine without linear axes gets its commands back
unchanged (``CompensationPlan.axes`` is empty) and the targets say so in a comment.

Error-parameter values: without ``runtime_params`` the file's known values (overridden by
``CodeOptions.values``) are put in as constants; a parameter with no value is an error (MachineDSLError),
never silently zero. With ``runtime_params`` every error parameter (``machine.parameters`` order) is an
input of the functions, with the known values (else 0) as defaults.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import sympy as sp

from machinedsl.errors import MachineDSLError
from machinedsl.kinematics.chain import axis_symbol
from machinedsl.kinematics.derive import (
    COMPONENT_NAMES,
    TIME_SYMBOL,
    derive,
    direction_symbol,
    parameter_symbols,
    pose_jacobian,
    second_order_error,
    term_symbol,
    tidy,
)
from machinedsl.kinematics.lags import LagInput, lag_inputs
from machinedsl.model import Machine
from machinedsl.targets.functions import term_values_for
from machinedsl.targets.operations import operation_count
from machinedsl.targets.options import CodeOptions

TEMP_PREFIX = "_t"


class sind(sp.Function):  # noqa: N801 - printed as SIN[...] by the degree-trig printers
    """sin of an angle in degrees (rs274ngc and Fanuc Macro B have no radian trigonometry)."""

    nargs = 1


class cosd(sp.Function):  # noqa: N801
    """cos of an angle in degrees."""

    nargs = 1


def degree_functions(table: Mapping[str, str]) -> frozenset[str]:
    """The functions of a term's value that a degree-trigonometry target prints with its printer's ``table``
    (sympy name -> the language's): sin and cos where it has ``sind`` / ``cosd``, and Piecewise (as IF blocks)."""
    return frozenset({"sind": "sin", "cosd": "cos"}.get(name, name) for name in table) | {"Piecewise"}


@dataclass(frozen=True)
class Statement:
    """One assignment ``name = expr`` of straight-line code."""

    name: str
    expr: sp.Expr

    @cached_property
    def names_read(self) -> frozenset[str]:
        """The names of the symbols the right-hand side reads (found once: sympy walks the whole tree for
        ``free_symbols`` every time, and a spline's statement has thousands of nodes)."""
        return frozenset(s.name for s in self.expr.free_symbols)


@dataclass(frozen=True)
class IRFunction:
    """A straight-line function: temporaries in evaluation order, then outputs (each a Statement)."""

    name: str
    inputs: tuple[str, ...]
    temporaries: tuple[Statement, ...]
    outputs: tuple[Statement, ...]
    operations: int

    @property
    def statements(self) -> tuple[Statement, ...]:
        return self.temporaries + self.outputs


@dataclass(frozen=True)
class CompensationPlan:
    """Which axes the compensation moves (``axes``, the linear ones) and which it holds."""

    axes: tuple[str, ...]
    held: tuple[str, ...]


@dataclass(frozen=True)
class ModelExpressions:
    """The three functions' outputs as sympy expressions of the inputs (and runtime parameters)."""

    error: tuple[sp.Expr, ...]  # ex, ey, ez (µm), ea, eb, ec (µrad), in term symbols (EXX, ...)
    values: dict[str, sp.Expr]  # each used term's value in the inputs (and runtime parameters)
    nominal: tuple[sp.Expr, ...]  # x, y, z of the tool in the workpiece frame, file length unit
    command: tuple[sp.Expr, ...]  # compensated command per axis, machine order, file units
    stages: dict[str, sp.Expr]  # intermediate values the commands read (q₁ of the fixed-point iteration)
    plan: CompensationPlan


@dataclass(frozen=True)
class Lowered:
    """Everything a code target prints, for one machine and one set of options."""

    machine: Machine
    inputs: tuple[str, ...]  # machine.inputs
    input_defaults: dict[str, float]  # dir_* = 1, t = 0, params = the file's values; never a sensor (none has one)
    runtime_params: tuple[str, ...]  # error-parameter symbols that are inputs (--runtime-params), else ()
    param_defaults: tuple[float, ...]  # their default values (known, else 0)
    error: IRFunction
    nominal: IRFunction
    compensate: IRFunction
    plan: CompensationPlan
    #: the sensors some term depends on (``machine.used_sensors``): inputs without a default, in ``inputs`` order
    sensors: tuple[str, ...] = ()
    #: the lagged sensors some term uses (``lag(tau=T) of=SENSOR``): inputs (``_lag_...``, last in ``inputs``) whose
    #: values a target that keeps state computes from the sensor (only the HAL component does)
    lags: tuple[LagInput, ...] = ()

    @property
    def positional(self) -> tuple[str, ...]:
        """The inputs that are not sensors (nor lags), in order (what targets that read sensors elsewhere take as
        arguments)."""
        lagged = {lag.name for lag in self.lags}
        return tuple(n for n in self.inputs if n not in self.sensors and n not in lagged)


def input_symbols(machine: Machine) -> dict[str, sp.Symbol]:
    """The symbol of every generated function's input, by input name (machine.inputs order)."""
    out: dict[str, sp.Symbol] = {}
    for name in machine.inputs:
        if name in machine.axis_names:
            out[name] = axis_symbol(name)
        elif name.startswith("dir_") and name[4:] in machine.axis_names:
            out[name] = direction_symbol(name[4:])
        elif name == "t":
            out[name] = TIME_SYMBOL
        else:
            out[name] = sp.Symbol(name, real=True)
    return out


def input_defaults(machine: Machine) -> dict[str, float]:
    """Default values of the non-axis inputs: dir_* = +1, t = 0 s, params = the file's values. A sensor has none:
    its value is the machine's state, never guessed (docs/thermal.md)."""
    out: dict[str, float] = {}
    for name in machine.inputs:
        if name.startswith("dir_") and name[4:] in machine.axis_names:
            out[name] = 1.0
        elif name == "t":
            out[name] = 0.0
    for p in machine.params:
        out[p.name] = float(p.value)
    return out


def parameter_values(machine: Machine, options: CodeOptions) -> dict[str, float]:
    """Known error-parameter values by symbol: the file's, overridden by ``options.values``."""
    values = {p.symbol: float(p.value) for p in machine.parameters if p.value is not None}
    given = dict(options.values or {})
    unknown = sorted(set(given) - {p.symbol for p in machine.parameters})
    if unknown:
        raise MachineDSLError(f"unknown error parameters: {', '.join(unknown)}")
    values.update({k: float(v) for k, v in given.items()})
    return values


def _missing_values_message(machine: Machine, missing: Sequence[str]) -> str:
    shown = ", ".join(missing[:6]) + (", ..." if len(missing) > 6 else "")
    return (f"{machine.name}: {len(missing)} of {len(machine.parameters)} error parameters have no value ({shown}); "
            f"generate from a fitted file (machinedsl fit FILE DATA.csv -o FITTED.machine) or pass --runtime-params "
            f"to load them at start-up")


def compensation_plan(machine: Machine) -> CompensationPlan:
    linear = tuple(j.axis for j in machine.axes if j.is_linear and machine.axis_side(j.axis).acts)
    held = tuple(a for a in machine.axis_names if a not in linear)
    return CompensationPlan(linear, held)


def _pythagoras(expr: sp.Expr) -> sp.Expr:
    """``expr`` expanded with sin² -> 1 − cos²: enough to reduce the Gram matrix of rotated unit directions to
    numbers, at a small part of ``trigsimp``'s cost (seconds on a five-axis machine)."""
    if not expr.has(sp.sin, sp.cos):
        return expr
    return sp.expand(sp.expand(expr).replace(
        lambda e: e.is_Pow and isinstance(e.base, sp.sin) and e.exp.is_Integer and e.exp >= 2,
        lambda e: (1 - sp.cos(e.base.args[0]) ** 2) ** (e.exp // 2) * e.base ** (e.exp % 2)))


def _pseudo_inverse(jac: sp.Matrix) -> sp.Matrix:
    """(JᵀJ)⁻¹Jᵀ of a small symbolic matrix, entries simplified (J's entries are short trigonometric terms).

    JᵀJ is the Gram matrix of the linear axes' directions in the workpiece frame: numbers when they are rotated
    together, which ``_pythagoras`` finds; ``trigsimp`` only where trigonometry is left."""
    jtj = (jac.T * jac).applyfunc(_pythagoras)
    if any(e.has(sp.sin, sp.cos) for e in jtj):
        jtj = jtj.applyfunc(sp.trigsimp)
        inverse = jtj.adjugate().applyfunc(sp.trigsimp) / sp.trigsimp(jtj.det())
    else:
        inverse = jtj.adjugate() / jtj.det()
    return (inverse * jac.T).applyfunc(sp.cancel)


def model_expressions(machine: Machine, options: CodeOptions, functions: frozenset[str] | None = None,
                      target: str = "") -> tuple[ModelExpressions, tuple[str, ...], tuple[float, ...]]:
    """Error, nominal position and compensated command of ``machine`` (see module docstring).

    ``functions``: the sympy functions the ``target``'s language prints (None: any); each term's value is written
    with them (``targets.functions``: the term models define what the target lacks).

    The error is Σ column_k · value_k with each term's value a stage of its own (named as the term, e.g.
    ``EXX``): the columns stay short products of trigonometric terms, and the models (splines are Piecewise)
    are never multiplied into them. Returns the expressions, the runtime parameter symbols (empty unless
    ``options.runtime_params``) and their defaults.
    """
    derivation = derive(machine)
    symbols = parameter_symbols(machine)
    known = parameter_values(machine, options)
    if options.runtime_params:
        runtime = tuple(p.symbol for p in machine.parameters)
        defaults = tuple(known.get(p.symbol, 0.0) for p in machine.parameters)
        fill: dict[sp.Symbol, sp.Expr] = {}
    else:
        missing = [p.symbol for p in machine.parameters if p.symbol not in known]
        if missing:
            raise MachineDSLError(_missing_values_message(machine, missing))
        fill = {symbols[name]: sp.Float(value, 17) for name, value in sorted(known.items())}
        runtime, defaults = (), ()
    error = derivation.error
    used = sorted({s.name for e in error for s in e.free_symbols})
    values = {t.name: derivation.term_values[t.name].xreplace(fill) for t in machine.terms if t.name in used}
    values = term_values_for(machine, values, functions, target)
    nominal = tuple(derivation.nominal[i, 3] for i in range(3))
    plan = compensation_plan(machine)
    stages, command = _compensated_command(machine, error, values, plan)
    # with order 2 (the default) the error output carries the second-order terms, staged per insertion; the
    # compensated command keeps first order plus its fixed-point iteration
    if options.order == 1:
        error_stages = dict(values)
    else:
        second, error = second_order_error(derivation)
        error_stages = {**values, **second}
    exprs = ModelExpressions(tuple(error), error_stages, nominal, command, stages, plan)
    return exprs, runtime, defaults


def _compensated_command(machine: Machine, error: Sequence[sp.Expr], values: Mapping[str, sp.Expr],
                         plan: CompensationPlan) -> tuple[dict[str, sp.Expr], tuple[sp.Expr, ...]]:
    """q' = q − J⁺ e(q₁), q₁ = q − J⁺ e(q): linear axes corrected for the position error, the others held.

    Returns the stages (term values at q by term name, q₁ as ``_q1_<AXIS>``, term values at q₁ as
    ``_q1_<TERM>``) and the commands, which read them as symbols.
    """
    axes = [axis_symbol(a) for a in machine.axis_names]
    if not plan.axes:
        return {}, tuple(axes)
    jac = pose_jacobian(machine)
    cols = [machine.axis_names.index(a) for a in plan.axes]
    j_lin = sp.Matrix([[jac[r, c] for c in cols] for r in range(3)]).applyfunc(tidy)
    gain = _pseudo_inverse(j_lin) / machine.units.length_to_um  # µm of error -> axis units of correction
    e_pos = sp.Matrix(error[:3])
    first = gain * e_pos
    stages: dict[str, sp.Expr] = dict(values)
    stages.update({f"_q1_{a}": axis_symbol(a) - first[k] for k, a in enumerate(plan.axes)})
    moved = {axis_symbol(a): sp.Symbol(f"_q1_{a}", real=True) for a in plan.axes}
    moved_terms = {term_symbol(name): sp.Symbol(f"_q1_{name}", real=True) for name in values}
    stages.update({f"_q1_{name}": _renamed(value, moved) if value.has(sp.Piecewise) else value.xreplace(moved)
                   for name, value in values.items()})
    second = gain * e_pos.xreplace({**moved, **moved_terms})
    out = list(axes)
    for k, c in enumerate(cols):
        out[c] = axes[c] - second[k]
    return stages, tuple(out)


def _renamed(expr: sp.Basic, symbols: Mapping[sp.Symbol, sp.Symbol], done: dict | None = None) -> sp.Basic:
    """``expr`` with symbols replaced by other, new symbols, the tree kept as it is (sums and products are not
    evaluated again): ``xreplace`` would re-flatten every product of a spline's piecewise cubic (a second or more
    on a five-axis machine) to get the same terms back, as no new symbol can combine with an old one."""
    done = {} if done is None else done
    if expr in symbols:
        return symbols[expr]
    if not expr.args:
        return expr
    hit = done.get(expr)
    if hit is None:
        args = tuple(_renamed(a, symbols, done) for a in expr.args)
        if args == expr.args:
            hit = expr
        elif isinstance(expr, (sp.Add, sp.Mul, sp.Pow)):
            hit = expr.func(*args, evaluate=False)
        else:
            hit = expr.func(*args)
        done[expr] = hit
    return hit


def _to_degree_trig(expr: sp.Expr, rad_per_deg: sp.Expr) -> sp.Expr:
    """sin(u) -> sind(u·180/π) (exact: π cancels against the file's deg -> rad factor)."""
    return expr.replace(lambda e: isinstance(e, (sp.sin, sp.cos)),
                        lambda e: (sind if isinstance(e, sp.sin) else cosd)(e.args[0] / rad_per_deg))


def _prepare(expr: sp.Expr, degrees: bool) -> sp.Expr:
    expr = sp.sympify(expr)
    return _to_degree_trig(expr, sp.pi / 180) if degrees else expr


def _ordered(statements: Sequence[Statement]) -> tuple[Statement, ...]:
    """Statements in an order where each reads only inputs and earlier statements (stable: earliest first)."""
    defined = {s.name for s in statements}
    needs = {i: s.names_read & defined for i, s in enumerate(statements)}
    done: set[str] = set()
    out: list[Statement] = []
    ready = [i for i in range(len(statements)) if not needs[i]]
    heapq.heapify(ready)
    waiting = {i for i in needs if needs[i]}
    while ready:
        i = heapq.heappop(ready)
        out.append(statements[i])
        done.add(statements[i].name)
        for j in sorted(waiting):
            if needs[j] <= done:
                waiting.discard(j)
                heapq.heappush(ready, j)
    if waiting:
        raise RuntimeError("cyclic statements in lowering")  # pragma: no cover - cse never makes cycles
    return tuple(out)


def lower_function(name: str, outputs: Mapping[str, sp.Expr], inputs: Sequence[str], degrees: bool = False,
                   stages: Mapping[str, sp.Expr] | None = None, whole: Sequence[str] = (),
                   memo: dict[sp.Basic, int] | None = None) -> IRFunction:
    """Flatten, convert numbers, one CSE over all outputs (and stage values) together -> IRFunction.

    ``stages`` are named intermediate values the outputs may read as symbols; they become temporaries. The
    stages named in ``whole`` stay out of the CSE (statements as they are). Temporaries of the CSE are named
    _t0, _t1, ...; everything is deterministic (canonical CSE order, stable topological order). ``memo``: operation
    counts by node, shared between the functions of one machine (``operation_count``).
    """
    stages = dict(stages or {})
    kept = [Statement(n, _prepare(e, degrees)) for n, e in stages.items() if n in whole]
    stages = {n: e for n, e in stages.items() if n not in whole}
    exprs = [_prepare(e, degrees) for e in list(stages.values()) + list(outputs.values())]
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols(TEMP_PREFIX, real=True), order="canonical")
    k = len(stages)
    staged = kept + [Statement(n, e) for n, e in zip(stages, reduced[:k])]
    temporaries = _ordered(staged + [Statement(str(s), e) for s, e in replacements])
    outs = tuple(Statement(n, e) for n, e in zip(outputs, reduced[k:]))
    return _function(name, inputs, _needed(temporaries, outs), outs, memo)


def _function(name: str, inputs: Sequence[str], temporaries: Sequence[Statement], outputs: Sequence[Statement],
              memo: dict[sp.Basic, int] | None = None) -> IRFunction:
    operations = operation_count((s.expr for s in tuple(temporaries) + tuple(outputs)), memo)
    return IRFunction(name, tuple(inputs), tuple(temporaries), tuple(outputs), operations)


def _needed(temporaries: Sequence[Statement], outputs: Sequence[Statement]) -> tuple[Statement, ...]:
    """The temporaries some output reads, directly or through other temporaries (no unused variables)."""
    wanted = {name for o in outputs for name in o.names_read}
    keep = []
    for st in reversed(temporaries):
        if st.name in wanted:
            keep.append(st)
            wanted |= st.names_read
    return tuple(reversed(keep))


def hoist_piecewise(function: IRFunction, prefix: str = "_pw") -> IRFunction:
    """Every Piecewise inside a larger expression becomes a temporary of its own, just before its first use.

    For targets that write piecewise values as IF statements (rs274ngc, Macro B): afterwards a Piecewise is
    only ever the whole right-hand side of a temporary.
    """
    counter = iter(range(10**9))
    temporaries: list[Statement] = []

    def split(expr: sp.Expr, top: bool) -> sp.Expr:
        if isinstance(expr, sp.Piecewise):
            pieces = sp.Piecewise(*[(split(e, False), split(c, False)) for e, c in expr.args])
            if top:
                return pieces
            symbol = sp.Symbol(f"{prefix}{next(counter)}", real=True)
            temporaries.append(Statement(symbol.name, pieces))
            return symbol
        if not expr.args or not expr.has(sp.Piecewise):
            return expr
        return expr.func(*[split(a, False) for a in expr.args])

    for st in function.temporaries:
        expr = split(st.expr, True)
        temporaries.append(Statement(st.name, expr))
    outputs = []
    for st in function.outputs:
        expr = split(st.expr, False)
        outputs.append(Statement(st.name, expr))
    return _function(function.name, function.inputs, temporaries, outputs)


def limit_size(function: IRFunction, fits: Callable[[sp.Expr], bool], prefix: str = "_s") -> IRFunction:
    """Split every statement whose right-hand side does not ``fits`` (line length, bracket nesting of a
    controller) into temporaries that do: arguments that do not fit are hoisted, long sums and products are
    cut into partial sums / products. Piecewise stays the whole right-hand side (its branches are split)."""
    counter = iter(range(10**9))
    out: list[Statement] = []

    def hoist(expr: sp.Expr) -> sp.Expr:
        if expr.is_Atom:
            return expr
        symbol = sp.Symbol(f"{prefix}{next(counter)}", real=True)
        out.append(Statement(symbol.name, expr))
        return symbol

    def split(op, args: list[sp.Expr]) -> sp.Expr:
        """A sum / product of arguments that each fit: whole if it fits, else two hoisted halves."""
        whole = op(*args, evaluate=False)
        if fits(whole) or len(args) < 2:
            return whole
        half = len(args) // 2
        parts = [part[0] if len(part) == 1 else hoist(split(op, part)) for part in (args[:half], args[half:])]
        pair = op(*parts, evaluate=False)
        return pair if fits(pair) else op(*[hoist(p) for p in parts], evaluate=False)

    def small(expr: sp.Expr) -> sp.Expr:
        """An expression equal to ``expr`` that fits (as an argument, it may need hoisting)."""
        if fits(expr) or expr.is_Atom:
            return expr
        args = [a if fits(a) else hoist(small(a)) for a in expr.args]
        if isinstance(expr, (sp.Add, sp.Mul)):
            return split(expr.func, args)
        result = expr.func(*args, evaluate=False) if isinstance(expr, sp.Pow) else expr.func(*args)
        return result if fits(result) else hoist(result)  # pragma: no cover - a call whose arguments all fit

    for st in function.temporaries:
        if isinstance(st.expr, sp.Piecewise):
            expr = sp.Piecewise(*[(small(e), small(c)) for e, c in st.expr.args])
        else:
            expr = small(st.expr)
        out.append(Statement(st.name, expr))
    temporaries = list(out)
    out.clear()
    outputs = []
    for st in function.outputs:
        outputs.append(Statement(st.name, small(st.expr)))
    return _function(function.name, function.inputs, temporaries + out, outputs)


def lower(machine: Machine, options: CodeOptions, degrees: bool = False, functions: frozenset[str] | None = None,
          target: str = "") -> Lowered:
    """The three functions of every code target: error, nominal_position, compensate (``functions``, ``target``:
    see ``model_expressions``)."""
    exprs, runtime, defaults = model_expressions(machine, options, functions, target)
    lags = lag_inputs(machine)  # a lagged sensor: an input the target keeps as a state (docs/codegen.md)
    inputs = tuple(machine.inputs) + tuple(lag.name for lag in lags) + runtime
    # splines with runtime parameters are piecewise cubics in symbols: the CSE spends seconds on them and gains
    # little (their branches share nothing with the rest), so their terms' values are written whole
    whole = [n for n, e in {**exprs.values, **exprs.stages}.items() if runtime and e.has(sp.Piecewise)]
    memo: dict[sp.Basic, int] = {}  # error() and compensate() share the terms' values
    error = lower_function("error", dict(zip(COMPONENT_NAMES, exprs.error)), inputs, degrees, stages=exprs.values,
                           whole=whole, memo=memo)
    position = dict(zip(("nominal_x", "nominal_y", "nominal_z"), exprs.nominal))
    sensors = tuple(machine.used_sensors)
    # the nominal position is the machine without errors: no sensor enters it
    nominal = lower_function("nominal_position", position, tuple(n for n in machine.inputs if n not in sensors),
                             degrees, memo=memo)
    compensate = lower_function("compensate", dict(zip([f"cmd_{a}" for a in machine.axis_names], exprs.command)), inputs, degrees,
                                stages=exprs.stages, whole=whole, memo=memo)
    return Lowered(machine, tuple(machine.inputs) + tuple(lag.name for lag in lags), input_defaults(machine), runtime,
                   defaults, error, nominal, compensate, exprs.plan, sensors, lags)


__all__ = ["CompensationPlan", "IRFunction", "Lowered", "ModelExpressions", "Statement", "TEMP_PREFIX", "cosd",
           "degree_functions",
           "input_defaults", "input_symbols", "lower", "lower_function", "model_expressions", "parameter_values", "sind",
           "hoist_piecewise", "limit_size"]
