"""What the cursor rests on, said in Markdown: an error term's ISO meaning, unit and parameters; a body's parent,
axis and place in the tree; an axis's motion; a param's value; a model's signature and the meaning of its values.

Everything comes from the syntax tree, so hover works while the file still has semantic problems; what only a
checked machine knows (a param's value, the chain an axis is on, a model's bound parameters) is added when the file
checks clean.
"""

from __future__ import annotations

from dataclasses import dataclass

from machinedsl.errors import MachineDSLError
from machinedsl.language import ast
from machinedsl.language.expressions import ExpressionError, to_float
from machinedsl.language.format import direction_text, expr_text, option_text
from machinedsl.lsp.analysis import Analysis
from machinedsl.lsp.index import AXIS, BODY, PARAM, SENSOR, Span, at, name_span, same
from machinedsl.model import Machine
from machinedsl.model.iso import describe, split_iso_name
from machinedsl.model.kinds import JointKind
from machinedsl.model.units import DEFAULTS, FACTORS, Units
from machinedsl.terms import TermModel, available_models


@dataclass(frozen=True)
class Hover:
    """Markdown to show, and the span of the word it is about."""

    text: str
    span: Span


def file_units(syntax: ast.MachineNode) -> Units:
    """The units the file declares (an unknown quantity or unit ignored: ``check`` reports it), else the defaults."""
    chosen = {q.text: u.text for s in syntax.statements if isinstance(s, ast.UnitsStmt) for q, u in s.items
              if q.text in FACTORS and u.text in FACTORS[q.text]}
    return Units(**{**DEFAULTS, **chosen})


def _placements(syntax: ast.MachineNode) -> dict[str, ast.BaseStmt | ast.AxisStmt | ast.PlacedStmt]:
    """Each body's first placing statement."""
    out: dict = {}
    for s in syntax.statements:
        if isinstance(s, (ast.BaseStmt, ast.AxisStmt, ast.PlacedStmt)):
            out.setdefault(s.body.text, s)
    return out


def _axes(syntax: ast.MachineNode) -> dict[str, ast.AxisStmt]:
    out: dict = {}
    for s in syntax.statements:
        if isinstance(s, ast.AxisStmt):
            out.setdefault(s.axis.text, s)
    return out


def chain(syntax: ast.MachineNode, body: str) -> list[str]:
    """The bodies from the base down to ``body`` (stops at an unknown parent or a cycle)."""
    places = _placements(syntax)
    path = [body]
    while body in places and not isinstance(places[body], ast.BaseStmt):
        body = places[body].parent.text
        if body in path:
            break
        path.append(body)
    return path[::-1]


def _value_of(syntax: ast.MachineNode, machine: Machine | None, name: str) -> float | None:
    """A param's value: the checked machine's, else the file's params evaluated in order as far as they go."""
    if machine is not None:
        return next((p.value for p in machine.params if p.name == name), None)
    values: dict[str, float] = {}
    for s in syntax.statements:
        if isinstance(s, ast.ParamStmt) and s.name.text not in values:
            try:
                values[s.name.text] = to_float(s.expr, values)
            except ExpressionError:
                pass
    return values.get(name)


def _side(machine: Machine | None, body: str) -> str:
    if machine is None:
        return ""
    try:
        return f" — on the **{machine.side(body)}** side"
    except (KeyError, ValueError, MachineDSLError):
        return ""


def body_text(analysis: Analysis, name: str) -> str:
    syntax = analysis.syntax
    stmt = _placements(syntax).get(name)
    if stmt is None:
        return f"**{name}**: no statement places this body"
    lines = [f"**body {name}**" + _side(analysis.machine, name)]
    if isinstance(stmt, ast.BaseStmt):
        lines.append("the base: the root of the tree")
    elif isinstance(stmt, ast.AxisStmt):
        lines.append(f"{stmt.kind.text} axis **{stmt.axis.text}**, on `{stmt.parent.text}`, {stmt.motion.text} "
                     f"`{direction_text(stmt.direction)}`")
    else:
        lines.append(f"{stmt.kind.text}, on `{stmt.parent.text}`")
    if not isinstance(stmt, ast.BaseStmt) and stmt.options:
        lines.append(", ".join(f"`{option_text(o)}`" for o in stmt.options))
    lines.append("tree: " + " → ".join(chain(syntax, name)))
    kids = [s.body.text for s in syntax.statements
            if isinstance(s, (ast.AxisStmt, ast.PlacedStmt)) and s.parent.text == name]
    if kids:
        lines.append("carries: " + ", ".join(kids))
    return "\n\n".join(lines)


def axis_text(analysis: Analysis, name: str) -> str:
    syntax = analysis.syntax
    stmt = _axes(syntax).get(name)
    if stmt is None:
        return f"**{name}**: not an axis of this machine"
    units = file_units(syntax)
    unit = units.position_unit(JointKind(stmt.kind.text))
    lines = [f"**{stmt.kind.text} axis {name}** ({unit})" + _side(analysis.machine, stmt.body.text),
             f"moves `{stmt.body.text}` on `{stmt.parent.text}` {stmt.motion.text} `{direction_text(stmt.direction)}`"]
    lines += [f"`{option_text(o)}`" for o in stmt.options]
    lines.append("tree: " + " → ".join(chain(syntax, stmt.body.text)))
    terms = [t.name.text for b in syntax.statements if isinstance(b, ast.ErrorsBlock) for t in b.terms
             if (iso := split_iso_name(t.name.text, tuple(_axes(syntax)))) is not None and iso.axis == name]
    if terms:
        lines.append("error terms: " + ", ".join(dict.fromkeys(terms)))
    return "\n\n".join(lines)


