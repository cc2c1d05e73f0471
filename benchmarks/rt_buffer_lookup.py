"""Benchmark: one lookup of seed 003's compensation buffer (target rt-buffer), in C, ns per call.

Builds trt_gear5's table (plausible random error values, --tol 0.5 µm), compiles the generated C with
gcc -O2 together with a small timing loop (clock_gettime over 10⁷ lookups of 4096 precomputed points),
for double and float, and prints the table size and the time per lookup.

    python benchmarks/rt_buffer_lookup.py
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.language import load_machine
from machinedsl.resources import machine_path
from machinedsl.targets import available_targets
from machinedsl.targets.rt_buffer import RtBufferOptions, build_buffer

MAIN = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "%(header)s"
#define NPTS 4096
int main(void) {
    static %(prefix)s_real pts[NPTS][3];
    %(prefix)s_real out[4], acc = 0;
    struct timespec t0, t1;
    long i, n = 10000000L;
    unsigned s = 12345u;
    for (i = 0; i < NPTS; ++i) {
        int a;
        for (a = 0; a < 3; ++a) { s = s * 1103515245u + 12345u; pts[i][a] = (%(prefix)s_real)((s >> 8) %% 100000u) / 100000; }
        pts[i][0] = -300 + 600 * pts[i][0]; pts[i][1] = -250 + 500 * pts[i][1]; pts[i][2] = -400 + 400 * pts[i][2];
    }
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (i = 0; i < n; ++i) {
        const %(prefix)s_real *p = pts[i & (NPTS - 1)];
        %(prefix)s_lookup(p[0], p[1], p[2], out);
        acc += out[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("%%.2f %%g\n", ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / n, (double)acc);
    return 0;
}
"""


def main() -> int:
    gcc = shutil.which("gcc")
    if gcc is None:
        print("gcc not found", file=sys.stderr)
        return 1
    machine = load_machine(machine_path("trt_gear5"))
    rng = np.random.default_rng(0)
    values = {p.symbol: float(rng.normal(0, 0.002 if "/" in p.unit else 2.0)) for p in machine.parameters}
    model = FirstOrderModel(machine)
    target = available_targets()["rt-buffer"]
    buffer = build_buffer(machine, RtBufferOptions(values=values, tol=0.5), model)
    print(f"trt_gear5 table: grid {buffer.intervals} intervals, {buffer.size} values, "
          f"tolerance {buffer.tolerance:.3g} um")
    for float32 in (False, True):
        options = RtBufferOptions(values=values, tol=0.5, float32=float32)
        files = target.render_buffer(machine, buffer, options)
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            for name, text in files.items():
                (folder / name).write_text(text)
            header = next(n for n in files if n.endswith(".h"))
            (folder / "bench.c").write_text(MAIN % {"header": header, "prefix": "trt_gear5_rt"})
            source = next(n for n in files if n.endswith(".c"))
            subprocess.run([gcc, "-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L", source, "bench.c", "-o", "bench"],
                           cwd=folder, check=True)
            ns = subprocess.run([str(folder / "bench")], capture_output=True, text=True, check=True).stdout.split()[0]
        kind = "float " if float32 else "double"
        print(f"rt-buffer lookup ({kind}): {ns} ns per lookup, table {buffer.size * (4 if float32 else 8) / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
