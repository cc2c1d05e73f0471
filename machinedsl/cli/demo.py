"""``machinedsl demo [-o DIR]``: the whole loop on a bundled example, narrated."""

from __future__ import annotations

import argparse

ORDER = 90


def register(sub) -> None:
    p = sub.add_parser("demo", help="the whole loop on a bundled example: fit, diagnose, fix, refit, generate",
                       description="Simulate a laser-tracker grid of a machine that has an X–Y squareness error "
                                   "its model lacks; fit; let diagnose name the missing effect; add its snippet "
                                   "to a copy of the model; refit down to the noise; generate code; write a report.",
                       epilog="example:\n  machinedsl demo -o demo\n  machinedsl demo -o demo --force   "
                              "(run again into the same folder)",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", default="demo", metavar="DIR", help="folder for the files (default: demo)")
    p.add_argument("--force", action="store_true", help="overwrite files from an earlier run")
    p.set_defaults(run=run)


def run(args) -> int:
    from machinedsl import api

    api.demo(args.output, args.force, say=lambda line: print(line, flush=True))
    return 0
