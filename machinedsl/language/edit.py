"""Structural edits: a Machine and statements (as data) in, a Machine out — no text is parsed.

``extend(machine, statements)`` is what pasting the statements before the machine's closing ``}`` and
parsing again would give; ``with_values(machine, values)`` is what writing ``[values]`` after each fitted
model would give. Both edit the machine's syntax tree and validate it again (``build``), so every check
of a file applies to them. The new nodes sit at ``ast.NOWHERE``: their uses have no location in the file;
``source`` and ``path`` stay those of the file the machine was read from, and ``edits`` names each edit made since,
so that code generated from the result names what it was derived from (:mod:`machinedsl.language.provenance`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping

from machinedsl.errors import MachineDSLError
from machinedsl.language import ast
from machinedsl.language.build import build
from machinedsl.language.format import model_text
from machinedsl.model import Machine
from machinedsl.terms.call import ModelCall


def _name(text: str) -> ast.Name:
    return ast.Name(text, ast.NOWHERE)


def number(value: float, full: bool = False) -> ast.Expr:
    """A number node: the shortest text that reads back as ``value`` (``12.5``, ``360``); ``full`` keeps
    Python's ``repr`` (``6.0``), as fitted values are written. Non-finite values are refused."""
    value = float(value)
    if not math.isfinite(value):
        raise MachineDSLError(f"cannot write the non-finite number {value!r} into a machine")
    if value == 0:
        return ast.Num("0", ast.NOWHERE)
    text = repr(abs(value))
    if not full and text.endswith(".0"):
        text = text[:-2]
    num = ast.Num(text, ast.NOWHERE)
    return ast.Neg(num, ast.NOWHERE) if value < 0 else num


def call_node(call: ModelCall, values: Iterable[float] | None = None) -> ast.ModelNode:
    """The syntax node of a model call (with known ``values`` if given)."""
    args = tuple(ast.Arg(None, a if isinstance(a, ast.Expr) else number(a), ast.NOWHERE) for a in call.args)
    args += tuple(ast.Arg(_name(k), number(v), ast.NOWHERE) for k, v in call.kwargs)
    vals = tuple(number(v, full=True) for v in values) if values is not None else None
    return ast.ModelNode(_name(call.name), args, vals, ast.NOWHERE, _name(call.of) if call.of is not None else None)


def call_text(call: ModelCall) -> str:
    """``fourier(1, period=20)``: the call as the formatter prints it."""
    return model_text(call_node(call))


def term_statement(term: str, op: str, call: ModelCall | float, values: Iterable[float] | None = None) -> ast.TermStmt:
    """``EXX += backlash`` (``op`` "=" or "+="; known ``values`` if given); a number makes a constant term
    ``EC0A2 = 0.005``."""
    if op not in ("=", "+="):
        raise ValueError(f"op must be '=' or '+=', got {op!r}")
    node = call_node(call, values) if isinstance(call, ModelCall) else ast.ConstNode(number(call), ast.NOWHERE)
    return ast.TermStmt(_name(term), op, (node,), ast.NOWHERE)


def errors_block(terms: Iterable[ast.TermStmt], axis: str | None = None) -> ast.ErrorsBlock:
    """``errors [AXIS] { ... }`` holding ``terms``."""
    return ast.ErrorsBlock(_name(axis) if axis else None, tuple(terms), ast.NOWHERE)


def statement_text(block: ast.ErrorsBlock) -> str:
    """A one-line ``errors { EXX += backlash }`` (what diagnose shows to paste)."""
    parts = "; ".join(f"{t.name.text} {t.op} {' + '.join(model_text(m) for m in t.models)}" for t in block.terms)
    head = f"errors {block.axis.text} " if block.axis else "errors "
    return f"{head}{{ {parts} }}"


def _syntax(machine: Machine) -> ast.MachineNode:
    if not isinstance(machine.syntax, ast.MachineNode):
        raise ValueError(f"machine {machine.name} was not built from a syntax tree")
    return machine.syntax


