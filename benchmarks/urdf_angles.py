"""Real URDF angles at the speed of round ones: derive, gen python, gen c and fit of a 7-joint arm.

The arm (``arm7.py``: Panda-like, on a prismatic torso, a tool point L past the flange, 13 fitted parameters)
is written twice: with the angles as a URDF writes them (``units angle rad``, ``turn x 1.57079632679``) and with
round angles (deg, ``turn x 90``). Each step runs the command line in a fresh process (start-up included), the
two variants one after the other in the same run; the ratio URDF / round is the goal (≤ 1.5), and gen python
≤ 10 s, fit of 13 parameters on 37 postures ≤ 3 s.

    python benchmarks/urdf_angles.py [--repo DIR]

``--repo DIR`` runs the machinedsl found in DIR instead (e.g. a worktree of an older commit), for a baseline.
The measurements come from ``machinedsl simulate`` (exact chain, registered, 0.01 µm noise, 37 random postures).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from arm7 import machine_text  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TRUTH = ("EC0A1 = 1.1; EC0A2 = -0.8; EC0A3 = 0.5; EC0A4 = 0.9; EC0A5 = -1.2; EC0A6 = 0.7; EC0A7 = -0.4; "
         "EX0A2 = 0.3; EY0A2 = -0.2; EX0A4 = 0.25; EY0A4 = 0.1; EX0A6 = -0.3; EY0A6 = 0.2")


def run(repo: Path, args: list[str], cwd: Path, repeat: int) -> float:
    """Median wall time (s) of ``machinedsl ARGS`` in a fresh process."""
    env = dict(os.environ, PYTHONPATH=str(repo), OPENBLAS_NUM_THREADS="1")
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "machinedsl", *args], check=True, capture_output=True, cwd=cwd, env=env)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repo", type=Path, default=ROOT, help="repository whose machinedsl to run")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, repo {args.repo}")
    rows: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for variant, urdf in (("round", False), ("urdf", True)):
            model = machine_text(urdf)
            errors = model[model.index("errors {") + len("errors { "):model.rindex(" }")]
            (work / f"{variant}.machine").write_text(model)
            (work / f"{variant}_truth.machine").write_text(model.replace(errors, TRUTH))
            run(args.repo, ["simulate", f"{variant}_truth.machine", "--plan", "random", "--points", "37", "--registered",
                            "--noise", "0.01", "--seed", "1", "-o", f"{variant}.csv", "--force"], work, 1)
            steps = {
                "derive": ["derive", f"{variant}.machine"],
                "gen python": ["gen", f"{variant}_truth.machine", "-t", "python", "-o", f"py_{variant}", "--force"],
                "gen python --runtime-params": ["gen", f"{variant}.machine", "-t", "python", "--runtime-params",
                                                "-o", f"pyr_{variant}", "--force"],
                "gen c": ["gen", f"{variant}_truth.machine", "-t", "c", "-o", f"c_{variant}", "--force"],
                "fit (13 parameters, 37 postures)": ["fit", f"{variant}.machine", f"{variant}.csv"],
            }
            rows[variant] = {name: run(args.repo, cmd, work, args.repeat) for name, cmd in steps.items()}
    print(f"{'step':36s} {'round s':>9s} {'URDF s':>9s} {'URDF/round':>11s}")
    for name in rows["round"]:
        a, b = rows["round"][name], rows["urdf"][name]
        print(f"{name:36s} {a:9.2f} {b:9.2f} {b / a:11.2f}")


if __name__ == "__main__":
    main()
