"""Where each body, axis, param and sensor of a machine file's syntax tree is named: its definition and every use.

Positions are the syntax tree's: 1-based lines, 1-based columns in characters, the end column exclusive. An axis is
also used inside the ISO names of its terms (the ``X`` of ``EYX``, of ``EC0X``), and a placed body inside its
location errors (the ``tip`` of ``EX0tip``): the occurrence is that part of the name, so a rename changes the terms
with it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass

from machinedsl.language import ast
from machinedsl.model.iso import split_iso_name

BODY, AXIS, PARAM, SENSOR = "body", "axis", "param", "sensor"


@dataclass(frozen=True)
class Span:
    """A single-line stretch of text: line, first column, column after the last (1-based, in characters)."""

    line: int
    start: int
    end: int

    def holds(self, line: int, column: int) -> bool:
        """Whether the cursor at (line, column) touches the span (its end included: the cursor after a word)."""
        return line == self.line and self.start <= column <= self.end


@dataclass(frozen=True)
class Occurrence:
    """One place a body, axis, param or sensor is named (``kind``: ``body``, ``axis``, ``param`` or ``sensor``)."""

    kind: str
    name: str
    span: Span
    definition: bool


def name_span(name: ast.Name) -> Span:
    end = name.pos.end_column if name.pos.end_column is not None else name.pos.column + len(name.text)
    return Span(name.pos.line, name.pos.column, end)


def refs(node) -> Iterator[ast.Ref]:
    """Every name used in an expression anywhere below ``node`` (an expression, an option, a direction, a model, or
    a tuple of them)."""
    stack = [node]
    while stack:
        item = stack.pop()
        if isinstance(item, ast.Ref):
            yield item
        elif isinstance(item, ast.Num) or item is None:
            continue
        elif isinstance(item, tuple):
            stack.extend(reversed(item))
        elif type(item) in _PARTS:
            stack.extend(reversed(_PARTS[type(item)](item)))
        elif dataclasses.is_dataclass(item) and not isinstance(item, (type, ast.Pos, ast.Name)):  # any other node
            stack.extend(reversed([getattr(item, f.name) for f in dataclasses.fields(item)]))


#: the parts of each syntax node that may hold expressions
_PARTS = {
    ast.Neg: lambda n: (n.operand,), ast.BinOp: lambda n: (n.left, n.right), ast.Call: lambda n: (n.arg,),
    ast.Vector: lambda n: n.items, ast.At: lambda n: (n.vector,), ast.Turn: lambda n: tuple(r.angle for r in n.rotations),
    ast.Range: lambda n: (n.low, n.high), ast.NamedDirection: lambda n: (), ast.VectorDirection: lambda n: (n.vector,),
    ast.ModelNode: lambda n: tuple(a.expr for a in n.args) + (n.values or ()), ast.ConstNode: lambda n: (n.expr,),
}


def _placements(machine: ast.MachineNode) -> list:
    return [s for s in machine.statements if isinstance(s, (ast.BaseStmt, ast.AxisStmt, ast.PlacedStmt))]


def names(machine: ast.MachineNode) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    """The bodies, axes and params the file defines, in file order (each once)."""
    places = _placements(machine)
    bodies = tuple(dict.fromkeys(s.body.text for s in places))
    axes = tuple(dict.fromkeys(s.axis.text for s in places if isinstance(s, ast.AxisStmt)))
    params = tuple(dict.fromkeys(s.name.text for s in machine.statements if isinstance(s, ast.ParamStmt)))
    return bodies, axes, params


def sensor_names(machine: ast.MachineNode) -> tuple[str, ...]:
    """The sensors the file declares, in file order (each once; docs/thermal.md)."""
    return tuple(dict.fromkeys(s.name.text for s in machine.statements if isinstance(s, ast.SensorStmt)))


def _site_occurrence(text: str, span: Span, axes: set[str], bodies: set[str], sites: tuple[str, ...]) -> Occurrence | None:
    """The axis or placed body inside an ISO term name (``EYX`` -> axis X at the name's third column); ``sites``:
    the axes and bodies, as one tuple."""
    iso = split_iso_name(text, sites)
    if iso is None or not (iso.axis in axes or iso.axis in bodies):
        return None
    start = span.start + len(text) - len(iso.axis)
    return Occurrence(AXIS if iso.axis in axes else BODY, iso.axis, Span(span.line, start, span.end), False)


def _expression_uses(node, axes: set[str], params: set[str], sensors: frozenset[str] = frozenset()
                     ) -> Iterator[Occurrence]:
    for ref in refs(node):
        kind = PARAM if ref.name in params else AXIS if ref.name in axes else SENSOR if ref.name in sensors else None
        if kind is not None:
            end = ref.pos.end_column if ref.pos.end_column is not None else ref.pos.column + len(ref.name)
            yield Occurrence(kind, ref.name, Span(ref.pos.line, ref.pos.column, end), False)


def occurrences(machine: ast.MachineNode) -> tuple[Occurrence, ...]:
    """Every definition and use of a body, axis or param in the file, in file order."""
    bodies, axes, params = (set(n) for n in names(machine))
    sensors = frozenset(sensor_names(machine))
    sites = tuple(axes) + tuple(bodies)
    found: list[Occurrence] = []
    for stmt in machine.statements:
        if isinstance(stmt, ast.SensorStmt):
            found.append(Occurrence(SENSOR, stmt.name.text, name_span(stmt.name), True))
            found.extend(_expression_uses(stmt.options, axes, params))
        elif isinstance(stmt, ast.ParamStmt):
            found.append(Occurrence(PARAM, stmt.name.text, name_span(stmt.name), True))
            found.extend(_expression_uses(stmt.expr, axes, params))
        elif isinstance(stmt, ast.BaseStmt):
            found.append(Occurrence(BODY, stmt.body.text, name_span(stmt.body), True))
        elif isinstance(stmt, (ast.AxisStmt, ast.PlacedStmt)):
            if isinstance(stmt, ast.AxisStmt):
                found.append(Occurrence(AXIS, stmt.axis.text, name_span(stmt.axis), True))
            found.append(Occurrence(BODY, stmt.body.text, name_span(stmt.body), True))
            found.append(Occurrence(BODY, stmt.parent.text, name_span(stmt.parent), False))
            found.extend(_expression_uses(stmt.options, axes, params))
            if isinstance(stmt, ast.AxisStmt):
                found.extend(_expression_uses(stmt.direction, axes, params))
        elif isinstance(stmt, ast.ErrorsBlock):
            if stmt.axis is not None and (stmt.axis.text in axes or stmt.axis.text in bodies):
                kind = AXIS if stmt.axis.text in axes else BODY
                found.append(Occurrence(kind, stmt.axis.text, name_span(stmt.axis), False))
            for term in stmt.terms:
                site = _site_occurrence(term.name.text, name_span(term.name), axes, bodies, sites)
                if site is not None:
                    found.append(site)
                for model in term.models:
                    found.extend(_expression_uses(model, axes, params, sensors))
                    of = getattr(model, "of", None)  # ``poly(1) of=T_spindle``
                    if of is not None and (of.text in sensors or of.text in axes):
                        found.append(Occurrence(SENSOR if of.text in sensors else AXIS, of.text, name_span(of), False))
    return tuple(found)


def at(found: tuple[Occurrence, ...], line: int, column: int) -> Occurrence | None:
    """The occurrence under the cursor (1-based line and column), if any."""
    return next((o for o in found if o.span.holds(line, column)), None)


def same(found: tuple[Occurrence, ...], target: Occurrence) -> list[Occurrence]:
    """Every occurrence of the body, axis or param ``target`` names (its definition first)."""
    hits = [o for o in found if o.kind == target.kind and o.name == target.name]
    return sorted(hits, key=lambda o: not o.definition)


def definition(found: tuple[Occurrence, ...], target: Occurrence) -> Occurrence | None:
    """Where the body, axis or param ``target`` names is defined."""
    return next((o for o in found if o.kind == target.kind and o.name == target.name and o.definition), None)
