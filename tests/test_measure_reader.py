"""The measurement reader: every bad input is a one-line error naming file, row and column (exit 2)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from machinedsl.errors import MachineDSLError
from machinedsl.language import load_machine
from machinedsl.measure import observations, parse_measurements
from tests.conftest import MACHINES

VMC3 = load_machine(MACHINES / "vmc3.machine")
GOOD = ("# units: length mm, angle deg, error um, tilt urad\nX,Y,Z,dir_X,t,line,L,ex,ey\n"
        "10,20,-5,1,0,a,100,1.5,\n-10,20,-5,-1,2,a,120,2.5,0.25\n")


def test_good_file_is_read_with_units_and_empty_cells():
    m = parse_measurements(GOOD.encode(), VMC3, "d.csv")
    assert m.n_rows == 2 and m.n_values == 3
    assert np.isnan(m.values[0, 1]) and m.values[1, 1] == 0.25
    assert list(m.inputs["dir_X"]) == [1, -1] and list(m.inputs["L"]) == [100, 120]
    assert list(m.file_lines) == [3, 4] and not m.registered


def test_units_line_converts_positions_and_deviations():
    text = "# units: length m, error mm\n# registered: yes\nX,Y,Z,ex\n0.1,0,-0.2,0.002\n"
    m = parse_measurements(text.encode(), VMC3, "d.csv")
    assert m.inputs["X"][0] == pytest.approx(100.0) and m.inputs["Z"][0] == pytest.approx(-200.0)
    assert m.values[0, 0] == pytest.approx(2.0)
    assert m.registered and observations(m).groups == ()


def test_bom_and_crlf_are_accepted():
    text = "\ufeff" + GOOD.replace("\n", "\r\n")
    m = parse_measurements(text.encode("utf-8"), VMC3, "d.csv")
    assert m.n_rows == 2


def test_out_of_range_is_a_warning_naming_rows_not_a_drop():
    text = "X,Y,Z,ex\n0,0,-1,1\n500,0,-1,1\n600,0,-1,1\n0,0,-1,1\n"
    m = parse_measurements(text.encode(), VMC3, "d.csv")
    assert m.n_rows == 4
    assert len(m.warnings) == 1 and "rows 2-3" in m.warnings[0] and "X" in m.warnings[0]


@pytest.mark.parametrize("data, must", [
    (b"", ["empty"]),
    (b"X,Y,Z,ex\n", ["no data rows"]),
    (b"X,Y,Z,ex,ex\n1,2,3,4,5\n", ["duplicate", "column 5", "ex"]),
    (b"X,Y,Z,ex,foo\n1,2,3,4,5\n", ["unknown column", "foo"]),
    (b"X,Y,ex\n1,2,3\n", ["'Z' is missing"]),
    (b"X,Y,Z\n1,2,3\n", ["no measured component"]),
    (b"X,Y,Z,ex\n1,2,3,4\n1,2\n", ["row 2", "line 3", "short row"]),
    (b"X,Y,Z,ex\n1,2,3,4,5\n", ["row 1", "long row"]),
    (b"X,Y,Z,ex\n1,2,3,abc\n", ["row 1", "column ex", "not a number"]),
    (b"X,Y,Z,ex\n1,nan,3,4\n", ["row 1", "column Y", "finite"]),
    (b"X,Y,Z,ex\n1,2,3,inf\n", ["row 1", "column ex", "finite"]),
    (b"X,Y,Z,ex\n1,2,3,1e300\n", ["column ex", "large"]),
    (b"X,Y,Z,ex\n1,,3,4\n", ["column Y", "empty"]),
    (b"X,Y,Z,ex,ey\n1,2,3,,\n", ["row 1", "nothing measured"]),
    (b"X,Y,Z,dir_X,ex\n1,2,3,0,1\n", ["dir_X", "+1 or -1"]),
    (b"X,Y,Z,ux,uy,uz,e\n1,2,3,0,0,0,1\n", ["zero"]),
    (b"X,Y,Z,ux,uy,e\n1,2,3,0,0,1\n", ["uz"]),
    (b"X,Y,Z,ex\n1,2,3,\xff\n", ["line 2", "not UTF-8"]),
    (b"# units: length furlong\nX,Y,Z,ex\n1,2,3,4\n", ["line 1", "units"]),
])
def test_bad_input_names_file_row_and_column(data, must):
    with pytest.raises(MachineDSLError) as info:
        parse_measurements(data, VMC3, "bad.csv")
    message = str(info.value)
    assert message.startswith("bad.csv") and "\n" not in message
    for word in must:
        assert word in message


def test_cli_bad_csv_is_one_line_and_exit_2(tmp_path):
    data = tmp_path / "bad.csv"
    data.write_bytes(b"X,Y,Z,ex\n1,2,3,oops\n")
    proc = subprocess.run([sys.executable, "-m", "machinedsl", "fit", str(MACHINES / "vmc3.machine"), str(data)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "row 1" in proc.stderr and "column ex" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


_CELLS = st.one_of(st.sampled_from(["", "nan", "inf", "-inf", "1e999", "1e308", "x", "1,5", "\"", "+1", "-1", "0"]),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=4))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(header=st.lists(st.sampled_from(["X", "Y", "Z", "ex", "ey", "ez", "e", "ux", "uy", "uz", "dir_X", "t", "line",
                                        "run", "L", "bogus", ""]), min_size=0, max_size=9),
       rows=st.lists(st.lists(_CELLS, max_size=10), max_size=5),
       prefix=st.sampled_from([b"", b"\xef\xbb\xbf", b"# units: length m\n", b"\xff", b"# registered: yes\n"]),
       crlf=st.booleans())
def test_fuzzed_csv_is_read_or_refused_with_one_line(header, rows, prefix, crlf):
    text = "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n"
    if crlf:
        text = text.replace("\n", "\r\n")
    data = prefix + text.encode("utf-8", "surrogatepass") if "\ud800" not in text else prefix
    try:
        m = parse_measurements(data, VMC3, "fuzz.csv")
    except MachineDSLError as err:
        assert str(err).startswith("fuzz.csv") and "\n" not in str(err)
        return
    assert np.all(np.isfinite(np.concatenate([v for v in m.inputs.values()])))
    assert m.n_values >= m.n_rows
