"""`machinedsl check` of machine files with many params: time and peak RSS, whole process (issue 17, item 5).

Run: python benchmarks/check_params.py [BASELINE_CHECKOUT]
With a second checkout (e.g. `git worktree add /tmp/old 56206d1`) the same files are checked with its code in the
same run, for the ratio. Each param refers to the one before it (p_i = p_{i-1} * 0.5 + 1.25).
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent
HEAD = """machine many "many params" {
    base bed
    linear X: table on bed along +x range -1 .. 1
    workpiece part on table
    tool tip on bed
"""


def machine_file(folder: Path, n: int) -> Path:
    lines = ["    param p0 = 0.5"] + [f"    param p{i} = p{i - 1} * 0.5 + 1.25" for i in range(1, n)]
    path = folder / f"p{n}.machine"
    path.write_text(HEAD + "\n".join(lines) + "\n}\n", encoding="utf-8")
    return path


def run(checkout: Path, path: Path, timeout: float) -> tuple[float, float, str]:
    """(seconds, peak RSS in MB of the child, outcome)."""
    env = dict(os.environ, PYTHONPATH=str(checkout))
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, "-m", "machinedsl", "check", str(path)], env=env, cwd=checkout,
                              capture_output=True, text=True, timeout=timeout)
        outcome = "ok" if done.returncode == 0 else f"exit {done.returncode}"
    except subprocess.TimeoutExpired:
        outcome = f"stopped after {timeout:.0f} s"
    dt = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return dt, max(peak, before) / 1024, outcome


def main() -> None:
    baseline = Path(sys.argv[1]) if len(sys.argv) > 1 else None
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for n in (1_000, 10_000, 50_000):
            path = machine_file(folder, n)
            size = path.stat().st_size / 1e6
            dt, rss, outcome = run(HERE, path, 120)
            line = f"{n:>6} params ({size:.2f} MB): {dt:6.2f} s, peak RSS {rss:5.0f} MB ({outcome})"
            if baseline is not None and n <= 10_000:
                bt, brss, bout = run(baseline, path, 120)
                line += f"; baseline {bt:6.2f} s ({bout}) = {bt / dt:.1f}x"
            print(line, flush=True)


if __name__ == "__main__":
    main()
