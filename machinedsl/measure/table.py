"""The one CSV reader: text -> located cells -> numbers, every problem a ``FILE:LINE[:COL]: ...`` message.

Every CSV the tool reads (measurement files, point lists, ISO 230-2 runs, identify-axis points) goes through here:

* bytes are decoded once, by :func:`machinedsl.io.decode_text` (UTF-8, a BOM dropped; a bad byte is named by
  line and column); a NUL byte is refused, line ends CRLF/CR/LF are all read;
* ``#`` lines are comments (kept with their line numbers), blank lines are skipped, the first other line is the
  header;
* the separator is found on the header: ``,``, ``;`` or a tab (one of them; a header mixing them, or naming its
  columns with spaces between, is refused with the reason). A ``;`` or tab file may write decimal commas
  (``1,5`` = 1.5), as spreadsheets in many locales do;
* cells may be quoted with ``"`` (``""`` inside for a quote);
* a number cell is ASCII decimal only: an optional sign, digits 0-9, an optional ``.`` fraction, an optional
  exponent (``1_5``, ``٣``, ``１２``, ``0x10`` are refused, not read as 15, 3, 12, 16), finite and at most
  :data:`HUGE` in magnitude.

Columns (COL) in messages are character columns, 1-based, where the cell starts.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.io import decode_text, read_bytes

#: cells larger than this (in magnitude) are refused: no machine moves a kilometre or errs by one
HUGE = 1e9
SEPARATORS = {",": "comma", ";": "semicolon", "\t": "tab"}
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NOT_FINITE = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}


@dataclass(frozen=True)
class Cell:
    """One cell: its text (stripped), the file line and the 1-based character column where it starts."""

    text: str
    line: int
    column: int


@dataclass(frozen=True)
class RawTable:
    """A CSV split into located cells: the comment lines (line number, text), the header and the data rows."""

    name: str
    comments: tuple[tuple[int, str], ...]
    header: tuple[Cell, ...]
    rows: tuple[tuple[Cell, ...], ...]
    separator: str = ","

    @property
    def decimal_comma(self) -> bool:
        return self.separator != ","

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(c.text for c in self.header)

    def at(self, cell: Cell) -> str:
        """``FILE:LINE:COL`` of a cell, the start of a message."""
        return f"{self.name}:{cell.line}:{cell.column}"


def decode(data: bytes | str, name: str, what: str = "CSV file") -> str:
    """The text of a CSV: UTF-8 decoded once (:func:`machinedsl.io.decode_text`), no NUL, line ends as ``\\n``."""
    text = decode_text(data, name, what, nul=False) if isinstance(data, bytes) else data.lstrip("\ufeff")
    if "\x00" in text:
        decode_text(text.encode("utf-8"), name, what, nul=False)
    return text.replace("\r\n", "\n").replace("\r", "\n")


def read_raw(path: str | Path, what: str = "CSV file") -> RawTable:
    """Read, decode and split the CSV at ``path``."""
    return split_table(decode(read_bytes(path, what), str(path), what), str(path))


def split_table(text: str, name: str) -> RawTable:
    """Split decoded CSV text (see the module docstring); the header may be missing only if there is no data."""
    comments: list[tuple[int, str]] = []
    header: tuple[Cell, ...] = ()
    rows: list[tuple[Cell, ...]] = []
    separator = ","
    for number, line_text in enumerate(text.split("\n"), start=1):
        stripped = line_text.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            comments.append((number, line_text))
            continue
        if not header:
            separator = _separator(line_text, name, number)
            header = _split_line(line_text, separator, name, number)
            continue
        rows.append(_split_line(line_text, separator, name, number))
    return RawTable(name, tuple(comments), header, tuple(rows), separator)


def _separator(line_text: str, name: str, number: int) -> str:
    """The header's separator: the one of ``,``, ``;``, tab that it uses outside quotes."""
    outside = re.sub(r'"[^"]*"', "", line_text)
    found = [s for s in SEPARATORS if s in outside]
    if len(found) > 1:
        names = " and ".join(SEPARATORS[s] for s in found)
        raise MachineDSLError(f"{name}:{number}: the header mixes separators ({names}) — separate the columns "
                              "with one of comma, semicolon or tab")
    if not found and len(outside.split()) > 1:
        raise MachineDSLError(f"{name}:{number}: the header's columns are separated by spaces — separate them with "
                              "commas, semicolons or tabs")
    return found[0] if found else ","


def _split_line(line_text: str, separator: str, name: str, number: int) -> tuple[Cell, ...]:
    """The cells of one line, each with the column where it starts; ``"`` quotes a cell."""
    cells: list[Cell] = []
    i, n = 0, len(line_text)
    while True:
        start = i
        while i < n and line_text[i] in " \t" and line_text[i] != separator:
            i += 1
        if i < n and line_text[i] == '"':
            column = i + 1
            i += 1
            parts: list[str] = []
            while True:
                close = line_text.find('"', i)
                if close < 0:
                    raise MachineDSLError(f"{name}:{number}:{column}: a quote that is not closed on this line")
                parts.append(line_text[i:close])
                if line_text.startswith('""', close):
                    parts.append('"')
                    i = close + 2
                    continue
                i = close + 1
                break
            end = line_text.find(separator, i)
            end = n if end < 0 else end
            if line_text[i:end].strip():
                raise MachineDSLError(f"{name}:{number}:{i + 1}: text after a quoted cell — put the whole cell "
                                      "in quotes")
            cells.append(Cell("".join(parts).strip(), number, column))
        else:
            end = line_text.find(separator, start)
            end = n if end < 0 else end
            raw = line_text[start:end]
            lead = len(raw) - len(raw.lstrip())
            cells.append(Cell(raw.strip(), number, start + lead + 1))
        if end >= n:
            return tuple(cells)
        i = end + 1


