"""The language: ``.machine`` text -> AST (lark) -> validated Machine (semantic checks with file:line:col)."""

from __future__ import annotations

from pathlib import Path

from machinedsl.errors import Diagnostic, Location, MachineFileError
from machinedsl.io import NotTextError, decode_text, read_bytes
from machinedsl.language.build import build
from machinedsl.language.edit import extend, with_values
from machinedsl.language.parse import parse_ast
from machinedsl.model import Machine


def parse_machine(text: str, path: str = "<string>") -> Machine:
    """Parse and validate machine text; raises MachineFileError with every problem found."""
    return build(parse_ast(text, path), path, text)


def read_source(path: str | Path) -> str:
    """A machine file's text; unreadable or non-UTF-8 files raise a one-line MachineDSLError."""
    path = Path(path)
    try:
        text = decode_text(read_bytes(path, "machine file"), path, "machine file", nul=False)
    except NotTextError as err:
        raise MachineFileError([Diagnostic(Location(err.path, err.line, err.column), err.problem, err.hint)]) from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


def load_machine(path: str | Path) -> Machine:
    """Read, parse and validate a ``.machine`` file."""
    return parse_machine(read_source(path), str(path))


__all__ = ["Machine", "extend", "load_machine", "parse_machine", "read_source", "with_values"]
