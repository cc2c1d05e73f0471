"""No input — random text, random bytes, truncated files — ever produces a Python traceback."""

from __future__ import annotations

import re

from conftest import MACHINES, SHIPPED
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from machinedsl import MachineDSLError, MachineFileError, parse_machine
from machinedsl.cli import main

SOURCES = [(MACHINES / f"{name}.machine").read_text() for name in SHIPPED]
LOCATED = re.compile(r"^m\.machine:(\d+):(\d+): \S")


def parse_or_diagnose(text: str) -> None:
    try:
        parse_machine(text, "m.machine")
    except MachineFileError as err:
        assert err.diagnostics
        lines = text.splitlines() or [""]
        for d in err.diagnostics:
            match = LOCATED.match(d.headline())
            assert match, d.headline()
            assert 1 <= int(match.group(1)) <= max(len(lines), 1) + 1
    except MachineDSLError:
        pass


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(max_size=300))
def test_random_text(text):
    parse_or_diagnose(text)


@settings(max_examples=80, deadline=None)
@given(st.sampled_from(SOURCES), st.data())
def test_truncated_shipped_machines(source, data):
    cut = data.draw(st.integers(min_value=0, max_value=len(source)))
    parse_or_diagnose(source[:cut])


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(SOURCES), st.data())
def test_spliced_shipped_machines(source, data):
    a = data.draw(st.integers(min_value=0, max_value=len(source)))
    b = data.draw(st.integers(min_value=0, max_value=len(source)))
    junk = data.draw(st.text(alphabet="(){}[],;=+-*/.:#\n 0123456789eExyzEXCABL_", max_size=12))
    parse_or_diagnose(source[:min(a, b)] + junk + source[max(a, b):])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=400))
def test_random_bytes_through_the_cli(tmp_path, capsys, data):
    path = tmp_path / "m.machine"
    path.write_bytes(data)
    code = main(["check", str(path)])
    captured = capsys.readouterr()
    assert code in (0, 1, 2)
    assert "Traceback" not in captured.err and "internal error" not in captured.err
