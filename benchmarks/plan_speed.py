"""Speed of ``machinedsl plan`` without data (issue 14 goal: trt_gear5 ≤ 10 s).

Times the whole planning in one process (catalogue, the design's information, the greedy choice) for vmc3 and
trt_gear5, and as the baseline in the same run the machine's own evaluation context (the first-order and exact
models every command derives before it does anything: plan needs both). Prints the load average beside the figures.
Run: python benchmarks/plan_speed.py

OpenBLAS busy-waits badly when its threads compete for few cores; unless OPENBLAS_NUM_THREADS is already set, this
script uses one thread.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time  # noqa: E402
from pathlib import Path  # noqa: E402

from machinedsl.identify.plan import plan  # noqa: E402
from machinedsl.kinematics.context import Context  # noqa: E402
from machinedsl.language import load_machine  # noqa: E402

MACHINES = Path(__file__).resolve().parent.parent / "machines"


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.2f}, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    for name in ("vmc3", "trt_gear5"):
        machine = load_machine(MACHINES / f"{name}.machine")
        t0 = time.perf_counter()
        context = Context(machine)
        context.first_order()
        _ = context.exact
        baseline = time.perf_counter() - t0
        t0 = time.perf_counter()
        result = plan(machine)
        seconds = time.perf_counter() - t0
        print(f"{name}: plan {seconds:.2f} s ({len(result.tests)} of {result.n_catalogue} tests, {result.rows} rows, "
              f"goals met: {result.goals_met}); baseline (evaluation context alone) {baseline:.2f} s, "
              f"ratio {seconds / baseline:.2f}; load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
