"""Speed of compensation: corrected commands, G-code rewriting and table rendering (prints numbers).

Run: python benchmarks/compensate.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from machinedsl.compensate.gcode import compensate_program
from machinedsl.compensate.points import PoseSolver, correct
from machinedsl.compensate.values import random_values
from machinedsl.kinematics.exact import ExactModel
from machinedsl.language import load_machine
from machinedsl.targets import available_targets

MACHINES = Path(__file__).resolve().parent.parent / "machines"
PROGRAM = "G21 G90 G17\nG0 X10 Y20 Z-50\nG1 X100 Y-30 F500\nG2 X150 Y20 I50 J0\nG3 X100 Y70 R50\n" \
          "G91 G1 X-20 Y5\nG90 G18 G2 X100 Z-50 I10 K0\nG17 G1 X-300 Y-200 Z-300\nM2\n"


def main() -> None:
    for name in ("vmc3", "ca_head5", "trt_gear5"):
        machine = load_machine(MACHINES / f"{name}.machine")
        values = random_values(machine, seed=1)
        rng = np.random.default_rng(0)
        pts = {j.axis: rng.uniform(*j.range, 1000) for j in machine.axes}
        solver = PoseSolver(machine, values)
        correct(machine, {k: v[:2] for k, v in pts.items()}, values, solver=solver)  # warm up (compile)
        for mode in ("position", "orientation"):
            t = time.perf_counter()
            result = correct(machine, pts, values, mode=mode, solver=solver)
            dt = time.perf_counter() - t
            run = dict(pts)
            run.update(result.commands)
            exact = ExactModel(machine)
            miss = np.linalg.norm(exact.poses(run, values)[..., :3, 3] - exact.nominal_position(pts), axis=-1) * 1000
            print(f"{name:10s} correct {mode:11s}: 1000 points in {dt * 1000:7.1f} ms, {result.iterations} iterations, "
                  f"error {result.before_um.max():6.2f} -> {miss.max():.2e} um")
    machine = load_machine(MACHINES / "vmc3.machine")
    values = random_values(machine, seed=1)
    for tol in (2.0, 0.5, 0.1):
        t = time.perf_counter()
        _, summary = compensate_program(machine, PROGRAM, values, tol_um=tol)
        dt = time.perf_counter() - t
        print(f"vmc3 gcode --tol {tol:<4}: {summary['moves']} moves -> {summary['segments']} segments in {dt:.2f} s "
              f"({summary['segments'] / dt:.0f} segments/s)")
    for target in ("linuxcnc-comp", "isg", "siemens", "fanuc-pitch", "fanuc-grid"):
        t = time.perf_counter()
        files = available_targets()[target].render(machine, available_targets()[target].Options(tol=0.5, values=values))
        dt = time.perf_counter() - t
        size = sum(len(v) for v in files.values())
        print(f"vmc3 table {target:14s}: {len(files)} files, {size / 1024:6.1f} KiB in {dt:.2f} s")


if __name__ == "__main__":
    main()
