"""Names from the machine file that are keywords of the target language are refused with a message."""

from __future__ import annotations

import inspect
import re
import types

import pytest

from machinedsl import MachineDSLError, parse_machine
from machinedsl.targets import available_targets

TEXT = """machine m {{
    param {param} = 10
    base bed
    linear X: table on bed along -x range -100 .. 100
    workpiece part on table
    tool tip on bed at (0, 0, {param})
    errors {{ EXX = poly(1) [0.01] }}
}}"""


@pytest.mark.parametrize("target,param", [("c", "double"), ("c", "sinf"), ("python", "lambda"), ("python", "len")])
def test_reserved_names_are_refused_with_the_spelling_that_would_work(target, param):
    machine = parse_machine(TEXT.format(param=param), "m.machine")
    with pytest.raises(MachineDSLError) as info:
        available_targets()[target].render(machine, available_targets()[target].Options())
    message = str(info.value)
    assert f"'{param}'" in message and "rename it in the machine file" in message and "e.g. to" in message


def test_ordinary_names_pass():
    machine = parse_machine(TEXT.format(param="L"), "m.machine")
    files = {target: available_targets()[target].render(machine, available_targets()[target].Options())
             for target in ("c", "python")}
    assert set(files["c"]) == {"m_error.c", "m_error.h"} and set(files["python"]) == {"m_error.py"}
    # the param keeps its name: an argument with its default in Python, a named input slot in C
    module = types.ModuleType("m_error")
    exec(compile(files["python"]["m_error.py"], "m_error.py", "exec"), module.__dict__)
    assert inspect.signature(module.error).parameters["L"].default == 10.0
    error = module.error(X=50.0)  # EXX = 0.01 X: 0.5 um in x, whatever the sign convention
    assert abs(abs(float(error[0])) - 0.5) < 1e-12 and abs(error[1:]).max() == 0
    assert re.search(r"^\s*M_IN_L = 1\b", files["c"]["m_error.h"], re.M)  # the input slot named after the param
