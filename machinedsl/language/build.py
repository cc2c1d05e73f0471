"""AST -> validated Machine: names resolved, the tree checked, models bound. All problems are collected.

Each problem becomes a Diagnostic ``FILE:LINE:COL: what is wrong — what would be right`` pointing at
the offending token; ``build`` raises MachineFileError with all of them, in file order.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping, MutableMapping
from dataclasses import replace

import sympy as sp

from machinedsl.errors import Diagnostic, Location, MachineFileError
from machinedsl.language import ast
from machinedsl.language.expressions import (
    MAX_VALUE,
    ExpressionError,
    axis_expression,
    checked_value,
    to_float,
    to_sympy,
)
from machinedsl.language.format import model_text
from machinedsl.model import ErrorTerm, Joint, Machine, ModelUse, Param, Sensor, Units
from machinedsl.model.columns import reserved_reason
from machinedsl.model.iso import split_iso_name
from machinedsl.model.units import DEFAULTS, FACTORS, REFERENCE_TEMPERATURE
from machinedsl.terms import AxisInfo, Basis, ModelArgumentError, TermModel, available_models
from machinedsl.terms.context import variable_units

_AXIS_VECTORS = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}
RESERVED = {"t", "pi", "sqrt", "abs", "q", "dir"}
MAX_TREE_DEPTH = 100  # bodies from the base to the deepest body
#: why a param or axis may not start with "_": such names belong to generated code (its temporaries ``_t0``, stages
#: ``_q1_X``, helpers ``_stack``), so no name from a file can ever be one of them (docs/codegen.md, "Names")
GENERATED_ONLY = "names that start with _ are kept for the names generated code makes itself"
#: units a tolerance (``within``) may be given in: kind -> unit -> µm or µrad
TOLERANCE_UNITS = {"length": {"mm": 1000.0, "um": 1.0, "nm": 1e-3, "m": 1e6, "in": 25400.0},
                   "angle": {"deg": math.pi / 180 * 1e6, "mrad": 1e3, "urad": 1.0, "rad": 1e6}}


def _suggest(name: str, choices: Iterable[str]) -> str:
    choices = sorted(set(choices))
    close = difflib.get_close_matches(name, choices, n=1)
    listing = ", ".join(choices) if choices else "none"
    return f"did you mean '{close[0]}'? (known: {listing})" if close else f"known: {listing}"


def _literal(expr: ast.Expr) -> str | None:
    """The text of a number literal (``400``, or ``-400``: a negated one), None for any other expression."""
    if isinstance(expr, ast.Num):
        return expr.text
    if isinstance(expr, ast.Neg) and isinstance(expr.operand, ast.Num):
        return "-" + expr.operand.text
    return None


def _closest(name: str, choices: Iterable[str]) -> str | None:
    """The name ``_suggest`` proposes for ``name``, or None."""
    close = difflib.get_close_matches(name, sorted(set(choices)), n=1)
    return close[0] if close else None


class _Builder:
    def __init__(self, path: str, source: str, models: Mapping[str, TermModel] | None = None,
                 literals: MutableMapping[str, float] | None = None):
        self.path = path
        self.models = models
        self.literals = literals
        self.lines = source.split("\n")  # as lark counts lines (str.splitlines also splits at \x0c, \u2028, ...)
        self.diagnostics: list[Diagnostic] = []

    # ---- reporting ------------------------------------------------------------------------------
    def loc(self, pos: ast.Pos) -> Location:
        return Location(self.path, pos.line, pos.column, pos.end_column)

    def where(self, pos: ast.Pos) -> Location | None:
        """Where a node is in the file; None for a node added by a structural edit (``ast.NOWHERE``)."""
        return None if pos.line == 0 else self.loc(pos)

    def error(self, pos: ast.Pos, message: str, hint: str = "", replacement: str | None = None) -> None:
        """Record a problem at ``pos``; ``replacement``: the text that would be right there (a "did you mean")."""
        line = self.lines[pos.line - 1] if 0 < pos.line <= len(self.lines) else None
        self.diagnostics.append(Diagnostic(self.loc(pos), message, hint, line, replacement))

    def value(self, expr: ast.Expr, names: dict) -> float | None:
        literal = _literal(expr) if self.literals is not None else None
        if literal is not None and literal in self.literals:
            return self.literals[literal]
        try:
            value = to_float(expr, names)
        except ExpressionError as err:
            self.error(err.node.pos, err.message, err.hint)
            return None
        if literal is not None:
            self.literals[literal] = value
        return value

    def of_axes(self, expr: ast.Expr, names: dict, axes: tuple[str, ...], units: Units) -> sp.Expr | None:
        """A model argument that is an expression of the axis positions (see ``axis_expression``)."""
        try:
            return axis_expression(expr, names, axes, units.angle_to_rad)
        except ExpressionError as err:
            self.error(err.node.pos, err.message, err.hint)
            return None

    def symbolic(self, expr: ast.Expr, names: dict) -> sp.Expr | None:
        try:
            value = to_sympy(expr, names)
            if value.is_number:
                checked_value(float(value), expr)
            return value
        except ExpressionError as err:
            self.error(err.node.pos, err.message, err.hint)
            return None

    # ---- the machine -------------------------------------------------------------------------------
    def build(self, node: ast.MachineNode, source: str, edits: tuple[str, ...] = ()) -> Machine:
        stmts = node.statements
        units = self.units([s for s in stmts if isinstance(s, ast.UnitsStmt)])
        placements = [s for s in stmts if isinstance(s, (ast.BaseStmt, ast.AxisStmt, ast.PlacedStmt))]
        axis_names = [s.axis.text for s in placements if isinstance(s, ast.AxisStmt)]
        params = self.params([s for s in stmts if isinstance(s, ast.ParamStmt)], axis_names)
        symbols = {p.name: sp.Symbol(p.name, real=True) for p in params}
        numbers = {p.name: p.value for p in params}
        sensors = self.sensors([s for s in stmts if isinstance(s, ast.SensorStmt)], axis_names, numbers)
        joints = self.joints(placements, symbols, numbers, units)
        self.tree(joints, placements)
        terms = self.terms([(i, s) for i, s in enumerate(stmts) if isinstance(s, ast.ErrorsBlock)], joints, numbers,
                           units, {s.name: s for s in sensors})
        if self.diagnostics:
            raise MachineFileError(self.diagnostics)
        machine = Machine(node.name.text, node.title, units, tuple(params), tuple(joints), tuple(terms),
                          tuple(sensors), source=source, path=self.path, syntax=node, edits=edits)
        self.params_apart_from_terms(machine, [s for s in stmts if isinstance(s, ast.ParamStmt)])
        self.sensors_apart_from_terms(machine, [s for s in stmts if isinstance(s, ast.SensorStmt)])
        if self.diagnostics:
            raise MachineFileError(self.diagnostics)
        return machine

    def params_apart_from_terms(self, machine: Machine, stmts: list[ast.ParamStmt]) -> None:
        """A param may not be named like an error term or one of its parameters (``EXX``, ``EXX_a1``): both are
        symbols of the derivation and the generated code, and would be taken for one another."""
        terms = {t.name for t in machine.terms}
        symbols = {p.symbol: p for p in machine.parameters}
        for stmt in stmts:
            name = stmt.name.text
            if name in terms:
                self.error(stmt.name.pos, f"'{name}' cannot be a param name: it is an error term of this machine",
                           "choose another name")
            elif name in symbols:
                self.error(stmt.name.pos, f"'{name}' cannot be a param name: it is parameter "
                           f"{symbols[name].name} of error term {symbols[name].term}", "choose another name")

    def sensors_apart_from_terms(self, machine: Machine, stmts: list[ast.SensorStmt]) -> None:
        """A sensor may not be named like an error term or one of its parameters: all are symbols of the derivation
        and of the generated code."""
        terms = {t.name for t in machine.terms}
        symbols = {p.symbol: p for p in machine.parameters}
        for stmt in stmts:
            name = stmt.name.text
            if name in terms:
                self.error(stmt.name.pos, f"'{name}' cannot be a sensor name: it is an error term of this machine",
                           "choose another name, e.g. T_spindle")
            elif name in symbols:
                self.error(stmt.name.pos, f"'{name}' cannot be a sensor name: it is parameter "
                           f"{symbols[name].name} of error term {symbols[name].term}", "choose another name")

    def sensors(self, stmts: list[ast.SensorStmt], axis_names: list[str], numbers) -> list[Sensor]:
        """The ``sensor`` statements (docs/thermal.md): a name no axis, param, reserved input or measurement column
        has, a unit of temperature (degC or K), an optional ``range LOW .. HIGH`` in that unit."""
        out: list[Sensor] = []
        seen: dict[str, ast.Name] = {}
        for stmt in stmts:
            name = stmt.name.text
            ok = True
            if name in seen:
                self.error(stmt.name.pos, f"sensor '{name}' is declared twice (first at line {seen[name].pos.line})",
                           "declare each sensor once")
                continue
            seen[name] = stmt.name
            if name in axis_names:
                self.error(stmt.name.pos, f"'{name}' cannot be a sensor name: it is an axis of this machine",
                           "choose another name, e.g. T_spindle")
                ok = False
            elif name in numbers:
                self.error(stmt.name.pos, f"'{name}' cannot be a sensor name: it is a param of this machine",
                           "choose another name, e.g. T_spindle")
                ok = False
            elif name in RESERVED or name.startswith("dir_"):
                self.error(stmt.name.pos, f"'{name}' cannot be a sensor name: it is a reserved input (t, dir_*, "
                           "pi, sqrt, abs, q)", "choose another name, e.g. T_spindle")
                ok = False
            elif name.startswith("_"):
                self.error(stmt.name.pos, f"'{name}' cannot be a sensor name: {GENERATED_ONLY}",
                           "choose a name that starts with a letter")
                ok = False
            elif reserved_reason(name):
                self.error(stmt.name.pos, f"'{name}' cannot be a sensor name: {reserved_reason(name)}",
                           "a sensor's name is also its column in measurement files; choose another name")
                ok = False
            if stmt.unit.text not in REFERENCE_TEMPERATURE:
                close = _closest(stmt.unit.text, REFERENCE_TEMPERATURE)
                self.error(stmt.unit.pos, f"unknown sensor unit '{stmt.unit.text}'",
                           "a sensor is a temperature: unit degC or K", close)
                ok = False
            rng = self.sensor_range(stmt, numbers)
            if ok and rng is not False:
                out.append(Sensor(name, stmt.label, stmt.unit.text, rng, self.loc(stmt.name.pos)))
        return out

    def sensor_range(self, stmt: ast.SensorStmt, numbers) -> tuple[float, float] | None | bool:
        """A sensor's ``range`` (None: none given); False, with an error recorded, when it is wrong."""
        rng: tuple[float, float] | None = None
        seen = False
        for option in stmt.options:
            if not isinstance(option, ast.Range):
                word = "at" if isinstance(option, ast.At) else "turn"
                self.error(option.pos, f"a sensor has no place: `{word}` does not apply to it",
                           "a sensor takes `unit degC|K` and an optional `range LOW .. HIGH`")
                return False
            if seen:
                self.error(option.pos, "`range` given twice", "give `range` once")
                return False
            seen = True
            lo, hi = self.value(option.low, numbers), self.value(option.high, numbers)
            if lo is None or hi is None:
                return False
            if lo >= hi:
                self.error(option.pos, f"range low ({lo:g}) is not below high ({hi:g})",
                           f"write `range {min(lo, hi):g} .. {max(lo, hi):g}`" if lo != hi
                           else "give a range with low < high")
                return False
            rng = (lo, hi)
        return rng

    def units(self, stmts: list[ast.UnitsStmt]) -> Units:
        chosen: dict[str, str] = {}
        for stmt in stmts:
            for quantity, unit in stmt.items:
                if quantity.text not in FACTORS:
                    self.error(quantity.pos, f"unknown quantity '{quantity.text}'",
                               "units sets length, angle, error and tilt, e.g. `units length mm, angle deg`")
                    continue
                if quantity.text in chosen:
                    self.error(quantity.pos, f"{quantity.text} unit given twice", "give each quantity once")
                    continue
                if unit.text not in FACTORS[quantity.text]:
                    self.error(unit.pos, f"unknown {quantity.text} unit '{unit.text}'",
                               f"use {' | '.join(FACTORS[quantity.text])}")
                    continue
                chosen[quantity.text] = unit.text
        return Units(**{**DEFAULTS, **chosen})

    def params(self, stmts: list[ast.ParamStmt], axis_names: list[str]) -> list[Param]:
        out: list[Param] = []
        values: dict[str, float] = {}
        for stmt in stmts:
            name = stmt.name.text
            if name in values:
                self.error(stmt.name.pos, f"param '{name}' is defined twice", "give each param one definition")
                continue
            if name in axis_names or name in RESERVED or name.startswith("dir_"):
                self.error(stmt.name.pos, f"'{name}' cannot be a param name",
                           "it names an axis or a reserved input (t, dir_*, pi); choose another name")
                continue
            if name.startswith("_"):
                self.error(stmt.name.pos, f"'{name}' cannot be a param name: {GENERATED_ONLY}",
                           "choose a name that starts with a letter")
                continue
            if reserved_reason(name):
                self.error(stmt.name.pos, f"'{name}' cannot be a param name: {reserved_reason(name)}",
                           "a param's name is also its column in measurement files; choose another name")
                continue
            value = self.value(stmt.expr, values)
            if value is None:
                continue
            values[name] = value
            out.append(Param(name, value, self.loc(stmt.name.pos)))
        return out

    # ---- joints and the tree -------------------------------------------------------------------------
    def joints(self, stmts, symbols, numbers, units: Units) -> list[Joint]:
        joints: list[Joint] = []
        bodies: dict[str, ast.Name] = {}
        axes: dict[str, ast.Name] = {}
        for stmt in stmts:
            if stmt.body.text in bodies:
                first = bodies[stmt.body.text].pos
                self.error(stmt.body.pos, f"body '{stmt.body.text}' is placed twice (first at line {first.line})",
                           "every body has one place in the tree; rename one of them")
                continue
            bodies[stmt.body.text] = stmt.body
            if isinstance(stmt, ast.BaseStmt):
                joints.append(Joint("base", stmt.body.text, None, location=self.loc(stmt.body.pos)))
                continue
            at, turn, rng = self.options(stmt, symbols, numbers)
            if isinstance(stmt, ast.PlacedStmt):
                joints.append(Joint(stmt.kind.text, stmt.body.text, stmt.parent.text, at, turn,
                                    location=self.loc(stmt.body.pos)))
                continue
            kind = stmt.kind.text
            if stmt.axis.text in axes:
                self.error(stmt.axis.pos, f"axis {stmt.axis.text} is used twice (first at line "
                           f"{axes[stmt.axis.text].pos.line})", "each axis moves one body; rename one of them")
            axes.setdefault(stmt.axis.text, stmt.axis)
            if stmt.axis.text.startswith("_"):
                self.error(stmt.axis.pos, f"'{stmt.axis.text}' cannot be an axis name: {GENERATED_ONLY}",
                           "choose a name that starts with a letter")
            elif reserved_reason(stmt.axis.text):
                self.error(stmt.axis.pos, f"'{stmt.axis.text}' cannot be an axis name: "
                           f"{reserved_reason(stmt.axis.text)}",
                           "an axis's name is also its column in measurement files; choose another name")
            wanted = "along" if kind == "linear" else "about"
            if stmt.motion.text != wanted:
                self.error(stmt.motion.pos, f"a {kind} axis moves {wanted} a direction, not {stmt.motion.text}",
                           f"write `{kind} {stmt.axis.text}: {stmt.body.text} on {stmt.parent.text} {wanted} ...`"
                           + (" or make it a rotary axis" if kind == "linear" else " or make it a linear axis"))
            direction = self.direction(stmt.direction, numbers)
            joints.append(Joint(kind, stmt.body.text, stmt.parent.text, at, turn, stmt.axis.text, direction, rng,
                                self.loc(stmt.axis.pos)))
        return joints

    def options(self, stmt, symbols, numbers):
        at: tuple = (sp.Integer(0),) * 3
        turn: tuple = ()
        rng = None
        seen: set[type] = set()
        for option in stmt.options:
            if type(option) in seen:
                word = {ast.At: "at", ast.Turn: "turn", ast.Range: "range"}[type(option)]
                self.error(option.pos, f"`{word}` given twice", f"give `{word}` once")
                continue
            seen.add(type(option))
            if isinstance(option, ast.At):
                items = [self.symbolic(e, symbols) for e in option.vector.items]
                if all(i is not None for i in items):
                    at = tuple(items)
            elif isinstance(option, ast.Turn):
                rotations = []
                for rotation in option.rotations:
                    if rotation.axis.text not in _AXIS_VECTORS:
                        self.error(rotation.axis.pos, f"cannot turn about '{rotation.axis.text}'",
                                   "turn about x, y or z, e.g. `turn x 90, z -90`")
                        continue
                    angle = self.symbolic(rotation.angle, symbols)
                    if angle is not None:
                        rotations.append((rotation.axis.text, angle))
                turn = tuple(rotations)
            else:
                if not isinstance(stmt, ast.AxisStmt):
                    self.error(option.pos, "only an axis has a range", "remove `range` or make this an axis")
                    continue
                lo, hi = self.value(option.low, numbers), self.value(option.high, numbers)
                if lo is not None and hi is not None:
                    if lo >= hi:
                        self.error(option.pos, f"range low ({lo:g}) is not below high ({hi:g})",
                                   f"write `range {min(lo, hi):g} .. {max(lo, hi):g}`" if lo != hi
                                   else "give a range with low < high")
                    else:
                        rng = (lo, hi)
        return at, turn, rng

    def direction(self, node, numbers) -> tuple:
        if isinstance(node, ast.NamedDirection):
            axis = node.axis.text.lower()
            if axis not in _AXIS_VECTORS or node.axis.text not in _AXIS_VECTORS:
                self.error(node.axis.pos, f"unknown direction '{node.sign}{node.axis.text}'",
                           "use +x, -x, +y, -y, +z, -z or a vector such as (1, 0, 0)")
                return (sp.Integer(1), sp.Integer(0), sp.Integer(0))
            sign = -1 if node.sign == "-" else 1
            return tuple(sp.Integer(sign * c) for c in _AXIS_VECTORS[axis])
        items = [self.value(e, numbers) for e in node.vector.items]
        if any(i is None for i in items):
            return (sp.Integer(1), sp.Integer(0), sp.Integer(0))
        norm = math.sqrt(sum(i * i for i in items))
        if norm < 1e-12:
            self.error(node.pos, "the direction vector is zero", "give a non-zero vector, e.g. (1, 0, 0)")
            return (sp.Integer(1), sp.Integer(0), sp.Integer(0))
        exact = [sp.nsimplify(sp.Rational(repr(i)), rational=True) for i in items]
        length = sp.sqrt(sum(e * e for e in exact))
        return tuple(sp.nsimplify(e / length) for e in exact)

    def tree(self, joints: list[Joint], stmts) -> None:
        by_body = {j.body: j for j in joints}
        pos_of = {s.body.text: s for s in stmts}
        for kind in ("base", "tool", "workpiece"):
            found = [j for j in joints if j.kind == kind]
            if not found:
                self.error(ast.Pos(1, 1), f"the machine has no {kind}",
                           {"base": "add `base BODY` (the bed: the root of the tree)",
                            "tool": "add `tool BODY on PARENT [at (x, y, z)]`",
                            "workpiece": "add `workpiece BODY on PARENT [at (x, y, z)]`"}[kind])
            for extra in found[1:] if kind != "tool" else ():  # several tool points: docs/language.md
                self.error(pos_of[extra.body].kind.pos if kind != "base" else pos_of[extra.body].body.pos,
                           f"a second {kind} ('{extra.body}'; the first is '{found[0].body}')",
                           f"a machine has exactly one {kind}")
        for joint in joints:
            if joint.parent is not None and joint.parent not in by_body:
                stmt = pos_of[joint.body]
                self.error(stmt.parent.pos, f"unknown body '{joint.parent}'", _suggest(joint.parent, by_body),
                           _closest(joint.parent, by_body))
        # cycles: follow parents from every body; a body whose way down was followed before is done
        # (linear in the number of bodies, also for a long chain)
        reported: set[str] = set()
        done: set[str] = set()
        for joint in joints:
            seen: list[str] = []
            on_path: set[str] = set()
            current = joint
            while current is not None and current.parent is not None and current.body not in done:
                if current.body in on_path:
                    cycle = seen[seen.index(current.body):]
                    if not reported.intersection(cycle):
                        reported.update(cycle)
                        stmt = pos_of[cycle[0]]
                        chain = " on ".join(cycle + [cycle[0]])
                        self.error(stmt.parent.pos, f"the bodies form a cycle: {chain}",
                                   "every body must lead down to the base; change one parent")
                    break
                seen.append(current.body)
                on_path.add(current.body)
                current = by_body.get(current.parent)
            done.update(seen)
        if not reported:
            self.depth(joints, pos_of)
            self.tool_points(joints, pos_of)

    def tool_points(self, joints: list[Joint], pos_of) -> None:
        """Several ``tool`` bodies are tool points of one end effector (docs/language.md): each must be carried by
        the same axes as the first."""
        by_body = {j.body: j for j in joints}

        def axes(body: str) -> list[str]:
            out, current, seen = [], by_body.get(body), set()
            while current is not None and current.body not in seen:
                seen.add(current.body)
                if current.is_axis:
                    out.append(current.axis)
                current = by_body.get(current.parent) if current.parent is not None else None
            return out[::-1]

        tools = [j for j in joints if j.kind == "tool"]
        if not tools:
            return
        first = axes(tools[0].body)
        for extra in tools[1:]:
            mine = axes(extra.body)
            if mine != first:
                self.error(pos_of[extra.body].kind.pos,
                           f"a second tool ('{extra.body}'; the first is '{tools[0].body}') carried by other axes "
                           f"({', '.join(mine) or 'none'}; the first by {', '.join(first) or 'none'})",
                           "several tools are tool points on one end effector (reflectors on one flange): place "
                           f"it on the body of '{tools[0].body}' or below it")

    def depth(self, joints: list[Joint], pos_of) -> None:
        """Refuse a tree deeper than MAX_TREE_DEPTH bodies (no machine is; everything after walks the chains)."""
        by_body = {j.body: j for j in joints}
        depth: dict[str, int] = {}
        for joint in joints:
            path = []
            current = joint
            while current is not None and current.body not in depth:
                path.append(current.body)
                current = by_body.get(current.parent) if current.parent is not None else None
            below = depth[current.body] if current is not None else 0
            for body in reversed(path):
                below += 1
                depth[body] = below
            if depth[joint.body] > MAX_TREE_DEPTH:
                self.error(pos_of[joint.body].body.pos, f"the tree is more than {MAX_TREE_DEPTH} bodies deep here",
                           "a machine's chains are a few bodies long; check the parents")
                return

    # ---- error terms --------------------------------------------------------------------------------
    def terms(self, blocks: list[tuple[int, ast.ErrorsBlock]], joints: list[Joint], numbers,
              units: Units, sensors: Mapping[str, Sensor] | None = None) -> list[ErrorTerm]:
        """The error terms of the ``errors`` blocks (with their statement indices), uses in ``=`` then ``+=`` order.
        ``sensors``: the declared sensors by name, which a model may take with ``of=`` or name in ``basis``."""
        sensors = dict(sensors or {})
        axes = {j.axis: j for j in joints if j.is_axis}
        axis_names = tuple(axes)
        # fixed placements (base, fixed, workpiece, tool) are sites of constant location errors: EX0tip
        placed = {j.body: j for j in joints if not j.is_axis and j.body not in axes}
        sites = axis_names + tuple(placed)
        models = self.models if self.models is not None else available_models()
        assigned: dict[str, ast.TermStmt] = {}
        tolerances: dict[str, float] = {}
        collected: dict[str, list] = {}
        info: dict[str, tuple] = {}
        for b, block in blocks:
            if block.axis is not None and block.axis.text not in sites:
                self.error(block.axis.pos, f"errors block for '{block.axis.text}', which is not an axis "
                           "or a placed body", _suggest(block.axis.text, sites), _closest(block.axis.text, sites))
                continue
            for t, stmt in enumerate(block.terms):
                iso = split_iso_name(stmt.name.text, sites)
                if iso is None:
                    self.error(stmt.name.pos, f"'{stmt.name.text}' is not an ISO 230 error name",
                               "write E + direction (X Y Z A B C) + axis, e.g. EXX (positioning of X), "
                               "EYX (straightness), EC0X (orientation of X: squareness), EX0tip (placement of tip)")
                    continue
                if iso.axis not in sites:
                    self.error(stmt.name.pos, f"{stmt.name.text}: '{iso.axis}' is not an axis of this machine",
                               _suggest(iso.axis, sites), _renamed_site(iso, _closest(iso.axis, sites)))
                    continue
                if iso.axis in placed and not iso.is_location:
                    self.error(stmt.name.pos, f"{stmt.name.text}: '{iso.axis}' is a fixed placement; it has no "
                               "motion errors", f"write its location error E{iso.component}0{iso.axis}")
                    continue
                if block.axis is not None and iso.axis != block.axis.text:
                    self.error(stmt.name.pos, f"{stmt.name.text} is a term of axis {iso.axis}, not {block.axis.text}",
                               f"move it to `errors {iso.axis} {{ }}` or `errors {{ }}`")
                    continue
                if stmt.op == "=":
                    if stmt.name.text in assigned:
                        first = assigned[stmt.name.text].pos.line
                        self.error(stmt.name.pos, f"{stmt.name.text} is assigned twice (first at line {first})",
                                   "use `+=` to add a model to a term")
                        continue
                    assigned[stmt.name.text] = stmt
                if iso.axis in placed and not self.constants_only(stmt):
                    continue
                uses = [self.model(m, stmt, iso, axes, numbers, units, models, (b, t, k), placed, sensors)
                        for k, m in enumerate(stmt.models)]
                entry = collected.setdefault(stmt.name.text, [[], []])
                entry[0 if stmt.op == "=" else 1].extend(u for u in uses if u is not None)
                info.setdefault(stmt.name.text, (iso, stmt))
                size = self.tolerance(stmt, block, iso.component in "XYZ", numbers, units)
                if size is not None:
                    tolerances.setdefault(stmt.name.text, size)
        out = []
        for name, (first, more) in collected.items():
            iso, stmt = info[name]
            out.append(ErrorTerm(name, iso.axis, iso.component, iso.is_location, tuple(first + more),
                                 self.where(stmt.name.pos), iso.axis in placed, tolerances.get(name)))
        return out

    def tolerance(self, stmt: ast.TermStmt, block: ast.ErrorsBlock, translational: bool, numbers,
                  units: Units) -> float | None:
        """The term's declared tolerance (its own ``within``, else its block's) in the term's unit (error unit for
        X Y Z, tilt unit for A B C); None when none of its kind is declared (docs/language.md, "Tolerances")."""
        own = self.sizes(stmt.within, numbers)
        kind = "length" if translational else "angle"
        known = all(any(t.unit.text in table for table in TOLERANCE_UNITS.values()) for t in stmt.within)
        if stmt.within and kind not in own and known and len(own) == len(stmt.within):
            wanted = "a length (mm, um, nm, m, in)" if translational else "an angle (deg, mrad, urad, rad)"
            self.error(stmt.within[0].pos, f"{stmt.name.text} is {'a translation' if translational else 'a turn'}: "
                       f"its tolerance must be {wanted}",
                       f"write e.g. `within {'10 um' if translational else '50 urad'}`")
            return None
        sizes = own if stmt.within else self.sizes(block.within, numbers)
        if kind not in sizes:
            return None
        to_term = float(units.error_to_um) if translational else float(units.tilt_to_urad)
        return sizes[kind] / to_term

    def sizes(self, within: tuple, numbers) -> dict[str, float]:
        """{"length": µm, "angle": µrad} of a ``within`` list; a bad value or unit is reported, located."""
        out: dict[str, float] = {}
        for t in within:
            value = self.value(t.expr, numbers)
            unit = t.unit.text
            kind = next((k for k, table in TOLERANCE_UNITS.items() if unit in table), None)
            if kind is None:
                self.error(t.unit.pos, f"'{unit}' is no unit of a tolerance",
                           "a length: mm, um, nm, m, in; an angle: deg, mrad, urad, rad")
                continue
            if value is None:
                continue
            if not (math.isfinite(value) and value > 0):
                self.error(t.pos, f"a tolerance must be a positive size, not {value:g}", "write e.g. `within 2 mm`")
                continue
            if kind in out:
                self.error(t.pos, f"two {kind} tolerances in one `within`", "give one length and/or one angle")
                continue
            out[kind] = value * TOLERANCE_UNITS[kind][unit]
        return out

    def constants_only(self, stmt: ast.TermStmt) -> bool:
        """A fixed placement does not move: its location errors are constants (``const`` or a number)."""
        for node in stmt.models:
            if isinstance(node, ast.ConstNode) or (node.name.text == "const" and not node.args):
                continue
            self.error(node.pos, f"{stmt.name.text} is the location error of a fixed placement: a constant, "
                       f"not '{model_text(node)}'", f"write `{stmt.name.text} = const` or a known value")
            return False
        return True

    def model(self, node, stmt: ast.TermStmt, iso, axes, numbers, units: Units,
              models: dict[str, TermModel], origin: tuple[int, int, int],
              placed: dict[str, Joint], sensors: Mapping[str, Sensor] | None = None) -> ModelUse | None:
        """One model of a term statement bound to its axis or, with ``of=``, to another axis or a sensor: its
        arguments read, checked by the model's ``bind``, its known values checked against the basis (None, with an
        error recorded, if anything is wrong)."""
        sensors = sensors or {}
        term_unit = units.term_unit(iso.component in "XYZ")
        text = model_text(node)
        if iso.axis in placed:  # a constant (checked by constants_only); no position to be a function of
            info = AxisInfo(iso.axis, placed[iso.axis].kind, None, units.length, term_unit)
            return self.placed_constant(node, iso.axis, info, numbers, models, text, origin)
        own = axes[iso.axis]
        if isinstance(node, ast.ConstNode):
            value = self.value(node.expr, numbers)
            if value is None:
                return None
            info = AxisInfo(own.axis, own.kind, own.range, units.position_unit(own.kind), term_unit)
            basis = models["const"].bind((), {}, info) if "const" in models else None
            return ModelUse("const", basis, own.axis, (value,), text, self.where(node.pos), origin=origin)
        name = node.name.text
        if name not in models:
            self.error(node.name.pos, f"unknown model '{name}'", _suggest(name, models), _closest(name, models))
            return None
        arguments = self.arguments(node, axes, own, numbers, units if models[name].axis_expressions else None,
                                   sensors)
        if arguments is None:
            return None
        args, kwargs, variable = arguments
        references = tuple((n, v.reference) for n, v in sensors.items())
        if isinstance(variable, Sensor):
            info = sensor_info(variable, term_unit, references)
        else:
            info = AxisInfo(variable.axis, variable.kind, variable.range, units.position_unit(variable.kind),
                            term_unit, references=references)
        if models[name].axis_expressions:
            info = replace(info, variable_units=variable_units(axes.values(), sensors, units))
        try:
            basis = models[name].bind(tuple(args), kwargs, info)
        except ModelArgumentError as err:
            self.error(node.pos, err.message, err.hint)
            return None
        if isinstance(variable, Sensor) and basis.uses_direction:
            self.error(node.pos, f"{name} uses the approach direction of its variable, and sensor {variable.name} "
                       "has none", f"write {name} of an axis (of=AXIS), or a model of a temperature, e.g. poly(1)")
            return None
        ok, values = self.known_values(node, f"{stmt.name.text} = {text}", basis, info, numbers)
        if not ok:
            return None
        return ModelUse(name, basis, info.name, values, text, self.where(node.pos), tuple(args),
                        tuple(kwargs.items()), origin)

    def placed_constant(self, node, site: str, info: AxisInfo, numbers, models: dict[str, TermModel], text: str,
                        origin: tuple[int, int, int]) -> ModelUse | None:
        """The location error of a fixed placement: ``const`` (fitted), ``const [v]`` or a number."""
        value = None
        if isinstance(node, ast.ConstNode):
            value = self.value(node.expr, numbers)
            if value is None:
                return None
        elif node.values is not None:
            given = [self.value(v, numbers) for v in node.values]
            if any(v is None for v in given):
                return None
            if len(given) != 1:
                self.error(node.pos, f"const has 1 parameter (v), got {len(given)} values", "give [v]")
                return None
            value = given[0]
        basis = models["const"].bind((), {}, info)
        return ModelUse("const", basis, site, None if value is None else (value,), text, self.where(node.pos),
                        origin=origin)

    def arguments(self, node, axes: dict[str, Joint], own: Joint, numbers,
                  of_axes: Units | None = None, sensors: Mapping[str, Sensor] | None = None,
                  ) -> tuple[list, dict[str, float], Joint | Sensor] | None:
        """A model call's positional and keyword arguments (numbers) and the axis or sensor it is a function of
        (``of=`` inside the parentheses or after them, else the term's own axis); None, with errors recorded, if any
        is wrong. With ``of_axes`` (the file's units) the positional arguments are expressions of the axis positions
        and sensor values (``TermModel.axis_expressions``), as sympy."""
        sensors = sensors or {}
        variables: dict[str, Joint | Sensor] = {**axes, **sensors}
        args: list = []
        kwargs: dict[str, float] = {}
        variable: Joint | Sensor = own
        ok = True
        of_given = False
        for arg in node.args:
            if arg.keyword is None:
                if kwargs:
                    self.error(arg.pos, "a positional argument after a keyword argument",
                               "put positional arguments first")
                    ok = False
                if of_axes is not None:
                    value = self.of_axes(arg.expr, numbers, tuple(axes) + tuple(sensors), of_axes)
                    ok = ok and value is not None
                    args.append(value if value is not None else sp.Integer(0))
                    continue
                value = self.value(arg.expr, numbers)
                ok = ok and value is not None
                args.append(value if value is not None else 0.0)
            elif arg.keyword.text == "of":
                of_given = True
                target = arg.expr.name if isinstance(arg.expr, ast.Ref) else None
                if target not in variables:
                    close = _closest(str(target), variables)
                    self.error(arg.pos, f"of= must name an axis{' or a sensor' if sensors else ''}, got "
                               f"'{self.text(arg.expr.pos)}'", _suggest(str(target), variables),
                               None if close is None else f"of={close}")
                    ok = False
                else:
                    variable = variables[target]
            else:
                if arg.keyword.text in kwargs:
                    self.error(arg.keyword.pos, f"{arg.keyword.text}= given twice", "give it once")
                    ok = False
                value = self.value(arg.expr, numbers)
                ok = ok and value is not None
                kwargs[arg.keyword.text] = value if value is not None else 0.0
        if node.of is not None:  # ``poly(1) of=T_spindle``
            if of_given:
                self.error(node.of.pos, "of= given twice", "give it once, inside the parentheses or after them")
                ok = False
            elif node.of.text not in variables:
                close = _closest(node.of.text, variables)
                self.error(node.of.pos, f"of= must name an axis{' or a sensor' if sensors else ''}, got "
                           f"'{node.of.text}'", _suggest(node.of.text, variables), close)
                ok = False
            else:
                variable = variables[node.of.text]
        return (args, kwargs, variable) if ok else None

    def known_values(self, node, written: str, basis: Basis, info: AxisInfo,
                     numbers) -> tuple[bool, tuple[float, ...] | None]:
        """The ``[...]`` values of a model (None: fitted), checked against its parameters and ``MAX_VALUE`` over
        the axis range; (False, None), with an error recorded, if they are wrong. ``written``: ``EXX = poly(2)``."""
        if node.values is None:
            return True, None
        given = [self.value(v, numbers) for v in node.values]
        if any(v is None for v in given):
            return False, None
        name = node.name.text
        if len(given) != basis.n_params:
            listing = ", ".join(basis.param_names)
            self.error(node.pos, f"{name} has {basis.n_params} parameter{'s' if basis.n_params != 1 else ''} "
                       f"({listing}), got {len(given)} value{'s' if len(given) != 1 else ''}",
                       f"give [{', '.join('…' for _ in basis.param_names)}] with {basis.n_params} values")
            return False, None
        values = tuple(given)
        reach = _largest_value(basis, values, info.range)
        if reach is not None:
            self.error(node.pos, f"{written} reaches {reach[0]:.3g} {info.term_unit} at {info.name} = {reach[1]:g}",
                       f"known values keep a term within ±{MAX_VALUE:g} over its axis range; check the values and "
                       "their units")
            return False, None
        return True, values

    def text(self, pos: ast.Pos) -> str:
        if not (0 < pos.line <= len(self.lines)):
            return ""
        line = self.lines[pos.line - 1]
        end = pos.end_column - 1 if pos.end_column else len(line)
        return line[pos.column - 1:end].strip()


