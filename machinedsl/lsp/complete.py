"""What may be typed at the cursor, found by the language's own LALR parser (``grammars/machine.lark``).

The text before the cursor (less the word being typed) is fed to the parser's interactive mode; the terminals it
would accept next give the keywords, and the tokens it read give the context of a name: a body after ``on``, an axis
or placed body after ``errors``, a term name at the start of a line in an ``errors`` block (the terms valid for that
block's axis: ``EXX EYX EZX EAX EBX ECX`` and ``EX0X`` ... ``EC0X`` for X), a model after ``=``/``+=``/``+`` in a
term, a model's keywords inside its parentheses and an axis or a sensor after ``of=``, a quantity and its units in
``units``, degC and K after a sensor's ``unit``,
x/y/z after ``turn``, a direction after ``along``/``about``, a param in an expression. The names come from the
syntax tree of the last version of the document that parsed (``known``): while a line is half-written the file
does not parse, and the other lines still name the bodies, axes and params.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from lark import Token
from lark.exceptions import LarkError

from machinedsl.language import ast
from machinedsl.language.parse import parser
from machinedsl.lsp.index import names, sensor_names
from machinedsl.model.units import FACTORS, REFERENCE_TEMPERATURE
from machinedsl.terms import available_models

KEYWORD, BODY, AXIS, TERM, MODEL, ARGUMENT, UNIT, PARAM, VALUE, SENSOR = (
    "keyword", "body", "axis", "term", "model", "argument", "unit", "param", "value", "sensor")

def keywords() -> dict[str, str]:
    """The keyword terminals of the grammar (``grammars/machine.lark``) and the word each one is."""
    return {t.name: t.pattern.value for t in parser().terminals
            if t.pattern.type == "str" and t.pattern.value.isalpha()}
DIRECTIONS = ("+x", "-x", "+y", "-y", "+z", "-z")
COMPONENTS = "XYZABC"
_WORD = re.compile(r"[A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Item:
    """One proposal: the text shown (``label``), what it is (``kind``), a one-line ``detail``, and the text to
    insert (``insert``; a snippet with ``${1:...}`` placeholders when ``snippet``)."""

    label: str
    kind: str
    detail: str = ""
    insert: str | None = None
    snippet: bool = False


def term_names(site: str, is_axis: bool) -> list[str]:
    """The ISO 230 terms of one axis (motion errors, then location errors) or of a placed body (location only)."""
    motion = [f"E{c}{site}" for c in COMPONENTS] if is_axis else []
    return motion + [f"E{c}0{site}" for c in COMPONENTS]


def _tokens(prefix: str) -> tuple[list[Token], set[str]] | None:
    """The tokens of ``prefix`` and the terminals the parser accepts after them; None if the prefix is no valid
    start of a machine file."""
    interactive = parser().parse_interactive(prefix)
    tokens: list[Token] = []
    try:
        for token in interactive.iter_parse():
            tokens.append(token)
        return tokens, set(interactive.accepts())
    except LarkError:
        return None


def _block(tokens: list[Token]) -> tuple[bool, str | None]:
    """Whether the cursor is inside an ``errors`` block, and the block's axis (None: ``errors {``)."""
    depth, block, axis = 0, False, None
    for i, token in enumerate(tokens):
        if token.type == "LBRACE":
            depth += 1
            if depth == 2:
                block = True
                axis = str(tokens[i - 1]) if i > 0 and tokens[i - 1].type == "NAME" else None
        elif token.type == "RBRACE":
            depth -= 1
            if depth < 2:
                block, axis = False, None
    return block, axis


def _statement(tokens: list[Token]) -> list[Token]:
    """The tokens of the statement the cursor is in (after the last line end, ``;`` or brace)."""
    for i in range(len(tokens) - 1, -1, -1):
        if tokens[i].type in ("_NL", "SEMICOLON", "LBRACE", "RBRACE"):
            return tokens[i + 1:]
    return tokens


def _open_model(stmt: list[Token]) -> str | None:
    """The model whose parentheses the cursor is in (``legendre(3, |``), if any."""
    depth = 0
    for i in range(len(stmt) - 1, -1, -1):
        if stmt[i].type == "RPAR":
            depth += 1
        elif stmt[i].type == "LPAR":
            if depth == 0:
                return str(stmt[i - 1]) if i > 0 and stmt[i - 1].type == "NAME" else None
            depth -= 1
    return None


def _model_items(models) -> list[Item]:
    out = []
    for name, model in sorted(models.items()):
        takes_n = "(n" in model.signature
        insert = f"{name}(${{1:n}})" if takes_n else None
        if model.keywords and not takes_n and "(" in model.signature.split("|")[-1]:
            insert = f"{name}({model.keywords[0]}=${{1}})"
        out.append(Item(name, MODEL, f"{model.signature} — {model.summary}", insert, insert is not None))
    return out


