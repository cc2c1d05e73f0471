"""A Fanuc/Haas program file as the controller holds it: tape marks, O-numbered programs, and the order in which
their lines run (``M98 P… L…`` calls expanded, ``M99`` returns), one line at a time.

A file is ``%``, the main program (from its ``O`` number, or from the first line) up to its ``M30``/``M02``, then
subprograms, each an ``O`` number up to its ``M99``, then ``%``. ``steps`` yields the lines the controller runs, in
order: the main program's, and at each ``M98 P<program> [L<times>]`` the called program's lines that many times
(nested calls too). What the controller would take from elsewhere, or where the order depends on the machine, is
refused with FILE:LINE:COL (see docs/compensation.md, "Fanuc and Haas programs").
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from machinedsl.compensate.gcode.tokens import Token, gcode_error, source_lines, tokenize

#: Fanuc and Haas: how many calls may be open at once (the controllers' limit is 4 to 10 by model; deeper is refused)
MAX_DEPTH = 10
_O_LINE = re.compile(r"^\s*[Oo]\s*(\d+)\s*(\(.*\))?\s*$")
_TAPE = re.compile(r"^\s*%")
_FANUC_HINT = re.compile(r"(?<![A-Za-z#<_])M\s*0*9[89](?![\d.])", re.IGNORECASE)
DIALECTS = ("auto", "fanuc", "haas", "linuxcnc")
_SPECIAL = re.compile(r"[MmOo%(;]")


def detect_dialect(text: str) -> tuple[str, str]:
    """The dialect of a program and why: ``fanuc`` when a line is an O number alone (``O1001 (PART)``; LinuxCNC's
    o-words always carry a keyword, ``o100 sub``) or the program calls ``M98``/``M99`` (which LinuxCNC has not);
    else ``linuxcnc``."""
    for number, raw in enumerate(text.splitlines()[:200], start=1):
        if _O_LINE.match(raw):
            return "fanuc", f"line {number} is a program number ({raw.strip()})"
    m = _FANUC_HINT.search(re.sub(r"\([^)\n]*\)|;[^\n]*", "", text))
    if m:
        return "fanuc", f"the program calls {m.group().upper().replace(' ', '')}"
    return "linuxcnc", "no program number and no M98/M99"


@dataclass(frozen=True)
class Source:
    """One line of the file: 1-based number, text and tokens."""

    number: int
    text: str
    tokens: tuple[Token, ...]


@dataclass(frozen=True)
class Program:
    """One O-numbered program (``number`` None: the main program without an O line): its lines ``first`` ..
    ``last`` (1-based), its O line's number (or None), and — for a subprogram — the lines themselves, the O line
    first (the main program's are read again from the text as it runs, so that memory does not grow with it)."""

    number: int | None
    first: int
    last: int
    o_line: int | None = None
    lines: tuple[Source, ...] = ()


@dataclass(frozen=True)
class Step:
    """One line as it runs. ``role``: ``line`` (run it), ``call`` (an M98 line: its call is expanded after it),
    ``enter`` (a called program starts: ``note`` says which and which pass), ``return`` (an M99 line)."""

    source: Source
    role: str
    note: str = ""
    depth: int = 0


def _words(tokens, letter: str) -> list[Token]:
    return [t for t in tokens if t.kind == "word" and t.letter == letter]


def _ends_main(tokens) -> bool:
    return any(t.value in (2.0, 30.0) for t in _words(tokens, "M"))


def _returns(tokens) -> bool:
    return any(t.value == 99.0 for t in _words(tokens, "M"))


def _numbered(text: str, path: str, first: int = 1, last: int | None = None) -> Iterator[Source]:
    """The lines ``first`` .. ``last`` of ``text`` with their tokens, one at a time."""
    for number, raw in enumerate(source_lines(text), start=1):
        if number < first:
            continue
        if last is not None and number > last:
            return
        yield Source(number, raw, tuple(tokenize(raw, path, number)))


def split_programs(text: str, path: str) -> tuple[list[Source], Program, dict[int, Program]]:
    """The file's tape-mark lines, its main program and its subprograms by number (one pass; only the
    subprograms' lines are kept)."""
    tape: list[Source] = []
    programs: list[Program] = []
    lines: list[Source] = []  # the lines of the subprogram being read
    first = last = 0  # the line numbers of the program being read (0: none yet)
    number: int | None = None
    o_line: int | None = None
    code_seen = False  # the program being read has a line with words
    ended = False  # it has ended (M30/M02 in the main program, M99 in a subprogram): only comments until an O line
    main_ends = False

    def close():
        programs.append(Program(number, first, last, o_line, tuple(lines) if programs else ()))

    for number_, raw in enumerate(source_lines(text), start=1):
        if first and not programs and not ended and not _SPECIAL.search(raw):
            # a line of the main program without M, O, %, comments: it neither ends nor starts a program (most
            # lines of a long program: not tokenized here, but when it runs)
            code_seen = code_seen or bool(raw.strip())
            last = number_
            continue
        s = Source(number_, raw, tuple(tokenize(raw, path, number_)))
        m = _O_LINE.match(s.text)
        if _TAPE.match(s.text):
            if s.text.strip() != "%":
                raise gcode_error(path, s.number, 1, "text after the tape mark '%': a '%' line holds nothing else")
            tape.append(s)
            continue
        if m:
            if first and code_seen and not ended:
                raise gcode_error(path, s.number, 1, f"program O{m.group(1)} starts before the program above ends "
                                                     "(M30 or M02 for the main program, M99 for a subprogram)")
            if first and code_seen:
                close()
                lines, first = [], s.number
            elif not first:
                first = s.number
            # (comments before the first O number stay in front of it, in the main program)
            lines.append(s)
            last, number, o_line, ended, code_seen = s.number, int(m.group(1)), s.number, False, False
            continue
        code = any(t.kind != "comment" for t in s.tokens)
        if ended:
            if code:
                raise gcode_error(path, s.number, s.tokens[0].column,
                                  "a line after the end of a program (M30, M02 or M99) and before the next O number: "
                                  "the controller runs it in no program (start a subprogram with its O number, or "
                                  "remove it)")
            continue  # comments between programs: in no program, not written
        if not first:
            first = s.number
        if programs:  # a subprogram's lines are kept; the main program's are read again as it runs
            lines.append(s)
        else:
            lines = lines[:1]
        last = s.number
        code_seen = code_seen or code
        # the main program ends at M30/M02 (an M99 there is refused as it runs), a subprogram at M99
        ended = code and (_ends_main(s.tokens) if not programs else _returns(s.tokens))
        main_ends = main_ends or (not programs and code and _ends_main(s.tokens))
    if first:
        close()
    if not programs:
        raise gcode_error(path, 1, 1, "the file holds no program")
    main, subs = programs[0], {}
    for p in programs[1:]:
        if p.number is None:
            continue
        if p.number in subs or p.number == main.number:
            raise gcode_error(path, p.first, 1, f"program O{p.number} is in the file twice")
        subs[p.number] = p
    if not main_ends:
        raise gcode_error(path, main.last, 1, "the main program has no end (M30 or M02): where the controller "
                                              "stops is not written")
    return tape, main, subs


def _call(s: Source, path: str, subs: dict[int, Program], dialect: str) -> tuple[int, int]:
    """(program, times) of an M98 line."""
    ps, ls = _words(s.tokens, "P"), _words(s.tokens, "L")
    m98 = next(t for t in _words(s.tokens, "M") if t.value == 98.0)
    if len(ps) != 1:
        raise gcode_error(path, s.number, m98.column, "M98 needs one P word (the program number)")
    p = ps[0]
    digits = p.text[1:].replace(" ", "").lstrip("+")
    if not digits.isdigit():
        raise gcode_error(path, s.number, p.column, f"{p.text}: a program number is a whole number")
    times = 1
    if ls:
        digits_l = ls[0].text[1:].replace(" ", "")
        if not digits_l.isdigit() or int(digits_l) < 1:
            raise gcode_error(path, s.number, ls[0].column, f"{ls[0].text}: L (repetitions) is a whole number >= 1")
        times = int(digits_l)
    number = int(digits)
    if number in subs:
        return number, times
    if len(digits) > 4 and not ls and dialect != "haas" and int(digits[-4:]) in subs:
        # Fanuc's own form: P<times><program in 4 digits> (M98 P30010: O0010 three times)
        return int(digits[-4:]), int(digits[:-4])
    raise gcode_error(path, s.number, p.column, f"M98 {p.text}: program O{number} is not in this file (the controller "
                                                "would run it from its memory, which compensate does not see): put "
                                                "it in the file after M30, as O" + f"{number} ... M99")


def steps(text: str, path: str, dialect: str) -> tuple[list[Source], Program, dict[int, Program], Iterator[Step]]:
    """The file's parts and the lines it runs, in order."""
    tape, main, subs = split_programs(text, path)
    return tape, main, subs, _run(_numbered(text, path, main.first, main.last), main.last, subs, path, dialect, ())


def _run(lines: Iterable[Source], last: int, subs: dict[int, Program], path: str, dialect: str,
         open_calls: tuple[int, ...]) -> Iterator[Step]:
    """The steps of one program's ``lines`` (its last line numbered ``last``)."""
    depth = len(open_calls)
    for s in lines:
        ms = [t for t in _words(s.tokens, "M")]
        if any(t.value == 97.0 for t in ms):
            t = next(t for t in ms if t.value == 97.0)
            raise gcode_error(path, s.number, t.column, "M97 (Haas local subprogram call by N number) is not expanded "
                                                        "by compensate: write the subprogram as O... M99 after M30 "
                                                        "and call it with M98")
        if any(t.value == 198.0 for t in ms):
            t = next(t for t in ms if t.value == 198.0)
            raise gcode_error(path, s.number, t.column, "M198 (a subprogram from the controller's memory or a device) "
                                                        "is not expanded by compensate: put it in the file, call it "
                                                        "with M98")
        if any(t.value == 98.0 for t in ms):
            others = [t for t in s.tokens if t.kind == "word" and t.letter not in "NMPL"]
            extra = [t for t in ms if t.value != 98.0]
            if others or extra or s.text.lstrip().startswith("/"):
                bad = (others or extra or [s.tokens[0]])[0]
                raise gcode_error(path, s.number, bad.column, "M98 on a line with other words or block delete: "
                                                              "the order is the controller's; put M98 P… L… on a "
                                                              "line of its own")
            number, times = _call(s, path, subs, dialect)
            if number in open_calls or len(open_calls) >= MAX_DEPTH:
                raise gcode_error(path, s.number, 1, f"M98 P{number}: calls nested {len(open_calls) + 1} deep or "
                                                     "recursive: not expanded")
            yield Step(s, "call", f"O{number} {times} pass{'es' * (times > 1)}", depth)
            sub = subs[number]
            for k in range(times):
                yield Step(sub.lines[0], "enter", f"O{number} pass {k + 1} of {times}", depth + 1)
                yield from _run(sub.lines[1:], sub.last, subs, path, dialect, (*open_calls, number))
            continue
        if _returns(s.tokens):
            t = next(t for t in ms if t.value == 99.0)
            if not open_calls:
                raise gcode_error(path, s.number, t.column, "M99 in the main program (the controller starts it again, "
                                                            "endlessly): not expanded; end it with M30")
            if _words(s.tokens, "P"):
                raise gcode_error(path, s.number, _words(s.tokens, "P")[0].column,
                                  "M99 P (return to a sequence number) is not expanded by compensate: return with "
                                  "M99 alone")
            yield Step(s, "return", "", depth)
            return
        if open_calls and _ends_main(s.tokens):
            t = next(t for t in ms if t.value in (2.0, 30.0))
            raise gcode_error(path, s.number, t.column, f"{t.text} in subprogram O{open_calls[-1]}: the program "
                                                        "would end inside the call; not expanded (end the main "
                                                        "program, return with M99)")
        yield Step(s, "line", "", depth)
        if not open_calls and _ends_main(s.tokens):
            return
    if open_calls:
        raise gcode_error(path, last, 1, f"program O{open_calls[-1]} has no M99: where it returns is not written")
