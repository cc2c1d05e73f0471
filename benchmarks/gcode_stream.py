"""Streaming G-code rewrite: time and peak RSS for a long program of short moves (prints numbers).

Run: python benchmarks/gcode_stream.py [LINES] [--baseline DIR] [--interpreter]   (default 1,000,000 lines)

``--interpreter``: the big program is read by LinuxCNC's interpreter in front (its Python module and rs274, two
child processes): the CPU time is the rewrite's plus its children's, the peak RSS the largest of the three.

Each measurement runs in a fresh Python process (peak RSS is that process's ru_maxrss). The baseline is the code
before the streaming rewrite (commit f59a087, read from git into a temporary folder), on a smaller program in
the same run, so the ratio is against today's machine load. ``--baseline DIR``: a checkout of another commit
(``git archive COMMIT | tar -x -C DIR``) rewrites the big program too (with ``--interpreter``, read by LinuxCNC's
interpreter too), before and after this one's run, and the ratio of CPU times is printed.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASELINE = "f59a087"
SMALL = 20_000

CHILD = """
import resource, sys, time
sys.path.insert(0, {path!r})
from machinedsl.compensate.values import random_values
from machinedsl.language import load_machine
from {module} import {function} as rewrite
machine = load_machine({machine!r})
values = random_values(machine, seed=1)
t, c = time.perf_counter(), time.process_time()
options = {options}
report = rewrite(machine, {program!r}, {output!r}, values, tol_um=0.5, force=True, **options)
dt, dc = time.perf_counter() - t, time.process_time() - c
children = resource.getrusage(resource.RUSAGE_CHILDREN)
dc += children.ru_utime + children.ru_stime if options else 0.0
rss = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, children.ru_maxrss if options else 0) / 1024.0
print(dt, dc, rss, report.splitlines()[0])
"""


def program(path: Path, lines: int) -> None:
    """A raster of short G1 moves (0.1 mm steps) over 20 x 100 mm on vmc3."""
    with path.open("w") as f:
        f.write("G21 G90 G17\nG0 X0 Y0 Z-50\nG1 F1000\n")
        for i in range(lines):
            f.write(f"X{(i % 200) * 0.1:.3f} Y{(i // 200) * 0.05 % 100:.3f}\n")
        f.write("M2\n")


def baseline_package(folder: Path) -> Path:
    """The previous G-code rewriter as a module ``old_gcode`` beside the installed package."""
    files = {"old_gcode.py": "machinedsl/compensate/gcode.py", "old_gcode_parse.py": "machinedsl/compensate/gcode_parse.py"}
    for name, path in files.items():
        text = subprocess.run(["git", "-C", str(ROOT), "show", f"{BASELINE}:{path}"], capture_output=True, text=True,
                              check=True).stdout
        (folder / name).write_text(text.replace("machinedsl.compensate.gcode_parse", "old_gcode_parse"))
    return folder


def measure(folder: Path, module: str, function: str, source: Path,
            interpreter: bool = False) -> tuple[float, float, float, str]:
    """Wall time (s), CPU time (s), peak RSS (MB) and the first report line of one rewrite in a fresh process."""
    options = {"interpreter": "linuxcnc", "start": {"X": 0.0, "Y": 0.0, "Z": 0.0}} if interpreter else {}
    code = CHILD.format(path=str(folder), module=module, function=function, machine=str(ROOT / "machines/vmc3.machine"),
                        program=str(source), output=str(source.with_suffix(".out.ngc")), options=repr(options))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split(maxsplit=3)
    return float(out[0]), float(out[1]), float(out[2]), out[3].strip()


def main() -> None:
    interpreter = "--interpreter" in sys.argv[1:]
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    baseline = next((Path(a.split("=", 1)[1]) for a in sys.argv[1:] if a.startswith("--baseline=")), None)
    lines = int(args[0]) if args else 1_000_000
    with tempfile.TemporaryDirectory() as tmp:
        folder = baseline_package(Path(tmp))
        small, big = Path(tmp) / "small.ngc", Path(tmp) / "big.ngc"
        program(small, SMALL)
        program(big, lines)
        t_old, c_old, rss_old, _ = measure(folder, "old_gcode", "compensate_gcode_file", small)
        t_new, c_new, rss_new, _ = measure(folder, "machinedsl.compensate.gcode", "compensate_gcode_file", small)
        print(f"{SMALL:>9,} lines: before {t_old:6.1f} s wall {c_old:6.1f} s CPU {rss_old:5.0f} MB   now {t_new:6.1f} s "
              f"wall {c_new:6.1f} s CPU {rss_new:5.0f} MB   speed-up x{t_old / t_new:.2f} wall, x{c_old / c_new:.2f} CPU")
        runs = []
        if baseline is not None:
            runs.append(("baseline", measure(baseline.resolve(), "machinedsl.compensate.gcode", "compensate_gcode_file",
                                             big, interpreter)))
        t_big, c_big, rss_big, report = measure(folder, "machinedsl.compensate.gcode", "compensate_gcode_file", big,
                                                interpreter)
        front = " with LinuxCNC's interpreter in front (CPU and RSS include its two processes)" if interpreter else ""
        print(f"{lines:>9,} lines{front}: now {t_big:6.1f} s wall, {c_big:6.1f} s CPU, peak RSS {rss_big:5.0f} MB "
              f"({report})")
        if baseline is not None:
            runs.append(("baseline", measure(baseline.resolve(), "machinedsl.compensate.gcode", "compensate_gcode_file",
                                             big, interpreter)))
            t_b = sum(r[1][0] for r in runs) / 2
            c_b = sum(r[1][1] for r in runs) / 2
            rss_b = max(r[1][2] for r in runs)
            print(f"{lines:>9,} lines: baseline {baseline} (mean of the runs before and after) {t_b:6.1f} s wall, "
                  f"{c_b:6.1f} s CPU, peak RSS {rss_b:5.0f} MB: now x{c_b / c_big:.2f} CPU, x{t_b / t_big:.2f} wall")
        with open("/proc/loadavg") as f:
            print(f"load average during the run: {f.read().split()[:3]} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
