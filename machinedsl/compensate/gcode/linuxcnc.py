"""LinuxCNC's interpreter in front: a program read by the interpreter that will run it, as the rewriter's lines.

Two runs of LinuxCNC's own interpreter read the program, with the same tool table and parameter file:

- its Python module ``gcode`` (the one LinuxCNC's preview uses), through ``canon_stream.py`` run by the system
  Python: the path at full precision — traverses, feeds, arcs in program coordinates with the source line of each,
  work offsets (G5x, G92/G52), tool length offsets and the XY rotation;
- the standalone ``rs274``: every canonical call in order — feed rate, spindle, coolant, tool changes, dwells,
  comments, messages, stops — which the module does not report (it prints 4 decimals, so it gives no position).

The k-th motion of one is the k-th motion of the other. Subroutines, loops, parameters, expressions, canned
cycles, G28/G30, cutter compensation and every offset come out expanded: each move is in machine coordinates
(offsets applied the interpreter's way), and the written program is in the work coordinates the program starts
in (the G5x and G92 offsets of the parameter file at its start), with every later offset, tool length and cutter
compensation already in its coordinates: it sets no offset, is delimited by % lines, and starts with G21 G90 G91.1 G17
G40 G49 G80 G94 (see
docs/compensation.md). The machine-axis positions where the program starts are unknown until a line programs
them (or ``--start``): the first lines' axis letters are read from the source.
"""

from __future__ import annotations

import fcntl
import math
import operator
import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

from machinedsl.compensate.gcode.geometry import ArcWords, Move, make_arc
from machinedsl.compensate.gcode.interpret import Line
from machinedsl.compensate.gcode.tokens import gcode_error
from machinedsl.compensate.gcode.units import GCODE_AXES, ProgramUnits
from machinedsl.errors import MachineDSLError
from machinedsl.model import Machine

SYSTEM_PYTHON = "/usr/bin/python3"
SCRIPT = Path(__file__).with_name("canon_stream.py")
#: canonical planes of arc_feed: the in-plane axes (first, second) and the normal axis, GCODE_AXES indices
ARC_PLANES = {1: (0, 1, 2), 2: (1, 2, 0), 3: (2, 0, 1)}
_LINEAR = (0, 1, 2, 6, 7, 8)  # x y z u v w of a canonical position
_TO_MM = tuple(25.4 if i in _LINEAR else 1.0 for i in range(9))  # canonical unit (inch, degree) -> mm, degree
#: bytes each interpreter may write ahead of the reader (Linux's limit for a pipe without privileges): some
#: thousand moves, more than a block of the rewrite, so neither waits for the other while the rewriter computes
PIPE_BYTES = 1 << 20
STDOUT = "/dev/stdout"
_CALL = re.compile(r"^\s*\d+ N\S*\s+(\w+)\((.*)\)")
_AXIS_LETTER = re.compile(r"(?<![A-Za-z#<_])([XYZABCUVWxyzabcuvw])\s*[-+.\d#\[]")
_COMMENT = re.compile(r"\([^)]*\)|;.*")
#: canonical calls the output has no word for, because they are in its coordinates or need none
SILENT = frozenset({"SET_G5X_OFFSET", "SET_G92_OFFSET", "SET_XY_ROTATION", "USE_TOOL_LENGTH_OFFSET", "ON_RESET",
                    "SET_FEED_REFERENCE", "SELECT_PLANE", "SET_TRAVERSE_RATE", "START_CHANGE", "SET_NAIVECAM_TOLERANCE",
                    "SET_CUTTER_RADIUS_COMPENSATION", "START_CUTTER_RADIUS_COMPENSATION",
                    "STOP_CUTTER_RADIUS_COMPENSATION", "SET_SPINDLE_MODE", "USE_LENGTH_UNITS", "SELECT_TOOL",
                    "ENABLE_SPEED_OVERRIDE", "DISABLE_SPEED_OVERRIDE", "SET_BLOCK_DELETE", "SET_OPTIONAL_PROGRAM_STOP",
                    "TURN_PROBE_OFF", "TURN_PROBE_ON", "MIST_OFF", "UNLOCK_ROTARY", "LOCK_ROTARY", "SET_MOTION_OUTPUT_BIT",
                    "PROGRAM_END", "FINISH", "ORIENT_SPINDLE", "WAIT_SPINDLE_ORIENT_COMPLETE"})