def sensor_info(sensor: Sensor, term_unit: str, references: tuple[tuple[str, float], ...] = ()) -> AxisInfo:
    """What a model of ``sensor`` (``poly(1) of=T_spindle``) sees: kind "sensor", its variable the deviation from
    the reference temperature in K (``position_unit`` "K", ``range`` the sensor's range less the reference)."""
    return AxisInfo(sensor.name, "sensor", sensor.deviation_range, "K", term_unit, sensor.reference, references)


def _renamed_site(iso, site: str | None) -> str | None:
    """The ISO name ``iso`` with its axis part replaced by ``site`` (None stays None)."""
    return None if site is None else f"E{iso.component}{'0' if iso.is_location else ''}{site}"


def _largest_value(basis, values: tuple[float, ...], axis_range) -> tuple[float, float] | None:
    """(value, q) where a model with known values first exceeds MAX_VALUE at its axis range's ends, else None.

    Evaluated at both ends and both approach directions at t = 0 and after an hour; beyond MAX_VALUE the exact
    chain and the compensation would overflow to inf and write NaN."""
    if axis_range is None:
        return None
    for q in axis_range:
        for direction in (1, -1):
            for t in (0.0, 3600.0):
                value = basis.value(sp.Float(q), sp.Integer(direction), sp.Float(t), tuple(sp.Float(v) for v in values))
                try:
                    number = abs(float(value))
                except (TypeError, ValueError):
                    continue  # a model whose value needs more than q, dir and t (e.g. another axis)
                if not number <= MAX_VALUE:
                    return number, float(q)
    return None


def build(node: ast.MachineNode, path: str, source: str, models: Mapping[str, TermModel] | None = None,
          literals: MutableMapping[str, float] | None = None, edits: tuple[str, ...] = ()) -> Machine:
    """Validate an AST and make the Machine, or raise MachineFileError listing every problem. ``source`` and
    ``path``: the file the tree was read from; ``edits``: the structural edits made to it since (``Machine.edits``).
    ``models``: the term
    models by name (default: the installed ones); ``literals``: the values of number literals by their text, read and
    filled (a literal's value depends on its text alone). The language server passes both, remembering bindings and
    numbers from one version of a document to the next."""
    return _Builder(path, source, models, literals).build(node, source, edits)