def _name_items(stmt: list[Token], accepts: set[str], block: tuple[bool, str | None], known) -> list[Item]:
    """The names that may stand at the cursor, by what precedes it."""
    bodies, axes, params = names(known) if known is not None else ((), (), ())
    sensors = sensor_names(known) if known is not None else ()
    placed = _placed(known)
    last = stmt[-1] if stmt else None
    kinds = [t.type for t in stmt]
    in_block, block_axis = block
    if last is not None and last.type == "ON":
        return [Item(b, BODY, "body") for b in bodies]
    if last is not None and last.type == "UNIT":  # sensor NAME ["label"] unit |
        return [Item(u, UNIT, "sensor unit (a temperature)") for u in REFERENCE_TEMPERATURE]
    if last is not None and last.type == "EQUAL" and len(stmt) > 1 and stmt[-2].type == "OF":  # poly(1) of=|
        return [Item(a, AXIS, "axis") for a in axes] + [Item(t, SENSOR, "sensor") for t in sensors]
    if last is not None and last.type == "ERRORS":
        return [Item(a, AXIS, "axis") for a in axes] + [Item(b, BODY, "placed body") for b in placed]
    if last is not None and last.type in ("ALONG", "ABOUT") and "SIGN" in accepts:
        return [Item(d, VALUE, "direction") for d in DIRECTIONS]
    if kinds[:1] == ["UNITS"]:
        if last.type in ("UNITS", "COMMA"):
            return [Item(q, UNIT, "quantity") for q in FACTORS]
        if last.type == "NAME" and str(last) in FACTORS:
            return [Item(u, UNIT, f"{last} unit") for u in FACTORS[str(last)]]
        return []
    if last is not None and (last.type == "TURN" or last.type == "COMMA" and "TURN" in kinds and "LPAR" not in kinds):
        return [Item(a, VALUE, "turn about") for a in ("x", "y", "z")]
    if in_block and not stmt:
        if block_axis is not None:
            return [Item(t, TERM, "error term") for t in term_names(block_axis, block_axis in axes)]
        return ([Item(t, TERM, "error term") for a in axes for t in term_names(a, True)]
                + [Item(t, TERM, "error term") for b in placed for t in term_names(b, False)])
    if in_block and last is not None and last.type in ("ASSIGN", "PLUS") and _open_model(stmt) is None:
        return _model_items(available_models())
    model = _open_model(stmt) if in_block else None
    if model is not None:
        if last.type == "EQUAL" and len(stmt) > 1 and str(stmt[-2]) == "of":
            return [Item(a, AXIS, "axis") for a in axes] + [Item(t, SENSOR, "sensor") for t in sensors]
        found = available_models().get(model)
        keys = [] if found is None else [Item(f"{k}=", ARGUMENT, f"{model} argument", f"{k}=") for k in
                                         (*found.keywords, "of")]
        if model == "basis" or found is not None and found.axis_expressions:
            keys += [Item(a, AXIS, "axis position") for a in axes]
            keys += [Item(t, SENSOR, "sensor value") for t in sensors]
        return keys + [Item(p, PARAM, "param") for p in params]
    if "NUMBER" in accepts and "NAME" in accepts:  # an expression: a param, or a function
        return [Item(p, PARAM, "param") for p in params]
    return []


def _placed(known: ast.MachineNode | None) -> tuple[str, ...]:
    if known is None:
        return ()
    return tuple(s.body.text for s in known.statements if isinstance(s, (ast.BaseStmt, ast.PlacedStmt)))


def completions(text: str, line: int, column: int, known: ast.MachineNode | None) -> list[Item]:
    """The proposals at (line, column), 1-based in characters; ``known``: the last syntax tree of the document."""
    lines = text.split("\n")
    if not 0 < line <= len(lines):
        return []
    before = lines[line - 1][: column - 1]
    word = _WORD.search(before).group(0)
    prefix = "\n".join(lines[: line - 1] + [before[: len(before) - len(word)]])
    parsed = _tokens(prefix)
    words = keywords()
    if parsed is None:
        return [Item(k, KEYWORD, "keyword") for k in words.values()]
    tokens, accepts = parsed
    stmt = _statement(tokens)
    items = [Item(words[t], KEYWORD, "keyword") for t in sorted(accepts) if t in words]
    if "NAME" in accepts or "SIGN" in accepts:
        items += _name_items(stmt, accepts, _block(tokens), known)
    return items
