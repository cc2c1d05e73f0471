"""Time and peak memory of ``machinedsl fit`` on a large CSV (issue 17 item 9: 2,000,000 rows ≤ 60 s, ≤ 2 GB).

Simulates N rows of vmc3 (``simulate --plan random``, 3 components each: 6,000,000 values for 2,000,000 rows; the
package's simulator, this measures speed only), then runs ``machinedsl fit MODEL DATA -o OUT`` as a child process
and reports its wall time, CPU time (user + sys) and peak RSS (the child's VmHWM through ``/usr/bin/time -f %M``,
not this process's). With ``--baseline DIR`` (a checkout of the code before, e.g.
``git archive main | tar -x -C /tmp/base``) the same command runs with ``PYTHONPATH=DIR`` too, alternately, on
``--baseline-rows`` rows (default 500,000: the dense baseline needs about 4 KB per row), and the printed outputs are
compared line by line.

OpenBLAS busy-waits badly when its threads compete for few cores (a fit of 2,000,000 rows took 93 s wall with two
threads and 50 s with one on the shared machine); unless OPENBLAS_NUM_THREADS is already set, the children get one
thread (set it yourself to compare).

Run: python benchmarks/fit_big.py [--rows N (0: none)] [--baseline DIR] [--baseline-rows M] [--repeat K]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MACHINE = ROOT / "machines" / "vmc3.machine"


def simulate(rows: int, path: Path) -> None:
    subprocess.run([sys.executable, "-m", "machinedsl", "simulate", str(MACHINE), "--plan", "random", "--points",
                    str(rows), "-o", str(path), "--force"], check=True, capture_output=True)


def fit(data: Path, out: Path, code: Path | None) -> tuple[float, float, float, list[str]]:
    """(wall s, cpu s, peak RSS MB, printed lines but the last) of one ``machinedsl fit`` child process."""
    env = dict(os.environ)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    if code is not None:
        env["PYTHONPATH"] = str(code)
    with tempfile.NamedTemporaryFile("r", suffix=".time") as timing:
        command = ["/usr/bin/time", "-o", timing.name, "-f", "%U %S %M", sys.executable, "-m", "machinedsl", "fit",
                   str(MACHINE), str(data), "-o", str(out), "--force"]
        start = time.perf_counter()
        done = subprocess.run(command, env=env, capture_output=True, text=True, cwd=data.parent)
        wall = time.perf_counter() - start
        if done.returncode:
            raise SystemExit(f"fit failed ({done.returncode}): {done.stderr[-2000:]}")
        user, system, peak_kb = timing.read().split()[-3:]
    return wall, float(user) + float(system), int(peak_kb) / 1024, done.stdout.splitlines()[:-1]


def report(label: str, rows: int, wall: float, cpu: float, peak: float) -> None:
    print(f"{label:>9} {rows:>9} rows: {wall:7.1f} s wall {cpu:7.1f} s cpu {peak:7.0f} MB peak", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rows", type=int, default=2_000_000)
    parser.add_argument("--baseline", type=Path)
    parser.add_argument("--baseline-rows", type=int, default=500_000)
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "1")
    print(f"load average {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores, OPENBLAS_NUM_THREADS={threads}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        data = tmp / f"big{args.rows}.csv"
        for _ in range(args.repeat if args.rows else 0):  # --rows 0: the comparison with the baseline only
            if not data.exists():
                simulate(args.rows, data)
            report("now", args.rows, *fit(data, tmp / "now.machine", None)[:3])
        if args.baseline is None:
            return
        small = tmp / f"big{args.baseline_rows}.csv"
        simulate(args.baseline_rows, small)
        for _ in range(args.repeat):
            *now, now_lines = fit(small, tmp / "now.machine", None)
            *base, base_lines = fit(small, tmp / "base.machine", args.baseline)
            report("now", args.baseline_rows, *now)
            report("baseline", args.baseline_rows, *base)
            print(f"ratio (baseline / now): wall {base[0] / now[0]:.2f}, cpu {base[1] / now[1]:.2f}, "
                  f"peak RSS {base[2] / now[2]:.2f}", flush=True)
            same = now_lines == base_lines
            print("printed output: " + ("the same" if same else "DIFFERENT"), flush=True)
            if not same:
                for a, b in zip(now_lines, base_lines):
                    if a != b:
                        print(f"  now:      {a}\n  baseline: {b}")
    print(f"load average {os.getloadavg()[0]:.2f}", flush=True)


if __name__ == "__main__":
    main()
