"""``machinedsl iso230-2 DATA.csv --axis X``: ISO 230-2:2014 positioning statistics from bidirectional runs."""

from __future__ import annotations

import argparse
import json

ORDER = 70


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
    from machinedsl import api
    from machinedsl.io import check_writable

    if args.plot:
        check_writable(args.plot, args.force)
    result = api.iso230_2(args.data, args.axis, args.component, args.run_column)
    if args.plot:
        result.write_plot(args.plot)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
        return 0
    print("\n".join(result.lines()))
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
