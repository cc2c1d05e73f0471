"""``machinedsl simulate FILE --plan PLAN -o DATA.csv``: virtual measurements of a machine with known values."""

from __future__ import annotations

import argparse
import sys
import textwrap

from machinedsl import api
from machinedsl.io import check_writable

ORDER = 40

def _plans_help() -> str:
    """The plans' help, one entry of the registry each (a new plan shows here by itself)."""
    plans = api.plans()
    width = max(len(name) for name in plans) + 2
    out = ["plans:"]
    for plan in plans.values():
        lines = textwrap.wrap(plan.help, 100 - width - 2)
        out.append(f"  {plan.name:<{width}}{lines[0]}")
        out += [" " * (width + 2) + line for line in lines[1:]]
    return "\n".join(out)


EPILOG = """the truth:
  The values come from the machine file: every model with known values, e.g.
      EXX = legendre(3) [4.1, -2.0, 0.5]      EC0X = 25      ECC = fourier(1, period=360) [3, 1]
  Models without values count as zero. To make a truth, copy your model and give its
  models values (a fitted file from `machinedsl fit -o` is one). The simulation uses the
  exact error chain (not the first-order model), adds an unknown instrument offset per
  line and measured component (10 um typical; --registered: none), then Gaussian noise
  of --noise um (um for positions and readings, urad for angles).

examples:
  machinedsl simulate truth.machine --plan grid -o tracker.csv --noise 0.5 --seed 1
  machinedsl simulate truth.machine --plan iso230-2 --axis X --points 21 -o x.csv
  machinedsl simulate truth.machine --poses next.csv -o filled.csv --seed 2
  machinedsl simulate truth.machine --plan iso230-2 --axis X --reading errors -o x.csv
  machinedsl plan truth.machine --iso230-3 spindle -o warmup_plan.csv
  machinedsl simulate truth.machine --poses warmup_plan.csv --temperatures profile.csv -o warmup.csv"""


def register(sub) -> None:
    p = sub.add_parser("simulate", help="virtual measurements from a machine with known values",
                       description="Simulate measurements of a machine whose error values are known (the truth "
                                   "is the file's values), with instrument offsets and Gaussian noise.",
                       epilog=_plans_help() + "\n\n" + EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", metavar="FILE.machine", help="the truth: a machine file with known values")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--plan", choices=tuple(api.plans()), help="what to measure (see below)")
    what.add_argument("--poses", metavar="NEXT.csv", help="fill the value cells of a planned measurement file "
                      "(machinedsl plan -o NEXT.csv): each row's sigma column is its noise, --noise where none")
    p.add_argument("-o", "--output", required=True, metavar="DATA.csv", help="the CSV to write")
    p.add_argument("--noise", type=float, default=1.0, help="σ of the Gaussian noise, um (default 1.0)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0): same seed, same file")
    p.add_argument("--points", type=int, default=None, help="points per axis / line / circle (plan default)")
    p.add_argument("--runs", type=int, default=5, help="runs (iso230-2, runs; default 5)")
    p.add_argument("--duration", type=float, default=3600.0, help="seconds covered by plan runs (3600)")
    p.add_argument("--axis", default=None, help="iso230-2: only this linear axis")
    p.add_argument("--radius", type=float, default=None, help="circles: ballbar radius in length units")
    p.add_argument("--registered", action="store_true", help="absolute data: no instrument offsets")
    p.add_argument("--reading", default=None, metavar="KIND",
                   help="simulate this reading kind at the plan's poses (an installed kind of the machinedsl.readings "
                        "entry points: errors, points, or an outside instrument's; docs/identify.md)")
    p.add_argument("--temperatures", metavar="PROFILE.csv",
                   help="the sensors' values over time (t, s, and one column per sensor of the truth), interpolated "
                        "onto the readings' times and written as the data's temperature columns: a timed plan or "
                        "--poses of one (plan --iso230-3 TEST; docs/thermal.md)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.set_defaults(run=run)


def run(args) -> int:
    check_writable(args.output, args.force)
    result = api.simulate(args.file, args.plan, args.noise, args.seed, points=args.points, runs=args.runs,
                          duration=args.duration, axis=args.axis, radius=args.radius, registered=args.registered,
                          poses=args.poses, reading=args.reading, temperatures=args.temperatures)
    print(result.write(args.output, args.force), file=sys.stderr)
    return 0
