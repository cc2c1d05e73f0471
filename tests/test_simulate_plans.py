"""A measurement plan is one entry of the simulate registry: added there, it is simulated, listed and read."""

from __future__ import annotations

import numpy as np

from machinedsl.cli import main
from machinedsl.language import load_machine
from machinedsl.measure import parse_measurements
from machinedsl.measure.simulate import PLAN_REGISTRY, Plan, PlanRows
from tests.conftest import MACHINES


def _straightness_x(machine, opt, rng) -> PlanRows:
    """A straightness test: ey along X at four positions (the other axes at 0)."""
    n = 4
    inputs = {a: np.zeros(n) for a in machine.axis_names}
    inputs["X"] = np.linspace(-300.0, 300.0, n)
    mask = np.zeros((n, 6), dtype=bool)
    mask[:, 1] = True
    return PlanRows(inputs, mask, None, np.full(n, "straightness", dtype=object), np.full(n, "1", dtype=object), ())


def test_a_plan_added_to_the_registry_alone_is_simulated_listed_and_read(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(PLAN_REGISTRY, "straightness-x", Plan("straightness-x", "ey along X at four positions.",
                                                              _straightness_x))
    out = tmp_path / "s.csv"
    assert main(["simulate", str(MACHINES / "vmc3.machine"), "--plan", "straightness-x", "-o", str(out)]) == 0
    data = parse_measurements(out.read_bytes(), load_machine(MACHINES / "vmc3.machine"), str(out))
    assert data.n_rows == 4 and list(data.inputs["X"]) == [-300, -100, 100, 300]
    assert np.isfinite(data.values[:, 1]).all() and np.isnan(data.values[:, 0]).all()
    capsys.readouterr()
    try:
        main(["simulate", "--help"])
    except SystemExit:
        pass
    listing = capsys.readouterr().out
    assert "straightness-x" in listing and "ey along X at four positions." in listing
    assert all(name in listing for name in ("grid", "iso230-2", "diagonals", "circles", "random", "runs"))
