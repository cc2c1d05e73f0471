"""``machinedsl diagnose FILE DATA``: what the model misses, ranked, with the line to add."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from machinedsl.errors import MachineDSLError
from machinedsl.io import atomic_write

ORDER = 42

EPILOG = """After fitting the model, every candidate effect (ISO terms the model lacks, backlash, drift,
thermal growth, cyclic errors of the usual pitches and of the residuals' strongest period, higher
orders) is scored against the residuals by a score test, with alias detection. A candidate is
reported missing when its Bonferroni-corrected p-value < 0.01, its dBIC < -10 and its size > 0.1 x
the noise. Paste its snippet before the machine's closing brace. A machine with sensors also gets
each sensor's candidates (linear at the tool, an axis scale, a lag with its time constant
estimated), held out by blocks of time, and a line saying which sensor explains what
(docs/thermal.md).

examples:
  machinedsl diagnose machines/vmc3.machine tracker.csv
  machinedsl diagnose vmc3t.machine warmup.csv     (a machine with sensors, a file logging them)
  machinedsl diagnose machines/vmc3.machine tracker.csv --json
  machinedsl diagnose machines/kr5.machine poses.csv --verbose   (full expressions of long candidates)
  machinedsl diagnose machines/vmc3.machine tracker.csv --plots plots/"""


def register(sub) -> None:
    p = sub.add_parser("diagnose", help="what the model misses: ranked candidate effects",
                       description="Fit the model, then rank candidate effects against the residuals and say "
                                   "which are missing, with a snippet to add and its physical cause.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", metavar="FILE.machine")
    p.add_argument("data", metavar="DATA.csv", nargs="+", help="one or more measurement files, one instrument each")
    p.add_argument("--json", action="store_true", help="print one JSON object (its fields: docs/identify.md)")
    p.add_argument("--plots", metavar="DIR", help="write the figures (PNG) into DIR: term curves, volumetric map, "
                   "ballbar polar plot, ISO 230-2 chart, residual views")
    p.add_argument("--force", action="store_true", help="overwrite existing plot files")
    p.add_argument("--verbose", action="store_true", help="print long candidates (a robot's gravity moment) with their "
                   "full expression and statement, not their short name (gravity(A2)); --json always has both")
    p.set_defaults(run=run)


def run(args) -> int:
    from machinedsl import api
    from machinedsl.present.progress import Progress

    if args.plots and Path(args.plots).exists() and not Path(args.plots).is_dir():
        raise MachineDSLError(f"--plots {args.plots}: exists and is not a folder")
    machine = api.load(args.file)
    meas = api.read_measurements(args.data, machine)
    for warning in (w for m in meas for w in m.warnings):  # the data's own problems, said before any result
        print(f"warning: {warning}", file=sys.stderr)
    with Progress("diagnose: candidates") as progress:
        d = api.diagnose(machine, meas, progress=progress)
    written = []
    if args.plots:
        for figure in d.figures():  # matplotlib: only when plots are asked for
            written.append(str(atomic_write(Path(args.plots) / figure.name, figure.png, args.force)))
    if args.json:
        out = d.to_dict()
        if written:
            out["plots"] = written
        print(json.dumps(out, indent=2, allow_nan=False, default=lambda v: None))
    else:
        print("\n".join(d.lines(verbose=args.verbose)))
        if written:
            print(f"\nplots: {', '.join(written)}")
    return 0
