"""``machinedsl fit FILE DATA``: fit the machine's free error parameters to measurements."""

from __future__ import annotations

import argparse
import json
import sys

from machinedsl.io import atomic_write, check_writable
from machinedsl.language import load_machine

ORDER = 41

EPILOG = """The design matrix comes from the first-order model; instrument offsets (per line and measured
component, DESIGN.md §4) are fitted as nuisances; aliased or unobservable parameters are held at 0 and
reported; the result is refined against the exact error chain. Standard errors are 1 sigma.

examples:
  machinedsl fit machines/vmc3.machine tracker.csv
  machinedsl fit machines/vmc3.machine tracker.csv --json
  machinedsl fit machines/vmc3.machine tracker.csv -o vmc3.fitted.machine
  machinedsl fit machines/vmc3.machine train.csv --test heldout.csv
  machinedsl fit machines/vmc3.machine tracker.csv laser_x.csv ballbar.csv   (one instrument per file)"""


def register(sub) -> None:
    p = sub.add_parser("fit", help="fit the error models to measurements",
                       description="Fit a machine's free error parameters (models without [values]) to a "
                                   "measurement CSV: values, standard errors, identifiability, rms before/after.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", metavar="FILE.machine")
    p.add_argument("data", metavar="DATA.csv", nargs="+", help="one or more measurement files, one instrument each")
    p.add_argument("-o", "--output", metavar="FITTED.machine", help="write the machine with the fitted values")
    p.add_argument("--json", action="store_true", help="print one JSON object (DESIGN.md §5)")
    p.add_argument("--test", metavar="TEST.csv", nargs="+", default=[],
                   help="held-out measurements: the fitted machine is evaluated on them (offsets fitted, nothing "
                        "of the machine) and printed beside the training data")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.set_defaults(run=run)


def run(args) -> int:
    from machinedsl.identify.fit import fit
    from machinedsl.identify.fitted_file import fitted_text, read_original
    from machinedsl.identify.summary import fit_table
    from machinedsl.measure import read_measurement_files

    if args.output:
        check_writable(args.output, args.force)
    machine = load_machine(args.file)
    meas = read_measurement_files(args.data, machine)
    for warning in (w for m in meas for w in m.warnings):  # the data's own problems, said before any result
        print(f"warning: {warning}", file=sys.stderr)
    result = fit(machine, meas)
    text = fitted_text(result, read_original(args.file))
    if args.output:
        atomic_write(args.output, text, args.force)
    held_out = None
    if args.test:
        from machinedsl.identify.evaluate import evaluate, side_by_side
        from machinedsl.language import parse_machine

        fitted = parse_machine(text, args.output or args.file)
        tests = read_measurement_files(args.test, fitted)
        for warning in (w for test in tests for w in test.warnings):
            print(f"warning: {warning}", file=sys.stderr)
        held_out = evaluate(fitted, list(meas) + tests)
    if args.json:
        out = result.to_json()
        if held_out is not None:
            files = held_out.to_json()["files"]
            out["train"], out["test"] = files[:len(meas)], files[len(meas):]
        print(json.dumps(out, indent=2, allow_nan=False, default=_nan_safe))
    else:
        print("\n".join(fit_table(result)))
        if held_out is not None:
            print("\n" + "\n".join(side_by_side(held_out, len(meas))))
        if args.output:
            print(f"\nwrote {args.output}")
    if not args.json:
        sys.stdout.flush()
    return 0


def _nan_safe(value):
    return None
