"""The rewrite, block by block: read lines, find the corrected nodes of their moves, write them.

Lines flow one way — tokens (``tokens``) → the modal interpreter's moves (``interpret``) → pieces and paths
(``geometry``) → corrected nodes (``subdivide``) → text (``output``) — in blocks of a bounded number of moves, so a
program of any length is rewritten in bounded memory.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping

import numpy as np

from machinedsl.compensate.gcode.geometry import Paths, pieces
from machinedsl.compensate.gcode.interpret import Interpreter, Line
from machinedsl.compensate.gcode.output import Writer, first_line
from machinedsl.compensate.gcode.subdivide import MoveError, NodeModel, Nodes, subdivide
from machinedsl.compensate.gcode.tokens import gcode_error
from machinedsl.compensate.gcode.units import GCODE_AXES
from machinedsl.model import Machine

#: moves per block (bounded memory; large enough that the model is evaluated on arrays)
BLOCK_MOVES = 2000
#: lines per block at most (a long run of lines without moves)
BLOCK_LINES = 20000
#: corrected commands beyond an axis range named one by one, at most (the rest counted)
RANGE_WARNINGS = 20


class Rewriter:
    """Rewrites one program for one machine at given error values (see the package docstring)."""

    def __init__(self, machine: Machine, values: Mapping[str, float] | None = None, tol_um: float = 0.5,
                 model: str = "exact", mode: str = "position", start: Mapping[str, float] | None = None,
                 g28: Mapping[str, float] | None = None):
        self.machine = machine
        self.tol_um = tol_um
        self.model = NodeModel(machine, dict(values or {}), model, mode)
        self.start = dict(start or {})
        self.g28 = dict(g28 or {})

    def rewrite(self, lines: Iterable[str], path: str, summary: dict | None = None) -> Iterator[list[str]]:
        """Rewrite ``lines`` (without newlines): yields the output lines block by block; when done, ``summary``
        holds moves, segments and the largest correction in µm."""
        run = _Run(self, path)
        block: list[Line] = []
        n_moves = 0
        for number, raw in enumerate(lines, start=1):
            line = run.interpreter.read(number, raw)
            block.append(line)
            n_moves += line.move is not None
            if n_moves >= BLOCK_MOVES or len(block) >= BLOCK_LINES:
                yield run.flush(block)
                block, n_moves = [], 0
        yield run.flush(block)
        if summary is not None:
            summary.update(moves=run.moves, segments=run.segments,
                           largest_correction_um=run.largest / run.interpreter.units.length_per_mm * 1000.0,
                           beyond_range=tuple(run.beyond), beyond_range_count=run.beyond_count)


class _Run:
    """The state of one rewrite that lasts from block to block."""

    def __init__(self, rewriter: Rewriter, path: str):
        self.rewriter = rewriter
        self.path = path
        self.interpreter = Interpreter(rewriter.machine, path, rewriter.start, rewriter.g28)
        self.writer = Writer(self.interpreter.units, self.interpreter.position)
        n = len(self.interpreter.axes)
        self.directions = np.ones(n)
        self.previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.moves = 0
        self.segments = 0
        self.largest = 0.0
        self.ranges = [(k, joint.axis, joint.range) for k, joint in enumerate(rewriter.machine.axes)
                       if joint.range is not None]
        self.beyond: list[str] = []
        self.beyond_count = 0

    def flush(self, block: list[Line]) -> list[str]:
        """The output lines of one block."""
        moves = [line.move for line in block if line.move is not None]
        if not moves:
            for line in block:
                self.writer.follow(line)
            return [line.text for line in block]
        units = self.interpreter.units
        paths = Paths(moves, len(units.axes))
        pcs = pieces(paths, len(moves), self.directions)
        try:
            nodes = subdivide(paths, pcs, self.rewriter.model, self.rewriter.tol_um, units, self.previous)
        except MoveError as err:
            move = moves[err.move]
            column = next((t.column for t in move.tokens if t.kind == "word" and t.letter in GCODE_AXES), 1)
            raise gcode_error(self.path, move.line, column, err.message) from None
        self.directions = pcs.directions[-1]
        end = nodes.order[-1]
        self.previous = (paths.at(np.array([len(moves) - 1]), np.array([1.0]))[0], pcs.directions[-1], nodes.q[end])
        self.largest = max(self.largest, nodes.largest)
        self.moves += len(moves)
        self._check_ranges(moves, pcs.move, nodes)
        return self._write(block, pcs.move, nodes)

    def _check_ranges(self, moves: list, piece_move: np.ndarray, nodes: Nodes) -> None:
        """Name the moves whose corrected commands leave an axis range (the file's ``range``): the controller's
        soft limits would stop the program there. The program is not changed; the user decides. (A piece's first
        node is where the machine already is, so only the nodes a move goes to count.)"""
        if not self.ranges:
            return
        columns = [k for k, _, _ in self.ranges]
        lo = np.array([r[0] for _, _, r in self.ranges])
        hi = np.array([r[1] for _, _, r in self.ranges])
        q = nodes.q[:, columns]
        beyond = (q < lo - 1e-9) | (q > hi + 1e-9)
        if not beyond.any():
            return
        machine = self.rewriter.machine
        for p in range(len(nodes.offsets) - 1):
            for node in nodes.order[nodes.offsets[p] + 1:nodes.offsets[p + 1]]:
                for j in np.flatnonzero(beyond[node]):
                    self.beyond_count += 1
                    if len(self.beyond) >= RANGE_WARNINGS:
                        continue
                    k, name, _ = self.ranges[j]
                    value = float(q[node, j])
                    by = value - hi[j] if value > hi[j] else lo[j] - value
                    unit = machine.units.length if machine.axes[k].is_linear else machine.units.angle
                    line = moves[int(piece_move[p])].line
                    self.beyond.append(f"{self.path}:{line}: the corrected {name} {value:.6g} lies {by:.3g} {unit} "
                                       f"beyond the axis range {lo[j]:g} .. {hi[j]:g}: the controller's soft limit "
                                       "may stop the program there")

    def _write(self, block: list[Line], piece_move: np.ndarray, nodes: Nodes) -> list[str]:
        out: list[str] = []
        emit = out.append
        inches = {line.inch for line in block if line.move is not None}
        ticks = {inch: self.writer.ticks(nodes.q, np.full(len(nodes.q), inch)).tolist() for inch in inches}
        q = nodes.q.tolist()
        n_moves = sum(line.move is not None for line in block)
        bounds = np.searchsorted(piece_move, np.arange(n_moves + 1)).tolist()
        index = 0
        for line in block:
            self.writer.follow(line)
            move = line.move
            if move is None:
                emit(line.text)
                continue
            code = "G0" if move.rapid else "G1"
            t = ticks[line.inch]
            first = True
            programmed = move.programmed
            last = bounds[index + 1] - 1
            for p in range(bounds[index], last + 1):
                piece_nodes = nodes.order[nodes.offsets[p]:nodes.offsets[p + 1]]
                for k, node in enumerate(piece_nodes):
                    # a piece's first node repeats where the machine is: it moves only if the approach directions
                    # changed (backlash take-up), or to the corrected start; a rapid from an unknown start has none
                    if k == 0 and not move.from_known:
                        continue
                    end = p == last and k == len(piece_nodes) - 1
                    words = self.writer.axis_words(t[node], q[node], programmed if end else frozenset())
                    if not words:
                        continue
                    if first:
                        emit(first_line(move.tokens, code, words, move.line))
                        first = False
                    else:
                        emit(f"{code} {' '.join(words)} (line {move.line})")
                    self.segments += 1
            if first:  # nothing to move (corrected target equals the current output): keep the line's other words
                emit(first_line(move.tokens, code, [], move.line))
            index += 1
        return out
