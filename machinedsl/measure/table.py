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
from itertools import repeat
from pathlib import Path

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.io import decode_text, read_bytes

#: cells larger than this (in magnitude) are refused: no machine moves a kilometre or errs by one
HUGE = 1e9
SEPARATORS = {",": "comma", ";": "semicolon", "\t": "tab"}
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: a character that is none of those of ASCII decimal numbers (nor a line end between a column's cells)
_OTHER_CHARACTER = re.compile(r"[^0-9+\-.eE\n]")
_NOT_FINITE = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}


@dataclass(frozen=True)
class Cell:
    """One cell: its text (stripped), the file line and the 1-based character column where it starts."""

    text: str
    line: int
    column: int


@dataclass(frozen=True)
class RawTable:
    """A CSV split into its parts: the comment lines (line number, text), the located header cells, the data lines
    (text) and the line number of each. Data lines are split into cells block by block (:func:`read_columns`),
    and where a cell starts is worked out only for a message, so a large file costs neither an object per cell
    nor all its cells at once."""

    name: str
    comments: tuple[tuple[int, str], ...]
    header: tuple[Cell, ...]
    lines: tuple[str, ...]
    row_lines: tuple[int, ...] = ()
    separator: str = ","
    quoted: frozenset[int] = frozenset()

    @property
    def decimal_comma(self) -> bool:
        return self.separator != ","

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(c.text for c in self.header)

    @property
    def n_rows(self) -> int:
        return len(self.lines)

    def at(self, cell: Cell) -> str:
        """``FILE:LINE:COL`` of a cell, the start of a message."""
        return f"{self.name}:{cell.line}:{cell.column}"

    def cells(self, r: int) -> tuple[str, ...]:
        """Data row ``r``'s cell texts (not stripped)."""
        line = self.lines[r]
        if '"' in line:
            return tuple(c.text for c in _split_line(line, self.separator, self.name, self.row_lines[r]))
        return tuple(line.split(self.separator))

    def cell(self, r: int, k: int) -> Cell:
        """Data row ``r``'s cell ``k`` (0-based), located."""
        return _split_line(self.lines[r], self.separator, self.name, self.row_lines[r])[k]

    def where(self, r: int, k: int) -> str:
        """``FILE:LINE:COL`` of data row ``r``'s cell ``k`` (0-based)."""
        return self.at(self.cell(r, k))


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
    data: list[str] = []
    lines: list[int] = []
    quoted: list[int] = []
    separator = ","
    for number, line_text in enumerate(text.split("\n"), start=1):
        stripped = line_text.strip()
        if not stripped:
            continue
        if stripped[0] == "#":
            comments.append((number, line_text))
            continue
        if not header:
            separator = _separator(line_text, name, number)
            header = _split_line(line_text, separator, name, number)
            continue
        if '"' in line_text:
            _split_line(line_text, separator, name, number)  # an unclosed quote is refused here, in file order
            quoted.append(len(data))
        data.append(line_text)
        lines.append(number)
    return RawTable(name, tuple(comments), header, tuple(data), tuple(lines), separator, frozenset(quoted))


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


def _cell_number(cell: Cell, table: RawTable, column: str) -> float:
    """The cell as a float; not ASCII decimal, not finite or huge: a located MachineDSLError."""
    text = cell.text
    if table.decimal_comma and text.count(",") == 1 and "." not in text:
        text = text.replace(",", ".")
    if not _NUMBER.fullmatch(text):
        if not text:
            raise MachineDSLError(f"{table.at(cell)}: column {column}: empty cell — {column} must be given on every "
                                  "row")
        if text.lower() in _NOT_FINITE:
            raise MachineDSLError(f"{table.at(cell)}: column {column}: {cell.text!r} is not a finite number (NaN "
                                  "and inf are refused; leave a measured cell empty if it was not measured)")
        raise MachineDSLError(f"{table.at(cell)}: column {column}: not a number: {cell.text!r}{_why(cell.text)}")
    value = float(text)
    if not np.isfinite(value) or abs(value) > HUGE:
        raise MachineDSLError(f"{table.at(cell)}: column {column}: {cell.text!r} is implausibly large "
                              f"(|value| > {HUGE:g})")
    return value


#: data rows split at a time (bounds the memory of the cell texts)
BLOCK = 8192


def read_columns(table: RawTable, numeric: dict[int, bool], text: tuple[int, ...] = ()
                 ) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    """The data columns: ``numeric`` maps a column index to whether an empty cell is allowed (NaN) there, ``text``
    lists the indices of id columns (stripped text). Rows are split a block at a time; a short or long row, or a
    bad number cell, is a located MachineDSLError."""
    width = len(table.header)
    parts: dict[int, list[np.ndarray]] = {k: [] for k in numeric}
    words: dict[int, list[str]] = {k: [] for k in text}
    for start in range(0, table.n_rows, BLOCK):
        stop = min(start + BLOCK, table.n_rows)
        flat = _flat_cells(table, start, stop)
        for k, empty in numeric.items():
            parts[k].append(_numbers(flat[k::width], table, start, k, empty))
        for k in text:
            words[k] += [w.strip() for w in flat[k::width]]
    numbers = {k: np.concatenate(v) if v else np.zeros(0) for k, v in parts.items()}
    return numbers, {k: np.array(v, dtype=object) for k, v in words.items()}


