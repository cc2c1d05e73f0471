"""A small RS274/NGC line reader for G-code rewriting: words, comments and their columns.

Only what compensation needs: each line becomes tokens (words ``LETTER NUMBER``, comments ``(...)`` and
``; ...``, and anything else verbatim), each with its 1-based column, so that errors say
``FILE:LINE:COL`` and untouched text is written back exactly as it came.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from machinedsl.errors import MachineDSLError

_NUMBER = re.compile(r"[ \t]*([+-]?(?:\d+\.?\d*|\.\d+))")
_OWORD_FLOW = re.compile(r"^\s*o\s*(?:<[^>]*>|\d+)\s*(sub|endsub|call|do|while|endwhile|if|elseif|else|endif|repeat|"
                         r"endrepeat|return|break|continue)\b", re.IGNORECASE)


@dataclass(frozen=True)
class Token:
    """One piece of a line: ``kind`` is ``word``, ``comment`` or ``other``; ``text`` exactly as written."""

    kind: str
    text: str
    column: int
    letter: str = ""
    value: float = 0.0


def gcode_error(path: str, line: int, column: int, message: str) -> MachineDSLError:
    return MachineDSLError(f"{path}:{line}:{column}: {message}")


def tokenize(text: str, path: str, line: int) -> list[Token]:
    """Tokens of one line (without its newline). Raises MachineDSLError for an unclosed comment."""
    tokens: list[Token] = []
    i = 0
    n = len(text)
    while i < n:
        ch = text[i]
        if ch in " \t\r":
            j = i
            while j < n and text[j] in " \t\r":
                j += 1
            tokens.append(Token("other", text[i:j], i + 1))
            i = j
        elif ch == "(":
            j = text.find(")", i)
            if j < 0:
                raise gcode_error(path, line, i + 1, "comment '(' is not closed on this line")
            if "(" in text[i + 1:j]:
                raise gcode_error(path, line, i + 1 + text[i + 1:j].index("(") + 1, "nested comment")
            tokens.append(Token("comment", text[i:j + 1], i + 1))
            i = j + 1
        elif ch == ";":
            tokens.append(Token("comment", text[i:], i + 1))
            i = n
        elif ch.isalpha():
            m = _NUMBER.match(text, i + 1)
            if m:
                tokens.append(Token("word", text[i:m.end()], i + 1, ch.upper(), float(m.group(1))))
                i = m.end()
            else:
                j = i + 1
                while j < n and text[j] not in " \t(;":
                    j += 1
                tokens.append(Token("other", text[i:j], i + 1))
                i = j
        else:
            j = i + 1
            while j < n and not (text[j].isalpha() or text[j] in " \t(;"):
                j += 1
            tokens.append(Token("other", text[i:j], i + 1))
            i = j
    return tokens


def is_flow_control(text: str) -> bool:
    """An o-word control-flow line (sub, call, while, if, ...)."""
    return bool(_OWORD_FLOW.match(text))
