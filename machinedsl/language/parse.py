"""Text -> AST with lark (LALR), turning lark's exceptions into located, readable diagnostics."""

from __future__ import annotations

import unicodedata
from functools import cache

from lark import Lark, Token, Tree, UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from machinedsl.errors import Diagnostic, Location, MachineFileError
from machinedsl.language.ast import MachineNode, ToAst
from machinedsl.resources import grammar_text

#: how terminals are named to a person
_TERMINALS = {
    "NAME": "a name", "NUMBER": "a number", "STRING": 'a "title"', "_NL": "end of line",
    "SEMICOLON": "';'", "LBRACE": "'{'", "RBRACE": "'}'", "LPAR": "'('", "RPAR": "')'",
    "LSQB": "'['", "RSQB": "']'", "COMMA": "','", "COLON": "':'", "EQUAL": "'='", "ASSIGN": "'=' or '+='",
    "SIGN": "'+' or '-'", "PLUS": "'+'", "MINUS": "'-'", "STAR": "'*'", "SLASH": "'/'", "__ANON_0": "'..'",
    "LINEAR": "linear", "ROTARY": "rotary", "ALONG": "along", "ABOUT": "about", "FIXED": "fixed",
    "WORKPIECE": "workpiece", "TOOL": "tool", "MACHINE": "machine", "UNITS": "units", "PARAM": "param",
    "BASE": "base", "ERRORS": "errors", "ON": "on", "AT": "at", "TURN": "turn", "RANGE": "range",
    "SENSOR": "sensor", "UNIT": "unit", "OF": "of",
    "$END": "end of file",
}

#: hints for sets of expected terminals that people run into
_HINTS = [
    ({"ALONG", "ABOUT"}, "an axis needs `along DIR` (linear) or `about DIR` (rotary), e.g. `along +x`"),
    ({"SIGN", "LPAR"}, "a direction is +x, -y, +z ... or a vector such as (1, 0, 0)"),
    ({"ON"}, "a body is placed with `BODY on PARENT`"),
    ({"COLON"}, "an axis statement reads `linear X: BODY on PARENT along +x`"),
    ({"UNITS", "PARAM", "BASE", "ERRORS"},
     "statements are units, param, sensor, base, linear, rotary, fixed, workpiece, tool, errors"),
    ({"UNIT"}, "a sensor reads `sensor T_spindle \"spindle housing\" unit degC` (unit degC or K)"),
    ({"ASSIGN"}, "an error term reads `EXX = legendre(3)` or `EXX += backlash`"),
    ({"MACHINE"}, "a file holds one `machine NAME { ... }` block"),
]


@cache
def parser() -> Lark:
    return Lark(grammar_text(), parser="lalr", propagate_positions=True, maybe_placeholders=True)


def _describe(expected: set[str]) -> str:
    names = sorted({_TERMINALS.get(t, t.lower()) for t in expected})
    if len(names) > 6:
        names = names[:6] + ["..."]
    return ", ".join(names)


def _hint(expected: set[str]) -> str:
    for keys, hint in _HINTS:
        if keys <= expected:
            return hint
    return f"expected {_describe(expected)}" if expected else ""


def syntax_diagnostic(err: UnexpectedInput, path: str, lines: list[str]) -> Diagnostic:
    line = max(getattr(err, "line", 1) or 1, 1)
    column = max(getattr(err, "column", 1) or 1, 1)
    source_line = lines[line - 1] if 0 < line <= len(lines) else None
    if isinstance(err, UnexpectedToken) and err.token.type == "$END" or isinstance(err, UnexpectedEOF):
        last = next((i for i in range(len(lines) - 1, -1, -1) if lines[i].strip()), 0)  # the last non-blank line
        line, column = last + 1, len(lines[last]) + 1 if lines else 1
        expected = set(getattr(err, "expected", ()) or ())
        return Diagnostic(Location(path, line, column), "the file ends too early",
                          "a closing `}` is missing" if "RBRACE" in expected or not expected else _hint(expected),
                          lines[last] if lines else None)
    if isinstance(err, UnexpectedToken):
        token = err.token
        text = str(token).replace("\n", "\\n")
        what = "end of line" if token.type == "_NL" else f"'{text}'"
        end = token.end_column if token.end_line == token.line and token.type != "_NL" else None
        return Diagnostic(Location(path, line, column, end), f"unexpected {what}", _hint(set(err.expected)),
                          source_line)
    if isinstance(err, UnexpectedCharacters):
        char = f"'{err.char}'" if err.char.isprintable() else ascii(err.char)
        if unicodedata.category(err.char) == "Nd" or unicodedata.numeric(err.char, None) is not None:
            name = unicodedata.name(err.char, "a digit")
            return Diagnostic(Location(path, line, column, column + 1),
                              f"{char} (U+{ord(err.char):04X} {name}) is not an ASCII digit",
                              "numbers are written with the digits 0-9", source_line)
        allowed = set(err.allowed or ())
        return Diagnostic(Location(path, line, column, column + 1), f"unexpected character {char}",
                          _hint(allowed) if allowed else "", source_line)
    return Diagnostic(Location(path, line, column), "syntax error", str(err).splitlines()[0], source_line)


