"""A Panda-like 7-joint arm on a prismatic torso, written as a URDF writes it (angles in rad, π/2 as
1.57079632679) and the same with round angles (deg): the machine files of ``urdf_angles.py``.

Geometry: Franka Emika Panda's published URDF (joint origins, m), a 0.3 m prismatic torso below it, a tool
point ``L`` past the flange. Errors: the seven joint zero offsets and six placement errors of joints 2, 4
and 6 (13 fitted parameters).
"""

from __future__ import annotations

HALF_PI = "1.57079632679"
QUARTER_PI = "0.785398163397"

# (axis, body, parent, at, turn as (axis, sign, quarter turns)), range (rad)
JOINTS = (
    ("A1", "link1", "torso", "(0, 0, 0.333)", None, (-2.8973, 2.8973)),
    ("A2", "link2", "link1", None, ("x", -1), (-1.7628, 1.7628)),
    ("A3", "link3", "link2", "(0, -0.316, 0)", ("x", 1), (-2.8973, 2.8973)),
    ("A4", "link4", "link3", "(0.0825, 0, 0)", ("x", 1), (-3.0718, -0.0698)),
    ("A5", "link5", "link4", "(-0.0825, 0.384, 0)", ("x", -1), (-2.8973, 2.8973)),
    ("A6", "link6", "link5", None, ("x", 1), (-0.0175, 3.7525)),
    ("A7", "link7", "link6", "(0.088, 0, 0)", ("x", 1), (-2.8973, 2.8973)),
)
ERRORS = ("EC0A1 = const; EC0A2 = const; EC0A3 = const; EC0A4 = const; EC0A5 = const; EC0A6 = const; "
          "EC0A7 = const; EX0A2 = const; EY0A2 = const; EX0A4 = const; EY0A4 = const; EX0A6 = const; EY0A6 = const")


def machine_text(urdf_angles: bool) -> str:
    """The arm's machine file: ``urdf_angles`` writes angles in rad as a URDF does, else in round degrees."""
    def angle(sign: int, quarters: int = 1) -> str:
        if urdf_angles:
            text = HALF_PI if quarters == 1 else QUARTER_PI
        else:
            text = "90" if quarters == 1 else "45"
        return ("-" if sign < 0 else "") + text

    def limit(value: float) -> str:
        return f"{value:.4f}" if urdf_angles else f"{value * 57.29577951308232:.3f}"

    lines = [
        f'machine arm7 "Panda-like arm on a prismatic torso ({"URDF" if urdf_angles else "round"} angles)" {{',
        f"    units length m, angle {'rad' if urdf_angles else 'deg'}, error mm, tilt mrad",
        "    param L = 0.1034",
        "    base world",
        "    workpiece frame on world",
        "    linear T: torso on world along +z at (0, 0, 0.3) range 0 .. 0.4",
    ]
    for axis, body, parent, at, turn, (lo, hi) in JOINTS:
        parts = [f"    rotary {axis}: {body} on {parent} about +z"]
        if at:
            parts.append(f"at {at}")
        if turn:
            parts.append(f"turn {turn[0]} {angle(turn[1])}")
        parts.append(f"range {limit(lo)} .. {limit(hi)}")
        lines.append(" ".join(parts))
    lines += [
        f"    fixed hand on link7 at (0, 0, 0.107) turn z {angle(-1, 2)}",
        "    tool tcp on hand at (0, 0, L)",
        f"    errors {{ {ERRORS} }}",
        "}",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    import sys

    sys.stdout.write(machine_text(len(sys.argv) < 2 or sys.argv[1] != "round"))