def extend(machine: Machine, statements: Iterable[ast.Statement]) -> Machine:
    """``machine`` with ``statements`` added after its last statement, validated again."""
    node = _syntax(machine)
    return build(dataclasses.replace(node, statements=node.statements + tuple(statements)), machine.path,
                 machine.source, edits=machine.edits + ("extend",))


def with_values(machine: Machine, values: Mapping[str, float]) -> Machine:
    """``machine`` with known values for every free model whose parameters (by symbol) are all in ``values``."""
    node = _syntax(machine)
    edits: dict[tuple[int, int, int], tuple[ast.Expr, ...]] = {}
    for term in machine.terms:
        for index, use in enumerate(term.models):
            own = [p for p in machine.parameters if p.term == term.name and p.model_index == index]
            if use.values is None and use.origin is not None and own and all(p.symbol in values for p in own):
                edits[use.origin] = tuple(number(values[p.symbol], full=True) for p in own)
    statements = list(node.statements)
    for (b, t, k), numbers in edits.items():
        block = statements[b]
        stmt = block.terms[t]
        models = list(stmt.models)
        models[k] = dataclasses.replace(models[k], values=numbers)
        terms = list(block.terms)
        terms[t] = dataclasses.replace(stmt, models=tuple(models))
        statements[b] = dataclasses.replace(block, terms=tuple(terms))
    return build(dataclasses.replace(node, statements=tuple(statements)), machine.path, machine.source,
                 edits=machine.edits + ("with_values",))


def without_values(machine: Machine) -> Machine:
    """``machine`` with every model's known values dropped, a bare number becoming ``const``: all its parameters free
    (what a re-identification of a calibrated file fits)."""
    def free(m):
        if isinstance(m, ast.ConstNode):
            return ast.ModelNode(ast.Name("const", m.pos), (), None, m.pos)
        return dataclasses.replace(m, values=None)

    node = _syntax(machine)
    statements = list(node.statements)
    for b, block in enumerate(statements):
        if not isinstance(block, ast.ErrorsBlock):
            continue
        terms = [dataclasses.replace(stmt, models=tuple(map(free, stmt.models)))
                 for stmt in block.terms]
        statements[b] = dataclasses.replace(block, terms=tuple(terms))
    return build(dataclasses.replace(node, statements=tuple(statements)), machine.path, machine.source,
                 edits=machine.edits + ("without_values",))


def statements_of(items) -> tuple[ast.Statement, ...]:
    """Statements from what a user holds: syntax nodes, text (``"errors { EXX += backlash }"``, parsed), a
    candidate of ``diagnose`` (its ``statement``), a scored one (its ``candidate``), or several of these."""
    from machinedsl.language.parse import parse_statements

    out: list[ast.Statement] = []
    for item in items:
        if isinstance(item, str):
            out += parse_statements(item)
        elif isinstance(item, (list, tuple)):
            out += statements_of(item)
        elif hasattr(item, "candidate") and hasattr(item.candidate, "statement"):
            out.append(item.candidate.statement)
        elif hasattr(item, "statement"):
            out.append(item.statement)
        else:
            out.append(item)
    return tuple(out)


def extend_located(machine: Machine, items) -> Machine:
    """``extend(machine, statements_of(items))`` (``machinedsl.extend``); a problem of an added statement, which has no
    place in the machine's file, is said without a file position instead of at line 0."""
    from machinedsl.errors import MachineFileError

    try:
        return extend(machine, statements_of(items))
    except MachineFileError as err:
        if not any(d.location is not None and d.location.line == 0 for d in err.diagnostics):
            raise
        raise MachineFileError([dataclasses.replace(d, location=None, source_line=None)
                                if d.location is not None and d.location.line == 0 else d
                                for d in err.diagnostics]) from None
