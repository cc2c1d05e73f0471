"""A machine file as an outline: its params, its tree of bodies (each under the body it sits on) and its errors
blocks with their terms, from the syntax tree (positions 1-based, end column exclusive)."""

from __future__ import annotations

from dataclasses import dataclass

from machinedsl.language import ast
from machinedsl.language.format import direction_text, expr_text
from machinedsl.lsp.index import Span, name_span

MACHINE, PARAM, BODY, AXIS_BODY, ERRORS, TERM, SENSOR = ("machine", "param", "body", "axis body", "errors", "term",
                                                          "sensor")


@dataclass(frozen=True)
class Symbol:
    """One entry of the outline: its name, what it is (``kind``), a detail, the whole statement's extent
    (``first``..``last``: (line, column) pairs) and the name's ``span``, and the entries below it."""

    name: str
    kind: str
    detail: str
    first: tuple[int, int]
    last: tuple[int, int]
    span: Span
    children: tuple[Symbol, ...] = ()


def _extent(pos: ast.Pos, lines: tuple[str, ...]) -> tuple[tuple[int, int], tuple[int, int]]:
    """Where a statement starts and ends: its end column, or the end of its last line when it spans several."""
    if pos.end_line is None:
        end = pos.end_column if pos.end_column is not None else len(lines[pos.line - 1]) + 1
        return (pos.line, pos.column), (pos.line, end)
    last = pos.end_line
    return (pos.line, pos.column), (last, len(lines[last - 1]) + 1 if 0 < last <= len(lines) else 1)


def _placed(stmt, lines, children: tuple[Symbol, ...]) -> Symbol:
    first, last = _extent(stmt.pos, lines)
    if isinstance(stmt, ast.BaseStmt):
        detail, kind = "base", BODY
    elif isinstance(stmt, ast.AxisStmt):
        detail, kind = f"{stmt.kind.text} {stmt.axis.text} {stmt.motion.text} {direction_text(stmt.direction)}", AXIS_BODY
    else:
        detail, kind = stmt.kind.text, BODY
    return Symbol(stmt.body.text, kind, detail, first, last, name_span(stmt.body), children)


def tree_symbols(syntax: ast.MachineNode, lines: tuple[str, ...]) -> list[Symbol]:
    """The bodies as a tree: each under its parent; a body whose parent is unknown (or in a cycle) at the top."""
    places = [s for s in syntax.statements if isinstance(s, (ast.BaseStmt, ast.AxisStmt, ast.PlacedStmt))]
    first_place = {}
    for s in places:
        first_place.setdefault(s.body.text, s)
    kids: dict[str, list] = {}
    for s in first_place.values():
        if not isinstance(s, ast.BaseStmt):
            kids.setdefault(s.parent.text, []).append(s)
    done: set[str] = set()

    def symbol(stmt) -> Symbol:
        done.add(stmt.body.text)
        below = tuple(symbol(k) for k in kids.get(stmt.body.text, []) if k.body.text not in done)
        return _placed(stmt, lines, below)

    roots = [symbol(s) for s in first_place.values() if isinstance(s, ast.BaseStmt)]
    roots += [symbol(s) for s in first_place.values() if s.body.text not in done]  # unknown parent, or a cycle
    return roots


def outline(syntax: ast.MachineNode, lines: tuple[str, ...]) -> list[Symbol]:
    """The document's outline: one machine symbol holding params, sensors, the body tree and the errors blocks."""
    inner: list[Symbol] = []
    for stmt in syntax.statements:
        if isinstance(stmt, ast.ParamStmt):
            first, last = _extent(stmt.pos, lines)
            inner.append(Symbol(stmt.name.text, PARAM, f"= {expr_text(stmt.expr)}", first, last, name_span(stmt.name)))
        elif isinstance(stmt, ast.SensorStmt):
            first, last = _extent(stmt.pos, lines)
            detail = (f"{stmt.label} " if stmt.label else "") + f"({stmt.unit.text})"
            inner.append(Symbol(stmt.name.text, SENSOR, detail, first, last, name_span(stmt.name)))
    inner += tree_symbols(syntax, lines)
    for stmt in syntax.statements:
        if isinstance(stmt, ast.ErrorsBlock):
            first, last = _extent(stmt.pos, lines)
            terms = []
            for term in stmt.terms:
                t_first, t_last = _extent(term.pos, lines)
                models = " + ".join(expr_text(m.expr) if isinstance(m, ast.ConstNode) else m.name.text
                                    for m in term.models)
                terms.append(Symbol(term.name.text, TERM, f"{term.op} {models}", t_first, t_last, name_span(term.name)))
            label = f"errors {stmt.axis.text}" if stmt.axis is not None else "errors"
            span = Span(stmt.pos.line, stmt.pos.column, stmt.pos.column + len("errors"))
            inner.append(Symbol(label, ERRORS, "", first, last, span, tuple(terms)))
    first, last = _extent(syntax.pos, lines)
    return [Symbol(syntax.name.text, MACHINE, syntax.title, first, last, name_span(syntax.name), tuple(inner))]
