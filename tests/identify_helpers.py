"""Shared pieces of the identification tests: small models, truths with known values, simulated data."""

from __future__ import annotations

import numpy as np

from machinedsl.identify.fitted_file import with_values
from machinedsl.language import parse_machine
from machinedsl.measure import parse_measurements
from machinedsl.measure.simulate import PlanOptions, simulate_csv
from machinedsl.model import Machine

#: a three-axis machine (vmc3's geometry) whose terms the tracker grid can all separate
M3 = """# small three-axis model for identification tests
machine m3 "test" {
    units length mm, angle deg, error um, tilt urad
    param L = 120
    base bed
    linear Y: saddle on bed    along -y  range -250 .. 250
    linear X: table  on saddle along -x  range -400 .. 400
    linear Z: head   on bed    along +z  at (0, 0, 450) range -350 .. 0
    workpiece part on table at (0, 0, 80)
    tool tip on head at (0, 0, -L)

    errors X {
        EXX = legendre(3)     # positioning
        EYX = legendre(2)
        EAX = poly(1)
    }
    errors Y {
        EYY = legendre(3)
        EZY = legendre(2)
    }
    errors Z {
        EZZ = legendre(3)
    }
    errors {
        EB0Z = const
        EA0Z = const
%EXTRA%
    }
}
"""


def m3_text(extra: str = "") -> str:
    return M3.replace("%EXTRA%", extra)


def machine_from(text: str, name: str = "model.machine") -> Machine:
    return parse_machine(text, name)


def add_snippet(text: str, snippet: str) -> str:
    """Paste a diagnose snippet before the machine's closing brace, as a user would."""
    end = text.rstrip().rfind("}")
    return text[:end] + "    " + snippet + "\n" + text[end:]


def random_values(machine: Machine, seed: int = 1, size: float = 3.0) -> dict[str, float]:
    """Plausible values for every free parameter: µm-sized shapes, µrad-sized angles."""
    rng = np.random.default_rng(seed)
    out = {}
    for p in machine.parameters:
        if p.value is None:
            per = p.unit.split("/")
            scale = size if len(per) == 1 else size / 400.0 ** int(per[1][-1] if per[1][-1].isdigit() else 1)
            if p.unit.startswith("urad") and len(per) == 1:
                scale = 3 * size
            out[p.symbol] = float(rng.normal(0.0, scale))
    return out


def truth_of(text: str, values: dict[str, float]) -> Machine:
    model = machine_from(text, "truth.machine")
    return machine_from(with_values(model, values), "truth.machine")


def simulate(truth: Machine, model: Machine, plan: str, noise: float = 1.0, seed: int = 0, **options):
    """Simulated measurements of ``truth`` read as data for ``model``."""
    csv = simulate_csv(truth, plan, noise, seed, PlanOptions(**options))
    return parse_measurements(csv, model, f"{plan}.csv"), csv
