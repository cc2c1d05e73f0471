"""``machinedsl derive FILE``: the closed-form first-order error, as text, LaTeX or JSON."""

from __future__ import annotations

import argparse
import json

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


def run(args) -> int:
    from machinedsl import api

    result = api.derive(args.file, args.frame, expand=args.expand)
    if args.format == "json":
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print("\n".join(result.latex_lines() if args.format == "latex" else result.lines()))
    return 0
