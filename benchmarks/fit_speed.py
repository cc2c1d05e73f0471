"""Speed of fit and diagnose: 1e5 measured values, 200 parameters; diagnose with 500 candidates.

Goals (issue 4): fit < 2 s, diagnose < 5 s. Prints measured seconds (setup — parsing, deriving,
simulating — is reported apart). Run: python benchmarks/fit_speed.py

OpenBLAS busy-waits badly when its threads compete for few cores; unless OPENBLAS_NUM_THREADS is
already set, this script uses one thread (set it yourself to compare).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cProfile  # noqa: E402
import pstats  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from machinedsl.identify.candidates import library  # noqa: E402
from machinedsl.identify.diagnose import diagnose  # noqa: E402
from machinedsl.identify.fit import fit  # noqa: E402
from machinedsl.kinematics.evaluate import FirstOrderModel  # noqa: E402
from machinedsl.language import extend, parse_machine, with_values  # noqa: E402
from machinedsl.language.edit import errors_block, term_statement  # noqa: E402
from machinedsl.measure import parse_measurements  # noqa: E402
from machinedsl.measure.simulate import PlanOptions, simulate_csv  # noqa: E402
from machinedsl.terms.call import ModelCall  # noqa: E402

MODEL = """machine bench "200 parameters" {
    base bed
    linear Y: saddle on bed    along -y  range -250 .. 250
    linear X: table  on saddle along -x  range -400 .. 400
    linear Z: head   on bed    along +z  at (0, 0, 450) range -350 .. 0
    workpiece part on table at (0, 0, 80)
    tool tip on head at (0, 0, -120)
    errors X { EXX = legendre(30); EYX = legendre(20); EZX = legendre(20); EAX = poly(6); EBX = poly(6); ECX = poly(6) }
    errors Y { EYY = legendre(30); EXY = legendre(20); EZY = legendre(20); EAY = poly(6); EBY = poly(6); ECY = poly(6) }
    errors Z { EZZ = legendre(24) }
}
"""


def _power(unit: str) -> int:
    if "/" not in unit:
        return 0
    tail = unit.split("/")[1]
    return int(tail.split("^")[1]) if "^" in tail else 1


def _simulate(model, values: dict, rows: int, extra: tuple = ()) -> object:
    """Measurements of ``model`` with ``values`` (and the statements ``extra``, with theirs), 1 µm noise."""
    truth = with_values(extend(model, extra), values)
    csv = simulate_csv(truth, "random", 1.0, 1, PlanOptions(points=rows))
    return parse_measurements(csv, model, "bench.csv")


def main() -> None:
    t0 = time.perf_counter()
    model = parse_machine(MODEL, "bench.machine")
    n_free = sum(p.value is None for p in model.parameters)
    rng = np.random.default_rng(0)
    # shapes of a few µm (µrad): a poly coefficient of q^k scaled by the stroke (400 mm) to the k
    values = {p.symbol: float(rng.normal(0, 0.5)) / 400.0 ** _power(p.unit) for p in model.parameters}
    rows = 33334
    meas = _simulate(model, values, rows)
    # the same machine with two effects the model lacks: lead-screw cycles of 20 mm on X and 32 mm on Y
    cycles = tuple(errors_block([term_statement(term, "+=", ModelCall("fourier", (1.0,), (("period", period),)),
                                                values=v)])
                   for term, period, v in (("EXX", 20.0, (1.5, 0.5)), ("EYY", 32.0, (1.0, -0.8))))
    hidden = _simulate(model, values, rows, cycles)
    first_order = FirstOrderModel(model)
    first_order.design_matrix({a: np.zeros(2) for a in model.axis_names})  # compile
    first_order.error({a: np.zeros(2) for a in model.axis_names})
    setup = time.perf_counter() - t0
    print(f"setup (parse, derive, compile, simulate 2 x {rows} poses, read CSV): {setup:.2f} s")
    print(f"problem: {meas.n_values} measured values, {n_free} parameters, "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    prof = cProfile.Profile()
    if os.environ.get("PROFILE"):
        prof.enable()
    t = time.perf_counter()
    result = fit(model, meas, exact=False, first_order=first_order)
    t_fit = time.perf_counter() - t
    prof.disable()
    print(f"fit (linear, first order):      {t_fit:.2f} s   (goal < 2 s)  rms {result.rms_after:.3f} um, "
          f"rank {result.identifiability['rank']}/{n_free}")
    if os.environ.get("PROFILE"):
        stats = pstats.Stats(prof).sort_stats(os.environ.get("SORT", "cumtime"))
        stats.print_stats(25)
        if os.environ.get("CALLERS"):
            stats.print_callers(os.environ["CALLERS"])
    if os.environ.get("STOP"):
        return
    t = time.perf_counter()
    exact = fit(model, meas, exact=True, first_order=first_order)
    print(f"fit (with exact refinement):    {time.perf_counter() - t:.2f} s   rms {exact.rms_after:.3f} um")

    periods = tuple(np.geomspace(2.0, 300.0, 160))
    cands = library(model, 0.0, periods=periods)[:500]
    t = time.perf_counter()
    d = diagnose(model, meas, result=result, candidates=cands)
    t_diag = time.perf_counter() - t
    estimated = sum("estimated" in s.candidate.cause for s in d.candidates)
    print(f"diagnose ({len(cands)} candidates):     {t_diag:.2f} s   (goal < 5 s)  verdict: {d.verdict}, "
          f"{len(d.aliased)} aliased, {estimated} estimated from the data (period, per linear axis)")
    result = fit(model, hidden, exact=False, first_order=first_order)
    t = time.perf_counter()
    d = diagnose(model, hidden, result=result, candidates=cands)
    t_diag = time.perf_counter() - t
    found = ", ".join(s.candidate.label for s in d.missing)
    print(f"diagnose, two hidden effects:   {t_diag:.2f} s   found {found}; rms {d.rms:.3f} -> "
          f"{d.missing[-1].rms_after if d.missing else d.rms:.3f} um")


if __name__ == "__main__":
    main()
