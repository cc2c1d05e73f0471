"""A minimal CSV reader/writer for point lists (compensation input and output only).

Comment lines start with ``#``; the first other line is the header. Columns are taken by name; every
cell must be a finite number. The full measurement reader (validation of every column kind) lives in
``machinedsl.measure``; this one only serves ``compensate --points``.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.io import read_text


@dataclass(frozen=True)
class Table:
    """Columns by name (float arrays), header order, and the comment lines that came before the header."""

    columns: dict[str, np.ndarray]
    header: tuple[str, ...]
    comments: tuple[str, ...] = ()

    @property
    def n_rows(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0


def read_table(path: str | Path) -> Table:
    """Read a numeric CSV; errors name the file, row (1-based line) and column."""
    text = read_text(path, "CSV file")
    comments: list[str] = []
    header: list[str] | None = None
    rows: list[list[float]] = []
    for lineno, row in enumerate(csv.reader(io.StringIO(text)), start=1):
        if not row or all(not c.strip() for c in row):
            continue
        if row[0].lstrip().startswith("#"):
            if header is None:
                comments.append(",".join(row))
            continue
        cells = [c.strip() for c in row]
        if header is None:
            dup = {c for c in cells if cells.count(c) > 1}
            if dup:
                raise MachineDSLError(f"{path}:{lineno}: duplicate column {sorted(dup)[0]!r}")
            header = cells
            continue
        if len(cells) != len(header):
            raise MachineDSLError(f"{path}:{lineno}: {len(cells)} cells, the header has {len(header)}")
        values = []
        for name, cell in zip(header, cells):
            try:
                v = float(cell)
            except ValueError:
                raise MachineDSLError(f"{path}:{lineno}: column {name}: not a number: {cell!r}") from None
            if not np.isfinite(v):
                raise MachineDSLError(f"{path}:{lineno}: column {name}: not finite: {cell!r}")
            values.append(v)
        rows.append(values)
    if header is None:
        raise MachineDSLError(f"{path}: no header line")
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    return Table({name: data[:, i].copy() for i, name in enumerate(header)}, tuple(header), tuple(comments))


def format_table(columns: dict[str, np.ndarray], header: list[str], comments: list[str], digits: int = 9) -> str:
    """CSV text: ``# `` comment lines, the header, then rows with ``digits`` decimals."""
    out = [c if c.startswith("#") else f"# {c}" for c in comments]
    out.append(",".join(header))
    n = len(columns[header[0]]) if header else 0
    for i in range(n):
        out.append(",".join(_number(columns[h][i], digits) for h in header))
    return "\n".join(out) + "\n"


def _number(value: float, digits: int) -> str:
    if float(value).is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:.{digits}f}".rstrip("0").rstrip(".")
