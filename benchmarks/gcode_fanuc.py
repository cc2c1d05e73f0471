"""A long Fanuc program through the Fanuc/Haas reader: time and peak RSS (prints numbers).

Run: python benchmarks/gcode_fanuc.py [LINES]   (default 1,000,000 lines)

The same raster of 0.1 mm G1 moves as ``gcode_stream.py``, written as a CAM post writes a Fanuc program (%, O
number, G54, G43 Z H, M30), with its offset and tool-length files; then the plain program (no offsets) read by the
own reader of LinuxCNC's subset, in the same run, so the ratio is against today's machine load. Each measurement
runs in a fresh Python process (peak RSS is that process's ru_maxrss).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = """
import resource, sys, time
from machinedsl.compensate.values import random_values
from machinedsl.compensate.gcode import compensate_gcode_file
from machinedsl.language import load_machine
machine = load_machine({machine!r})
values = random_values(machine, seed=1)
t, c = time.perf_counter(), time.process_time()
report = compensate_gcode_file(machine, {program!r}, {output!r}, values, tol_um=0.5, force=True, **{options})
dt, dc = time.perf_counter() - t, time.process_time() - c
print(dt, dc, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, report.splitlines()[0])
"""


def raster(f, lines: int) -> None:
    for i in range(lines):
        f.write(f"X{(i % 200) * 0.1:.3f} Y{(i // 200) * 0.05 % 100:.3f}\n")


def fanuc_program(path: Path, lines: int) -> None:
    """The raster in G54 with a tool length: machine Z -50 at program Z 5 (G54 Z-155, H1 100)."""
    with path.open("w") as f:
        f.write("%\nO1000 (RASTER)\nG90 G94 G17 G49 G40 G80\nG21\nG28 G91 Z0.\nG90\nG54\nG0 X0. Y0.\nG43 Z5. H1\n"
                "G1 F1000.\n")
        raster(f, lines)
        f.write("M30\n%\n")
    (path.parent / "offsets.csv").write_text("register,X_mm,Y_mm,Z_mm\nG54,0,0,-155.\nG28,0,0,0\n")
    (path.parent / "tools.csv").write_text("H,length_mm\n1,100.\n")


def plain_program(path: Path, lines: int) -> None:
    with path.open("w") as f:
        f.write("G21 G90 G17\nG0 X0 Y0 Z-50\nG1 F1000\n")
        raster(f, lines)
        f.write("M2\n")


def measure(program: Path, options: dict) -> list[str]:
    code = CHILD.format(machine=str(ROOT / "machines" / "vmc3.machine"), program=str(program),
                        output=str(program.with_suffix(".out")), options=options)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if run.returncode != 0:
        raise SystemExit(run.stderr[-2000:])
    out = run.stdout
    return out.split(maxsplit=3)


def main() -> None:
    lines = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        fanuc, plain = folder / "fanuc.nc", folder / "plain.ngc"
        fanuc_program(fanuc, lines)
        plain_program(plain, lines)
        start = {"X": 0.0, "Y": 0.0, "Z": 0.0}
        wall, cpu, rss, what = measure(fanuc, {"dialect": "fanuc", "parameters": str(folder / "offsets.csv"),
                                               "tool_table": str(folder / "tools.csv"), "start": start})
        print(f"fanuc reader, {lines} lines: {float(wall):.1f} s wall, {float(cpu):.1f} s CPU, {float(rss):.0f} MB "
              f"peak ({what.strip()})")
        wall2, cpu2, rss2, _ = measure(plain, {"dialect": "linuxcnc", "interpreter": "own"})
        print(f"own reader (LinuxCNC's subset), same raster: {float(wall2):.1f} s wall, {float(cpu2):.1f} s CPU, "
              f"{float(rss2):.0f} MB peak; CPU ratio {float(cpu) / float(cpu2):.2f}")


if __name__ == "__main__":
    main()
