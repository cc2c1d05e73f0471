"""``machinedsl iso230-2 DATA.csv --axis X``: ISO 230-2:2014 positioning statistics from bidirectional runs."""

from __future__ import annotations

import argparse
import json

import numpy as np

from machinedsl.errors import MachineDSLError

ORDER = 70
COMPONENTS = {"X": "ex", "Y": "ey", "Z": "ez", "A": "ea", "B": "eb", "C": "ec"}


def register(sub) -> None:
    p = sub.add_parser(
        "iso230-2", help="ISO 230-2 positioning statistics (A, R, B, E, M) of one axis",
        description="ISO 230-2:2014 statistics from bidirectional runs of one axis: per target the mean "
                    "deviations up and down, their standard uncertainties, reversal B_i and repeatability R_i; "
                    "for the axis A, A_up, A_down, R, R_up, R_down, B, B_mean, E, E_up, E_down, M (um, or the "
                    "component's unit). The CSV has the axis column (target positions), the deviation column "
                    "(measured minus target), optionally dir_<AXIS> (+1 up, -1 down; otherwise inferred from the "
                    "order of the targets within each run) and a run column.",
        epilog="examples:\n  machinedsl iso230-2 laser_x.csv --axis X\n"
               "  machinedsl iso230-2 laser_x.csv --axis X --component ex --run run --json --plot x.png",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("data", metavar="DATA.csv")
    p.add_argument("--axis", required=True, help="axis column (target positions)")
    p.add_argument("--component", help="deviation column (default: ex/ey/ez/ea/eb/ec after the axis letter)")
    p.add_argument("--run", dest="run_column", default="run", metavar="COLUMN", help="run-id column (default: run, if present)")
    p.add_argument("--json", action="store_true", help="print the values as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="write the ISO 230-2 chart")
    p.add_argument("--force", action="store_true", help="overwrite the plot file")
    p.set_defaults(run=run)


def run(args) -> int:
    from machinedsl.compensate._csv import read_table
    from machinedsl.compensate.iso230_2 import KEYS, infer_directions, plot, statistics
    from machinedsl.io import check_writable

    table = read_table(args.data)
    component = args.component or COMPONENTS.get(args.axis.upper(), "ex")
    for name in (args.axis, component):
        if name not in table.columns:
            raise MachineDSLError(f"{args.data}: no column {name!r} (the header is {', '.join(table.header)})")
    if args.plot:
        check_writable(args.plot, args.force)
    runs = table.columns.get(args.run_column)
    if args.run_column != "run" and runs is None:
        raise MachineDSLError(f"{args.data}: no run column {args.run_column!r}")
    positions = table.columns[args.axis]
    dcol = f"dir_{args.axis}"
    if dcol in table.columns:
        directions = table.columns[dcol]
        if not np.all(np.isin(directions, (-1.0, 1.0))):
            raise MachineDSLError(f"{args.data}: column {dcol} must hold +1 or -1")
    else:
        directions = infer_directions(positions, runs)
    result = statistics(positions, table.columns[component], directions)
    if args.plot:
        plot(result, args.plot, args.axis)
    if args.json:
        print(json.dumps(result.as_dict(), indent=2))
        return 0
    print(f"ISO 230-2:2014, axis {args.axis}, deviation {component}, {len(result.targets)} targets")
    print(f"  {'target':>10} {'x_up':>8} {'x_down':>8} {'s_up':>7} {'s_down':>7} {'B_i':>8} {'R_i':>7}")
    for t in result.targets:
        print(f"  {t.position:10.3f} {t.mean_up:8.3f} {t.mean_down:8.3f} {t.s_up:7.3f} {t.s_down:7.3f} "
              f"{t.B:8.3f} {t.R:7.3f}")
    print("  " + "  ".join(f"{k} = {getattr(result, k):.3f}" for k in KEYS))
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
