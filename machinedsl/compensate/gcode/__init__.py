"""G-code rewriting: every G0/G1/G2/G3 move replaced by straight moves to corrected absolute targets.

The program's axis words are machine-axis commands: the program is taken as written in machine coordinates,
so work offsets (G54..G59.3), tool length offsets (G43) and cutter compensation (G41/G42) are refused by name.
Each move is a path q₀(s) in axis space — a straight line for G0/G1, an arc (helical where the normal axis
moves) for G2/G3 in the G17/G18/G19 plane. The rewritten program visits corrected commands q_c(s) =
correct(q₀(s)) at nodes along the path, joined by straight moves; a segment is halved until the exact
model, moved along the straight segment between corrected nodes, stays within ``0.6 · tol`` µm of the
intended path at the quarter points (the rest of ``tol`` is left for what lies between those samples
and for the output resolution of 1e-6 mm / 1e-7 in / 1e-6 deg). Corrections are computed on absolute
targets; in G91 the increments are differences of the rounded absolute outputs, so nothing accumulates.

Positions are unknown until the program (or ``start``, or G28 to a given ``g28`` position) gives them; a move
whose compensation needs an unknown axis is refused with FILE:LINE:COL naming the axes. Every axis word of a
move appears on the output line that reaches its end.

Approach directions (``dir_<AXIS>``, for backlash) follow each axis's direction of programmed travel; moves
are split where an axis reverses (arcs at quadrant points), and a reversal emits the short move that takes
up the change of correction. Time ``t`` is 0; params keep the file's values.

Passed through untouched: comments, unrecognised words (M, S, T, F on its own line, G64 P.., ...), G28 lines
and every line without axis words. Rejected with FILE:LINE:COL: G-codes that move the machine or change
coordinates in ways the rewriter cannot follow (G30, G53, G92, G10, G52, canned cycles, G93 inverse time,
splines, lathe diameter mode), M98/M99 and o-word control flow, and expressions or parameters in a move.

The modules follow the data: ``tokens`` (one pass per line) → ``interpret`` (the modal state, each line's
move) → ``geometry`` (``Arc``, paths, pieces) → ``subdivide`` (corrected nodes within tol) → ``output``
(text); ``rewrite`` runs them block by block, so memory does not grow with the program.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator, Mapping
from contextlib import contextmanager

from machinedsl.compensate.gcode.rewrite import Rewriter
from machinedsl.compensate.gcode.tokens import source_lines
from machinedsl.errors import MachineDSLError
from machinedsl.model import Machine

__all__ = ["Rewriter", "compensate_gcode_file", "compensate_program", "front_for"]

#: who reads the program: LinuxCNC's interpreter where it is installed ("auto"), or always ("linuxcnc"), or the own
#: reader of the plain subset ("own")
INTERPRETERS = ("auto", "linuxcnc", "own")


def compensate_program(machine: Machine, text: str, values: Mapping[str, float] | None = None, tol_um: float = 0.5,
                       model: str = "exact", path: str = "<program>", mode: str = "position",
                       start: Mapping[str, float] | None = None,
                       g28: Mapping[str, float] | None = None, interpreter: str = "own",
                       tool_table: str | None = None, parameters: str | None = None,
                       keep_arcs: bool = True, dialect: str = "linuxcnc",
                       sensors: Mapping[str, float] | None = None) -> tuple[str, dict]:
    """Rewrite a G-code program (text) for ``machine``; returns (text, summary).

    ``start``: axis positions at the start of the program (mm, degrees), ``g28``: the G28 reference position (own
    reader). ``interpreter``: one of ``INTERPRETERS``; LinuxCNC's reads the file ``path`` (it must hold ``text``),
    with ``tool_table`` and ``parameters`` (LinuxCNC's formats). ``keep_arcs``: arcs written as arcs where they
    stay within tol (else always as straight moves). ``sensors``: the temperatures the program runs at, by sensor
    name (the sensor's unit), held for the whole program (``temperatures.held_temperatures``)."""
    if not tol_um > 0:
        raise MachineDSLError("the tolerance must be positive (um)")
    summary: dict = {}
    front = front_for(machine, interpreter, path, start, tool_table, parameters, dialect, text, g28)
    chunks = _chunks(Rewriter(machine, values, tol_um, model, mode, start, g28, keep_arcs,
                              getattr(front, "LINE_TAG", "line"), sensors), text, path, summary, front)
    with _cycles_not_collected():
        out = "".join(chunks)
    return out, summary


def front_for(machine: Machine, interpreter: str, path: str, start: Mapping[str, float] | None,
              tool_table: str | None, parameters: str | None, dialect: str = "linuxcnc", text: str = "",
              g28: Mapping[str, float] | None = None):
    """Who reads the program: the Fanuc/Haas reader (``fanuc.Front``), LinuxCNC's interpreter (``linuxcnc.Front``),
    or None for the own reader of LinuxCNC's plain subset. ``dialect``: one of ``DIALECTS`` (``auto``: from the
    program, ``fanuc_program.detect_dialect``)."""
    from machinedsl.compensate.gcode import linuxcnc
    from machinedsl.compensate.gcode.fanuc_program import DIALECTS, detect_dialect

    if interpreter not in INTERPRETERS:
        raise MachineDSLError(f"interpreter {interpreter!r}: one of {', '.join(INTERPRETERS)}")
    if dialect not in DIALECTS:
        raise MachineDSLError(f"dialect {dialect!r}: one of {', '.join(DIALECTS)}")
    why = f"--dialect {dialect}"
    if dialect == "auto":
        dialect, why = detect_dialect(text)
        why = f"detected, {why}"
    if dialect in ("fanuc", "haas"):
        return _fanuc_front(machine, interpreter, path, start, tool_table, parameters, dialect, why, g28)
    if interpreter == "own" or (interpreter == "auto" and not linuxcnc.available()):
        if tool_table or parameters:
            raise MachineDSLError("--tool-table and --parameters are read by LinuxCNC's interpreter, which is not "
                                  "in front (--interpreter own, or LinuxCNC not installed: install linuxcnc-uspace)")
        return None
    if not linuxcnc.available():
        raise MachineDSLError(f"{path}:1:1: {linuxcnc.INSTALL}")
    from pathlib import Path

    if not Path(path).is_file():
        raise MachineDSLError(f"{path}: LinuxCNC's interpreter reads a program file (and its subroutines beside "
                              "it): give the program as a file")
    return linuxcnc.Front(machine, path, linuxcnc.Inputs(tool_table, parameters), start)


def _fanuc_front(machine: Machine, interpreter: str, path: str, start, tool_table: str | None,
                 parameters: str | None, dialect: str, why: str, g28):
    """The Fanuc/Haas reader with its tables (docs/compensation.md, "Fanuc and Haas programs")."""
    from machinedsl.compensate.gcode import fanuc
    from machinedsl.compensate.gcode.fanuc_tables import read_offsets, read_tool_lengths
    from machinedsl.compensate.gcode.units import ProgramUnits
    from machinedsl.io import read_text

    if interpreter == "linuxcnc":
        raise MachineDSLError(f"{path}:1:1: a {dialect} program ({why}) is read by compensate's own Fanuc/Haas reader; "
                              "LinuxCNC's interpreter reads LinuxCNC's dialect (--interpreter auto, or --dialect "
                              "linuxcnc)")
    units = ProgramUnits.of(machine)
    offsets = read_offsets(read_text(parameters, "offset file"), parameters, units) if parameters else None
    tools = read_tool_lengths(read_text(tool_table, "tool-length file"), tool_table, units) if tool_table else None
    return fanuc.Front(machine, path, dialect, why, fanuc.Tables(offsets, tools), start, g28)


@contextmanager
def _cycles_not_collected() -> Iterator[None]:
    """The cyclic garbage collector paused while a program is rewritten. The rewrite makes no reference cycles;
    its many short-lived tokens and lines would otherwise trigger full collections over every object of the
    process (sympy's included): 15 % of the time of a long program. Memory is still freed, by reference counting."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _chunks(rewriter: Rewriter, text: str, path: str, summary: dict, front=None):
    """The rewritten program as text chunks, one per block (lines joined by newlines; a final newline where the
    input has one, or is empty)."""
    first = True
    blocks = (rewriter.rewrite(source_lines(text), path, summary) if front is None
              else rewriter.rewrite_read(front.lines(text), path, summary))
    for block in blocks:
        if block:
            yield ("" if first else "\n") + "\n".join(block)
            first = False
    if text.endswith("\n") or not text:
        yield "\n"


def compensate_gcode_file(machine: Machine, source, output, values: Mapping[str, float] | None = None,
                          tol_um: float = 0.5, model: str = "exact", force: bool = False, mode: str = "position",
                          start: Mapping[str, float] | None = None, g28: Mapping[str, float] | None = None,
                          summary: dict | None = None, interpreter: str = "own", tool_table: str | None = None,
                          parameters: str | None = None, dialect: str = "linuxcnc",
                          sensors: Mapping[str, float] | None = None) -> str:
    """Rewrite the program in ``source`` into ``output``; returns a one-paragraph summary (``summary``, if given,
    receives the numbers: moves, segments, largest_correction_um)."""

    from machinedsl.io import atomic_write, check_writable, read_text

    if not tol_um > 0:
        raise MachineDSLError("the tolerance must be positive (um)")
    check_writable(output, force)
    text = read_text(source, "G-code program")
    summary = {} if summary is None else summary
    front = front_for(machine, interpreter, str(source), start, tool_table, parameters, dialect, text, g28)
    with _cycles_not_collected():
        rewriter = Rewriter(machine, values, tol_um, model, mode, start, g28, tag=getattr(front, "LINE_TAG", "line"),
                            sensors=sensors)
        atomic_write(output, _chunks(rewriter, text, str(source), summary, front), force)
    return (f"{summary['moves']} moves -> {summary['segments']} moves (lines and arcs) within {tol_um:g} um "
            f"(largest correction {summary['largest_correction_um']:.2f} um)\nwrote {output}")
