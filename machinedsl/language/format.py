"""The canonical layout of a ``.machine`` file, printed back from its AST with every comment kept.

Layout: 4-space indentation, one statement per line, ``errors AXIS {`` ... ``}`` blocks, one space
around ``=`` ``+`` ``-`` ``*`` ``/`` ``..`` and after commas, the columns of consecutive axis
statements and the ``=`` of consecutive error terms aligned, trailing comments of consecutive
lines aligned two spaces after the longest of them. Blank lines between statements are kept
(several become one); none directly inside ``{`` or before ``}``.

Comments come from lark's token stream with their positions. A comment after code on its line is a
*trailing* comment: it stays on the line of the last statement that starts on that line. A comment
on a line of its own is a *standalone* comment: it stays just before the statement (or closing
``}``) that follows it, indented like it.

``format_machine`` checks its own result: the re-parsed output must give the same syntax tree
(positions aside) and the same comments in the same order, else it raises FormatError and writes
nothing.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from machinedsl.language import ast
from machinedsl.language.parse import parse_ast, parser, source_lines

INDENT = "    "
_AXIS_COLUMNS = 6  # `linear X:`, body, on, parent, along|about, direction; then the options
COMMENT_GAP = 2  # spaces between code and its trailing comment


class FormatError(RuntimeError):
    """The formatter would have changed the meaning or lost a comment (a bug: nothing is written)."""


@dataclass(frozen=True)
class Comment:
    """A ``#`` comment: where it is (1-based), its text (trailing blanks removed), and whether code precedes it."""

    line: int
    column: int
    text: str
    trailing: bool


def comments(text: str) -> list[Comment]:
    """Every comment of syntactically valid machine text, in file order."""
    lines = source_lines(text)
    found = []
    for token in parser().lex(text, dont_ignore=True):
        if token.type == "COMMENT":
            before = lines[token.line - 1][: token.column - 1]
            found.append(Comment(token.line, token.column, str(token).rstrip(), bool(before.strip())))
    return found


# ---- expressions ------------------------------------------------------------------------------------
_PRECEDENCE = {"+": 1, "-": 1, "*": 2, "/": 2, "^": 4}
_NEG, _ATOM = 3, 5


def _precedence(expr: ast.Expr) -> int:
    if isinstance(expr, ast.BinOp):
        return _PRECEDENCE[expr.op]
    return _NEG if isinstance(expr, ast.Neg) else _ATOM


def _wrapped(expr: ast.Expr, minimum: int) -> str:
    text = expr_text(expr)
    return f"({text})" if _precedence(expr) < minimum else text


def expr_text(expr: ast.Expr) -> str:
    """An expression with the fewest parentheses that parse back to the same tree (grammars/machine.lark)."""
    if isinstance(expr, ast.Num):
        return expr.text
    if isinstance(expr, ast.Ref):
        return expr.name
    if isinstance(expr, ast.Call):
        return f"{expr.func}({expr_text(expr.arg)})"
    if isinstance(expr, ast.Neg):
        operand = expr.operand
        return "-" + (f"({expr_text(operand)})" if isinstance(operand, ast.Neg) else _wrapped(operand, _NEG))
    if expr.op == "^":  # power: the base is an atom, the exponent a unary (right-associative)
        return f"{_wrapped(expr.left, _ATOM)}^{_wrapped(expr.right, _NEG)}"
    level = _PRECEDENCE[expr.op]
    return f"{_wrapped(expr.left, level)} {expr.op} {_wrapped(expr.right, level + 1)}"


def vector_text(vector: ast.Vector) -> str:
    return "(" + ", ".join(expr_text(e) for e in vector.items) + ")"


def option_text(option: ast.Option) -> str:
    if isinstance(option, ast.At):
        return f"at {vector_text(option.vector)}"
    if isinstance(option, ast.Turn):
        return "turn " + ", ".join(f"{r.axis.text} {expr_text(r.angle)}" for r in option.rotations)
    return f"range {expr_text(option.low)} .. {expr_text(option.high)}"


def direction_text(direction) -> str:
    if isinstance(direction, ast.NamedDirection):
        return f"{direction.sign}{direction.axis.text}"
    return vector_text(direction.vector)


def model_text(node: ast.ModelNode | ast.ConstNode) -> str:
    if isinstance(node, ast.ConstNode):
        expr = node.expr
        simple = isinstance(expr, ast.Num) or isinstance(expr, ast.Neg) and isinstance(expr.operand, ast.Num)
        return expr_text(expr) if simple else f"({expr_text(expr)})"
    text = node.name.text
    if node.args:
        text += "(" + ", ".join((f"{a.keyword.text}=" if a.keyword else "") + expr_text(a.expr) for a in node.args) + ")"
    if node.of is not None:
        text += f" of={node.of.text}"
    if node.values is not None:
        text += " [" + ", ".join(expr_text(v) for v in node.values) + "]"
    return text


