"""Where users wait, against a baseline in the same run: the python target's points/s on ca_head5 and
``gen --runtime-params`` of trt_gear5.

    python benchmarks/python_target.py [--baseline DIR] [--gen-only]

``--baseline DIR``: a checkout of an older commit (e.g. ``git archive 56206d1 | tar -x -C DIR``); each
measurement runs in a fresh process with PYTHONPATH set to this repository, then to DIR, alternately, and the
median of ``--repeat`` runs is printed with the ratio (gen: wall time of the whole process, start-up included, and
its CPU time, which a busy machine inflates less). ``--gen-only`` skips the points/s measurement. Goals (issue 15):
≥ 1e6 points/s, gen ≤ 2 s.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# error() of the generated ca_head5 module (fitted-looking values, as gen_c_speed.py) on 1e6 random points
POINTS = """
import sys, time, types
import numpy as np
sys.path.insert(0, "tests")
from test_gen_common import machine, random_inputs, render, scaled_values
m = machine("ca_head5")
text = render(m, "python", values=scaled_values(m, np.random.default_rng(1)))["ca_head5_error.py"]
module = types.ModuleType("ca_head5_error")
exec(compile(text, "ca_head5_error.py", "exec"), module.__dict__)
inputs = random_inputs(m, np.random.default_rng(2), 1_000_000)
module.error(**{k: v[:1000] for k, v in inputs.items()})
times = []
for _ in range(3):
    start = time.perf_counter()
    module.error(**inputs)
    times.append(time.perf_counter() - start)
print(1e6 / min(times))
"""


def measure_points(repo: Path) -> float:
    """points/s of the generated python error() (best of three calls in one process)."""
    out = subprocess.run([sys.executable, "-c", POINTS], check=True, capture_output=True, text=True, cwd=repo,
                         env=dict(os.environ, PYTHONPATH=str(repo)))
    return float(out.stdout.strip().splitlines()[-1])


def measure_gen(repo: Path, folder: Path) -> tuple[float, float]:
    """Wall and CPU seconds of ``machinedsl gen machines/trt_gear5.machine --target python --runtime-params``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "machinedsl", "gen", str(repo / "machines" / "trt_gear5.machine"), "-t",
                    "python", "--runtime-params", "-o", str(folder), "--force"], check=True, capture_output=True,
                   env=dict(os.environ, PYTHONPATH=str(repo)), cwd=repo)  # -m puts the working folder first on the path
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", type=Path, help="checkout of an older commit to compare with")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--gen-only", action="store_true", help="measure only gen --runtime-params")
    args = parser.parse_args()
    repos = {"this": ROOT} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, load {os.getloadavg()[0]:.1f}")
    points: dict[str, list[float]] = {k: [] for k in repos}
    gen: dict[str, list[float]] = {k: [] for k in repos}
    cpu: dict[str, list[float]] = {k: [] for k in repos}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeat):
            for name, repo in repos.items():  # alternately, so that a change of load hits both
                if not args.gen_only:
                    points[name].append(measure_points(repo))
                wall, used = measure_gen(repo, Path(tmp) / name)
                gen[name].append(wall)
                cpu[name].append(used)
    for name in repos:
        rate = f"{statistics.median(points[name]):.3g} points/s" if points[name] else "not measured"
        print(f"{name:9s} python error() ca_head5: {rate}; gen trt_gear5 --runtime-params: "
              f"{statistics.median(gen[name]):.2f} s wall, {statistics.median(cpu[name]):.2f} s CPU")
    if args.baseline:
        ratio = (f"points/s {statistics.median(points['this']) / statistics.median(points['baseline']):.2f}x, "
                 if points["this"] else "")
        print(f"ratio this/baseline: {ratio}gen time {statistics.median(gen['this']) / statistics.median(gen['baseline']):.2f} "
              f"wall, {statistics.median(cpu['this']) / statistics.median(cpu['baseline']):.2f} CPU")
    print(f"load average after the run: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
