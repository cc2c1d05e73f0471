"""The Fanuc/Haas dialect read by compensate's own reader: the program as the controller runs it, as the rewriter's
lines (moves in machine coordinates), for a program the same controller runs.

The file's programs and the order of their lines come from ``fanuc_program`` (``M98 P… L…`` expanded, ``M99``);
this module follows the modal state that decides where the machine goes: G20/G21, G90/G91, G17/G18/G19, the work
system (G54–G59, G54.1 P, Haas G154 P and G110–G129: from the offset file, plus EXT), the tool length (G43/G44 H
from the tool-length file, G49), the XY rotation (G68 X Y R in G17, G69), G53 (machine coordinates, this line
only, no tool length) and G28 (to the reference position of the offset file, or ``--g28``; Haas: machine zero).

What the output keeps and what it expands (docs/compensation.md, "Fanuc and Haas programs"): the work systems and
tool lengths stay the controller's — every G54…/G43 H word is written as it came and the coordinates are written in
them, so the controller applies its own table, and each such line says the value it was compensated for; what the
program itself says is expanded: subprograms (the calls become comments), the G68 rotation (written into the
coordinates; G68/G69 become comments) and the G81/G82/G83/G73 drilling cycles (moves). Every other word stays in its order.
What it cannot follow — macro B (``#``, ``[ ]``, IF/WHILE/GOTO, G65/G66), the other canned cycles, cutter
compensation, G92/G52/G10, scaling and mirroring,
polar coordinates, a state the program has not set — is refused with FILE:LINE:COL.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

from machinedsl.compensate.gcode.fanuc_program import Source, Step, steps
from machinedsl.compensate.gcode.fanuc_tables import Offsets, ToolLengths
from machinedsl.compensate.gcode.geometry import PLANES, ArcWords, Move, make_arc
from machinedsl.compensate.gcode.interpret import Line
from machinedsl.compensate.gcode.tokens import Token, gcode_error
from machinedsl.compensate.gcode.units import GCODE_AXES, ProgramUnits
from machinedsl.errors import MachineDSLError
from machinedsl.model import Machine

_WHAT = "compensate's Fanuc reader"
#: refused G-codes, by what they are
REFUSED_G = {
    10.0: "G10 data setting (it changes the controller's offsets)", 92.0: "G92 coordinate system setting",
    52.0: "G52 local coordinate system", 41.0: "G41 cutter compensation (the controller would offset the compensated "
    "path: program the tool centre)", 42.0: "G42 cutter compensation (the controller would offset the compensated "
    "path: program the tool centre)", 65.0: "G65 macro call", 66.0: "G66 modal macro call", 67.0: "G67",
    50.0: "G50 scaling cancel", 51.0: "G51 scaling", 50.1: "G50.1 mirror image", 51.1: "G51.1 mirror image",
    15.0: "G15 polar coordinates", 16.0: "G16 polar coordinates", 30.0: "G30 return to a second reference position",
    29.0: "G29 return from the reference position", 27.0: "G27 reference position check", 31.0: "G31 skip",
    33.0: "G33 threading", 93.0: "G93 inverse-time feed (a split move's time would change)",
    68.2: "G68.2 tilted working plane", 53.1: "G53.1", 43.4: "G43.4 tool centre point control",
    43.5: "G43.5 tool centre point control", 5.0: "G5 high-speed cycle", 7.1: "G7.1 cylindrical interpolation",
    12.1: "G12.1 polar interpolation", 13.1: "G13.1", 2.4: "G2.4 3D arc", 3.4: "G3.4 3D arc", 6.2: "G6.2 NURBS",
    60.0: "G60 single-direction positioning", 12.0: "G12 circular pocket (Haas)", 13.0: "G13 circular pocket (Haas)",
    47.0: "G47 engraving (Haas)", 150.0: "G150 pocket milling (Haas)", 141.0: "G141 3D cutter compensation",
    268.0: "G268 feature coordinates (Haas)", 254.0: "G254 dynamic work offset (Haas)", 234.0: "G234 tool centre "
    "point control (Haas)", 7.0: "G7", 5.2: "G5.2", 2.2: "G2.2 involute", 3.2: "G3.2 involute"}
REFUSED_G.update({float(g): f"G{g} canned cycle" for g in (74, 76, *range(84, 90))})
#: canned cycles expanded into moves, as Fanuc and Haas define them: G81 drilling, G82 with a dwell, G83 peck
#: drilling (back to R after each peck), G73 high-speed peck drilling (back by d after each peck)
CYCLES = (73.0, 81.0, 82.0, 83.0)
#: the most pecks of one hole expanded
MAX_PECKS = 10000
#: G-codes that move nothing and change nothing the path depends on: passed through as written
PASS_G = frozenset({4.0, 9.0, 61.0, 62.0, 63.0, 64.0, 5.1, 8.0, 40.0, 80.0, 94.0, 95.0, 98.0, 99.0, 187.0, 103.0})
_MOTION = (0.0, 1.0, 2.0, 3.0)
#: the modal and one-shot codes the reader follows (besides motion, work systems and cycles)
_FOLLOWED = frozenset({17.0, 18.0, 19.0, 20.0, 21.0, 90.0, 91.0, 28.0, 43.0, 44.0, 49.0, 53.0, 68.0, 69.0, 54.1})
_WORK = {54.0: "G54", 55.0: "G55", 56.0: "G56", 57.0: "G57", 58.0: "G58", 59.0: "G59"}
_HAAS_WORK = {float(110 + k): f"G54.1 P{k + 1}" for k in range(20)}  # Haas G110..G129 = G154 P1..P20
_LENGTH_WORDS = frozenset("XYZABCUVWIJKR")
_LETTERS = frozenset("NOGMSTFHDPLQRIJKEXYZABCUVW")
_BLOCK_DELETE_OK = frozenset("NSFTM")
_ISO = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 .-+=/*:")
_FLOW = ("IF", "WHILE", "GOTO", "END", "DO", "POPEN", "PCLOS", "DPRNT", "BPRNT")


@dataclass(frozen=True)
class Tables:
    """What the program refers to besides itself: offsets (``--parameters``) and tool lengths (``--tool-table``),
    None where not given."""

    offsets: Offsets | None = None
    tools: ToolLengths | None = None


@dataclass
class _State:
    """The modal state; None where the program has not set it yet (the controller's state at the start is not
    known: a previous program or a parameter decides it)."""

    inch: bool | None = None
    incremental: bool | None = None
    plane: float | None = None
    motion: float | None = None
    work: str | None = None
    tool: float | None = None  # signed tool length along Z (file units); 0.0 after G49
    tool_word: str = ""
    rotation: tuple[float, float, float] | None = None  # centre X, Y (work coordinates, file units), angle (rad)
    retract: float | None = None  # G98 (to the initial level) or G99 (to the R level)
    #: the canned cycle in force: (code, Z bottom, R level, initial level, P dwell as written, Q peck, d retract),
    #: lengths in program units
    cycle: tuple[float, float, float, float, str, float, float] | None = None


def iso(text: str) -> str:
    """A comment's text in the characters a Fanuc reads in comments (ISO 840: upper case, digits, ``. - + = / * :``
    and blanks); any other character becomes ``-``."""
    return "".join(c if c in _ISO else "-" for c in text.upper())


def header(machine: Machine, dialect: str, why: str, tables: Tables) -> list[str]:
    """The comment lines after the program number: how the program was made and what the controller must hold."""
    offsets = f"work offsets from {Path(tables.offsets.path).name}" if tables.offsets else "no offset file"
    tools = f"tool lengths from {Path(tables.tools.path).name}" if tables.tools else "no tool-length file"
    return [f"({iso(f'compensated for machine {machine.name} - {dialect} dialect: {why}')})",
            "(WORK OFFSETS AND TOOL LENGTHS STAY THE CONTROLLERS: THE CODES ARE KEPT AND THE COORDINATES ARE IN "
            "THEM - EACH G54 TO G59 AND G43 LINE SAYS THE VALUE COMPENSATED FOR: THE CONTROLLER MUST HOLD IT)",
            f"({iso(f'{offsets} - {tools} - subprograms and g68 and drilling cycles expanded - docs/compensation.md')})"]


class Front:
    """A Fanuc/Haas program's lines as the controller runs them, for one machine."""

    #: the rewriter's ``(LINE N)`` on each move: a Fanuc reads only ISO 840 characters (no lower case) in comments
    LINE_TAG = "LINE"

    def __init__(self, machine: Machine, path: str, dialect: str, why: str, tables: Tables,
                 start: Mapping[str, float] | None = None, g28: Mapping[str, float] | None = None):
        self.machine = machine
        self.path = path
        self.dialect = dialect
        self.why = why
        self.tables = tables
        self.units = ProgramUnits.of(machine)
        self.axes = list(self.units.axes)
        self.index = {a: k for k, a in enumerate(self.axes)}
        self.n = len(self.axes)
        self.z = self.index.get("Z")
        self.range = [None if j.range is None else (float(j.range[0]), float(j.range[1])) for j in machine.axes]
        self.backlash = [self.index[a] for a in machine.direction_axes]
        self.state = _State()
        self.position = [math.nan] * self.n
        for a, v in (start or {}).items():
            if a not in self.index:
                raise MachineDSLError(f"--start: machine {machine.name} has no axis {a}")
            self.position[self.index[a]] = self.units.to_file(self.index[a], float(v), False)
        self.reference = self._reference(g28)
        self.written_frame: tuple[float, ...] | None = None
        self._zero = tuple([0.0] * self.n)
        self._frame_key: tuple | None = None  # (work system, tool length) of the frame last computed
        self._frame_value = self._zero

    def _reference(self, g28: Mapping[str, float] | None) -> list[float]:
        """The G28 reference position (machine coordinates, file units; nan where not known)."""
        if g28:
            out = [math.nan] * self.n
            for a, v in g28.items():
                if a not in self.index:
                    raise MachineDSLError(f"--g28: machine {self.machine.name} has no axis {a}")
                out[self.index[a]] = self.units.to_file(self.index[a], float(v), False)
            return out
        row = self.tables.offsets.get("G28") if self.tables.offsets else None
        if row is not None:
            return list(row)
        return [0.0] * self.n if self.dialect == "haas" else [math.nan] * self.n  # Haas: G28 is machine zero

    def _error(self, number: int, column: int, message: str) -> MachineDSLError:
        return gcode_error(self.path, number, column, message)

    # --- the lines -------------------------------------------------------------------------------------------------

    def lines(self, text: str) -> Iterator[Line]:
        tape, main, _subs, run = steps(text, self.path, self.dialect)
        first_program_line = main.first
        opening = [t for t in tape if t.number < first_program_line]
        closing = [t for t in tape if t.number > first_program_line]
        if opening:
            yield self._text(opening[0].number, "%")
        o_line = main.o_line
        if o_line is None:
            yield from self._header()
        for step in run:
            yield from self._step(step)
            if step.source.number == o_line and step.role == "line":
                yield from self._header()
        if closing:
            yield self._text(closing[-1].number, "%")

    def _header(self) -> Iterator[Line]:
        for k, text in enumerate(header(self.machine, self.dialect, self.why, self.tables)):
            yield Line(0, text, [], None, False, False, (), tuple([0.0] * self.n) if k == 0 else None)
        self.written_frame = tuple([0.0] * self.n)

    def _text(self, number: int, text: str, homed=(), frame=None) -> Line:
        s = self.state
        return Line(number, text, [], None, bool(s.inch), bool(s.incremental), tuple(homed), frame)

    def _step(self, step: Step) -> Iterator[Line]:
        s = step.source
        if step.role == "enter":
            yield self._text(s.number, f"({iso(step.note)})")
            return
        if step.role in ("call", "return"):
            kept = [t.text for t in s.tokens if t.kind == "comment" or t.letter == "N"]
            called = " ".join(t.text for t in s.tokens if t.kind == "word" and t.letter in "MPL")
            what = f"expanded below: {step.note}" if step.role == "call" else "return - expanded"
            words = [t for t in kept if not t.startswith("(")] + [f"({iso(called + ' ' + what)})"] + \
                    [t for t in kept if t.startswith("(")]
            yield self._text(s.number, " ".join(words))
            return
        yield from self._read(s)

    def _frame(self, machine: bool = False) -> tuple[float, ...]:
        """The origin of the written coordinates in the machine's: the work system (plus EXT) and the tool length
        along Z; zero on a G53 line (or before the program selects a work system)."""
        st = self.state
        if machine or st.work is None:
            return self._zero
        key = (st.work, st.tool)
        if key != self._frame_key:
            origin = list(self._work_origin(st.work))
            if self.z is not None and st.tool:
                origin[self.z] += st.tool
            self._frame_key, self._frame_value = key, tuple(origin)
        return self._frame_value

    def _work_origin(self, name: str) -> tuple[float, ...]:
        offsets = self.tables.offsets
        work = offsets.get(name) if offsets else None
        ext = offsets.get("EXT") if offsets else None
        return tuple(w + (e if ext is not None else 0.0) for w, e in zip(work, ext or [0.0] * self.n))

    def _attach(self, line: Line, frame: tuple[float, ...]) -> Line:
        """``line`` with ``frame`` where it differs from the last one written."""
        if frame == self.written_frame:
            return line
        self.written_frame = frame
        return Line(line.number, line.text, line.tokens, line.move, line.inch, line.incremental, line.homed, frame)

    # --- one line ----------------------------------------------------------------------------------------------------

    def _read(self, s: Source) -> Iterator[Line]:
        number, tokens = s.number, list(s.tokens)
        words = [t for t in tokens if t.kind == "word"]
        self._check_tokens(s, tokens, words)
        gs = [t for t in words if t.letter == "G"]
        codes = [round(t.value, 2) for t in gs]
        ms = [t.value for t in words if t.letter == "M"]
        by = {}
        for t in words:
            if t.letter in by and t.letter not in "GM":
                raise self._error(number, t.column, f"{t.letter} appears twice on this line")
            by[t.letter] = t
        axis_words = [t for t in words if t.letter in self.index or t.letter in GCODE_AXES]
        st = self.state
        notes: list[str] = []
        # modal codes in the order the controller applies them
        for g, code in zip(gs, codes):
            self._check_code(number, g, code)
            if code in (20.0, 21.0):
                if st.inch is not None and st.inch != (code == 20.0):
                    raise self._error(number, g.column, "a change of units within the program is not followed "
                                                        f"by {_WHAT}: one of G20/G21 for the whole program")
                st.inch = code == 20.0
            elif code in (90.0, 91.0):
                st.incremental = code == 91.0
            elif code in (98.0, 99.0):
                st.retract = code
            elif code == 80.0:
                st.cycle = None
            elif code in PLANES:
                if st.rotation is not None and code != 17.0:
                    raise self._error(number, g.column, "a plane other than G17 with G68 in force: G68 is followed "
                                                        "in the XY plane only")
                st.plane = code
        if 28.0 in codes:
            yield from self._home(s, tokens, axis_words, gs[codes.index(28.0)])
            return
        if 4.0 in codes:
            bad = [t for t in axis_words if t.letter != "X"]
            if bad:
                raise self._error(number, bad[0].column, "axis words on a dwell (G4) line: a dwell moves nothing")
            yield self._attach(self._text(number, s.text), self._frame())
            return
        machine = 53.0 in codes
        for g, code in zip(gs, codes):
            if code in _WORK or code == 54.1 or (self.dialect == "haas" and (code in _HAAS_WORK or code == 154.0)):
                notes.append(self._select_work(number, g, code, by))
            elif code in (43.0, 44.0):
                notes.append(self._tool_length(number, g, code, by))
            elif code == 49.0:
                if "Z" not in by and st.tool != 0.0 and self.z is not None:
                    self.position = list(self.position)
                    self.position[self.z] = math.nan  # the controller may move Z to take the offset out
                st.tool, st.tool_word = 0.0, ""
            elif code == 68.0:
                yield self._rotate(s, tokens, g, by)
                return
            elif code == 69.0:
                st.rotation = None
                yield self._attach(self._text(number, _commented(tokens, {id(g)}, "WRITTEN INTO THE COORDINATES")),
                                   self._frame())
                return
        if "H" in by and not ({43.0, 44.0} & set(codes)):
            raise self._error(number, by["H"].column, "H without G43/G44 on its line: which length the controller "
                                                      "takes is not written (write G43 H… with the Z it goes to)")
        motions = [g for g, code in zip(gs, codes) if code in _MOTION]
        if len(motions) > 1:
            raise self._error(number, motions[1].column, "two motion G-codes on one line")
        if motions:
            st.motion = round(motions[0].value, 1)
            st.cycle = None  # a motion code ends a canned cycle
        cycle = [g for g, code in zip(gs, codes) if code in CYCLES]
        if cycle or (st.cycle is not None and ("X" in by or "Y" in by)):
            yield from self._cycle(s, tokens, by, cycle[0] if cycle else None, notes)
            return
        if st.cycle is not None and ("Z" in by or "R" in by):
            t = by.get("Z") or by["R"]
            raise self._error(number, t.column, f"{t.text} in a canned cycle without a hole (X/Y): whether the "
                                                "controller drills here is not followed; give the hole's X/Y, or G80")
        if 6.0 in ms:
            if axis_words:
                raise self._error(number, axis_words[0].column, "axis words on a tool change (M6) line: the order "
                                                                "is the controller's; put the move on its own line")
            yield self._attach(self._text(number, _with_notes(s.text, notes), self._tool_change()), self._frame())
            return
        arc_words = [t for t in words if t.letter in "IJKR"]
        if axis_words or (arc_words and st.motion in (2.0, 3.0)):
            out_tokens = tokens + [Token("comment", f"({n})", len(s.text) + 2) for n in notes]
            move = self._move(s, out_tokens, by, axis_words, machine)
            line = Line(number, s.text, out_tokens, move, bool(st.inch), bool(st.incremental))
            yield self._attach(line, self._frame(machine))
            return
        if arc_words:
            raise self._error(number, arc_words[0].column, f"{arc_words[0].letter} without an arc (G2/G3) in force")
        if machine:
            raise self._error(number, gs[codes.index(53.0)].column, "G53 without axis words")
        yield self._attach(self._text(number, _with_notes(s.text, notes)), self._frame())

    def _check_tokens(self, s: Source, tokens: list[Token], words: list[Token]) -> None:
        """Refuse what is not a plain word: macro B, control flow, corner rounding, block delete on what it
        decides, length words without a decimal point."""
        number = s.number
        for t in tokens:
            if t.kind != "other":
                continue
            text = t.text.strip()
            if text == "/" and t is tokens[0]:
                continue
            upper = text.upper()
            if upper.startswith(_FLOW):
                what = f"macro B control flow ({re.split(r'[^A-Z]', upper)[0]}) is not expanded"
            elif any(c in text for c in "#[]="):
                what = "macro B variables and expressions (#, [ ]) are not expanded"
            elif text.startswith(","):
                what = "corner rounding or chamfer (,R ,C) is not expanded"
            else:
                what = "not a word"
            raise self._error(number, t.column, f"{text!r}: {what} by {_WHAT}: expand the program first (the "
                                                "controller's own output of it, or the CAM system's without it)")
        for t in words:
            if t.letter not in _LETTERS or (t.letter == "O" and t is not words[0]):
                raise self._error(number, t.column, f"{t.text}: not a word of the {self.dialect} dialect {_WHAT} "
                                                    "reads")
        if s.text.lstrip().startswith("/"):
            bad = [t for t in words if t.letter not in _BLOCK_DELETE_OK
                   or (t.letter == "M" and t.value in (2.0, 6.0, 30.0, 98.0, 99.0))]
            if bad:
                raise self._error(number, s.text.index("/") + 1,
                                  f"block delete ('/') on a line with {bad[0].text}: the controller runs it or not "
                                  "by the operator's switch, and compensate would have to guess which; remove the "
                                  "'/' (or the line)")
        codes = {round(t.value, 2) for t in words if t.letter == "G"}
        if 4.0 in codes or 28.0 in codes:
            return  # the controller reads those words itself (dwell time, intermediate point): copied as written
        cycle = any(73.0 <= c <= 89.0 for c in codes)  # (K there is a count of repeats)
        for t in words:
            if t.letter in _LENGTH_WORDS and t.value != 0.0 and "." not in t.text and not (cycle and t.letter == "K"):
                raise self._error(number, t.column, f"{t.text} has no decimal point: Fanuc and Haas read it in "
                                                    "least input increments or whole units by a parameter; write "
                                                    f"{t.text}. (or the value meant)")

    def _check_code(self, number: int, g: Token, code: float) -> None:
        if code in REFUSED_G:
            raise self._error(number, g.column, f"{REFUSED_G[code]} is not expanded by {_WHAT}: expand it first "
                                                "(the CAM system's output without it)")
        known = (code in PASS_G or code in _MOTION or code in CYCLES or code in _FOLLOWED or code in _WORK
                 or (self.dialect == "haas" and (code in _HAAS_WORK or code == 154.0)))
        if not known:
            hint = " (a Haas code: --dialect haas)" if code in _HAAS_WORK or code == 154.0 else ""
            raise self._error(number, g.column, f"G{code:g} is not a G-code {_WHAT} follows (what it does to the "
                                                f"path is not modelled){hint}")

    def _select_work(self, number: int, g: Token, code: float, by: dict) -> str:
        """Select a work system; the note the line carries."""
        if code in (54.1, 154.0):
            p = by.get("P")
            if p is None or p.value != int(p.value) or p.value < 1:
                raise self._error(number, g.column, f"G{code:g} needs P<n>, the number of the extra work system")
            name = f"G54.1 P{int(p.value)}"
        else:
            name = _WORK.get(code) or _HAAS_WORK[code]
        offsets = self.tables.offsets
        if offsets is None:
            raise self._error(number, g.column, f"{g.text}: the work offset is the controller's; give it in an "
                                                "offset file, --parameters offsets.csv (register,X_mm,Y_mm,Z_mm "
                                                f"with a row {name}, docs/compensation.md)")
        if offsets.get(name) is None:
            raise self._error(number, g.column, f"{g.text}: {Path(offsets.path).name} has no row {name}")
        self.state.work = name
        ext = f" + EXT {offsets.written['EXT']}" if "EXT" in offsets.written else ""
        return iso(f"{name} = {offsets.written[name]}{ext} from {Path(offsets.path).name}")

    def _tool_length(self, number: int, g: Token, code: float, by: dict) -> str:
        h = by.get("H")
        if h is None:
            raise self._error(number, g.column, f"{g.text} without H: which tool length is not written")
        if "Z" not in by or self.z is None:
            raise self._error(number, g.column, f"{g.text} {h.text} without Z on the line: whether the controller "
                                                "moves Z by the offset here is its parameter's; give the Z it goes "
                                                "to on the same line (G43 Z15. H1, as CAM posts write)")
        if h.value != int(h.value) or h.value < 0:
            raise self._error(number, h.column, f"{h.text}: an offset number is a whole number")
        k = int(h.value)
        tools = self.tables.tools
        if k == 0:
            length, written = 0.0, "0"
        elif tools is None:
            raise self._error(number, h.column, f"{h.text}: the tool length is the controller's; give it in a "
                                                "tool-length file, --tool-table tools.csv (H,length_mm,wear_mm, "
                                                "docs/compensation.md)")
        elif k not in tools.lengths:
            raise self._error(number, h.column, f"{h.text}: {Path(tools.path).name} has no row H {k}")
        else:
            length, written = tools.lengths[k], tools.written[k]
        self.state.tool = length if code == 43.0 else -length
        return iso(f"{g.text} H{k} = {written} from {Path(tools.path).name if tools else 'H0'}")

    def _tool_change(self) -> tuple[tuple[int, float], ...]:
        """Where a tool change leaves the axes: the offset file's M6 row (an empty cell: the axis stays); without
        it every axis is unknown afterwards (the machine's tool-change macro decides)."""
        row = self.tables.offsets.get("M6") if self.tables.offsets else None
        homed = []
        self.position = list(self.position)
        for k in range(self.n):
            value = math.nan if row is None else row[k]
            if row is not None and math.isnan(value):
                continue
            self.position[k] = value
            homed.append((k, value))
        return tuple(homed)

    def _home(self, s: Source, tokens: list[Token], axis_words: list[Token], g: Token) -> Iterator[Line]:
        """G28: the named axes go to the reference position through the intermediate point (the controller's
        rapid, written as it came)."""
        st = self.state
        if st.rotation is not None:
            raise self._error(s.number, g.column, "G28 with G68 in force: the intermediate point is rotated, and "
                                                  "G68 is written into the coordinates; cancel G69 first")
        if not axis_words:
            if self.dialect != "haas":
                raise self._error(s.number, g.column, "G28 without axis words: a Fanuc moves no axis, a Haas every "
                                                      "axis; name the axes (G28 G91 Z0.), or say --dialect haas")
            homed = list(range(self.n))
        else:
            for t in axis_words:
                if t.letter not in self.index:
                    raise self._error(s.number, t.column, f"axis {t.letter}: machine {self.machine.name} has no such "
                                                          "axis")
            homed = [self.index[t.letter] for t in axis_words]
        self.position = list(self.position)  # (the last move's end stays as it was)
        for k in homed:
            self.position[k] = self.reference[k]
        line = self._text(s.number, s.text, [(k, self.reference[k]) for k in homed])
        yield self._attach(line, self._frame())

    def _rotate(self, s: Source, tokens: list[Token], g: Token, by: dict) -> Line:
        """G68 X Y R in the XY plane: the rotation is written into the coordinates; the line becomes a comment."""
        st = self.state
        number = s.number
        if st.plane != 17.0:
            raise self._error(number, g.column, "G68 outside G17 (or before the program selects a plane): "
                                                "followed in the XY plane only")
        for letter in "IJKZ":
            if letter in by:
                raise self._error(number, by[letter].column, f"G68 with {letter}: a three-dimensional coordinate "
                                                             "rotation is not followed (XY rotation only)")
        if st.rotation is not None:
            raise self._error(number, g.column, "G68 while G68 is in force: cancel it (G69) first")
        if "R" not in by:
            raise self._error(number, g.column, "G68 without R: the angle would be the controller's parameter; "
                                                "write R")
        if st.incremental is not False:
            raise self._error(number, g.column, "G68 in G91 (or before G90): whether R and the centre are "
                                                "incremental is the controller's parameter; write G68 in G90")
        if st.inch is None or st.work is None:
            raise self._error(number, g.column, "G68 before the program sets its units (G20/G21) and work system")
        p = self._program(self.position)
        cx, cy = self.index.get("X"), self.index.get("Y")
        if cx is None or cy is None:
            raise self._error(number, g.column, f"G68 needs axes X and Y; machine {self.machine.name} lacks one")
        centre = []
        for letter, k in (("X", cx), ("Y", cy)):
            if letter in by:
                centre.append(self.units.to_file(k, by[letter].value, st.inch))
            elif math.isnan(p[k]):
                raise self._error(number, g.column, f"G68 without {letter}: the centre is the current position, "
                                                    "which the program has not given")
            else:
                centre.append(p[k])
        st.rotation = (centre[0], centre[1], math.radians(by["R"].value))
        ids = {id(g), *(id(by[a]) for a in "XYR" if a in by)}
        return self._attach(self._text(number, _commented(tokens, ids, "WRITTEN INTO THE COORDINATES")), self._frame())

    def _cycle(self, s: Source, tokens: list[Token], by: dict, g: Token | None, notes: list[str]) -> Iterator[Line]:
        """G81/G82/G83/G73 as Fanuc and Haas define them: at rapid to the hole's X Y, at rapid to the R level, at
        feed to Z (G82: dwell P; G83/G73: in pecks, ``_drill``), at rapid back to the initial level (G98) or the R
        level (G99); later lines with X/Y drill again, until G80 or a motion code. The cycle words become a
        comment; the moves are compensated."""
        st = self.state
        number = s.number
        column = (g or next(t for t in tokens if t.kind == "word" and t.letter in "XY")).column
        if g is not None:
            code = round(g.value, 1)
            for letter in "KL" + ("Q" if code in (81.0, 82.0) else ""):
                if letter in by:
                    raise self._error(number, by[letter].column, f"{by[letter].text} in G{code:g}: repeats and "
                                                                 "shifts are not expanded")
            for letter in ("Z", "R", *("P" if code == 82.0 else ""), *("Q" if code in (73.0, 83.0) else "")):
                if letter not in by:
                    raise self._error(number, g.column, f"G{code:g} without {letter}: the controller's previous "
                                                        "cycle data is not known; write it on the line")
            if st.plane != 17.0:
                raise self._error(number, g.column, f"G{code:g} outside G17 (or before the program selects a "
                                                    "plane): expanded along Z only")
            if st.incremental is not False:
                raise self._error(number, g.column, f"G{code:g} in G91 (or before G90): R and Z increments are not "
                                                    "expanded; write the cycle in G90")
            if st.retract is None:
                raise self._error(number, g.column, f"G{code:g} before the program says G98 or G99: the return "
                                                    "level is the controller's state")
            if self.z is None or st.work is None or st.inch is None or st.tool is None:
                raise self._error(number, g.column, f"G{code:g} before the program sets its units, work system and "
                                                    "tool length (G43 H/G49)")
            initial = self._program(self.position)[self.z]
            if math.isnan(initial):
                raise self._error(number, g.column, f"G{code:g}: the initial level (Z here) is not known")
            initial = self.units.to_program(self.z, initial, st.inch)
            q, d = self._peck(number, g, code, by) if code in (73.0, 83.0) else (0.0, 0.0)
            st.cycle = (code, by["Z"].value, by["R"].value, initial, by["P"].text if "P" in by else "", q, d)
        code, bottom, r_level, initial, dwell, q, d = st.cycle
        ids = {id(t) for t in tokens if t is g or (t.kind == "word" and t.letter in "ZRPQ" and g is not None)}
        said = " ".join(t.text for t in tokens if id(t) in ids)
        base = [t for t in tokens if id(t) not in ids]
        base += [Token("comment", f"({n})", len(s.text) + 2) for n in notes]
        base.append(Token("comment", f"({iso(said)} EXPANDED)" if said else f"(G{code:g} HOLE EXPANDED)", len(s.text) + 2))
        xy = [t for t in base if t.kind == "word" and t.letter in "XY"]
        z = lambda value: [Token("word", f"Z{value:g}", column, "Z", value)]  # noqa: E731
        # (rapid or feed, the move's tokens, its axis words): the line's own words go on its first move
        plan = [(0.0, base, xy)] if xy else [(0.0, base + z(r_level), z(r_level)[:1])]
        if xy:
            plan.append((0.0, z(r_level), None))
        plan += [(mode, z(level), None) for mode, level in _drill(code, bottom, r_level, q, d)]
        motion = st.motion
        try:
            for k, (mode, toks, words) in enumerate(plan):
                st.motion = mode
                words = [t for t in toks if t.kind == "word" and t.letter in "XYZ"] if words is None else words
                if not xy and k == 0:
                    words = [toks[-1]]
                move = self._move(s, toks, {}, words, False)
                yield self._attach(Line(number, s.text, toks, move, bool(st.inch), False), self._frame())
            if code == 82.0:
                yield self._attach(self._text(number, f"G4 {dwell}"), self._frame())
            st.motion = 0.0
            words = z(initial if st.retract == 98.0 else r_level)
            yield self._attach(Line(number, s.text, words, self._move(s, words, {}, words, False), bool(st.inch),
                                    False), self._frame())
        finally:
            st.motion = motion

    def _peck(self, number: int, g: Token, code: float, by: dict) -> tuple[float, float]:
        """(Q, d) of a pecking cycle in program units: Q from the line, d from the offset file's G73/G83 row."""
        q = by["Q"]
        if "." not in q.text or not q.value > 0:
            raise self._error(number, q.column, f"{q.text}: the peck depth Q is a positive length with a decimal "
                                                "point")
        bottom, r_level = by["Z"].value, by["R"].value
        if (r_level - bottom) / q.value > MAX_PECKS:
            raise self._error(number, q.column, f"{q.text}: more than {MAX_PECKS} pecks per hole")
        name = f"G{code:g}"
        row = self.tables.offsets.get(name) if self.tables.offsets else None
        if row is None or math.isnan(row[self.z]) or not row[self.z] > 0:
            raise self._error(number, g.column, f"{name}: its retract distance d is the controller's (Fanuc "
                                                f"parameter {5114 if code == 73.0 else 5115}, Haas setting 22); "
                                                f"give it in the offset file, a row {name} with d in the Z cell")
        return q.value, self.units.to_program(self.z, row[self.z], bool(self.state.inch))

    # --- coordinates ---------------------------------------------------------------------------------------------

    def _program(self, machine: list[float], on_g53: bool = False) -> list[float]:
        """Machine positions -> the program's coordinates (file units; the rotation undone)."""
        frame = self._frame(on_g53)
        p = [m - f for m, f in zip(machine, frame)]
        rot = self.state.rotation
        if rot is not None and not on_g53:
            x, y = self.index["X"], self.index["Y"]
            cx, cy, a = rot
            dx, dy = p[x] - cx, p[y] - cy
            p[x], p[y] = cx + math.cos(a) * dx + math.sin(a) * dy, cy - math.sin(a) * dx + math.cos(a) * dy
        return p

    def _machine(self, program: list[float], on_g53: bool = False) -> list[float]:
        """The program's coordinates -> machine positions (file units)."""
        p = list(program)
        rot = self.state.rotation
        if rot is not None and not on_g53:
            x, y = self.index["X"], self.index["Y"]
            cx, cy, a = rot
            dx, dy = p[x] - cx, p[y] - cy
            p[x], p[y] = cx + math.cos(a) * dx - math.sin(a) * dy, cy + math.sin(a) * dx + math.cos(a) * dy
        return [v + f for v, f in zip(p, self._frame(on_g53))]

    # --- moves -----------------------------------------------------------------------------------------------------

    def _move(self, s: Source, tokens: list[Token], by: dict, axis_words: list[Token], on_g53: bool) -> Move:
        st = self.state
        number = s.number
        column = (axis_words or [t for t in tokens if t.kind == "word" and t.letter in "IJKR"])[0].column
        for t in axis_words:
            if t.letter not in self.index:
                raise self._error(number, t.column, f"axis {t.letter}: machine {self.machine.name} has no such axis "
                                                    f"(its axes: {', '.join(self.axes)})")
        unset = [what for what, value in (("units (G20/G21)", st.inch), ("distance mode (G90/G91)", st.incremental),
                                           ("motion (G0/G1/G2/G3)", st.motion)) if value is None]
        if not on_g53:
            unset += [what for what, value in (("work system (G54..G59)", st.work),
                                               ("tool length (G43 H/G49)", st.tool)) if value is None]
        if unset:
            raise self._error(number, column, f"a move before the program sets its {', '.join(unset)}: the "
                                              "controller's state at the start is a previous program's (set it, as "
                                              "CAM posts do in their first lines)")
        rapid = st.motion == 0.0
        if on_g53:
            if st.incremental:
                raise self._error(number, column, "G53 in G91: G53 takes absolute machine coordinates")
            if st.motion in (2.0, 3.0):
                raise self._error(number, column, "G53 with an arc: G53 positions at rapid")
            rapid = True
        start = list(self.position)
        p_start = self._program(start, on_g53)
        p_end = list(p_start)
        for t in axis_words:
            k = self.index[t.letter]
            v = self.units.to_file(k, t.value, st.inch)
            p_end[k] = p_start[k] + v if st.incremental else v
        end = self._machine(p_end, on_g53)
        written = {self.index[t.letter] for t in axis_words}
        if self.state.rotation is not None and written & {self.index["X"], self.index["Y"]}:
            written |= {self.index["X"], self.index["Y"]}
        start_known = self._check_known(number, column, start, end, written, rapid, axis_words)
        arc = None
        if st.motion in (2.0, 3.0) and not on_g53:
            arc = self._arc(number, by, p_start, p_end, start, end, column)
        self._check_range(number, end, axis_words, column)
        self.position = end
        programmed = frozenset(self.index[t.letter] for t in axis_words)
        if not start_known:
            return Move(number, tokens, True, end, end, None, False, programmed, True,
                        code_prefix="G53 " if on_g53 else "")
        return Move(number, tokens, rapid, start, end, arc, True, programmed, True,
                    code_prefix="G53 " if on_g53 else "")

    def _check_known(self, number: int, column: int, start: list[float], end: list[float], written: set[int],
                     rapid: bool, axis_words: list[Token]) -> bool:
        """Refuse a move whose compensation needs a position the program has not given; whether its start is
        known (the own reader's rules, docs/compensation.md)."""
        if not any(math.isnan(v) for v in start):
            return True
        names = lambda ks: ", ".join(a for a in GCODE_AXES if a in self.index and self.index[a] in ks)  # noqa: E731
        if self.state.incremental:
            lost = {k for k in written if math.isnan(end[k])}
            if lost:
                raise self._error(number, column, f"G91 increment of {names(lost)} from a position the program has "
                                                  "not given (give it absolutely first, or --start)")
        unknown = {k for k in range(self.n) if math.isnan(end[k])}
        if unknown:
            raise self._error(number, column, f"position of {names(unknown)} unknown here: the compensation of this "
                                              f"move needs every axis (program {names(unknown)} before, or give "
                                              "--start; after G28 the offset file's G28 row, after M6 its M6 row)")
        if not rapid:
            raise self._error(number, column, f"this feed move starts where the program has not said "
                                              f"({names({k for k in range(self.n) if math.isnan(start[k])})} "
                                              "unknown): its path cannot be compensated (a G0 to a full position "
                                              "first, or --start)")
        backlash = {k for k in self.backlash if math.isnan(start[k])}
        if backlash:
            raise self._error(number, column, f"approach direction of {names(backlash)} unknown (the start is not "
                                              f"known and machine {self.machine.name} models backlash): give --start")
        return False

    def _check_range(self, number: int, end: list[float], axis_words: list[Token], column: int) -> None:
        for k, a in enumerate(self.axes):
            lo_hi = self.range[k]
            if lo_hi is not None and not (lo_hi[0] - 1e-9 <= end[k] <= lo_hi[1] + 1e-9):
                col = next((t.column for t in axis_words if t.letter == a), column)
                unit = self.machine.units.length if self.units.linear[k] else self.machine.units.angle
                raise self._error(number, col, f"{a} target {end[k]:g} {unit} (machine coordinates) is outside the "
                                               f"axis range {lo_hi[0]:g} .. {lo_hi[1]:g} ({unit})")

    def _arc(self, number: int, by: dict, p_start: list[float], p_end: list[float], start: list[float],
             end: list[float], column: int):
        """The arc in machine coordinates: its centre found in the program's (I J K incremental, or R), moved with
        the work system, tool length and rotation."""
        st = self.state
        if st.plane is None:
            raise self._error(number, column, "an arc before the program selects its plane (G17/G18/G19)")
        a1, a2, _, o1, o2 = PLANES[st.plane]
        for a in (a1, a2):
            if a not in self.index or not self.units.linear[self.index[a]]:
                raise self._error(number, column, f"an arc in G{st.plane:g} needs linear axes {a1} and {a2}")
        if "P" in by:
            raise self._error(number, by["P"].column, "P on an arc line: not a Fanuc/Haas arc word")
        if "R" in by and (o1 in by or o2 in by):
            raise self._error(number, by["R"].column, "an arc takes R or the centre offsets, not both")
        if "R" not in by and o1 not in by and o2 not in by:
            raise self._error(number, column, f"an arc in G{st.plane:g} needs {o1}/{o2} centre offsets or R")
        normal_offset = {"I": "X", "J": "Y", "K": "Z"}
        for letter in "IJK":
            if letter in by and letter not in (o1, o2):
                raise self._error(number, by[letter].column, f"{letter} ({normal_offset[letter]} centre offset) on "
                                                             f"an arc in G{st.plane:g}")
        length = lambda letter: self.units.length_to_file(by[letter].value, st.inch) if letter in by else None  # noqa: E731
        words = ArcWords(length(o1), length(o2), length("R"), by["R"].value if "R" in by else 0.0, 1,
                         st.motion == 2.0, True)
        i1, i2 = self.index[a1], self.index[a2]
        at = {"R": by["R"].column if "R" in by else column, "axis": column}
        fail = lambda where, message: self._error(number, at[where], message)  # noqa: E731
        program_arc = make_arc(words, i1, i2, p_start, p_end, fail, self.units.length_per_mm)
        centre = list(p_start)
        centre[i1], centre[i2] = program_arc.c1, program_arc.c2
        c = self._machine(centre)
        machine_words = ArcWords(c[i1], c[i2], None, 0.0, 1, st.motion == 2.0, False)
        return make_arc(machine_words, i1, i2, start, end, fail, self.units.length_per_mm)