def _flat_cells(table: RawTable, start: int, stop: int) -> list[str]:
    """The cells of rows ``start`` to ``stop``, row after row, in one flat list (cell k of row r at
    ``(r - start) * width + k``): one split of the block's text, no object per row. A short or long row is refused."""
    width = len(table.header)
    separator = table.separator
    block = table.lines[start:stop]
    if not any(start <= r < stop for r in table.quoted) and \
            set(map(str.count, block, repeat(separator, len(block)))) == {width - 1}:
        return "\n".join(block).replace(separator, "\n").split("\n")
    flat = []
    for r in range(start, stop):
        row = table.cells(r)
        if len(row) != width:
            word = "short" if len(row) < width else "long"
            raise MachineDSLError(f"{table.name}:{table.row_lines[r]}: {word} row: {len(row)} cells, the header has "
                                  f"{width} ({', '.join(table.columns)})")
        flat += row
    return flat


def _numbers(cells: list[str], table: RawTable, start: int, k: int, empty: bool) -> np.ndarray:
    """One column of a block of rows (from row ``start``) as floats. The column is checked as one text (only the
    characters of ASCII decimal numbers) and converted by numpy, so a large file is read at C speed; a bad cell
    is then found and refused with its place (:func:`_cell_number` says why)."""
    column = table.columns[k]
    joined = "\n".join(cells)
    if " " in joined or "\t" in joined:
        cells = [c.strip() for c in cells]
        joined = "\n".join(cells)
    if table.decimal_comma:
        joined = joined.replace(",", ".")
    values = None
    if not _OTHER_CHARACTER.search(joined):
        found = joined.split("\n")
        try:
            values = np.array([p or "nan" for p in found] if empty else found, dtype=float)
        except ValueError:
            values = None
    if values is not None:
        big = np.flatnonzero(np.abs(np.nan_to_num(values, nan=0.0)) > HUGE)
        if not len(big):
            return values
        bad = [int(big[0])]
    else:
        bad = range(len(cells))
    for r in bad:
        if not (empty and cells[r] == ""):
            _cell_number(table.cell(start + r, k), table, column)
    raise AssertionError("a cell failed the column's check but passes alone")  # pragma: no cover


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


def read_table(path: str | Path, label_columns: tuple[str, ...] = (), empty: bool = False) -> Table:
    """Read a numeric CSV at ``path``; columns named in ``label_columns`` are text; ``empty``: an empty number cell is NaN
    (else refused). Every error is ``FILE:LINE[:COL]: ...``."""
    return table_of(read_raw(path), label_columns, empty)


def parse_table(text: str, name: str, label_columns: tuple[str, ...] = (), empty: bool = False) -> Table:
    """As :func:`read_table`, from CSV text (messages name ``name``)."""
    return table_of(split_table(decode(text, name), name), label_columns, empty)


def table_of(table: RawTable, label_columns: tuple[str, ...] = (), empty: bool = False) -> Table:
    """The numbers and texts of a split CSV (see :func:`read_table`)."""
    check_header(table)
    header = table.columns
    numbers, words = read_columns(table, {k: empty for k, c in enumerate(header) if c not in label_columns},
                                  tuple(k for k, c in enumerate(header) if c in label_columns))
    columns = {header[k]: v for k, v in numbers.items()}
    text = {header[k]: v for k, v in words.items()}
    comments = tuple(t for line, t in table.comments if line < table.header[0].line)
    return Table(columns, header, comments, text, np.array(table.row_lines, dtype=int), table.header[0].line)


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


def column_length(columns, name: str) -> int:
    """The common length of in-memory columns; different lengths are refused, naming ``name``."""
    lengths = {len(v) for v in columns.values()}
    if len(lengths) > 1:
        raise MachineDSLError(f"{name}: the columns have different lengths ({', '.join(map(str, sorted(lengths)))})")
    return lengths.pop() if lengths else 0


def label_cells(column) -> np.ndarray:
    """An in-memory label column as text cells ("" for None or NaN)."""
    return np.array(["" if v is None or v != v else str(v).strip() for v in column], dtype=object)


def column_numbers(column, n: int, name: str, key: str, empty: bool, hint: str = "") -> np.ndarray:
    """An in-memory column of ``n`` numbers, checked as a file's cells are (finite, at most :data:`HUGE`; NaN only
    where ``empty``); the message names ``name``, the 1-based row and the column ``key``, then ``hint``."""
    try:
        values = np.asarray(column, dtype=float).reshape(n)
    except (TypeError, ValueError):
        raise MachineDSLError(f"{name}: column {key}: not numbers") from None
    bad = np.flatnonzero(np.isinf(values) | (np.abs(np.nan_to_num(values)) > HUGE) | (np.isnan(values) & (not empty)))
    if len(bad):
        r = int(bad[0])
        what = "empty (NaN)" if np.isnan(values[r]) else f"{values[r]!r} is not a finite number of at most {HUGE:g}"
        raise MachineDSLError(f"{name}: row {r + 1}, column {key}: {what}{hint}")
    return values


def table_from_columns(columns, name: str, label_columns: tuple[str, ...] = (), empty: bool = False) -> Table:
    """A :class:`Table` from in-memory columns (``{name: sequence}``), checked as a file's cells are: numbers finite
    and at most :data:`HUGE` in magnitude, NaN only where ``empty`` allows it; a message names ``name``, the row
    (1-based, also ``file_lines``) and the column."""
    header = tuple(str(c) for c in columns)
    n = column_length(columns, name)
    numbers: dict[str, np.ndarray] = {}
    labels: dict[str, np.ndarray] = {}
    for key, column in zip(header, columns.values()):
        if key in label_columns:
            labels[key] = label_cells(column)
        else:
            numbers[key] = column_numbers(column, n, name, key, empty)
    return Table(numbers, header, (), labels, np.arange(1, n + 1), 0)
