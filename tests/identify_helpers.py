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
from tests import reference as ref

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


# --- m3 on the independent reference (tests/reference.py): data for fitting and diagnosis ------------------------

M3_RANGES = {"Y": (-250.0, 250.0), "X": (-400.0, 400.0), "Z": (-350.0, 0.0)}
M3_REFERENCE = ref.vmc3(120.0)  # m3 is vmc3's geometry with L = 120


def _legendre_sum(values: dict[str, float], term: str, n: int, axis: str):
    shapes = [(values.get(f"{term}_a{k}", 0.0), ref.legendre_shape(k, *M3_RANGES[axis])) for k in range(1, n + 1)]
    return lambda q: sum(a * shape(q) for a, shape in shapes)


def m3_errors(values: dict[str, float], extra_x=None) -> ref.Errors:
    """m3's error terms written out by hand for the reference, with the values by symbol (µm, µrad, µrad/mm);
    ``extra_x(q, direction, t)`` adds a hidden positioning error of X (µm)."""
    exx, eyx = _legendre_sum(values, "EXX", 3, "X"), _legendre_sum(values, "EYX", 2, "X")
    eyy, ezy = _legendre_sum(values, "EYY", 3, "Y"), _legendre_sum(values, "EZY", 2, "Y")
    ezz = _legendre_sum(values, "EZZ", 3, "Z")
    eax = values.get("EAX_c1", 0.0)
    extra = extra_x or (lambda q, d, t: 0.0)
    return ref.Errors(
        location={"Z": ref.Small(ea=values.get("EA0Z_v", 0.0), eb=values.get("EB0Z_v", 0.0)),
                  "X": ref.Small(ec=values.get("EC0X_v", 0.0))},
        motion={"X": lambda q, d, t: ref.Small(ex=exx(q) + extra(q, d, t), ey=eyx(q), ea=eax * q),
                "Y": lambda q, d, t: ref.Small(ey=eyy(q), ez=ezy(q)),
                "Z": lambda q, d, t: ref.Small(ez=ezz(q))})


def m3_rows(plan: str, rng_seed: int = 0, **options) -> list[dict]:
    """Positions (and directions, times) of a plan on m3: ``grid`` (points per axis), ``lines`` (ISO 230-2 along
    ``axes``, points, runs), ``runs`` (a 3-point grid measured ``runs`` times over ``duration`` s), ``random``."""
    rng = np.random.default_rng(rng_seed)
    if plan == "grid":
        return ref.grid_rows(M3_RANGES, options.get("points", 5))
    if plan == "lines":
        rows: list[dict] = []
        for axis in options.get("axes", ("Y", "X", "Z")):
            rows += ref.line_rows(M3_RANGES, axis, {"X": "ex", "Y": "ey", "Z": "ez"}[axis], options.get("points", 11),
                                  options.get("runs", 5), rng, rows[-1]["t"] + 2.0 if rows else 0.0)
        return rows
    if plan == "runs":
        one = ref.grid_rows(M3_RANGES, 3, line="runs")
        runs = options.get("runs", 5)
        times = np.linspace(0.0, options.get("duration", 3600.0), len(one) * runs)
        return [dict(r, t=float(t)) for r, t in zip(one * runs, times)]
    if plan == "random":
        n = options.get("points", 200)
        return [{a: float(rng.uniform(lo, hi)) for a, (lo, hi) in M3_RANGES.items()} | {"line": "random",
                "measure": ("ex", "ey", "ez")} for _ in range(n)]
    raise ValueError(plan)


FIELDS = dict(zip("XYZABC", ("ex", "ey", "ez", "ea", "eb", "ec")))


def _shape(use, name: str, lo: float, hi: float):
    """The value at q of one basis function of the shipped models (DESIGN.md's term models, written out here)."""
    k = int(name[1:]) if name[1:].isdigit() else 0
    if use.model == "const":
        return lambda q: 1.0
    if use.model == "poly":
        return lambda q: q ** k
    if use.model == "legendre":
        return ref.legendre_shape(k, lo, hi)
    if use.model == "fourier":
        w = 2 * np.pi * k / dict(use.kwargs)["period"]
        return (lambda q: np.sin(w * q)) if name[0] == "s" else (lambda q: np.cos(w * q) - 1.0)
    raise AssertionError(f"no reference shape for {use.model}")


def reference_errors(machine: Machine, reference: ref.Machine, values: dict[str, float], length_um: float = 1.0,
                     tilt_urad: float = 1.0) -> ref.Errors:
    """The error terms of ``machine`` (the truth: which terms, which models, read from its file) with ``values``
    by symbol (else the file's known values) as plain functions for tests/reference.py. ``length_um`` and
    ``tilt_urad``: µm per unit of the file's errors and µrad per unit of its tilts (kr5: 1000 and π/180·1e6)."""
    scale = {f: length_um if f in ("ex", "ey", "ez") else tilt_urad for f in FIELDS.values()}
    location: dict[str, dict[str, float]] = {}
    motion: dict[str, list] = {}
    for term in machine.terms:
        params = [p for p in machine.parameters if p.term == term.name]
        field = FIELDS[term.component]
        if term.is_location:
            location.setdefault(term.axis, {})[field] = scale[field] * sum(values.get(p.symbol, p.value)
                                                                          for p in params)
            continue
        parts = []
        for p in params:
            use = term.models[p.model_index]
            parts.append((scale[field] * values.get(p.symbol, p.value),
                          _shape(use, p.name, *reference.ranges[use.variable])))
        motion.setdefault(term.axis, []).append((field, parts))

    def moving(terms):
        return lambda q, d, t: ref.Small(**{f: sum(v * shape(q) for v, shape in parts) for f, parts in terms})

    return ref.Errors(location={a: ref.Small(**f) for a, f in location.items()},
                      motion={a: moving(t) for a, t in motion.items()})


def random_rows(reference: ref.Machine, points: int, seed: int) -> list[dict]:
    """``points`` poses of every axis uniformly over its range, measuring ex, ey, ez (a tracker's random plan)."""
    rng = np.random.default_rng(seed)
    return [{a: float(rng.uniform(*reference.ranges[a])) for a in reference.axes} | {"line": "random",
            "measure": ("ex", "ey", "ez")} for _ in range(points)]


def reference_measurements(truth: Machine, reference: ref.Machine, model: Machine, rows: list[dict],
                           noise: float = 1.0, seed: int = 0, **units: float):
    """Measurements of ``rows`` on ``reference`` with the errors of ``truth`` (``reference_errors``), read as data
    for ``model``: the CSV text of a tracker (``measure`` in the rows) or of readings along ``u``."""
    errors = reference_errors(truth, reference, {}, **units)
    write = ref.reading_csv if "u" in rows[0] else ref.measurement_csv
    csv = write(reference, rows, errors, noise, seed)
    return parse_measurements(csv, model, "reference.csv"), csv


def m3_measurements(model: Machine, values: dict[str, float], plan: str, noise: float = 1.0, seed: int = 0,
                    extra_x=None, **options):
    """Reference measurements of m3 with ``values`` (and a hidden X positioning error) read as data for ``model``."""
    csv = ref.measurement_csv(M3_REFERENCE, m3_rows(plan, seed, **options), m3_errors(values, extra_x), noise, seed)
    return parse_measurements(csv, model, f"{plan}.csv"), csv
