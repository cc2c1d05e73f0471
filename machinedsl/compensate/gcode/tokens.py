"""A small RS274/NGC line reader for G-code rewriting: words, comments and their columns, in one pass per line.

Only what compensation needs: each line becomes tokens (words ``LETTER NUMBER``, comments ``(...)`` and
``; ...``, and anything else verbatim; blanks between tokens are dropped), each with its 1-based column, so that errors say
``FILE:LINE:COL`` and untouched text is written back exactly as it came.

Blanks inside a word are read as LinuxCNC's interpreter reads them: it removes every space and tab outside
comments before parsing, so ``G 0 X 10`` is ``G0 X10``, ``G1 X 2 0`` is ``G1 X20`` and ``Y - 1 . 5`` is ``Y-1.5``.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import NamedTuple

from machinedsl.errors import MachineDSLError

# a number whose characters may be separated by blanks (it never ends in a blank)
_NUMBER = r"[+-]?[ \t]*(?:\d(?:[ \t]*\d)*(?:[ \t]*\.(?:[ \t]*\d)*)?|\.(?:[ \t]*\d)+)"
_TOKEN = re.compile(
    r"(?P<blank>[ \t\r]+)"
    r"|(?P<comment>\([^)]*\)?|;.*)"
    rf"|(?P<word>[A-Za-z][ \t]*(?P<number>{_NUMBER}))"
    r"|(?P<bad>[A-Za-z][^ \t(;]*)"
    r"|(?P<other>[^A-Za-z \t\r(;][^A-Za-z \t(;]*)"
)
_BLANKS = str.maketrans("", "", " \t")
# a line of plain words (letter, number without blanks) each followed by one space or the end: most lines of a long
# program; read by the fast path of ``tokenize`` into the same tokens as ``_TOKEN`` gives
_PLAIN_LINE = re.compile(r"(?:[A-Za-z][+-]?(?:\d+\.?\d*|\.\d+)(?: |$))+")
_PLAIN_WORD = re.compile(r"[A-Za-z]([+-]?(?:\d+\.?\d*|\.\d+))")
_OWORD_FLOW = re.compile(r"^\s*o\s*(?:<[^>]*>|\d+)\s*(sub|endsub|call|do|while|endwhile|if|elseif|else|endif|repeat|"
                         r"endrepeat|return|break|continue)\b", re.IGNORECASE)


class Token(NamedTuple):
    """One piece of a line: ``kind`` is ``word``, ``comment`` or ``other``; ``text`` exactly as written.

    ``letter`` (upper case) and ``value`` are set for words; ``column`` is 1-based."""

    kind: str
    text: str
    column: int
    letter: str = ""
    value: float = 0.0


def gcode_error(path: str, line: int, column: int, message: str) -> MachineDSLError:
    """The one-line error ``PATH:LINE:COL: message``."""
    return MachineDSLError(f"{path}:{line}:{column}: {message}")


def tokenize(text: str, path: str, line: int) -> list[Token]:
    """Tokens of one line (without its newline). Raises MachineDSLError for an unclosed or nested comment."""
    if _PLAIN_LINE.fullmatch(text):
        return [Token("word", m.group(), m.start() + 1, m.group()[0].upper(), float(m.group(1)))
                for m in _PLAIN_WORD.finditer(text)]
    tokens: list[Token] = []
    for m in _TOKEN.finditer(text):
        kind = m.lastgroup
        start = m.start()
        if kind == "number":  # the inner group of a word
            kind = "word"
        if kind == "blank":
            continue
        if kind == "word":
            number = m.group("number").translate(_BLANKS)
            tokens.append(Token("word", m.group(), start + 1, text[start].upper(), float(number)))
        elif kind == "comment":
            body = m.group()
            if body[0] == "(":
                if not body.endswith(")"):
                    raise gcode_error(path, line, start + 1, "comment '(' is not closed on this line")
                if "(" in body[1:]:
                    raise gcode_error(path, line, start + 1 + body[1:].index("(") + 1, "nested comment")
            tokens.append(Token("comment", body, start + 1))
        else:
            tokens.append(Token("other", m.group(), start + 1))
    return tokens


def is_flow_control(text: str) -> bool:
    """An o-word control-flow line (sub, call, while, if, ...)."""
    return bool(_OWORD_FLOW.match(text))


#: the line ends of ``str.splitlines``
_EOL = re.compile("\r\n|[\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029]")


def source_lines(text: str) -> Iterator[str]:
    """The lines of ``text`` as ``str.splitlines`` gives them, one at a time (a long program is never split whole)."""
    start = 0
    for m in _EOL.finditer(text):
        yield text[start:m.start()]
        start = m.end()
    if start < len(text):
        yield text[start:]
