"""Structural edits give the Machine that pasting the printed text and parsing it again would give."""

from __future__ import annotations

import pytest

from machinedsl.identify.candidates import Candidate, library
from machinedsl.identify.fitted_file import text_with_values
from machinedsl.language import extend, parse_machine, with_values
from machinedsl.language.edit import errors_block, statement_text, term_statement
from machinedsl.terms import available_models
from machinedsl.terms.call import ModelCall
from tests.conftest import MACHINES, SHIPPED
from tests.identify_helpers import m3_text, random_values


def add_snippet(text: str, snippet: str) -> str:
    """Paste a diagnose snippet before the machine's closing brace, as a user would (only this test does)."""
    end = text.rstrip().rfind("}")
    return text[:end] + "    " + snippet + "\n" + text[end:]


def test_every_candidate_pasted_or_added_structurally_gives_the_same_machine():
    text = m3_text()
    model = parse_machine(text)
    cands = library(model, duration=3600.0, periods=(20.0, 13.7))
    # what diagnose estimates from data: each estimating model at a value of 4 significant digits, as it shows it
    cands += [Candidate("EXX", "X", "X", False, m.at(1834.0), m.estimated_kind, "estimated", False, 40)
              for m in available_models().values() if m.estimates]
    assert {c.kind for c in cands} >= {"motion error", "squareness", "backlash", "thermal", "drift", "cyclic",
                                       "higher order"}
    for c in cands:
        pasted = parse_machine(add_snippet(text, c.snippet))
        added = extend(model, [c.statement])
        assert added == pasted, c.label
        use = added.term(c.term).models[-1]
        # the data printed and read back are the data: nothing is lost by the printer
        assert (use.model, use.args, use.kwargs) == (c.call.name, c.call.args, c.call.kwargs), c.label
        assert use.location is None and pasted.term(c.term).models[-1].location is not None


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_machines_extended_like_pasted(name):
    text = (MACHINES / f"{name}.machine").read_text()
    model = parse_machine(text, f"{name}.machine")
    axis = model.axes[0].axis
    blocks = [errors_block([term_statement(f"EC0{axis}", "+=" if any(t.name == f"EC0{axis}" for t in model.terms)
                                           else "=", 0.25)]),
              errors_block([term_statement(f"EX{axis}" if model.axes[0].kind == "linear" else f"EC{axis}", "+=",
                                           ModelCall("backlash"))])]
    pasted = text
    for block in blocks:
        pasted = add_snippet(pasted, statement_text(block))
    assert extend(model, blocks) == parse_machine(pasted, f"{name}.machine")
    added = extend(model, blocks)
    assert added.source == model.source and added.path == model.path
    assert added != model


@pytest.mark.parametrize("name", SHIPPED + ["m3"])
def test_with_values_equals_the_written_values_parsed(name):
    text = m3_text() if name == "m3" else (MACHINES / f"{name}.machine").read_text()
    model = parse_machine(text, f"{name}.machine")
    values = random_values(model, seed=11)
    if values:
        values[next(iter(values))] = -0.0  # a signed zero writes as 0
    structural = with_values(model, values)
    written = parse_machine(text_with_values(model, values), f"{name}.machine")
    assert structural == written
    assert all(p.value is not None for p in structural.parameters)
    if values:
        assert structural != model


def test_with_values_refuses_a_non_finite_value():
    from machinedsl.errors import MachineDSLError

    model = parse_machine(m3_text())
    with pytest.raises(MachineDSLError, match="non-finite"):
        with_values(model, {p.symbol: float("nan") for p in model.parameters})


def test_an_invalid_added_statement_is_refused_like_a_pasted_one():
    from machinedsl.errors import MachineFileError

    model = parse_machine(m3_text())
    with pytest.raises(MachineFileError, match="unknown model 'nosuch'"):
        extend(model, [errors_block([term_statement("EXX", "+=", ModelCall("nosuch"))])])
