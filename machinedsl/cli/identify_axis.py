"""``machinedsl identify-axis POINTS.csv --joint A3 FILE``: a rotary joint's location errors from a measured circle."""

from __future__ import annotations

import argparse
import json
import sys

from machinedsl.errors import MachineDSLError
from machinedsl.io import atomic_write, check_writable

ORDER = 45

EPILOG = """The points CSV has one column per axis of the machine (the commanded positions, file units; only
--joint may vary) and x, y, z: the measured reflector position in the workpiece (robot base) frame, in
the file's length unit. '#' lines are comments.

The errors are relative to the joint's frame as the machine file predicts it at the measured pose (all
other errors of the file included, the joint's own location errors zero): identify joint after joint
(A1, paste its block into the file, then A2, ...) to get each joint's own errors (seed 001, Table 2).

examples:
  machinedsl identify-axis a3_points.csv --joint A3 machines/kr5.machine --reflector 60,40,30
  machinedsl identify-axis a3_points.csv --joint A3 kr5.machine --json
  machinedsl identify-axis a3_points.csv --joint A3 kr5.machine --tolerance-depth 10
  machinedsl identify-axis a3_points.csv --joint A3 kr5.machine -o a3_errors.machine --force"""


def register(sub) -> None:
    p = sub.add_parser(
        "identify-axis", help="location errors of a rotary joint from points measured while it turns (seed 001)",
        description="Fit a circle to the points of a reflector measured while one rotary joint turns (SVD plane, "
                    "Rodrigues rotation to 2-D, least-squares circle, back to 3-D: seed 001 eq. 12–19) and give the "
                    "joint's location errors (EX0<J>, EY0<J>, EZ0<J> and the two tilts) as DSL statements, with "
                    "1-sigma uncertainties from a bootstrap on the fit's residuals.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("points", metavar="POINTS.csv")
    p.add_argument("--joint", required=True, metavar="AXIS", help="the rotary axis that turned (e.g. A3)")
    p.add_argument("file", metavar="FILE.machine")
    p.add_argument("--reflector", default="0,0,0", metavar="X,Y,Z",
                   help="reflector position in the tool frame, file length unit (default 0,0,0: the tool point)")
    p.add_argument("--bootstrap", type=int, default=200, metavar="N", help="bootstrap samples (default 200)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the bootstrap (default 0)")
    p.add_argument("--tolerance-depth", type=float, metavar="L",
                   help="also give the perpendicularity/parallelism tolerance δ = L·tan θ of the joint's bore of "
                        "depth L (file length unit; seed 001 eq. 8, 20) and its position tolerances")
    p.add_argument("--json", action="store_true", help="print a JSON object instead of DSL statements")
    p.add_argument("-o", "--output", metavar="OUT", help="write the statements (or JSON) to OUT")
    p.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    p.set_defaults(run=run)


def _vector(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.replace("(", "").replace(")", "").split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise MachineDSLError(f"--reflector takes three numbers X,Y,Z, got {text!r}")
    return values  # type: ignore[return-value]


def run(args) -> int:
    from machinedsl import api

    reflector = _vector(args.reflector)
    if args.output:
        check_writable(args.output, args.force)
    result = api.identify_axis(args.points, args.joint, args.file, reflector, args.bootstrap, args.seed,
                               args.tolerance_depth)
    text = json.dumps(result.to_dict(), indent=2) + "\n" if args.json else result.statements
    for warning in result.warnings:
        print(f"machinedsl identify-axis: warning: {warning}", file=sys.stderr)
    if args.output:
        atomic_write(args.output, text, args.force)
        print(f"wrote {args.output}")
    else:
        print(text, end="")
    return 0