def _drill(code: float, bottom: float, r_level: float, q: float, d: float) -> list[tuple[float, float]]:
    """The Z moves of one hole after it reaches the R level: (0 rapid or 1 feed, Z level), program units. G81/G82:
    feed to the bottom. G83: each peck feeds Q deeper (the last one to the bottom), then rapid back to R and rapid
    down to d above where it was. G73: each peck feeds Q deeper, then rapid back up by d."""
    if code in (81.0, 82.0):
        return [(1.0, bottom)]
    out: list[tuple[float, float]] = []
    depth = max(r_level - q, bottom)
    out.append((1.0, depth))
    while depth > bottom:
        if code == 83.0:
            out.append((0.0, r_level))
        out.append((0.0, depth + d))
        depth = max(depth - q, bottom)
        out.append((1.0, depth))
    return out


def _commented(tokens: list[Token], ids: set[int], why: str) -> str:
    """The line with the tokens ``ids`` put into one comment saying ``why`` (the rest as written)."""
    inner = " ".join(t.text for t in tokens if id(t) in ids)
    parts, done = [], False
    for t in tokens:
        if id(t) in ids:
            if not done:
                parts.append(f"({iso(inner + ' ' + why)})")
                done = True
        else:
            parts.append(t.text)
    return " ".join(parts)


def _with_notes(text: str, notes: list[str]) -> str:
    return " ".join([text, *(f"({n})" for n in notes)]) if notes else text