#: deepest parse tree accepted (a statement and its expression nesting); deeper input is refused with a
#: message before anything recursive (the AST transformer, sympy) walks it
MAX_DEPTH = 100


def source_lines(text: str) -> list[str]:
    """The lines of ``text`` as lark counts them (only ``\\n`` ends a line, unlike ``str.splitlines``)."""
    return text.split("\n")


def _too_deep(tree: Tree, limit: int) -> Tree | None:
    """The first subtree deeper than ``limit`` levels (found without recursion), or None."""
    stack = [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > limit:
            return node
        stack.extend((child, depth + 1) for child in node.children if isinstance(child, Tree))
    return None


def _first_token(tree: Tree) -> Token | None:
    while isinstance(tree, Tree):
        tree = next((c for c in tree.children if c is not None), None)
    return tree if isinstance(tree, Token) else None


#: the largest machine text accepted, in characters. Parsing costs about 200 bytes of memory per character
#: (measured: 20,000 params in 0.73 MB peaked at 260 MB), so 2 MiB (~55,000 params) stays well under 1 GB.
MAX_CHARS = 2 * 1024 * 1024


def parse_ast(text: str, path: str = "<string>") -> MachineNode:
    """Parse machine text into its AST; syntax errors raise MachineFileError with file:line:col."""
    if len(text) > MAX_CHARS:
        raise MachineFileError([Diagnostic(
            Location(path, 1, 1), f"the machine text is {len(text) / 2**20:.1f} MiB, over the limit of "
            f"{MAX_CHARS // 2**20} MiB", "a machine file describes a machine; measured values go in a measurement file")])
    lines = source_lines(text)
    try:
        tree = parser().parse(text)
    except UnexpectedInput as err:
        raise MachineFileError([syntax_diagnostic(err, path, lines)]) from None
    deep = _too_deep(tree, MAX_DEPTH)
    if deep is not None:
        token = _first_token(deep)
        line, column = (token.line, token.column) if token is not None else (1, 1)
        raise MachineFileError([Diagnostic(Location(path, line, column), "expression nested too deeply",
                                           f"at most {MAX_DEPTH} levels; split it into params",
                                           lines[line - 1] if 0 < line <= len(lines) else None)])
    return ToAst().transform(tree)


def parse_statements(text: str, path: str = "<statement>") -> tuple:
    """The statements of ``text`` (what may stand between a machine's braces, e.g. ``errors { EXX += backlash }``)
    as syntax nodes placed nowhere (``ast.NOWHERE``), like the nodes of a structural edit. A syntax error is a
    MachineFileError located in ``text`` (``path:LINE:COL``)."""
    import dataclasses

    from machinedsl.language import ast

    wrapped = "machine _ {\n" + text + "\n}\n"
    try:
        node = parse_ast(wrapped, path)
    except MachineFileError as err:
        lines = source_lines(text)

        def moved(d: Diagnostic) -> Diagnostic:
            if d.location is None:
                return d
            line = min(max(d.location.line - 1, 1), max(len(lines), 1))
            return dataclasses.replace(d, location=dataclasses.replace(d.location, line=line),
                                       source_line=lines[line - 1] if lines else None)

        raise MachineFileError([moved(d) for d in err.diagnostics]) from None

    def nowhere(value):
        if isinstance(value, ast.Pos):
            return ast.NOWHERE
        if isinstance(value, tuple):
            return tuple(nowhere(v) for v in value)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return dataclasses.replace(value, **{f.name: nowhere(getattr(value, f.name)) for f in dataclasses.fields(value)
                                                  if f.init})
        return value

    return nowhere(node.statements)