WORDS = {"START_SPINDLE_CLOCKWISE": "M3", "START_SPINDLE_COUNTERCLOCKWISE": "M4", "STOP_SPINDLE_TURNING": "M5",
         "FLOOD_ON": "M8", "MIST_ON": "M7", "FLOOD_OFF": "M9", "PROGRAM_STOP": "M0",
         "OPTIONAL_PROGRAM_STOP": "M1", "ENABLE_FEED_OVERRIDE": "M48", "DISABLE_FEED_OVERRIDE": "M49"}
LOGS = {"LOGOPEN": "LOGOPEN", "LOGAPPEND": "LOGAPPEND", "LOGCLOSE": "LOGCLOSE", "LOG": "LOG"}
MOTIONS = {"STRAIGHT_TRAVERSE": "T", "STRAIGHT_FEED": "F", "ARC_FEED": "A", "STRAIGHT_PROBE": "S", "RIGID_TAP": "K"}
#: the calls of M2/M30 before PROGRAM_END (from SET_G5X_OFFSET on): the written M2 or M30 makes them again
_ENDING = frozenset({"SET_G5X_OFFSET", "SET_XY_ROTATION", "SET_FEED_MODE", "SET_FEED_RATE", "STOP_SPINDLE_TURNING",
                     "SET_SPINDLE_MODE", "PALLET_SHUTTLE"})
#: splines and NURBS (G5, G5.1, G5.2): the Python module gives them as the straight moves LinuxCNC makes of them,
#: all on the spline's line
SPLINES = frozenset({"NURBS_FEED", "SPLINE_FEED", "NURBS_G5_FEED", "NURBS_G6_FEED"})
#: a program line that reads a probe result (#5061..#5070, outside comments; not an assignment to one)
_PROBE_READ = re.compile(r"#\s*0*(50(?:6[1-9]|70))(?!\d)")
_CALLED = re.compile(r"[Oo]\s*<\s*([^>]+?)\s*>\s*call", re.IGNORECASE)
_PROBE_WORD = re.compile(r"[Gg]\s*0*38\s*\.\s*([2-5])(?!\d)")
_PROBE_WRITE = re.compile(r"^\s*(?:[Nn]\d+\s*)?#\s*0*50(?:6[1-9]|70)\s*=")
INSTALL = "LinuxCNC's interpreter is not installed: install the Debian package linuxcnc-uspace"


def available() -> bool:
    """LinuxCNC's interpreter can be run here: rs274 and the system Python with LinuxCNC's ``gcode`` module."""
    if shutil.which("rs274") is None or not os.access(SYSTEM_PYTHON, os.X_OK):
        return False
    probe = subprocess.run([SYSTEM_PYTHON, "-c", "import gcode"], capture_output=True)
    return probe.returncode == 0


@dataclass(frozen=True)
class Inputs:
    """What the interpreter reads besides the program: LinuxCNC's tool table and parameter (.var) files (None:
    an empty table, a parameter file of zeros)."""

    tool_table: str | None = None
    parameters: str | None = None


