"""``machinedsl check FILE``: validate a machine file, print its tree and error terms."""

from __future__ import annotations

import argparse

ORDER = 10


def register(sub) -> None:
    p = sub.add_parser(
        "check", help="validate a .machine file; print the tree and the error terms",
        description="Validate a machine file. Prints the kinematic tree (bodies, joints, which side — tool or "
                    "workpiece — each axis is on) and the error terms with their parameter counts. Exit 1 if "
                    "the file has errors, each reported as FILE:LINE:COL: what is wrong — what would be right.",
        epilog="example:\n  machinedsl check machines/vmc3.machine",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", metavar="FILE.machine")
    p.set_defaults(run=run, file_error_exit=1)


def run(args) -> int:
    from machinedsl import api

    print("\n".join(api.check(args.file).lines(args.file)))
    return 0
