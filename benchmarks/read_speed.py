"""Speed and peak memory of reading a measurement CSV (machinedsl/measure/table.py + csvfile.py).

The baseline in the same run is the least any reader must do: Python's ``csv`` module splitting every row and
``float()`` on every number cell (no validation, no messages). Each measurement runs in a fresh process, so the
peak RSS is that of one read (the imports, the machine and the file's text included).

Run: python benchmarks/read_speed.py [ROWS ...]   (default 200000 and 1000000 rows of `simulate --plan random`)
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

MACHINE = Path(__file__).resolve().parent.parent / "machines" / "vmc3.machine"

PEAK = """def peak():
    # VmHWM: this process's peak RSS in MB (ru_maxrss would carry the parent's across fork and exec)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
"""

READER = """
import sys, time
PEAK
from machinedsl.language import load_machine
from machinedsl.measure import read_measurements
machine = load_machine(sys.argv[1])
start = time.perf_counter()
meas = read_measurements(sys.argv[2], machine)
print(time.perf_counter() - start, peak(), meas.n_rows)
"""

BASELINE = """
import csv, sys, time
PEAK
import numpy as np
from machinedsl.language import load_machine
machine = load_machine(sys.argv[1])
start = time.perf_counter()
with open(sys.argv[2], encoding="utf-8") as f:
    rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
header, rows = rows[0], rows[1:]
numeric = [k for k, c in enumerate(header) if c not in ("line", "run")]
columns = {header[k]: np.array([float(r[k]) if r[k] else np.nan for r in rows]) for k in numeric}
print(time.perf_counter() - start, peak(), len(rows))
"""


def _run(script: str, data: Path) -> tuple[float, float]:
    command = [sys.executable, "-c", script.replace("PEAK", PEAK), str(MACHINE), str(data)]
    out = subprocess.run(command, capture_output=True, text=True, check=True).stdout.split()
    return float(out[0]), float(out[1])


def main(sizes: list[int]) -> None:
    from machinedsl.language import load_machine
    from machinedsl.measure.simulate import PlanOptions, simulate_csv

    machine = load_machine(MACHINE)
    with tempfile.TemporaryDirectory() as tmp:
        for rows in sizes:
            data = Path(tmp) / f"random_{rows}.csv"
            data.write_text(simulate_csv(machine, "random", 1.0, 1, PlanOptions(points=rows)), encoding="utf-8")
            mb = data.stat().st_size / 1e6
            reader_s, reader_mb = _run(READER, data)
            base_s, base_mb = _run(BASELINE, data)
            print(f"{rows:>8} rows ({mb:.0f} MB): read_measurements {reader_s:.2f} s, peak {reader_mb:.0f} MB; "
                  f"csv+float baseline {base_s:.2f} s, peak {base_mb:.0f} MB; ratio {reader_s / base_s:.2f}")


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [200_000, 1_000_000])