def header(inputs: Inputs, g5x: int, frame_mm: list[float], machine: Machine) -> list[str]:
    """The output's first lines: how it was made and the coordinates it is written in."""
    axes = [a for a in GCODE_AXES if a in machine.axis_names]
    linear = {j.axis for j in machine.axes if j.is_linear}
    parts = [(" ".join(f"{a}{frame_mm[GCODE_AXES.index(a)]:.6g}" for a in axes if (a in linear) == keep), unit)
             for keep, unit in ((True, "mm"), (False, "deg"))]
    offset = ", ".join(f"{words} {unit}" for words, unit in parts if words)
    system = f"G{53 + g5x}" if g5x <= 6 else f"G59.{g5x - 6}"
    params = f"parameter file {Path(inputs.parameters).name}" if inputs.parameters else "no parameter file: zeros"
    tools = f"tool table {Path(inputs.tool_table).name}" if inputs.tool_table else "no tool table"
    return ["%", f"(compensated for machine {machine.name} from LinuxCNC's interpreter, {params}, {tools})",
            f"(coordinates: the machine's, in {system} plus G92 at the start, offset {offset}: the controller's)",
            "(later work offsets, G92, tool lengths and cutter compensation are in the coordinates: see "
            "docs/compensation.md)",
            "G21 G90 G91.1 G17 G40 G49 G80 G94"]


class Front:
    """The program's lines as LinuxCNC's interpreter reads them, for one machine."""

    def __init__(self, machine: Machine, path: str, inputs: Inputs, start: Mapping[str, float] | None = None):
        self.machine = machine
        self.path = path
        self.inputs = inputs
        self.units = ProgramUnits.of(machine)
        self.columns = [GCODE_AXES.index(a) for a in self.units.axes]  # machine axis k -> canonical index
        # (canonical index, file units per mm or degree) of each machine axis, and the canonical axes it has not
        self.to_file = [(i, self.units.to_file(k, 1.0, False)) for k, i in enumerate(self.columns)]
        self.foreign = [i for i in range(9) if i not in self.columns]
        self.foreign_of = operator.itemgetter(*self.foreign) if self.foreign else lambda p: ()
        self.start = dict(start or {})

    def _error(self, line: int, message: str) -> MachineDSLError:
        return gcode_error(self.path, max(line, 1), 1, message)

    def lines(self, text: str) -> Iterator[Line]:
        """The rewriter's lines: the header, each canonical call's words, each move in machine coordinates."""
        if not available():
            raise self._error(1, INSTALL)
        with tempfile.TemporaryDirectory(prefix="machinedsl-canon-") as tmp:
            params = Path(tmp) / "run.var"
            if self.inputs.parameters:
                shutil.copyfile(self.inputs.parameters, params)
            else:
                params.write_text("")
            params2 = Path(tmp) / "rs274.var"
            shutil.copyfile(params, params2)
            tools = ["-t", str(Path(self.inputs.tool_table).resolve())] if self.inputs.tool_table else []
            empty = Path(tmp) / "empty.tbl"
            empty.write_text("")
            program = str(Path(self.path).resolve())
            cwd = str(Path(self.path).resolve().parent)
            # each interpreter its own HOME: both make LinuxCNC's tool memory there ($HOME/.tool.mmap), and two
            # processes creating it in one place clobber each other (rs274 then stops early, saying nothing)
            homes = [Path(tmp) / "module", Path(tmp) / "rs274"]
            for home in homes:
                home.mkdir()
            env_module, env_rs274 = ({**os.environ, "HOME": str(home)} for home in homes)
            table = str(Path(self.inputs.tool_table).resolve()) if self.inputs.tool_table else ""
            with open(Path(tmp) / "module.err", "w") as err1, open(Path(tmp) / "rs274.err", "w") as err2:
                init = " ".join(f"{a}{float(v)!r}" for a, v in self.start.items())
                module = subprocess.Popen([SYSTEM_PYTHON, str(SCRIPT), program, str(params), table,
                                           f"G53 G0 {init}" if init else ""],
                                          stdout=subprocess.PIPE, stderr=err1, text=True, cwd=cwd, env=env_module,
                                          bufsize=1 << 16)
                # its output file is its standard output: rs274 writes that one unbuffered (a system call per word),
                # a file it opens in blocks
                rs274 = subprocess.Popen(["rs274", *(tools or ["-t", str(empty)]), "-v", str(params2), "-g", program,
                                          *([STDOUT] if os.path.exists(STDOUT) else [])],
                                         stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=err2, text=True,
                                         cwd=cwd, env=env_rs274, bufsize=1 << 16)
                for process in (module, rs274):
                    _widen(process.stdout)
                try:
                    yield from _Merge(self, text, module.stdout, rs274.stdout, Path(tmp)).lines()
                finally:
                    for process in (module, rs274):
                        process.kill()
                        process.wait()


