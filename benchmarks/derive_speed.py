"""Derivation speed: the adjoint method against the naive one (sympy diff of the multiplied error chain).

Goal (foundation issue): `machinedsl derive` of ca_head5 (37 terms) under 2 s wall, start-up included.
The naive derivation is timed on vmc3 beside the adjoint one, so the ratio is visible.

    python benchmarks/derive_speed.py
"""

from __future__ import annotations

import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import sympy as sp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from machinedsl import load_machine  # noqa: E402
from machinedsl.kinematics.chain import Chains  # noqa: E402
from machinedsl.kinematics.derive import derive  # noqa: E402
from machinedsl.kinematics.transforms import skew  # noqa: E402
from machinedsl.model import Side  # noqa: E402


def wall(args: list[str], repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "machinedsl", *args], check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def naive_position_columns(machine):
    """Multiply the whole chain with symbolic first-order error matrices, then differentiate (the naive way)."""
    chains = Chains(machine)
    eps = {}

    def small(axis, location, sign):
        key = (axis, location)
        comps = [sp.Symbol(f"e_{axis}_{'L' if location else 'E'}_{i}") for i in range(6)]
        eps[key] = comps
        d = sp.Matrix(comps[:3]) * sp.Rational(1, 1000)
        w = sp.Matrix(comps[3:]) * sp.Rational(1, 10**6)
        m = sp.eye(4)
        m[:3, :3] += sign * skew(w)
        m[:3, 3] = sign * d
        return m

    def chain(body):
        factors = []
        for joint in machine.chain_to(body):
            steps = chains.steps(joint.body)
            side = machine.side(joint.body)
            sign = -1 if side is Side.WORKPIECE else 1
            for step in steps:
                if step.key[1] == "move" and joint.is_rotary:
                    factors += [small(joint.axis, True, sign), small(joint.axis, False, sign)]
                if step.key[1] == "move" and joint.is_linear:
                    factors.append(small(joint.axis, True, sign))
                factors.append(step.matrix)
                if step.key[1] == "move" and joint.is_linear:
                    factors.append(small(joint.axis, False, sign))
        return factors

    t_bt = sp.eye(4)
    for f in chain(machine.tool):
        t_bt = t_bt * f
    t_wt = t_bt
    for f in chain(machine.workpiece):  # T_bw^-1 T_bt, factor by factor (rigid inverse of each factor)
        r = f[:3, :3].T
        inverse = sp.eye(4)
        inverse[:3, :3] = r
        inverse[:3, 3] = -r * f[:3, 3]
        t_wt = inverse * t_wt
    pose = sp.Matrix([*t_wt[:3, 3]])
    zero = {s: 0 for comps in eps.values() for s in comps}
    return [[sp.diff(p, s).subs(zero) for s in comps] for comps in eps.values() for p in pose]


def main() -> None:
    print(f"machine: {platform.node()} — {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    ca = ROOT / "machines" / "ca_head5.machine"
    vmc = ROOT / "machines" / "vmc3.machine"
    machine = load_machine(ca)
    start = time.perf_counter()
    _ = derive(machine).error
    in_process = time.perf_counter() - start
    print(f"ca_head5: {len(machine.terms)} terms, {len(machine.parameters)} parameters")
    print(f"  derive in process (adjoint):           {in_process * 1000:8.1f} ms")
    print(f"  `machinedsl derive` wall, start-up incl: {wall(['derive', str(ca)]):8.2f} s   (goal < 2 s)")
    print(f"  `machinedsl derive --format json` wall:  {wall(['derive', str(ca), '--format', 'json']):8.2f} s")
    vm = load_machine(vmc)
    start = time.perf_counter()
    _ = derive(vm).error
    adjoint = time.perf_counter() - start
    start = time.perf_counter()
    naive_position_columns(vm)
    naive = time.perf_counter() - start
    print(f"vmc3: {len(vm.terms)} terms")
    print(f"  adjoint:                                {adjoint * 1000:8.1f} ms")
    print(f"  naive (multiply chain, inv, diff):      {naive:8.2f} s")
    print(f"  ratio naive / adjoint:                  {naive / adjoint:8.0f} x")


if __name__ == "__main__":
    main()
