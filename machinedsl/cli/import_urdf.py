"""``machinedsl import-urdf ROBOT.urdf --tool LINK``: a robot's URDF chain as a .machine file."""

from __future__ import annotations

import argparse
import math
import sys

from machinedsl.errors import MachineDSLError
from machinedsl.io import atomic_write, check_writable

ORDER = 90

EPILOG = """The chain from the base link (default: the URDF's root) to the tool link becomes bodies and axes:
revolute and continuous joints -> rotary, prismatic -> linear, fixed -> fixed placements; origins and axes exactly;
limits -> ranges; mimic, floating and planar joints on the chain are refused by name. Lengths in mm, angles in deg
(a URDF angle that is no short decimal in deg is written exactly as RAD*180/pi). Names the language cannot take are
mangled; the mapping is printed and kept as comments. --errors location declares every joint's meaningful location
errors, the base link's registration (6) and the tool point's position (3).

examples:
  machinedsl import-urdf ur5_robot.urdf --tool tool0 -o ur5.machine
  machinedsl import-urdf panda.urdf --tool panda_hand --tool-point 0,0,103.4 --errors location -o panda.machine"""


def register(sub) -> None:
    p = sub.add_parser("import-urdf", help="a robot's URDF chain (base link to tool link) as a .machine file",
                       description="Read a URDF and write the serial chain from --base to --tool as a machine file.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("urdf", metavar="ROBOT.urdf")
    p.add_argument("--tool", required=True, metavar="LINK", help="the link that carries the tool point")
    p.add_argument("--base", metavar="LINK", help="the chain's first link (default: the URDF's root link)")
    p.add_argument("--tool-point", metavar="X,Y,Z", default="0,0,0",
                   help="the measured point in the tool link's frame, mm (default 0,0,0)")
    p.add_argument("--errors", choices=("none", "location"), default="none",
                   help="declare no error terms (default) or every meaningful location error")
    p.add_argument("-o", "--output", required=True, metavar="ROBOT.machine")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.set_defaults(run=run)


def _point(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise MachineDSLError(f"--tool-point {text!r}: give three finite numbers in mm, e.g. 0,0,68")
    return values


def run(args) -> int:
    from machinedsl import api

    point = _point(args.tool_point)
    check_writable(args.output, args.force)
    result = api.import_urdf(args.urdf, args.tool, args.base, point, args.errors, name=args.output)
    atomic_write(args.output, result.text, args.force)
    print("\n".join(result.lines()))
    print(f"wrote {args.output}")
    sys.stdout.flush()
    return 0
