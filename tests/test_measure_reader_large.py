"""The measurement reader on large files: a bad cell deep in the file is found with its place, whatever block of
the file it lies in; the result does not depend on how the text is cut into blocks; ids cost one str each."""

from __future__ import annotations

import numpy as np
import pytest

from machinedsl.errors import MachineDSLError
from machinedsl.language import load_machine
from machinedsl.measure import parse_measurements, read_measurements
from machinedsl.measure import table as table_module
from tests.conftest import MACHINES

VMC3 = load_machine(MACHINES / "vmc3.machine")
HEADER = "X,Y,Z,run,line,ex,ey,ez,sigma"
ROWS = 200_000
BAD_ROW = 150_000  # 1-based data row; the file's line is BAD_ROW + 2 (a comment line, then the header)


def _cells(i: int) -> list[str]:
    """Data row i (0-based) of the large file, as cell texts."""
    return [f"{(i % 1000) * 0.5 - 250:.3f}", f"{(i % 777) * 0.25 - 90:.4f}", f"{-(i % 333) * 0.75:.2f}",
            str(i // 50_000 + 1), ("ab", "cd", "ef")[i % 3], f"{(i % 97) * 0.01:.2f}", f"{(i % 89) * -0.02:.2f}",
            f"{(i % 83) * 0.03:.2f}", "1.5"]


def _write(path, change: dict[int, str] | None = None, short: bool = False) -> str:
    """A 200,000-row file written as plain text; ``change`` sets cells of row BAD_ROW (by column index), ``short``
    drops that row's last cell. Returns the text of row BAD_ROW."""
    lines = ["# units: length mm, error um", HEADER]
    bad = ""
    for i in range(ROWS):
        cells = _cells(i)
        if i == BAD_ROW - 1:
            cells = [change.get(k, c) for k, c in enumerate(cells)] if change else cells
            cells = cells[:-1] if short else cells
            bad = ",".join(cells)
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return bad


def _column(row: str, k: int) -> int:
    """The 1-based character column where cell k of a comma-separated row starts."""
    return len(",".join(row.split(",")[:k])) + (1 if k == 0 else 2)


@pytest.mark.parametrize("k, cell, tail", [
    (7, "1_5", "column ez: not a number: '1_5' (no '_' inside a number: write 15, not 1_5)"),
    (0, "\u0663", "column X: not a number: '\u0663' (a number is written with the ASCII digits 0-9)"),
    (1, "\uff11\uff12", "column Y: not a number: '\uff11\uff12' (a number is written with the ASCII digits 0-9)"),
    (5, "nan", "column ex: 'nan' is not a finite number (NaN and inf are refused; leave a measured cell empty if it "
               "was not measured)"),
    (2, "1e999", "column Z: '1e999' is implausibly large (|value| > 1e+09)"),
    (0, "", "column X: empty cell — X must be given on every row"),
    (8, "0", "column sigma: the standard uncertainty must be > 0 (um), not 0"),
])
def test_a_bad_cell_deep_in_a_large_file_is_refused_at_its_place(tmp_path, k, cell, tail):
    path = tmp_path / "big.csv"
    row = _write(path, {k: cell})
    with pytest.raises(MachineDSLError) as err:
        read_measurements(path, VMC3)
    assert str(err.value) == f"{path}:{BAD_ROW + 2}:{_column(row, k)}: {tail}"


def test_a_short_row_deep_in_a_large_file_is_refused_with_its_line(tmp_path):
    path = tmp_path / "big.csv"
    _write(path, short=True)
    with pytest.raises(MachineDSLError) as err:
        read_measurements(path, VMC3)
    assert str(err.value) == f"{path}:{BAD_ROW + 2}: short row: 8 cells, the header has 9 ({HEADER.replace(',', ', ')})"


def test_a_byte_that_is_not_utf8_deep_in_a_large_file_is_named_by_line_and_column(tmp_path):
    path = tmp_path / "big.csv"
    row = _write(path, {4: "LINE"})
    data = path.read_bytes().replace(b"LINE", b"L\xffNE")
    path.write_bytes(data)
    with pytest.raises(MachineDSLError) as err:
        read_measurements(path, VMC3)
    column = len(row.encode()[: row.index("LINE") + 1]) + 1
    assert str(err.value) == f"{path}:{BAD_ROW + 2}:{column}: the measurement file is not UTF-8 text — save it as UTF-8"


def test_a_large_file_is_read_whole_with_its_lines_and_ids(tmp_path):
    path = tmp_path / "big.csv"
    _write(path)
    m = read_measurements(path, VMC3)
    i = np.arange(ROWS)
    assert m.n_rows == ROWS and list(m.file_lines[[0, -1]]) == [3, ROWS + 2]
    assert np.array_equal(m.inputs["X"], np.round((i % 1000) * 0.5 - 250, 3))
    assert np.array_equal(m.values[:, 2], np.round((i % 83) * 0.03, 2))
    assert np.isnan(m.values[:, 3:]).all() and np.array_equal(m.sigma, np.full(ROWS, 1.5))
    assert list(m.line[:4]) == ["ab", "cd", "ef", "ab"] and list(dict.fromkeys(m.run)) == ["1", "2", "3", "4"]
    # one str per distinct id, shared by its rows (8 bytes a row, not a str a row)
    assert len({id(v) for v in m.line}) == 3 and len({id(v) for v in m.run}) == 4
    # the fields the file leaves out cost no memory per row
    for absent in (m.points, m.quaternions, m.u, m.e, m.station):
        assert absent.strides == (0,) * absent.ndim and not absent.flags.writeable
    assert np.isnan(m.points).all() and m.stations == ("",)


MIXED = ("\ufeff# units: length mm\n"
         "X;Y;Z;station;line;ex;ey\n"
         "1,5;2;-3;s1;\"a;b\";0,25;\n"
         "\n"
         "   \n"
         "# registered: no\n"
         " 4 ; 5 ;-6; s1 ;\u00b5-line;;1e-1\n"
         "7;8;-9;\"s 2\";\u00b5-line;-0,5;2\n")


@pytest.mark.parametrize("ends", ["\n", "\r\n", "\r"])
@pytest.mark.parametrize("size", [1, 5, 17, 64, 1 << 20])
def test_the_result_does_not_depend_on_the_blocks_the_text_is_cut_into(monkeypatch, ends, size):
    monkeypatch.setattr(table_module, "BLOCK_SIZE", size)
    m = parse_measurements(MIXED.replace("\n", ends).encode("utf-8"), VMC3, "m.csv")
    assert list(m.file_lines) == [3, 7, 8]
    assert np.array_equal(m.inputs["X"], [1.5, 4, 7]) and np.array_equal(m.inputs["Z"], [-3, -6, -9])
    assert np.array_equal(m.values[:, :2], [[0.25, np.nan], [np.nan, 0.1], [-0.5, 2]], equal_nan=True)
    assert list(m.station) == ["s1", "s1", "s 2"] and list(m.line) == ["a;b", "\u00b5-line", "\u00b5-line"]
    assert m.stations == ("s1", "s 2")


@pytest.mark.parametrize("size", [1, 9, 1 << 20])
def test_a_bad_cell_is_located_whatever_the_blocks(monkeypatch, size):
    monkeypatch.setattr(table_module, "BLOCK_SIZE", size)
    text = MIXED.replace("-0,5;2", "-0,5;2_0")
    with pytest.raises(MachineDSLError) as err:
        parse_measurements(text.encode("utf-8"), VMC3, "m.csv")
    assert str(err.value) == ("m.csv:8:26: column ey: not a number: '2_0' (no '_' inside a number: write 15, "
                              "not 1_5)")


def test_a_cell_padded_with_a_no_break_space_is_read_as_a_padded_cell():
    m = parse_measurements("X,Y,Z,ex\n1,2,3,4\u00a0\n\u00a05,6,7,8\n".encode(), VMC3, "p.csv")
    assert np.array_equal(m.values[:, 0], [4, 8]) and np.array_equal(m.inputs["X"], [1, 5])
