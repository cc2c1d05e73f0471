"""``machinedsl plan FILE [DATA...] -o NEXT.csv``: which standard tests to measure next."""

from __future__ import annotations

import argparse
import json
import sys

from machinedsl.errors import MachineDSLError
from machinedsl.io import atomic_write, check_writable

ORDER = 43

EPILOG = """The tests to choose from: ISO 230-2 lines of each linear axis (the others at rest or at either end),
ISO 230-4 ballbar circles in each plane (the third axis at rest or at either end), ISO 230-6 body
diagonals, a tracker grid, R-test poses (a probe sphere at up to four places, the rotary axes stepped)
and random poses; each with its instrument's typical noise (laser 0.3 um, ballbar 0.5, diagonals 0.5,
tracker 5, R-test 1). Without data: the fewest tests that make every parameter identifiable with the
standard error of its effect within --target um; what no test can identify is named. With data: the
groups diagnose finds (candidates the data cannot tell apart) and the parameters the data leave
aliased, and the fewest tests that tell them apart (whitened smallest singular value per um of effect
>= 5). NEXT.csv holds the chosen tests' poses with empty value cells; measure them (or
`machinedsl simulate TRUTH --poses NEXT.csv -o FILLED.csv`) and give the filled file to fit or
diagnose beside the earlier ones.

Tests are weighed together, not one at a time: when no single test meets a goal, pairs (then triples)
are tried, so two lines that tell a group apart only together are found. A group is told apart when the
chi-square difference between its first candidate (at the size the data show it) and each other member
is at least 5 sigma. Members that no position reading can tell apart are named ("act alike at the
tool"); when no test of the catalogue tells a member apart but a line at another held position, a
straightness line or a circle of another radius would, that test is named and plan exits 1 (a finding).
Exit 0: a plan (or nothing to plan); 1: a goal no test of the catalogue meets; 2: bad input.

--gcode writes a program through the poses, each reached from its dir_<AXIS> after an overtravel of
1 mm / 1 degree; a pose at (or within the overtravel of) the minimum of a range is planned with dir -1
(arriving from inside, moving down), at the maximum with dir +1. `--poses NEXT.csv --gcode NEXT.ngc`
writes the program for a planned file (an edited or earlier one) without planning; a pose whose approach
would start outside its axis range is refused (FILE:LINE), never clamped.

examples:
  machinedsl plan machines/trt_gear5.machine -o next.csv
  machinedsl plan model.machine ballbar.csv -o next.csv --gcode next.ngc --json
  machinedsl plan model.machine --noise tracker-grid=10 --noise circle=1 --max-tests 4 -o next.csv
  machinedsl plan model.machine ballbar.csv --only iso230-2 -o next.csv
  machinedsl plan machines/vmc3.machine --poses next.csv --gcode next.ngc

ISO 230-3 thermal tests (--iso230-3 etve|spindle|linear-axes; docs/thermal.md): the fixed poses of the test read
every --interval s over --duration s (etve 12 h, spindle 8 h, linear-axes 4 h), each row with its time t, the value
cells and one column per sensor of the machine empty; the comment lines say what the machine does between the
readings (at rest; the spindle running the first half; the axis's duty cycle). Five-point test of a test mandrel
(ex ey ez ea eb) at the middle of the travel, or --tracker (ex ey ez at the centre and corners of the linear axes'
box); linear-axes reads --axis at three targets along it (a laser). --at gives the fixed poses.
  machinedsl plan truth.machine --iso230-3 spindle -o warmup_plan.csv
  machinedsl plan truth.machine --iso230-3 etve --duration 86400 --interval 600 --tracker -o etve_plan.csv
  machinedsl plan truth.machine --iso230-3 linear-axes --axis X --at X=-300 --at X=300 -o x_plan.csv
  machinedsl simulate truth.machine --poses warmup_plan.csv --temperatures profile.csv -o warmup.csv"""


def _noise(text: str) -> tuple[str, float]:
    name, eq, value = text.rpartition("=")
    try:
        sigma = float(value)
    except ValueError:
        sigma = float("nan")
    if not eq or not name:
        raise argparse.ArgumentTypeError(f"{text!r}: write TEST=SIGMA (a kind such as circle, or a test's name; um)")
    return name.strip(), sigma


