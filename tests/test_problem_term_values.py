"""Problem.term_values: the terms' values at the measured poses from the kept pose basis (a linear model: the
known parameters' part plus basis · x) are the compiled term values, and the exact prediction made from them is
the exact prediction; a nonlinear model has none (it evaluates them)."""

from __future__ import annotations

import numpy as np

from machinedsl.identify.problem import Problem
from machinedsl.language import parse_machine, with_values
from machinedsl.measure import parse_measurements
from tests.identify_helpers import m3_text


def _deviations(machine, rng, n: int = 40) -> str:
    lines = ["X,Y,Z,ex,ey,ez"]
    for _ in range(n):
        q = [rng.uniform(*machine.axis(a).range) for a in ("X", "Y", "Z")]
        lines.append(",".join(repr(float(v)) for v in q + list(rng.normal(0, 1, 3))))
    return "\n".join(lines) + "\n"


def test_term_values_from_the_basis_are_the_compiled_ones():
    rng = np.random.default_rng(5)
    base = parse_machine(m3_text(), "m3.machine")
    eyy = {p.symbol: float(rng.normal(0, 2)) for p in base.parameters if p.term == "EYY"}
    machine = with_values(base, eyy)  # EYY known (its values from the file), the rest free
    assert any(p.value is not None for p in machine.parameters)
    problem = Problem(machine, parse_measurements(_deviations(machine, rng), machine, "dev.csv"))
    x = rng.normal(0, 3, len(problem.free))
    compiled = problem.first_order.term_values(problem.inputs, problem.values(x))
    assert np.ptp(compiled[:, [t.name for t in machine.terms].index("EYY")]) > 0.1  # the known part counts
    got = problem.term_values(x)
    assert np.allclose(got, compiled, rtol=1e-12, atol=1e-12)
    assert np.allclose(problem.predict(x, exact=True, terms=got), problem.predict(x, exact=True),
                       rtol=1e-12, atol=1e-12)
    assert not np.allclose(problem.term_values(2 * x), compiled, rtol=1e-6, atol=1e-6)


def test_a_nonlinear_model_evaluates_its_term_values():
    machine = parse_machine(m3_text("EC0X = sines(1)"), "m3.machine")
    problem = Problem(machine, parse_measurements(_deviations(machine, np.random.default_rng(6)), machine, "d.csv"))
    assert problem.nonlinear.any() and problem.term_values(problem.initial()) is None
