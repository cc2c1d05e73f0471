"""A G-code program (rs274ngc / LinuxCNC dialect) that takes the machine through planned poses, dwelling at each.

Nothing about the machine's state is assumed: the program first sets every modal state it relies on (units, absolute
distance, plane, feed per minute, cutter and tool-length compensation off, canned cycles off), and its first move
is a feed move (never a rapid) from wherever the machine is. Axis words are machine-axis positions, as
``compensate --gcode`` reads them: run it with work offsets cleared. Each pose is reached from its approach
direction (``dir_<AXIS>``, for backlash): where the previous position does not lie on that side, the axis first goes
an overtravel past the target on the approach side (clamped to the axis range), then onto it. Poses are visited in
file order.
"""

from __future__ import annotations

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.model import Machine

LETTERS = ("X", "Y", "Z", "A", "B", "C", "U", "V", "W")
#: overtravel to take up an approach direction: 1 mm / 0.04 in on linear axes, 1 degree on rotary ones
OVERTRAVEL = {"mm": 1.0, "m": 0.001, "in": 0.04, "deg": 1.0, "rad": np.pi / 180}


def _word(axis: str, value: float) -> str:
    return f"{axis}{value:.6f}".rstrip("0").rstrip(".") if abs(value) > 5e-7 else f"{axis}0"


def gcode_program(machine: Machine, inputs: dict[str, np.ndarray], feed: float, dwell: float, title: str = "") -> str:
    """The program through the poses ``inputs`` (axis positions and ``dir_<AXIS>`` per row, machine units); ``feed``
    in length units per minute, ``dwell`` s."""
    bad = [a for a in machine.axis_names if a not in LETTERS]
    if bad:
        raise MachineDSLError(f"--gcode: axis {bad[0]} of {machine.name} is no G-code axis letter "
                              f"({' '.join(LETTERS)}); a robot is moved by its own controller, not G-code")
    if not (np.isfinite(feed) and feed > 0) or not (np.isfinite(dwell) and dwell >= 0):
        raise MachineDSLError(f"--feed must be > 0 and --dwell ≥ 0, not {feed:g} and {dwell:g}")
    units = "G20" if machine.units.length == "in" else "G21"
    if machine.units.length == "m":
        raise MachineDSLError("--gcode: the machine file's lengths are in m; G-code takes mm or in")
    axes = list(machine.axis_names)
    out = ["%", f"(machinedsl plan: {title or machine.name}; {len(inputs[axes[0]])} poses, dwell {dwell:g} s each)",
           "(axis words are machine-axis positions: clear work offsets first; the first move starts from wherever "
           "the machine is: clear the path)",
           f"{units} G90 G17 G94 G40 G49 G80", "M5 M9", f"F{feed:g}"]
    last: dict[str, float | None] = {a: None for a in axes}
    came: dict[str, float] = {a: 0.0 for a in axes}  # the direction each axis last arrived from
    for i in range(len(inputs[axes[0]])):
        target = {a: float(inputs[a][i]) for a in axes}
        pre = {}
        for a in axes:
            d = float(inputs.get(f"dir_{a}", np.ones(1))[i]) if f"dir_{a}" in inputs else 1.0
            prev = last[a]
            move = 0.0 if prev is None else target[a] - prev
            if prev is None or move * d < 0 or (move == 0 and came[a] != d):
                joint = machine.axis(a)
                step = OVERTRAVEL[machine.units.position_unit(joint.kind)]
                q = target[a] - d * step
                if joint.range is not None:
                    q = min(max(q, joint.range[0]), joint.range[1])
                if q != target[a] and (prev is None or q != prev):
                    pre[a] = q
        if pre:
            out.append("G1 " + " ".join(_word(a, pre.get(a, target[a] if last[a] is None else last[a]))
                                        for a in axes))
        out.append("G1 " + " ".join(_word(a, target[a]) for a in axes))
        out.append(f"G4 P{dwell:g}")
        came = {a: float(inputs[f"dir_{a}"][i]) if f"dir_{a}" in inputs else 1.0 for a in axes}
        last = dict(target)
    out += ["M2", "%"]
    return "\n".join(out) + "\n"