def _widen(pipe) -> None:
    """Let the writer of ``pipe`` run ``PIPE_BYTES`` ahead (where the system allows; else its default, 64 KiB)."""
    try:
        fcntl.fcntl(pipe.fileno(), fcntl.F_SETPIPE_SZ, PIPE_BYTES)
    except (AttributeError, OSError):  # not Linux, or over the user's limit of pipe memory: only slower
        pass


class _Merge:
    """The two interpreter streams merged into lines (one pass, bounded memory)."""

    def __init__(self, front: Front, text: str, module, rs274, tmp: Path):
        self.front = front
        self.text = text
        self.module = module
        self.rs274 = rs274
        self.tmp = tmp
        units = front.units
        n = len(units.axes)
        self.seq = 0
        self.g5x = [0.0] * 9
        self.g5x_index = 1
        self.g92 = [0.0] * 9
        self.tool = [0.0] * 9
        self.rotation = 0.0
        self.plane = 1
        self.inch = False  # rs274's program units (for feed rates and G64 tolerances)
        self.frame: list[float] | None = None  # mm/deg, the output's coordinates' origin in the machine's
        self.position = [math.nan] * n  # machine, file units
        self.interp = [0.0] * 9  # the interpreter's last canonical position (program coordinates, inches/deg)
        self.known = [False] * n
        for a, v in front.start.items():
            if a not in units.axes:
                raise MachineDSLError(f"--start: machine {front.machine.name} has no axis {a}")
            k = units.axes.index(a)
            self.position[k] = units.to_file(k, float(v), False)
            self.known[k] = True
        self.source: list[str] | None = None
        self.done = False  # the module's result was read
        self.initial: dict = {}  # the G5x (index, offsets) and G92 offsets at the start, before any line
        self.incremental = False  # G91 in force before the current line
        self.pallet = False
        self.sync: float | None = None  # K (program units per revolution) of spindle-synchronised motion, if on
        #: after a probe: (its line, canonical indices of the axes it moves): where it stops is not known
        self.probed: tuple[int, list[int]] | None = None
        self.scanned = False  # the program searched for reads of probe results
        self.changing = False  # between a tool change's START_CHANGE and its CHANGE_TOOL
        self.mode_set = False  # the call before was SET_FEED_MODE

    # --- the module's stream -----------------------------------------------------------------------------------

    def _next_motion(self) -> list[str] | None:
        """The module's next motion event (its fields), following line numbers and offsets on the way."""
        for raw in self.module:
            fields = raw.rstrip("\n").split("\t")
            kind = fields[0]
            if kind in ("T", "F", "A", "S", "K"):
                return fields
            if kind == "N":
                self.seq = int(fields[1])
                self.incremental = fields[2] == "910"
            elif kind == "O":
                self.g5x_index = int(fields[1])
                self.g5x = [float(v) for v in fields[2:11]]
                self.initial.setdefault("g5x", (self.g5x_index, self.g5x))
            elif kind == "G":
                self.g92 = [float(v) for v in fields[1:10]]
                self.initial.setdefault("g92", self.g92)
            elif kind == "L":
                self.tool = [float(v) for v in fields[1:10]]
            elif kind == "R":
                self.rotation = float(fields[1])
            elif kind == "P":
                self.plane = int(fields[1])
            elif kind == "E":
                if fields[1] != "0":
                    raise self.front._error(self.seq, f"LinuxCNC's interpreter: {fields[3]}")
                self.done = True
                return None
        if self.done:
            return None
        raise self.front._error(self.seq, "LinuxCNC's interpreter stopped without a result: "
                                          + (self.tmp / "module.err").read_text()[-300:].strip())

    def _machine_mm(self, p: list[float]) -> list[float]:
        """Canonical program coordinates (inches, degrees) -> machine positions (mm, degrees)."""
        if self.rotation != 0.0:
            raise self.front._error(self.seq, f"an XY rotation of {self.rotation:g} deg (G10 L2 R) is not "
                                              "supported by compensate")
        return [(v + g92 + g5x + tool) * mm for v, g92, g5x, tool, mm in zip(p, self.g92, self.g5x, self.tool, _TO_MM)]

    # --- the lines -----------------------------------------------------------------------------------------------

    def lines(self) -> Iterator[Line]:
        first = self._next_motion()  # the offsets at the start come before the first motion
        if self.front.start and first is not None:  # the move of the start position (INITCODE)
            self.interp = [float(v) for v in first[1:10]]
            first = self._next_motion()
        index, g5x = self.initial.get("g5x", (1, [0.0] * 9))
        g92 = self.initial.get("g92", [0.0] * 9)
        self.frame = [(g5x[i] + g92[i]) * (25.4 if i in _LINEAR else 1.0) for i in range(9)]
        front = self.front
        frame = tuple(front.units.to_file(k, self.frame[i], False) for k, i in enumerate(front.columns))
        for k, text in enumerate(header(front.inputs, index, self.frame, front.machine)):
            yield Line(0, text, [], None, False, False, (), frame if k == 0 else None)
        pending = first
        held: list[Line] | None = None  # the words of what may be a program end's own calls (see _ENDING)
        for raw in self.rs274:
            m = _CALL.match(raw)
            if m is None:
                continue
            name, args = m.group(1), m.group(2)
            if held is not None and name not in _ENDING:
                if name != "PROGRAM_END":  # not an end: its words as they came
                    yield from held
                held = None
            if name == "SET_G5X_OFFSET":
                yield from held or []  # what came before is not the end's
                held = []
            if held is not None:
                words = self._words(name, args)
                if words:
                    held.append(_text(self.seq, words))
                continue
            if name in MOTIONS or name in SPLINES:
                fields = pending if pending is not None else self._next_motion()
                pending = None
                if fields is None or fields[0] != MOTIONS.get(name, "F"):
                    raise self.front._error(self.seq, f"LinuxCNC's interpreter gave {name} where its Python "
                                                      "module gave another move: the program is read differently "
                                                      "by the two")
                yield from self._move(fields)
                if name in SPLINES:  # the module's straight moves of the same line
                    line = self.seq
                    while True:
                        pending = self._next_motion()
                        if pending is None or pending[0] != "F" or self.seq != line:
                            break
                        yield from self._move(pending)
                        pending = None
            else:
                words = self._words(name, args)
                if words:
                    yield _text(self.seq, words)
        if pending is not None or self._next_motion() is not None:
            message = " ".join((self.tmp / "rs274.err").read_text().split())[-300:]
            raise self.front._error(self.seq, f"LinuxCNC's interpreter (rs274) stopped here: {message}")
        yield _text(self.seq, "%")  # the output is %-delimited: it ends where the program's end or its % says

    def _words(self, name: str, args: str) -> str:
        """The G-code words of one canonical call (none for calls that are in the coordinates)."""
        values = [a.strip() for a in args.split(",")] if args else []
        mode_set, self.mode_set = self.mode_set, name == "SET_FEED_MODE"
        if name == "USE_LENGTH_UNITS":
            self.inch = "INCHES" in args
        per = 25.4 if self.inch else 1.0
        if name == "PALLET_SHUTTLE":
            self.pallet = True
            return ""
        if name in ("PROGRAM_STOP", "PROGRAM_END") and self.pallet:
            self.pallet = False
            return "M60" if name == "PROGRAM_STOP" else "M30"
        if name == "START_CHANGE":
            self.changing = True
        if name == "CHANGE_TOOL":
            self.changing = False
        if name == "STOP_SPINDLE_TURNING" and self.changing:
            return ""  # M6 stops the spindle itself: the written T.. M6 does it again
        if name == "PROGRAM_END":
            return "M2"
        if name in WORDS:
            return WORDS[name]
        if name in SILENT:
            return ""
        if name == "SET_FEED_RATE":
            if mode_set and float(values[0]) == 0.0:
                return ""  # G93/G94/G95 sets the feed to 0 itself: the written word does it again
            return f"F{_number(float(values[0]) * per)}"
        if name == "SET_SPINDLE_SPEED":
            return f"S{_number(float(values[-1]))}"
        if name == "DWELL":
            return f"G4 P{_number(float(values[0]))}"
        if name == "CHANGE_TOOL":
            return f"T{int(float(values[0]))} M6"
        if name == "CHANGE_TOOL_NUMBER":
            return f"M61 Q{int(float(values[0]))}"
        if name in LOGS:
            return f"({LOGS[name]}{',' + args.strip()[1:-1] if args.strip() else ''})"
        if name == "START_SPEED_FEED_SYNC":  # K per revolution, and whether it is G95's feed per revolution
            if len(values) < 2 or float(values[1]) == 0.0:
                self.sync = float(values[0])
            return ""
        if name in ("STOP_SPEED_FEED_SYNCH", "STOP_SPEED_FEED_SYNC"):
            self.sync = None
            return ""
        if name == "COMMENT":
            body = args.strip()[1:-1]
            return "" if body.startswith("interpreter:") else f"({body})"
        if name == "MESSAGE":
            return f"(MSG,{args.strip()[1:-1]})"
        if name == "SET_MOTION_CONTROL_MODE":
            if "EXACT_STOP" in args:
                return "G61.1"
            if "EXACT_PATH" in args:
                return "G61"
            tolerance = float(values[1]) if len(values) > 1 else 0.0
            return f"G64 P{_number(tolerance * per)}" if tolerance > 0 else "G64"
        if name == "SET_FEED_MODE":  # 0 per minute (G94, and G93: the interpreter gives each move its feed per
            # minute), 1 per revolution (G95)
            return "G95" if int(values[-1]) == 1 else "G94"
        raise self.front._error(self.seq, f"LinuxCNC's interpreter gave {name}({args}), which compensate does "
                                          "not rewrite")

    def _axes_of_source(self, seq: int) -> set[str]:
        """The axis letters line ``seq`` of the program writes (comments stripped), while some axis is unknown."""
        if self.source is None:
            self.source = self.text.splitlines()
        if not 1 <= seq <= len(self.source):
            return set()
        return {m.group(1).upper() for m in _AXIS_LETTER.finditer(_COMMENT.sub("", self.source[seq - 1]))}

    def _scan_probe_reads(self) -> None:
        """Refuse a program that reads a probe result: what it does after that depends on where the probe
        trips, which only the running controller knows. The program and the subroutine files it calls (beside
        it, by name) are searched."""
        self.scanned = True
        for path, lines in self._files():
            for number, line in enumerate(lines, start=1):
                code = _COMMENT.sub("", line)
                m = _PROBE_READ.search(code)
                if m is not None and not (_PROBE_WRITE.match(code) and len(_PROBE_READ.findall(code)) == 1):
                    raise gcode_error(path, number, 1, f"the program reads the probe result #{m.group(1)}: what it "
                                                       "does from here depends on where the probe trips, known only "
                                                       "when it runs, so compensate cannot write it out (compensate "
                                                       "it at run time with the HAL component, machinedsl gen "
                                                       "--target linuxcnc-hal; or run the measuring part as a "
                                                       "program of its own, uncompensated)")

    def _files(self) -> list[tuple[str, list[str]]]:
        """The program's lines and those of the subroutine files it calls (``o<name> call``, ``name.ngc`` beside
        it, as LinuxCNC finds them), each with its path."""
        folder = Path(self.front.path).parent
        out, todo, seen = [], [(self.front.path, self.text.splitlines())], set()
        while todo:
            path, lines = todo.pop()
            out.append((path, lines))
            for name in _CALLED.findall(_COMMENT.sub("", "\n".join(lines))):
                sub = folder / f"{name.lower()}.ngc"
                if name.lower() not in seen and sub.is_file():
                    seen.add(name.lower())
                    todo.append((str(sub), sub.read_text(errors="replace").splitlines()))
        return out

    def _after_probe(self, fields: list[str]) -> bool:
        """Whether this move, the first after a probe, may follow it: a G0 that gives every axis the probe moves,
        absolutely (only its end is then compensated); anything else is refused, located."""
        line, moved = self.probed
        self.probed = None
        names = ", ".join(GCODE_AXES[i] for i in moved)
        letters = self._axes_of_source(self.seq)
        source = self.source[self.seq - 1] if 1 <= self.seq <= len(self.source) else ""
        absolute = not self.incremental and not re.search(r"[Gg]\s*0*91(?![.\d])", _COMMENT.sub("", source))
        # each probed axis written on the line and moved by it (the interpreter's probe ends at its target: an
        # axis the line does not give stays there)
        target = self.interp
        moves = [abs(float(fields[1 + i]) - target[i]) > 1e-12 for i in moved] if fields[0] == "T" else []
        if fields[0] == "T" and absolute and all(GCODE_AXES[i] in letters for i in moved) and all(moves):
            return True
        raise self.front._error(self.seq, f"this move starts where the probe of line {line} stopped, known only "
                                          f"when the program runs: after a probe, compensate writes a G0 that gives "
                                          f"{names} absolutely (then only its end is compensated); or "
                                          f"compensate at run time with machinedsl gen --target linuxcnc-hal")

    def _move(self, fields: list[str]) -> list[Line]:
        front = self.front
        units = front.units
        kind = fields[0]
        after_probe = self.probed is not None and self._after_probe(fields)
        if kind == "K":  # a rigid tap to x, y, z and back, the other axes where they are
            fields = ["F", *fields[1:4], *map(repr, self.interp[3:9])]
        if fields[0] == "A":
            first, second, c1, c2 = (float(v) for v in fields[1:5])
            turns = int(fields[5])
            if self.plane not in ARC_PLANES:
                raise front._error(self.seq, "an arc in a UVW plane (G17.1, G18.1, G19.1) is not supported")
            i1, i2, i3 = ARC_PLANES[self.plane]
            p = list(self.interp)
            p[i1], p[i2], p[i3] = first, second, float(fields[6])
            p[3:9] = (float(v) for v in fields[7:13])
            centre = [0.0] * 9
            centre[i1], centre[i2] = c1, c2
        else:
            p = list(map(float, fields[1:10]))
        end_mm = self._machine_mm(p)
        interp = self.interp
        if front.foreign_of(p) != front.foreign_of(interp):  # (exactly the same: the common case, checked at once)
            for i in front.foreign:
                if abs(p[i] - interp[i]) > 1e-12:
                    raise front._error(self.seq, f"the program moves axis {GCODE_AXES[i]}: machine "
                                                 f"{front.machine.name} has no such axis (its axes: "
                                                 f"{', '.join(units.axes)})")
        self.interp = p
        end = [end_mm[i] * per for i, per in front.to_file]
        start = self.position
        rapid = fields[0] == "T"
        if not all(self.known):
            letters = self._axes_of_source(self.seq)
            if self.incremental or re.search(r"[Gg]\s*0*91(?![.\d])", _COMMENT.sub("", self.source[self.seq - 1]
                                                                                 if self.seq <= len(self.source) else "")):
                raise front._error(self.seq, "G91 increments from a position the program has not given (give it "
                                             "absolutely first, or --start)")
            for k, i in enumerate(front.columns):
                if abs(p[i] - interp[i]) > 1e-12 or units.axes[k] in letters:
                    self.known[k] = True
            unknown = [a for a, known in zip(units.axes, self.known) if not known]
            if unknown:
                names = ", ".join(unknown)
                raise front._error(self.seq, f"position of {names} unknown here: the compensation of this move "
                                             f"needs every axis (program {names} before, or give --start)")
            if any(v != v for v in start):
                if not rapid:
                    raise front._error(self.seq, "this feed move starts where the program has not said: its path "
                                                 "cannot be compensated (a G0 to a full position first, or --start)")
                if front.machine.direction_axes:
                    raise front._error(self.seq, f"approach direction unknown (the start is not known and machine "
                                                 f"{front.machine.name} models backlash): give --start")
                self.position = end
                return [Line(self.seq, "", [], Move(self.seq, [], True, end, end, None, False, frozenset()), False,
                             False)]
        if after_probe:  # a G0 from where the probe stopped
            self.position = end
            every = frozenset(range(len(units.axes)))
            return [Line(self.seq, "", [], Move(self.seq, [], True, end, end, None, False, every), False, False)]
        if kind == "S":
            if not self.scanned:
                self._scan_probe_reads()
            self._axes_of_source(self.seq)
            source = _COMMENT.sub("", self.source[self.seq - 1]) if 1 <= self.seq <= len(self.source) else ""
            word = _PROBE_WORD.search(source)
            if word is None:
                for path, lines in self._files()[1:]:
                    if self.seq <= len(lines) and _PROBE_WORD.search(_COMMENT.sub("", lines[self.seq - 1])):
                        raise gcode_error(path, self.seq, 1, f"a probe in a subroutine's own file (called by "
                                                             f"{Path(front.path).name}): compensate follows a probe "
                                                             "and the moves after it on the program's own lines "
                                                             "(put the subroutine in the program, or run it "
                                                             "uncompensated)")
                raise front._error(self.seq, "a probe move whose line in the program has no G38.2 .. G38.5 word "
                                             "(modal G38): compensate writes the probe's own word, so it needs "
                                             "G38.n on the probe's line")
            code = f"G38.{word.group(1)}"
            self.probed = (self.seq, [i for i in range(9) if abs(p[i] - interp[i]) > 1e-12])
            self.position = end
            every = frozenset(range(len(units.axes)))
            return [Line(self.seq, "", [], Move(self.seq, [], False, start, end, None, True, every, code=code),
                         False, False)]
        if kind == "K" or (self.sync is not None and kind == "F"):
            if self.sync is None:
                raise front._error(self.seq, "a rigid tap without its pitch (START_SPEED_FEED_SYNC)")
            pitch = units.length_to_file(self.sync, self.inch)
            every = frozenset(range(len(units.axes)))
            down = Move(self.seq, [], False, start, end, None, True, every, code="G33.1" if kind == "K" else "G33",
                        pitch=pitch)
            if kind != "K":
                self.position = end
                return [Line(self.seq, "", [], down, False, False)]
            self.interp = interp  # the controller takes the tap back to where it started
            back = Move(self.seq, [], False, end, start, None, True, every, silent=True)
            return [Line(self.seq, "", [], down, False, False), Line(self.seq, "", [], back, False, False)]
        arc = None
        if fields[0] == "A":
            c_mm = self._machine_mm([centre[i] if i in (i1, i2) else p[i] for i in range(9)])
            k1, k2 = units.axes.index(GCODE_AXES[i1]), units.axes.index(GCODE_AXES[i2])
            for k in (k1, k2):
                if not units.linear[k]:
                    raise front._error(self.seq, "an arc needs two linear axes in its plane")
            words = ArcWords(units.to_file(k1, c_mm[i1], False), units.to_file(k2, c_mm[i2], False), None, 0.0,
                             abs(turns), turns < 0, False)
            arc = make_arc(words, k1, k2, start, end, lambda at, message: front._error(self.seq, message),
                           units.length_per_mm)
        self.position = end
        return [Line(self.seq, "", [], Move(self.seq, [], rapid, start, end, arc, True, frozenset()), False, False)]


def _text(number: int, text: str) -> Line:
    """A line of words or comments written as it is."""
    return Line(number, text, [], None, False, False)


def _number(value: float) -> str:
    """A feed, speed or time for a word: up to 6 decimals, no trailing zeros."""
    text = f"{value:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text
