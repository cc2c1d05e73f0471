"""Diagnosis with sensors on held-out data: how the choices behave over seeds and test days (docs/thermal.md).

For each case (the vmc3 of tests/reference_thermal.py without and with a 40-minute lag between spindle and housing)
and each seed: diagnose the first day, refit with what it names, predict the second day (another temperature profile,
other noise). Printed per run: the named effects, the refit's rms over the noise, the second day's rms over the noise,
the estimated τ. A third case logs the same temperatures with no thermal error at all (nothing should be named). A fourth
("spurious bed") has the spindle's effect only, the bed's temperature a random walk that affects nothing and the
instrument drifting by another random walk: two independent random walks correlate by chance, and a held-out check
that interpolates between neighbouring rows lets the bed take the drift.
Then the same diagnoses with the held-out folds made by a fixed shuffle of the rows instead of by
blocks of time, to compare what each lets through.

    python benchmarks/thermal_diagnose.py [SEEDS] [BED_STEP DRIFT_STEP]   (the steps: only the random-walk case)
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from machinedsl import api  # noqa: E402
from machinedsl.identify import heldout  # noqa: E402
from tests import reference_thermal as rt  # noqa: E402

CASES = {"no lag": (rt.DAY_ONE, rt.DAY_TWO, None, 1.0), "lag 40 min": (rt.LAG_DAY_ONE, rt.LAG_DAY_TWO, 2400.0, 1.0),
         "no thermal": (rt.LAG_DAY_ONE, rt.LAG_DAY_TWO, 2400.0, 0.0)}


def run(folder: Path, seed: int, case: str) -> dict:
    one, two, tau, size = CASES[case]
    train, test = folder / f"{case}-{seed}-1.csv", folder / f"{case}-{seed}-2.csv"
    rt.write_day(train, one, tau, seed=100 + seed, z_gain=size * rt.Z_GAIN, x_ppm=size * rt.X_PPM)
    rt.write_day(test, two, tau, seed=200 + seed, z_gain=size * rt.Z_GAIN, x_ppm=size * rt.X_PPM)
    machine = folder / "vmc3t.machine"
    machine.write_text(rt.MACHINE_TEXT)
    start = time.perf_counter()
    d = api.diagnose(str(machine), str(train)).to_dict()
    took = time.perf_counter() - start
    missing = d["missing"]
    out = {"named": [m["term"] + " " + m["model"] for m in missing], "seconds": took, "verdict": d["verdict"]}
    if missing:
        out["refit"] = missing[-1]["rms_after"] / rt.NOISE
        grown = api.extend(str(machine), *[m["snippet"] for m in missing])
        fitted = api.fit(grown, str(train), test=str(test))
        out["day2"] = float(fitted.held_out.files[-1].rms) / rt.NOISE
    taus = [e["tau_s"] for f in d["sensors"] for e in f["explains"] if e["tau_s"] is not None]
    out["tau"] = taus[0] if taus else None
    return out


def walk(rng, step_std: float, mean: float):
    """A random walk sampled every minute over the test (``step_std`` per minute), read by linear interpolation."""
    grid = np.arange(0.0, rt.HOURS * 3600 + 600, 60.0)
    values = mean + np.cumsum(rng.normal(0.0, step_std, len(grid)))
    return lambda t: np.interp(np.asarray(t, dtype=float), grid, values)


#: the random walks' steps per minute: the bed's (K) and the instrument's drift (um); SPURIOUS_STEPS overrides them
SPURIOUS_STEPS = (0.04, 0.08)


def spurious(folder: Path, seed: int) -> dict:
    """The spindle's effect only (no lag); the bed's temperature a random walk with no effect on the machine; the
    instrument drifting in z by another random walk (no sensor sees it). Is the bed named for the drift?"""
    rng = np.random.default_rng(500 + seed)
    bed_step, drift_step = SPURIOUS_STEPS
    day = rt.Day(rt.DAY_ONE.spindle, walk(rng, bed_step, 20.5))
    drift = walk(rng, drift_step, 0.0)
    rows = rt.rows(day, None, seed=300 + seed, x_ppm=0.0)
    for row in rows:
        row["ez"] += float(drift(np.array(row["t"])))
    path = folder / f"spurious-{seed}.csv"
    rt.ref.write_csv(path, rt.COLUMNS, rows)
    machine = folder / "vmc3t.machine"
    machine.write_text(rt.MACHINE_TEXT)
    d = api.diagnose(str(machine), str(path)).to_dict()
    return {"named": [m["term"] + " " + m["model"] for m in d["missing"]],
            "bed": any(f["sensor"] == "T_bed" and f["explains"] for f in d["sensors"])}


def shuffled_rows(problem, k=heldout.K_FOLDS):
    by_row = np.random.default_rng(0).permutation(problem.meas.n_rows) % k
    return by_row[problem.obs.row]


def main() -> None:
    global SPURIOUS_STEPS
    seeds = range(int(sys.argv[1]) if len(sys.argv) > 1 else 4)
    if len(sys.argv) > 3:
        SPURIOUS_STEPS = (float(sys.argv[2]), float(sys.argv[3]))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for label, folds in (("folds by time blocks", heldout.folds), ("folds by shuffled rows", shuffled_rows)):
            heldout.folds = folds
            import machinedsl.identify.diagnose as diagnose_module

            diagnose_module.fold_ids = folds
            print(f"== {label}")
            wrong = 0
            for seed in range(2 * len(seeds)):
                r = spurious(folder, seed)
                wrong += r["bed"]
                print(f"spurious bed seed {seed}: {'T_bed NAMED' if r['bed'] else 'T_bed not named'}; named: "
                      f"{'; '.join(r['named'])}")
            print(f"spurious bed: T_bed named in {wrong} of {2 * len(seeds)}")
            if len(sys.argv) > 2:
                continue
            for case in CASES:
                for seed in seeds:
                    r = run(folder, seed, case)
                    tau = f"tau {r['tau']:.0f} s" if r["tau"] else ""
                    print(f"{case:11s} seed {seed}: refit {r.get('refit', float('nan')):.3f} sigma, day 2 "
                          f"{r.get('day2', float('nan')):.3f} sigma {tau} ({r['seconds']:.1f} s) named: "
                          f"{'; '.join(r['named']) or r['verdict']}")


if __name__ == "__main__":
    main()
