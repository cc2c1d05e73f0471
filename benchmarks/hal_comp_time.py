"""Per-call time of the linuxcnc-hal component inside HAL (LinuxCNC's uspace rtapi, 1 ms servo thread).

HAL records each function's last call in ``<funct>.time`` and the largest in ``<funct>.tmax``, in CPU clocks
(rtapi_get_clocks: the TSC on x86); this script measures the TSC rate against CLOCK_MONOTONIC with a small C
program to give nanoseconds. For each machine (vmc3, ca_head5, trt_gear5; every parameter given a value), the
component and a stock ``sum2`` (the baseline: HAL's cost of calling any function) run on the same thread; ``time``
is read 200 times, 10 ms apart. Needs root (to install the component and create the unprivileged user rtapi wants),
halcompile, halrun and gcc.

    python benchmarks/hal_comp_time.py
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from rtapi_user import give_to_user, realtime_lock, user, user_folder  # noqa: E402

from machinedsl.language import parse_machine  # noqa: E402
from machinedsl.resources import machine_path  # noqa: E402
from machinedsl.targets import available_targets  # noqa: E402

READS = 200
TSC = r"""
#include <stdio.h>
#include <time.h>
#include <x86intrin.h>
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
int main(void) {
    double t0 = now(); unsigned long long c0 = __rdtsc();
    while (now() - t0 < 0.5) {}
    double t1 = now(); unsigned long long c1 = __rdtsc();
    printf("%.6f\n", (double)(c1 - c0) / ((t1 - t0) * 1e9));
    return 0;
}
"""


def clocks_per_ns() -> float:
    with tempfile.TemporaryDirectory() as d:
        src, exe = Path(d) / "tsc.c", Path(d) / "tsc"
        src.write_text(TSC)
        subprocess.run(["gcc", "-O2", str(src), "-o", str(exe)], check=True)
        return float(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout)


def measure(name: str) -> tuple[list[float], float, list[float], float]:
    """(component times, component tmax, sum2 times, sum2 tmax) in clocks."""
    text = machine_path(name).read_text().replace(f"machine {name} ", f"machine bench_{name} ", 1)
    m = parse_machine(text, f"bench_{name}.machine")
    values = {p.symbol: 0.01 * (1 + k % 7) * (-1) ** k for k, p in enumerate(m.parameters)}
    target = available_targets()["linuxcnc-hal"]
    files = target.render(m, target.Options(values=values))
    inst = f"bench-{name.replace('_', '-')}-comp.0"
    lines = ["loadrt threads name1=servo period1=1000000", f"loadrt {m.name}_comp", "loadrt sum2 count=1",
             f"addf {inst} servo", "addf sum2.0 servo"]
    lines += [f"setp {inst}.{a.lower()} {10.0 + k}" for k, a in enumerate(m.axis_names)]
    lines += ["start", "loadusr -w sleep 1"]
    for _ in range(READS):
        lines += [f"getp {inst}.time", "getp sum2.0.time", "loadusr -w sleep 0.01"]
    lines += [f"getp {inst}.tmax", "getp sum2.0.tmax", "stop"]
    with user_folder() as folder, realtime_lock():
        for fname, body in files.items():
            (folder / fname).write_text(body)
        subprocess.run(["halcompile", "--install", f"{m.name}_comp.comp"], cwd=folder, check=True,
                       capture_output=True)
        (folder / "bench.hal").write_text("\n".join(lines) + "\n")
        give_to_user(folder)
        out = subprocess.run(["su", user(), "-c", f"halrun -f {folder / 'bench.hal'}"], capture_output=True,
                             text=True, timeout=600).stdout
        subprocess.run(["su", user(), "-c", "halrun -U"], capture_output=True)
    numbers = [float(v) for v in out.split() if v.lstrip("-").isdigit()]
    comp, base = numbers[0:2 * READS:2], numbers[1:2 * READS:2]
    return comp, numbers[-2], base, numbers[-1]


def main() -> None:
    for tool in ("halcompile", "halrun", "gcc"):
        if shutil.which(tool) is None:
            sys.exit(f"{tool} is not installed")
    rate = clocks_per_ns()
    print(f"TSC: {rate:.3f} clocks per ns")
    for name in ("vmc3", "ca_head5", "trt_gear5"):
        comp, comp_max, base, base_max = measure(name)
        c, b = statistics.median(comp) / rate, statistics.median(base) / rate
        print(f"{name}: component {c:.0f} ns per call (median of {len(comp)}; p90 "
              f"{sorted(comp)[int(0.9 * len(comp))] / rate:.0f} ns; tmax {comp_max / rate:.0f} ns) — sum2 baseline "
              f"{b:.0f} ns (tmax {base_max / rate:.0f} ns): component - baseline {c - b:.0f} ns")


if __name__ == "__main__":
    main()
