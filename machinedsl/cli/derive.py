"""``machinedsl derive FILE``: the closed-form first-order error, as text, LaTeX or JSON."""

from __future__ import annotations

import argparse
import json

import sympy as sp

from machinedsl.kinematics.derive import COMPONENT_NAMES, derive, pose_jacobian, tw_matrices
from machinedsl.language import load_machine

ORDER = 20


def register(sub) -> None:
    p = sub.add_parser(
        "derive", help="closed-form first-order error of every component",
        description="Derive the first-order volumetric error of the tool relative to the workpiece, per "
                    "component: ex, ey, ez (µm) and ea, eb, ec (µrad), as sums of the error terms (EXX, EC0X, ...) "
                    "times closed-form functions of the axis positions and params. --format json gives "
                    "sympy-parsable strings; with --frame tool it also gives seed 000's TW matrices per body.",
        epilog="examples:\n  machinedsl derive machines/vmc3.machine\n"
               "  machinedsl derive machines/b2k3032_grinder.machine --frame tool --format json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", metavar="FILE.machine")
    p.add_argument("--frame", choices=("workpiece", "tool"), default="workpiece",
                   help="frame the error is expressed in (default: workpiece)")
    p.add_argument("--format", choices=("text", "latex", "json"), default="text", help="output format")
    p.add_argument("--expand", action="store_true",
                   help="replace each term by its models (in the model parameters) instead of its name")
    p.set_defaults(run=run)


def _strings(matrix: sp.Matrix) -> list[list[str]]:
    return [[str(matrix[i, j]) for j in range(matrix.cols)] for i in range(matrix.rows)]


def run(args) -> int:
    machine = load_machine(args.file)
    derivation = derive(machine, args.frame)
    error = derivation.error_in_parameters() if args.expand else derivation.error
    jacobian = pose_jacobian(machine)
    if args.format == "json":
        out = {
            "machine": machine.name,
            "frame": args.frame,
            "units": {"position_error": "um", "orientation_error": "urad", "length": machine.units.length,
                      "angle": machine.units.angle, "terms": {"translational": machine.units.error,
                                                              "rotational": machine.units.tilt}},
            "inputs": list(machine.inputs),
            "error": {name: str(e) for name, e in zip(COMPONENT_NAMES, error)},
            "terms": {name: str(v) for name, v in derivation.term_values.items()},
            "columns": {name: [str(c) for c in col] for name, col in derivation.columns.items()},
            "nominal": {"position": [str(derivation.nominal[i, 3]) for i in range(3)],
                        "rotation": _strings(derivation.nominal[:3, :3])},
            "pose_jacobian": {"axes": list(machine.axis_names), "rows": ["dx", "dy", "dz", "wx", "wy", "wz"],
                              "matrix": _strings(jacobian)},
        }
        if args.frame == "tool":
            out["tw"] = {body: _strings(m) for body, m in tw_matrices(machine).items()}
        print(json.dumps(out, indent=2))
        return 0
    if args.format == "latex":
        names = {"ex": r"e_x", "ey": r"e_y", "ez": r"e_z", "ea": r"e_a", "eb": r"e_b", "ec": r"e_c"}
        for name, e in zip(COMPONENT_NAMES, error):
            print(f"{names[name]} = {sp.latex(e)} \\\\")
        if args.frame == "tool":
            for body, m in tw_matrices(machine).items():
                print(f"TW[M_{{{body}}}^t] = {sp.latex(m)} \\\\")
        return 0
    frame = "workpiece frame" if args.frame == "workpiece" else "tool frame"
    print(f"{machine.name}: first-order error of the tool relative to the workpiece, {frame}")
    print(f"  position error ex, ey, ez in um; orientation error ea, eb, ec in urad; axis positions in "
          f"{machine.units.length} / {machine.units.angle}; terms in {machine.units.error} / {machine.units.tilt}\n")
    for name, e in zip(COMPONENT_NAMES, error):
        print(f"{name} = {e}")
    if not args.expand:
        print("\nterms:")
        for name, value in derivation.term_values.items():
            print(f"  {name} = {value}")
    print("\nnominal tool position in the workpiece frame:")
    for axis, value in zip("xyz", derivation.nominal[:3, 3]):
        print(f"  {axis} = {value}")
    if args.frame == "tool":
        print("\nTW matrices (differential motion of each body's frame -> tool frame, seed 000 eq. 2):")
        for body, m in tw_matrices(machine).items():
            print(f"  TW[{body}] = {m.tolist()}")
    return 0
