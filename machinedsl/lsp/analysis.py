"""One version of an open ``.machine`` document, read the way ``machinedsl check`` reads a file.

The text goes through the package's own parser and checks (``machinedsl.language``): the problems are the
Diagnostics ``check`` prints, the syntax tree (when the text parses) gives the names for hover, completion,
definitions and rename, and the Machine (when there is no problem) gives what only a checked model knows (a param's
value, which chain an axis is on, a model's bound parameters). Warnings are the notes ``check`` prints beside a term
that cannot act: a term of an axis on neither or both chains moves the tool and the workpiece alike.
"""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping
from dataclasses import dataclass

from machinedsl.errors import Diagnostic, Location, MachineDSLError, MachineFileError
from machinedsl.language import ast
from machinedsl.language.build import build
from machinedsl.language.parse import parse_ast, source_lines
from machinedsl.lsp.incremental import reparse
from machinedsl.lsp.index import Occurrence, occurrences
from machinedsl.model import Machine
from machinedsl.terms import TermModel


@dataclass(frozen=True)
class Analysis:
    """What is known of one document version: its lines, syntax tree and Machine (None where they fail), the
    errors (as ``check`` reports them, in file order) and the warnings, and every name's occurrence."""

    lines: tuple[str, ...]
    syntax: ast.MachineNode | None
    machine: Machine | None
    errors: tuple[Diagnostic, ...]
    warnings: tuple[Diagnostic, ...]
    names: tuple[Occurrence, ...]


def normalised(text: str) -> str:
    """The text as ``machinedsl check`` reads a file: CRLF and lone CR become LF (lines keep their numbers)."""
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _no_effect(machine: Machine) -> tuple[Diagnostic, ...]:
    """A warning at every term whose axis or placement is on neither chain or on both (``check``'s "no effect")."""
    out = []
    sides = {axis: machine.axis_side(axis) for axis in {t.axis for t in machine.terms}}
    for term in machine.terms:
        side = sides[term.axis]
        if side.acts or term.location is None or term.axis in machine.tools[1:]:  # a further tool point: its rows
            continue
        where = "placement" if term.placement else "axis"
        out.append(Diagnostic(term.location, f"{term.name} has no effect: its {where} {term.axis} is on the {side} "
                              "chain", "a term moves the tool relative to the workpiece only on one of the two "
                              "chains; remove it or check the tree"))
    return tuple(out)


def _unused_sensors(machine: Machine) -> tuple[Diagnostic, ...]:
    """A remark at every sensor no term depends on (``check``'s note; docs/thermal.md)."""
    return tuple(Diagnostic(s.location, f"sensor {s.name} is used by no term",
                            f"add a term of it, e.g. `EZZ += poly(1) of={s.name}`, or let diagnose propose one")
                 for s in machine.sensors if s.name not in machine.used_sensors and s.location is not None)


def analyse(text: str, path: str = "<string>", previous: Analysis | None = None,
            models: Mapping[str, TermModel] | None = None, literals: MutableMapping[str, float] | None = None) -> Analysis:
    """Parse and check ``text`` (named ``path`` in the messages); never raises for a bad machine. ``previous``: the
    analysis of the document's last version (only the statements an edit touched are parsed again); ``models``: the
    term models to bind (default: the installed ones); ``literals``: number literals' values, read and filled."""
    text = normalised(text)
    lines = tuple(source_lines(text))
    syntax = None
    if previous is not None and previous.syntax is not None:
        syntax = reparse(previous.lines, previous.syntax, text, path)
    if syntax is None:
        try:
            syntax = parse_ast(text, path)
        except MachineFileError as err:
            return Analysis(lines, None, None, err.diagnostics, (), ())
    found = occurrences(syntax)
    try:
        machine = build(syntax, path, text, models, literals)
    except MachineFileError as err:
        return Analysis(lines, syntax, None, err.diagnostics, (), found)
    except MachineDSLError as err:  # e.g. no term models installed: one problem, at the top of the file
        return Analysis(lines, syntax, None, (Diagnostic(Location(path, 1, 1), str(err)),), (), found)
    return Analysis(lines, syntax, machine, (), _no_effect(machine) + _unused_sensors(machine), found)