def within_text(within: tuple) -> str:
    """`` within 2 mm, 0.5 deg`` (empty without tolerances)."""
    if not within:
        return ""
    return " within " + ", ".join(f"{expr_text(t.expr)} {t.unit.text}" for t in within)


def statement_fields(stmt) -> tuple[str, ...]:
    """A one-line statement as its columns (joined by single spaces, or padded when aligned)."""
    if isinstance(stmt, ast.UnitsStmt):
        return ("units " + ", ".join(f"{q.text} {u.text}" for q, u in stmt.items),)
    if isinstance(stmt, ast.ParamStmt):
        return (f"param {stmt.name.text} = {expr_text(stmt.expr)}",)
    if isinstance(stmt, ast.BaseStmt):
        return (f"base {stmt.body.text}",)
    if isinstance(stmt, ast.SensorStmt):
        label = f' "{stmt.label}"' if stmt.label else ""
        return (" ".join([f"sensor {stmt.name.text}{label} unit {stmt.unit.text}"]
                         + [option_text(o) for o in stmt.options]),)
    if isinstance(stmt, ast.AxisStmt):
        return (f"{stmt.kind.text} {stmt.axis.text}:", stmt.body.text, "on", stmt.parent.text, stmt.motion.text,
                direction_text(stmt.direction), *(option_text(o) for o in stmt.options))
    if isinstance(stmt, ast.PlacedStmt):
        return (" ".join([stmt.kind.text, stmt.body.text, "on", stmt.parent.text]
                         + [option_text(o) for o in stmt.options]),)
    if isinstance(stmt, ast.TermStmt):
        return (stmt.name.text, stmt.op, " + ".join(model_text(m) for m in stmt.models) + within_text(stmt.within))
    raise TypeError(f"not a one-line statement: {stmt!r}")  # pragma: no cover


# ---- layout ----------------------------------------------------------------------------------------
@dataclass
class _Line:
    """One output line: code (as columns) with an optional trailing comment, a standalone comment, or blank."""

    depth: int
    fields: tuple[str, ...] = ()
    comment: str | None = None
    source_line: int = 0
    align: str | None = None  # "axis" | "term": lines of one group and kind share column widths
    brace: bool = False  # a closing brace (a trailing comment prefers the statement before it)
    kind: str = "code"  # "code" | "comment" | "blank"
    opens: bool = False  # ends with "{"

    def code(self, widths: tuple[int, ...] | None = None) -> str:
        widths = widths or ()
        last = len(self.fields) - 1
        return " ".join(f.ljust(widths[i]) if i < min(len(widths), last) else f
                        for i, f in enumerate(self.fields)).rstrip()


class _Layout:
    def __init__(self, source: str):
        found = comments(source)
        self.starts: set[int] = set()
        self.found = found
        self.lines: list[_Line] = []
        self.pending: list[Comment] = []
        self.last_source_line = 0

    # -- comments and blank lines --
    def prepare(self, machine: ast.MachineNode) -> None:
        """Which lines a statement starts on (trailing comments there attach to it; others stand alone)."""
        starts = {machine.pos.line, _end_line(machine.pos)}
        for stmt in machine.statements:
            starts.add(stmt.pos.line)
            if isinstance(stmt, ast.ErrorsBlock):
                starts.add(_end_line(stmt.pos))
                starts.update(t.pos.line for t in stmt.terms)
        self.starts = starts
        self.pending = [c for c in self.found if not (c.trailing and c.line in starts)]

    def gap(self, source_line: int) -> None:
        """A blank line where the source had one, except right after an opening brace."""
        if self.lines and source_line > self.last_source_line + 1 and not self.lines[-1].opens:
            self.lines.append(_Line(0, kind="blank"))

    def flush(self, before: int | None, depth: int) -> None:
        """Emit the standalone comments above source line ``before`` (all of them when None)."""
        while self.pending and (before is None or self.pending[0].line < before):
            comment = self.pending.pop(0)
            self.gap(comment.line)
            self.lines.append(_Line(depth, comment=comment.text, source_line=comment.line, kind="comment"))
            self.last_source_line = comment.line

    def emit(self, depth: int, fields: tuple[str, ...], source_line: int, align: str | None = None,
             brace: bool = False, opens: bool = False) -> None:
        self.flush(source_line, depth)
        if not brace:
            self.gap(source_line)
        self.lines.append(_Line(depth, fields, None, source_line, align, brace, opens=opens))
        self.last_source_line = max(self.last_source_line, source_line)

    def close(self, depth: int, line: int, after: str = "") -> None:
        self.flush(line, depth + 1)
        self.emit(depth, ("}" + after,), line, brace=True)

    # -- the tree --
    def machine(self, node: ast.MachineNode) -> None:
        self.prepare(node)
        title = f' "{node.title}"' if node.title else ""
        self.emit(0, (f"machine {node.name.text}{title} {{",), node.pos.line, opens=True)
        for stmt in node.statements:
            if isinstance(stmt, ast.ErrorsBlock):
                self.block(stmt)
            else:
                align = "axis" if isinstance(stmt, ast.AxisStmt) else None
                self.emit(1, statement_fields(stmt), stmt.pos.line, align)
        self.close(0, _end_line(node.pos))
        self.flush(None, 0)

    def block(self, block: ast.ErrorsBlock) -> None:
        axis = f" {block.axis.text}" if block.axis is not None else ""
        self.emit(1, (f"errors{axis} {{",), block.pos.line, opens=True)
        for term in block.terms:
            self.emit(2, statement_fields(term), term.pos.line, "term")
        self.close(1, _end_line(block.pos), within_text(block.within))

    # -- trailing comments and alignment --
    def attach(self) -> None:
        for comment in self.found:
            if not (comment.trailing and comment.line in self.starts):
                continue
            candidates = [ln for ln in self.lines if ln.kind == "code" and ln.source_line == comment.line]
            statements = [ln for ln in candidates if not ln.brace]
            (statements or candidates)[-1].comment = comment.text

    def text(self) -> str:
        self.attach()
        out: list[str] = []
        for group in _groups(self.lines):
            widths = _widths(group)
            codes = [ln.code(widths.get(ln.align)) if ln.kind == "code" else "" for ln in group]
            with_comment = [len(c) for c, ln in zip(codes, group) if ln.kind == "code" and ln.comment]
            column = max(with_comment, default=0) + COMMENT_GAP
            for code, ln in zip(codes, group):
                indent = INDENT * ln.depth
                if ln.kind == "blank":
                    out.append("")
                elif ln.kind == "comment":
                    out.append(indent + ln.comment)
                elif ln.comment:
                    out.append(indent + code.ljust(column) + ln.comment)
                else:
                    out.append(indent + code)
        return "\n".join(out) + "\n"


