"""The language server knows sensors (docs/thermal.md, docs/editor.md): the `sensor` keyword and its units in
completion, sensors after `of=` (inside and after the parentheses) and inside `basis`, hover, definition and rename
occurrences, the outline, and the unused sensor as a warning where `check` puts its note."""

from __future__ import annotations

from machinedsl.lsp.analysis import analyse
from machinedsl.lsp.complete import completions
from machinedsl.lsp.hover import hover
from machinedsl.lsp.index import SENSOR, at, same
from machinedsl.lsp.outline import outline

TEXT = """machine m {
    sensor T_spindle "spindle housing" unit degC range 15 .. 60
    sensor T_bed unit K
    base bed
    linear X: table on bed along +x range 0 .. 500
    linear Z: head on bed along +z range -300 .. 0
    tool tip on head
    workpiece part on table
    errors {
        EZZ += poly(1) of=T_spindle
        EXX += basis(X * (T_spindle - 20))
    }
}
"""


def column_of(line: str, word: str, nth: int = 0) -> int:
    """1-based column of the ``nth`` occurrence of ``word`` in ``line``."""
    start = -1
    for _ in range(nth + 1):
        start = line.index(word, start + 1)
    return start + 1


def labels(text: str, line: int, column: int, known) -> set[str]:
    return {item.label for item in completions(text, line, column, known)}


def test_keyword_units_and_sensor_names_are_completed():
    known = analyse(TEXT, "m.machine").syntax
    assert "sensor" in labels("machine m {\n    \n}\n", 2, 5, None)
    typed = TEXT.replace("sensor T_bed unit K", "sensor T_bed unit ")
    assert labels(typed, 3, len("    sensor T_bed unit ") + 1, known) >= {"degC", "K"}
    after = TEXT.replace("poly(1) of=T_spindle", "poly(1) of=")
    assert {"T_spindle", "T_bed", "X", "Z"} <= labels(after, 10, len("        EZZ += poly(1) of=") + 1, known)
    inside = TEXT.replace("poly(1) of=T_spindle", "poly(1, of=")
    assert {"T_spindle", "T_bed"} <= labels(inside, 10, len("        EZZ += poly(1, of=") + 1, known)
    basis = TEXT.replace("basis(X * (T_spindle - 20))", "basis(X * ")
    assert {"T_spindle", "T_bed", "X"} <= labels(basis, 11, len("        EXX += basis(X * ") + 1, known)


def test_hover_occurrences_and_outline_of_a_sensor():
    analysis = analyse(TEXT, "m.machine")
    assert not analysis.errors
    line10 = TEXT.splitlines()[9]
    shown = hover(analysis, 10, column_of(line10, "T_spindle"))
    assert shown is not None and "sensor T_spindle" in shown.text and "spindle housing" in shown.text
    assert "EZZ" in shown.text and "EXX" in shown.text and "range 15 .. 60 degC" in shown.text
    found = at(analysis.names, 10, column_of(line10, "T_spindle"))
    assert found is not None and found.kind == SENSOR
    hits = same(analysis.names, found)
    assert [(o.span.line, o.definition) for o in hits] == [(2, True), (10, False), (11, False)]
    symbols = outline(analysis.syntax, analysis.lines)
    inner = symbols[0].children
    assert any(s.name == "T_spindle" and s.kind == "sensor" for s in inner)


def test_an_unused_sensor_is_a_warning_at_its_name():
    analysis = analyse(TEXT, "m.machine")
    unused = [d for d in analysis.warnings if "T_bed" in d.message]
    assert len(unused) == 1
    assert (unused[0].location.line, unused[0].location.column) == (3, 12)
    assert "used by no term" in unused[0].message
