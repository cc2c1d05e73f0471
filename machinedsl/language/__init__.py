"""The language: ``.machine`` text -> AST (lark) -> validated Machine (semantic checks with file:line:col)."""

from __future__ import annotations

from pathlib import Path

from machinedsl.errors import Diagnostic, Location, MachineFileError
from machinedsl.io import read_bytes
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
    data = read_bytes(path, "machine file")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data[: err.start].count(b"\n") + 1
        column = err.start - (data.rfind(b"\n", 0, err.start) + 1) + 1
        raise MachineFileError([Diagnostic(Location(str(path), line, column), "the file is not UTF-8 text",
                                           "save it as UTF-8")]) from None
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise MachineFileError([Diagnostic(Location(str(path), line, 1), "the file holds a NUL byte",
                                           "a machine file is text")])
    return text.replace("\r\n", "\n").replace("\r", "\n")


def load_machine(path: str | Path) -> Machine:
    """Read, parse and validate a ``.machine`` file."""
    return parse_machine(read_source(path), str(path))


__all__ = ["Machine", "extend", "load_machine", "parse_machine", "read_source", "with_values"]
