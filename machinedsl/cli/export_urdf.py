"""``machinedsl export-urdf FITTED.machine --urdf ROBOT.urdf -o CALIBRATED.urdf``: the fit back in the URDF."""

from __future__ import annotations

import argparse

from machinedsl.io import atomic_write, check_writable

ORDER = 91

EPILOG = """FITTED.machine is a machine made by import-urdf from ROBOT.urdf, fitted (fit -o). Its location errors
are folded exactly into the joint origins (origin' = origin · L); a joint's zero offset too, not into <calibration>,
which kinematics libraries ignore. Every other byte of the URDF is kept. Printed apart: the base link's fitted
registration in the instrument frame and the fitted tool point (the URDF holds neither); motion errors, which a URDF
cannot hold, are named.

example:
  machinedsl export-urdf ur5.fitted.machine --urdf ur5_robot.urdf -o ur5.calibrated.urdf"""


def register(sub) -> None:
    p = sub.add_parser("export-urdf", help="fold a fitted robot's location errors back into its URDF",
                       description="Write the URDF with the fitted machine's location errors in its joint origins.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("fitted", metavar="FITTED.machine")
    p.add_argument("--urdf", required=True, metavar="ROBOT.urdf")
    p.add_argument("-o", "--output", required=True, metavar="CALIBRATED.urdf")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.set_defaults(run=run)


def run(args) -> int:
    from machinedsl import api

    check_writable(args.output, args.force)
    result = api.export_urdf(args.fitted, args.urdf)
    atomic_write(args.output, result.text, args.force)
    print("\n".join(result.lines()))
    print(f"wrote {args.output}")
    return 0