def param_text(analysis: Analysis, name: str) -> str:
    stmt = next((s for s in analysis.syntax.statements if isinstance(s, ast.ParamStmt) and s.name.text == name), None)
    if stmt is None:
        return f"**{name}**: no param of this name"
    value = _value_of(analysis.syntax, analysis.machine, name)
    written = expr_text(stmt.expr)
    shown = f"{value:g}" if value is not None else "(no value: see the problems of this file)"
    head = f"**param {name}** = {shown}"
    uses = len(same(analysis.names, next(o for o in analysis.names if o.kind == PARAM and o.name == name))) - 1
    return "\n\n".join([head] + ([f"written `{written}`"] if written != shown else []) + [f"used {uses}×"])


def sensor_text(analysis: Analysis, name: str) -> str:
    """A sensor's hover: its label, unit, range, the reference its models are deviations from, the terms using it."""
    stmt = next((s for s in analysis.syntax.statements if isinstance(s, ast.SensorStmt) and s.name.text == name), None)
    if stmt is None:
        return f"**{name}**: no sensor of this name"
    head = f"**sensor {name}**" + (f" — {stmt.label}" if stmt.label else "") + f" ({stmt.unit.text})"
    lines = [head, "a temperature: an input without a default, a measurement column of that name; a model of it "
             "(`poly(1) of=" + name + "`) is a function of its deviation from 20 °C, in K (docs/thermal.md)"]
    machine = analysis.machine
    if machine is not None and name in machine.sensor_names:
        sensor = machine.sensor(name)
        if sensor.range is not None:
            lines.append(f"range {sensor.range[0]:g} .. {sensor.range[1]:g} {sensor.unit}")
        users = [t.name for t in machine.terms if any(u.variable == name or name in u.basis.axes for u in t.models)]
        lines.append("error terms: " + ", ".join(users) if users else "used by no term")
    return "\n\n".join(lines)


def model_text(model: TermModel) -> str:
    keywords = ", ".join(f"`{k}=`" for k in (*model.keywords, "of"))
    parts = [f"**{model.signature or model.name}** — {model.summary}"]
    if model.meaning:
        parts.append(f"values: `{model.meaning}`")
    parts.append(f"keywords: {keywords}")
    return "\n\n".join(parts)


def term_text(analysis: Analysis, stmt: ast.TermStmt) -> str:
    syntax = analysis.syntax
    axes = _axes(syntax)
    places = _placements(syntax)
    placed = tuple(b for b, s in places.items() if not isinstance(s, ast.AxisStmt))
    name = stmt.name.text
    iso = split_iso_name(name, tuple(axes) + placed)
    if iso is None or not (iso.axis in axes or iso.axis in placed):
        return f"**{name}**: not an ISO 230 error name of this machine's axes or placed bodies"
    kind = JointKind(axes[iso.axis].kind.text) if iso.axis in axes else JointKind.FIXED
    unit = file_units(syntax).term_unit(iso.component in "XYZ")
    kind_word = "location error" if iso.is_location else "motion error"
    lines = [f"**{name}** — {describe(name, iso, kind)}", f"ISO 230 {kind_word} of `{iso.axis}`, in **{unit}**"]
    machine = analysis.machine
    if machine is not None and any(t.name == name for t in machine.terms):
        params = [p for p in machine.parameters if p.term == name]
        lines.append("parameters: " + ", ".join(
            f"`{p.symbol}` ({p.unit}" + (f" = {p.value:g})" if p.value is not None else ", fitted)") for p in params))
        side = machine.axis_side(iso.axis)
        if not side.acts and iso.axis not in machine.tools[1:]:  # a further tool point acts on its rows
            lines.append(f"no effect: on the {side} chain")
    return "\n\n".join(lines)


def _term_at(syntax: ast.MachineNode, line: int, column: int) -> ast.TermStmt | None:
    for block in syntax.statements:
        if isinstance(block, ast.ErrorsBlock):
            for term in block.terms:
                if name_span(term.name).holds(line, column):
                    return term
    return None


def _model_at(syntax: ast.MachineNode, line: int, column: int) -> ast.ModelNode | None:
    for block in syntax.statements:
        if isinstance(block, ast.ErrorsBlock):
            for term in block.terms:
                for model in term.models:
                    if isinstance(model, ast.ModelNode) and name_span(model.name).holds(line, column):
                        return model
    return None


def hover(analysis: Analysis, line: int, column: int) -> Hover | None:
    """The hover at (line, column), 1-based in characters; None where there is nothing to say (or no syntax)."""
    syntax = analysis.syntax
    if syntax is None:
        return None
    term = _term_at(syntax, line, column)
    if term is not None:
        return Hover(term_text(analysis, term), name_span(term.name))
    model = _model_at(syntax, line, column)
    if model is not None:
        models = available_models()
        if model.name.text in models:
            return Hover(model_text(models[model.name.text]), name_span(model.name))
        return None
    found = at(analysis.names, line, column)
    if found is None:
        return None
    text = {BODY: body_text, AXIS: axis_text, PARAM: param_text, SENSOR: sensor_text}[found.kind](analysis, found.name)
    return Hover(text, found.span)
