"""Which way a machine can approach a pose: the approach direction ``dir_<AXIS>`` at the ends of an axis range.

``dir_<AXIS>`` = +1: the axis arrives at its target moving in +, i.e. from below — it starts an overtravel below the
target (:data:`OVERTRAVEL`) and moves up onto it; −1: it arrives moving in −, from above, starting an overtravel
above. The start must lie in the axis range, so:

- at the **minimum** of a range (or within the overtravel above it) the axis can only arrive from inside the range,
  which lies above the target: it moves down onto it, **dir −1**;
- at the **maximum** (or within the overtravel below it) it can only arrive from below: **dir +1**;
- an axis without a range (a continuous rotary axis, an unlimited one) takes either direction anywhere.

A range shorter than two overtravels leaves a target near both ends with neither direction; such a pose keeps its
direction and the G-code writer refuses it. Units: the machine file's length or angle unit.
"""

from __future__ import annotations

import numpy as np

from machinedsl.model import Machine

#: overtravel to take up an approach direction: 1 mm / 0.04 in on linear axes, 1 degree on rotary ones
OVERTRAVEL = {"mm": 1.0, "m": 0.001, "in": 0.04, "deg": 1.0, "rad": np.pi / 180}


def overtravel(machine: Machine, axis: str) -> float:
    """How far past a target ``axis`` starts to arrive from its approach direction (its position unit)."""
    return OVERTRAVEL[machine.units.position_unit(machine.axis(axis).kind)]


def approach_start(machine: Machine, axis: str, target, direction) -> np.ndarray:
    """Where ``axis`` starts to arrive at ``target`` moving in ``direction`` (±1): target − direction · overtravel."""
    return np.asarray(target, dtype=float) - np.asarray(direction, dtype=float) * overtravel(machine, axis)


def outside_range(machine: Machine, axis: str, target, direction) -> np.ndarray:
    """True where the approach to ``target`` in ``direction`` would start outside the axis range (never for an axis
    without a range; ``direction`` 0: the target itself). Positions within 1e-9 of the range's span of an end count as
    inside."""
    start = approach_start(machine, axis, target, direction)
    limits = machine.axis(axis).range
    if limits is None:
        return np.zeros(start.shape, dtype=bool)
    lo, hi = limits
    tol = 1e-9 * max(1.0, hi - lo)
    return (start < lo - tol) | (start > hi + tol)


def inside_directions(machine: Machine, axis: str, target, direction) -> np.ndarray:
    """``direction`` (±1 per pose) with each approach that would start outside the range turned round to come from
    inside (module docstring: −1 at the minimum, +1 at the maximum), where the other way is possible."""
    d = np.asarray(direction, dtype=float).copy()
    turn = outside_range(machine, axis, target, d) & ~outside_range(machine, axis, target, -d)
    d[turn] = -d[turn]
    return d