def _end_line(pos: ast.Pos) -> int:
    return pos.end_line if pos.end_line is not None else pos.line


def _groups(lines: list[_Line]) -> list[list[_Line]]:
    """Runs of code lines at one depth; every blank or comment line is a group of its own."""
    groups: list[list[_Line]] = []
    for line in lines:
        if line.kind == "code" and groups and groups[-1][-1].kind == "code" and groups[-1][-1].depth == line.depth:
            groups[-1].append(line)
        else:
            groups.append([line])
    return groups


def _widths(group: list[_Line]) -> dict[str | None, tuple[int, ...]]:
    """Column widths per alignment kind in a group (all columns but the last are padded)."""
    widths: dict[str | None, tuple[int, ...]] = {}
    for kind in ("axis", "term"):
        rows = [ln.fields for ln in group if ln.align == kind]
        if len(rows) < 2:
            continue
        # options (at, turn, range) are columns too when every axis line has the same ones in the same order
        same = len({tuple(f.split(" ", 1)[0] for f in r[_AXIS_COLUMNS:]) for r in rows}) == 1
        n = 1 if kind == "term" else max(len(r) for r in rows) - 1 if same else _AXIS_COLUMNS
        widths[kind] = tuple(max(len(r[i]) for r in rows if i < len(r)) for i in range(n))
    return widths


# ---- the checked entry point ------------------------------------------------------------------------
def plain(node):
    """An AST as nested tuples without positions (to compare two parses of differently laid-out text)."""
    if isinstance(node, ast.Pos):
        return None
    if dataclasses.is_dataclass(node):
        return (type(node).__name__,) + tuple(plain(getattr(node, f.name)) for f in dataclasses.fields(node)
                                               if f.name != "pos")
    if isinstance(node, (tuple, list)):
        return tuple(plain(item) for item in node)
    return node


def format_machine(text: str, path: str = "<string>") -> str:
    """``text`` in canonical layout. Syntax errors raise MachineFileError (file:line:col).

    The result is checked: it parses to the same syntax tree and holds the same comments in the same
    order, or FormatError is raised.
    """
    tree = parse_ast(text, path)
    layout = _Layout(text)
    layout.machine(tree)
    result = layout.text()
    again = parse_ast(result, f"{path} (formatted)")
    if plain(again) != plain(tree):
        raise FormatError(f"{path}: formatting would change the meaning (a bug in machinedsl fmt; nothing written)")
    if [c.text for c in comments(result)] != [c.text for c in layout.found]:
        raise FormatError(f"{path}: formatting would lose or reorder a comment (a bug in machinedsl fmt; "
                          "nothing written)")
    return result


def canonical_text(node: ast.MachineNode) -> str:
    """A syntax tree in canonical layout, without comments: the text of what a machine states — also of an edited
    machine, whose tree no file holds (:mod:`machinedsl.language.provenance` hashes it)."""
    layout = _Layout("")
    layout.machine(node)
    return layout.text()