def register(sub) -> None:
    p = sub.add_parser("plan", help="which standard tests to measure next",
                       description="Choose the fewest standard tests (ISO 230-2/-4/-6, tracker, R-test, random poses) "
                                   "that identify every term, or that tell apart what the data cannot.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", metavar="FILE.machine")
    p.add_argument("data", metavar="DATA.csv", nargs="*", help="measurements so far (optional), one instrument each")
    p.add_argument("-o", "--output", metavar="NEXT.csv", help="the planned poses, value cells empty (required unless "
                                                              "--poses)")
    p.add_argument("--poses", metavar="NEXT.csv", help="do not plan: write --gcode for the poses of this planned file")
    p.add_argument("--max-tests", type=int, default=8, metavar="N", help="at most N tests (default 8)")
    p.add_argument("--noise", type=_noise, action="append", default=[], metavar="TEST=SIGMA",
                   help="σ of a kind of test (iso230-2, circle, diagonals, tracker-grid, r-test, random) or of one "
                        "test by name, um; repeatable")
    p.add_argument("--only", metavar="KIND[,KIND...]", help="choose only tests of these kinds (the instruments at "
                                                           "hand: iso230-2, circle, diagonals, tracker-grid, r-test, "
                                                           "random)")
    p.add_argument("--target", type=float, default=1.0, metavar="UM",
                   help="without data: the largest standard error of each parameter's effect, um (default 1)")
    p.add_argument("--gcode", metavar="NEXT.ngc", help="also write a G-code program through the poses")
    p.add_argument("--feed", type=float, default=500.0, help="--gcode feed, length units per minute (500)")
    p.add_argument("--dwell", type=float, default=2.0, help="--gcode dwell at each pose, s (2)")
    p.add_argument("--seed", type=int, default=0, help="layout of irregular targets and random poses (0)")
    thermal = p.add_argument_group("ISO 230-3 thermal tests (see below)")
    thermal.add_argument("--iso230-3", dest="iso230_3", choices=("etve", "spindle", "linear-axes"),
                         help="plan this thermal test instead of choosing tests (no data files)")
    thermal.add_argument("--duration", type=float, default=None, metavar="S",
                         help="--iso230-3: seconds the test lasts (etve 43200, spindle 28800, linear-axes 14400)")
    thermal.add_argument("--interval", type=float, default=300.0, metavar="S",
                         help="--iso230-3: seconds between two readings of a pose (300)")
    thermal.add_argument("--at", action="append", default=[], metavar="AXIS=V,...",
                         help="--iso230-3: a fixed pose (the axes not named at the middle of their range); repeatable")
    thermal.add_argument("--tracker", action="store_true",
                         help="--iso230-3: a tracker reading ex ey ez at fixed poses instead of the five-point test")
    thermal.add_argument("--axis", default=None, help="--iso230-3 linear-axes: the moving axis (the first linear one)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(run=run)


def _program_for_poses(args) -> int:
    """``--poses NEXT.csv --gcode NEXT.ngc``: the program through a planned file's poses, refused (FILE:LINE) where
    an approach would leave an axis range."""
    from machinedsl import api

    if not args.gcode or args.output or args.data:
        raise MachineDSLError("plan --poses NEXT.csv takes --gcode NEXT.ngc and neither -o nor data files: it writes "
                              "the program for poses already planned")
    check_writable(args.gcode, args.force)
    text = api.poses_gcode(args.file, args.poses, args.feed, args.dwell)
    atomic_write(args.gcode, text, args.force)
    if args.json:
        print(json.dumps({"poses": args.poses, "written": [args.gcode]}, indent=2))
    else:
        print(f"wrote {args.gcode} through the poses of {args.poses}")
    return 0


def _thermal_test(args) -> int:
    """``--iso230-3 TEST -o NEXT.csv``: the test's fixed poses with their times (docs/thermal.md)."""
    from machinedsl import api

    if args.data or args.poses or args.gcode or not args.output:
        raise MachineDSLError("plan --iso230-3 TEST takes -o NEXT.csv and neither data files, --poses nor --gcode: "
                              "it writes the fixed poses of the test with their times")
    check_writable(args.output, args.force)
    kinds = {"five-point", "tracker", "laser"}
    unknown = [k for k, _ in args.noise if k not in kinds]
    if unknown:
        raise MachineDSLError(f"--noise {unknown[0]}: with --iso230-3 the instruments are {', '.join(sorted(kinds))}")
    result = api.plan_iso230_3(args.file, args.iso230_3, duration=args.duration, interval=args.interval,
                               at=tuple(args.at), tracker=args.tracker, axis=args.axis, noise=dict(args.noise))
    result.write(args.output, args.force)
    if args.json:
        print(json.dumps(result.to_dict() | {"written": [args.output]}, indent=2, allow_nan=False))
    else:
        print("\n".join(result.lines()))
        print(f"\nwrote {args.output}")
    return 0


def run(args) -> int:
    from machinedsl import api

    if args.iso230_3:
        return _thermal_test(args)
    thermal = [o for o, v in (("--duration", args.duration is not None), ("--at", args.at), ("--tracker", args.tracker),
                              ("--axis", args.axis is not None), ("--interval", args.interval != 300.0)) if v]
    if thermal:
        raise MachineDSLError(f"{thermal[0]} is an option of an ISO 230-3 test: give --iso230-3 etve|spindle|linear-axes")
    if args.poses:
        return _program_for_poses(args)
    if not args.output:
        raise MachineDSLError("plan needs -o NEXT.csv (or --poses NEXT.csv --gcode NEXT.ngc to write the program "
                              "for poses already planned)")
    check_writable(args.output, args.force)
    if args.gcode:
        check_writable(args.gcode, args.force)
    machine = api.load(args.file)
    data = api.read_measurements(list(args.data), machine) if args.data else None
    for warning in (w for m in data or [] for w in m.warnings):
        print(f"warning: {warning}", file=sys.stderr)
    only = tuple(k.strip() for k in args.only.split(",") if k.strip()) if args.only else None
    result = api.plan(machine, data, args.max_tests, dict(args.noise), args.target, args.seed, only)
    code = 1 if result.short else 0  # a goal no test of the catalogue meets is a finding, not bad input
    if not result.tests:
        if args.json:
            print(json.dumps(result.to_dict() | {"written": []}, indent=2, allow_nan=False, default=lambda v: None))
        else:
            print("\n".join(result.lines()))
            print("\nnothing to plan: " + ("the data already meet every goal" if result.goals_met else
                                           "no test of the catalogue adds what these data lack (see above)") +
                  f"; {args.output} not written")
        return code
    gcode = result.gcode_text(args.feed, args.dwell, args.output) if args.gcode else None  # refused before anything is written
    atomic_write(args.output, result.poses_text(), args.force)
    written = [args.output]
    if gcode is not None:
        atomic_write(args.gcode, gcode, args.force)
        written.append(args.gcode)
    if args.json:
        out = result.to_dict()
        out["written"] = written
        print(json.dumps(out, indent=2, allow_nan=False, default=lambda v: None))
    else:
        print("\n".join(result.lines()))
        print(f"\nwrote {', '.join(written)}")
    return code
