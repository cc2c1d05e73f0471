"""Speed and memory of reading a measurement CSV (machinedsl/measure/table.py + csvfile.py).

Each read runs in a fresh process, which prints its wall and CPU time (s), its peak RSS (VmHWM, MB: the imports,
the machine and the file included) and its RSS once the file is read (MB, what the Measurements keep alive).

The baseline in the same run is either the least any reader must do, Python's ``csv`` module splitting every row
and ``float()`` on every number cell (no validation, no messages), or, with ``--baseline DIR``, the reader of
another checkout (``git archive main | tar -x -C DIR``), run alternately with this one.

Run: python benchmarks/read_speed.py [--baseline DIR] [ROWS ...]
     (default 200000 and 1000000 rows of `simulate --plan random` on vmc3)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MACHINE = ROOT / "machines" / "vmc3.machine"

MEMORY = """def memory(key):
    # this process's VmHWM (peak RSS) or VmRSS in MB (ru_maxrss would carry the parent's across fork and exec)
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024
"""

READER = """
import gc, sys, time
MEMORY
from machinedsl.language import load_machine
from machinedsl.measure import read_measurements
machine = load_machine(sys.argv[1])
start, cpu = time.perf_counter(), time.process_time()
meas = read_measurements(sys.argv[2], machine)
wall, cpu = time.perf_counter() - start, time.process_time() - cpu
gc.collect()
print(wall, cpu, memory("VmHWM"), memory("VmRSS"), meas.n_rows)
"""

CSV_FLOAT = """
import csv, gc, sys, time
MEMORY
import numpy as np
from machinedsl.language import load_machine
machine = load_machine(sys.argv[1])
start, cpu = time.perf_counter(), time.process_time()
with open(sys.argv[2], encoding="utf-8") as f:
    rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
header, rows = rows[0], rows[1:]
numeric = [k for k, c in enumerate(header) if c not in ("line", "run")]
columns = {header[k]: np.array([float(r[k]) if r[k] else np.nan for r in rows]) for k in numeric}
wall, cpu = time.perf_counter() - start, time.process_time() - cpu
n = len(rows)
del rows
gc.collect()
print(wall, cpu, memory("VmHWM"), memory("VmRSS"), n)
"""


def _run(script: str, data: Path, tree: Path) -> tuple[float, float, float, float]:
    """(wall s, CPU s, peak MB, resident after reading MB) of ``script`` on ``data``, importing from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    command = [sys.executable, "-c", script.replace("MEMORY", MEMORY), str(MACHINE), str(data)]
    # run in the tree: ``-c`` puts the working folder first on sys.path, before PYTHONPATH
    out = subprocess.run(command, capture_output=True, text=True, check=True, env=env, cwd=tree).stdout.split()
    return float(out[0]), float(out[1]), float(out[2]), float(out[3])


def _say(what: str, figures: tuple[float, float, float, float]) -> str:
    wall, cpu, peak, resident = figures
    return f"{what} {wall:.2f} s wall, {cpu:.2f} s CPU, peak {peak:.0f} MB, resident after {resident:.0f} MB"


def main(sizes: list[int], baseline: Path | None) -> None:
    from machinedsl.language import load_machine
    from machinedsl.measure.simulate import PlanOptions, simulate_csv

    machine = load_machine(MACHINE)
    with tempfile.TemporaryDirectory() as tmp:
        for rows in sizes:
            data = Path(tmp) / f"random_{rows}.csv"
            data.write_text(simulate_csv(machine, "random", 1.0, 1, PlanOptions(points=rows)), encoding="utf-8")
            mb = data.stat().st_size / 1e6
            if baseline is None:
                now, base = _run(READER, data, ROOT), _run(CSV_FLOAT, data, ROOT)
                label = "csv+float baseline"
            else:  # alternately: baseline, this tree, baseline, this tree; the smaller CPU time of each
                runs = [(_run(READER, data, baseline), _run(READER, data, ROOT)) for _ in range(2)]
                base = min((b for b, _ in runs), key=lambda f: f[1])
                now = min((n for _, n in runs), key=lambda f: f[1])
                label = f"baseline {baseline}"
            print(f"{rows:>8} rows ({mb:.0f} MB): {_say('read_measurements', now)}; {_say(label, base)}; "
                  f"CPU ratio {now[1] / base[1]:.2f}, peak ratio {now[2] / base[2]:.2f}", flush=True)
        data.unlink()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rows", nargs="*", type=int, default=[200_000, 1_000_000])
    parser.add_argument("--baseline", type=Path, help="a checkout whose reader is the baseline (run alternately)")
    args = parser.parse_args()
    main(args.rows, args.baseline.resolve() if args.baseline else None)