def number(cell: Cell, table: RawTable, column: str) -> float:
    """The cell as a float; not ASCII decimal, not finite or huge: a located MachineDSLError."""
    text = cell.text
    if table.decimal_comma and text.count(",") == 1 and "." not in text:
        text = text.replace(",", ".")
    if not _NUMBER.fullmatch(text):
        if text.lower() in _NOT_FINITE:
            raise MachineDSLError(f"{table.at(cell)}: column {column}: {cell.text!r} is not a finite number (NaN "
                                  "and inf are refused; leave a measured cell empty if it was not measured)")
        raise MachineDSLError(f"{table.at(cell)}: column {column}: not a number: {cell.text!r}{_why(cell.text)}")
    value = float(text)
    if not np.isfinite(value) or abs(value) > HUGE:
        raise MachineDSLError(f"{table.at(cell)}: column {column}: {cell.text!r} is implausibly large "
                              f"(|value| > {HUGE:g})")
    return value


def _why(text: str) -> str:
    if "_" in text:
        return " (no '_' inside a number: write 15, not 1_5)"
    if any(not ch.isascii() for ch in text):
        return " (a number is written with the ASCII digits 0-9)"
    if "," in text:
        return " (a decimal comma is read only in a file separated by semicolons or tabs)"
    return ""


def check_header(table: RawTable) -> None:
    """A header exists and has no empty and no duplicate column name."""
    if not table.header:
        raise MachineDSLError(f"{table.name}: no header line — the first line that is not a comment must name the "
                              "columns")
    seen: dict[str, Cell] = {}
    for cell in table.header:
        if not cell.text:
            raise MachineDSLError(f"{table.at(cell)}: empty column name in the header")
        if cell.text in seen:
            raise MachineDSLError(f"{table.at(cell)}: duplicate column {cell.text!r} (also at column "
                                  f"{seen[cell.text].column})")
        seen[cell.text] = cell


def check_width(table: RawTable, row: tuple[Cell, ...]) -> None:
    """A row has as many cells as the header."""
    if len(row) != len(table.header):
        word = "short" if len(row) < len(table.header) else "long"
        raise MachineDSLError(f"{table.name}:{row[0].line}: {word} row: {len(row)} cells, the header has "
                              f"{len(table.header)} ({', '.join(table.columns)})")


@dataclass(frozen=True)
class Table:
    """A numeric CSV by column name: float arrays (NaN for an empty cell where allowed), text columns in
    ``labels``, the header order, the comment lines before the header, each row's line in the file and the
    header's line."""

    columns: dict[str, np.ndarray]
    header: tuple[str, ...]
    comments: tuple[str, ...] = ()
    labels: dict[str, np.ndarray] = field(default_factory=dict)
    file_lines: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    header_line: int = 0

    @property
    def n_rows(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0


def read_table(path: str | Path, labels: tuple[str, ...] = (), empty: bool = False) -> Table:
    """Read a numeric CSV at ``path``; columns named in ``labels`` are text; ``empty``: an empty number cell is NaN
    (else refused). Every error is ``FILE:LINE[:COL]: ...``."""
    table = read_raw(path)
    check_header(table)
    header = table.columns
    numeric = [c for c in header if c not in labels]
    data = np.full((len(table.rows), len(numeric)), np.nan)
    text: dict[str, list[str]] = {c: [] for c in header if c in labels}
    for r, row in enumerate(table.rows):
        check_width(table, row)
        k = 0
        for name, cell in zip(header, row):
            if name in text:
                text[name].append(cell.text)
                continue
            if cell.text or not empty:
                if not cell.text:
                    raise MachineDSLError(f"{table.at(cell)}: column {name}: empty cell")
                data[r, k] = number(cell, table, name)
            k += 1
    comments = tuple(t for line, t in table.comments if not table.header or line < table.header[0].line)
    return Table({name: data[:, i].copy() for i, name in enumerate(numeric)}, header, comments,
                 {c: np.array(v, dtype=object) for c, v in text.items()},
                 np.array([row[0].line for row in table.rows], dtype=int), table.header[0].line)


def format_table(columns: dict[str, np.ndarray], header: list[str], comments: list[str], digits: int = 9) -> str:
    """CSV text: ``# `` comment lines, the header, then rows with ``digits`` decimals."""
    out = [c if c.startswith("#") else f"# {c}" for c in comments]
    out.append(",".join(header))
    n = len(columns[header[0]]) if header else 0
    for i in range(n):
        out.append(",".join(_format_number(columns[h][i], digits) for h in header))
    return "\n".join(out) + "\n"


def _format_number(value: float, digits: int) -> str:
    if float(value).is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:.{digits}f}".rstrip("0").rstrip(".")
