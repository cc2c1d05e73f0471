"""Tolerancing of joint geometric errors (seed 001, §2.3 and §4.3: eq. 8–10, 20, Table 4).

A joint's axis tilted by e_β (about y) and e_γ (about x) is the axis of a hole (or shaft) of depth l whose
perpendicularity or parallelism tolerance zone is a cylinder of diameter δ (GD&T, the paper's Fig. 3):

    θ = √(e_β² + e_γ²)                      (eq. 20, the tilt of the axis)
    θ = arctan(δ / l)   ⇔   δ = l · tan θ    (eq. 8)
    e_β = arctan(δ cos μ / l),  e_γ = arctan(δ sin μ cos e_β / l)   (eq. 9–10, μ: the direction of the tilt)

and the position tolerances are the joint's position errors e_x, e_y, e_z themselves (Table 4 repeats
Table 3's columns). Eq. 9–10 define δ slightly differently from eq. 8 + 20 (both agree to first order in
the tilts); Table 4 follows eq. 8 + 20, so ``perpendicularity`` does too and ``direction_tolerance`` gives
eq. 9–10's (δ, μ).

Units: angles in rad unless a function says otherwise; δ in the unit of l.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from machinedsl.errors import MachineDSLError
from machinedsl.identify.circle import AxisIdentification
from machinedsl.model import Machine


def tilt_angle(e_beta: float, e_gamma: float) -> float:
    """θ of eq. 20 (same unit as the inputs)."""
    return math.hypot(e_beta, e_gamma)


def perpendicularity(theta: float, depth: float) -> float:
    """δ = l · tan θ (eq. 8): the tolerance-zone diameter of an axis tilted by θ (rad) over depth l."""
    return depth * math.tan(theta)


def tolerance_depth(delta: float, theta: float) -> float:
    """l = δ / tan θ: the depth at which a tilt θ (rad) uses a tolerance δ (eq. 8 solved for l)."""
    if theta == 0:
        raise MachineDSLError("a joint without tilt has no tolerance depth")
    return delta / math.tan(theta)


def tilts_from_tolerance(delta: float, mu: float, depth: float) -> tuple[float, float]:
    """(e_β, e_γ) in rad of eq. 9–10 for a tolerance δ in direction μ (rad) over depth l."""
    e_beta = math.atan(delta * math.cos(mu) / depth)
    e_gamma = math.atan(delta * math.sin(mu) * math.cos(e_beta) / depth)
    return e_beta, e_gamma


def direction_tolerance(e_beta: float, e_gamma: float, depth: float) -> tuple[float, float]:
    """(δ, μ) of eq. 9–10 from the tilts (rad): the exact inverse of ``tilts_from_tolerance``."""
    c = depth * math.tan(e_beta)  # δ cos μ
    s = depth * math.tan(e_gamma) / math.cos(e_beta)  # δ sin μ
    return math.hypot(c, s), math.atan2(s, c)


@dataclass(frozen=True)
class JointTolerance:
    """Table 4's row for one joint: δ (perpendicularity or parallelism, in the length unit) and positions."""

    axis: str
    depth: float  # l, file length unit
    theta: float  # eq. 20, rad
    delta: float  # eq. 8, file length unit
    mu: float  # eq. 9–10's direction, rad
    position: tuple[float, float, float]  # e_x, e_y, e_z in the file length unit


def joint_tolerances(machine: Machine, depths: dict[str, float]) -> list[JointTolerance]:
    """Table 4 from the machine's known location errors (E?0<axis>), for the joints given depths l.

    The joint's two tilts are its EA0 and EB0 (a joint about z, as on seed 001's robot: e_γ, e_β).
    """
    u = machine.units
    to_rad = float(u.tilt_to_urad) * 1e-6
    to_length = float(u.error_to_um / u.length_to_um)
    known = {p.term: p.value for p in machine.parameters if p.model == "const" and p.value is not None}
    rows = []
    for axis, depth in depths.items():
        if axis not in machine.axis_names:
            raise MachineDSLError(f"{axis} is not an axis of {machine.name}")
        e_gamma = known.get(f"EA0{axis}", 0.0) * to_rad
        e_beta = known.get(f"EB0{axis}", 0.0) * to_rad
        position = tuple(known.get(f"E{c}0{axis}", 0.0) * to_length for c in "XYZ")
        rows.append(axis_tolerance(e_beta, e_gamma, position, depth, axis))
    return rows


def format_table(rows: list[JointTolerance], unit: str = "mm") -> str:
    """Table 4's layout: joint, δ, position x, y, z."""
    lines = [f"{'joint':<6}{'l':>8}{'delta':>10}{'x':>10}{'y':>10}{'z':>10}   ({unit})"]
    for r in rows:
        x, y, z = r.position
        lines.append(f"{r.axis:<6}{r.depth:>8g}{r.delta:>10.4f}{x:>10.4f}{y:>10.4f}{z:>10.4f}")
    return "\n".join(lines) + "\n"


def axis_tolerance(e_beta: float, e_gamma: float, position: tuple[float, float, float], depth: float,
                   axis: str = "") -> JointTolerance:
    """Table 4's row for tilts (rad) and position errors (length unit) of one joint, over depth l."""
    theta = tilt_angle(e_beta, e_gamma)
    _, mu = direction_tolerance(e_beta, e_gamma, depth)
    return JointTolerance(axis, depth, theta, perpendicularity(theta, depth), mu, tuple(position))


def identified_tolerance(result: AxisIdentification, machine: Machine, depth: float) -> JointTolerance:
    """Table 4's row for a joint identified by ``identify_axis`` (its two tilts and three position errors)."""
    u = machine.units
    to_rad = float(u.tilt_to_urad) * 1e-6
    to_length = float(u.error_to_um / u.length_to_um)
    tilts = [v * to_rad for n, v in result.values.items() if n[1] in "ABC"]
    position = tuple(result.values[f"E{c}0{result.axis}"] * to_length for c in "XYZ")
    # for a joint about z the tilts are (EA0, EB0) = (e_γ, e_β); θ (eq. 20) does not depend on the order
    return axis_tolerance(tilts[1], tilts[0], position, depth, result.axis)
