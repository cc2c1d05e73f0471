"""Shared pieces of the identification tests: small models, truths with known values, simulated data."""

from __future__ import annotations

import numpy as np

from machinedsl.language import extend, parse_machine, with_values
from machinedsl.language.ast import ErrorsBlock
from machinedsl.language.edit import errors_block, term_statement
from machinedsl.measure import parse_measurements
from machinedsl.measure.simulate import PlanOptions, simulate_csv
from machinedsl.model import Machine
from machinedsl.terms.call import ModelCall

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


def statement(term: str, op: str, model: str | float, *args: float, **kwargs: float) -> ErrorsBlock:
    """``errors { TERM OP model(args, kwargs) }`` as data (a number: a constant term ``EC0A2 = 0.005``)."""
    call = model if isinstance(model, float) else ModelCall(model, tuple(map(float, args)),
                                                             tuple((k, float(v)) for k, v in kwargs.items()))
    return errors_block([term_statement(term, op, call)])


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


def truth_of(text: str, values: dict[str, float], added: tuple[ErrorsBlock, ...] = ()) -> Machine:
    """The machine of ``text`` with the statements ``added`` and known ``values`` (structural edits)."""
    return with_values(extend(machine_from(text, "truth.machine"), added), values)


def simulate(truth: Machine, model: Machine, plan: str, noise: float = 1.0, seed: int = 0, **options):
    """Simulated measurements of ``truth`` read as data for ``model``."""
    csv = simulate_csv(truth, plan, noise, seed, PlanOptions(**options))
    return parse_measurements(csv, model, f"{plan}.csv"), csv
