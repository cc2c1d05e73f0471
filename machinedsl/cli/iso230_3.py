"""``machinedsl iso230-3 DATA.csv``: ISO 230-3:2020 thermal-test figures (drift per direction, relation to the
temperatures)."""

from __future__ import annotations

import argparse
import json

ORDER = 71


def register(sub) -> None:
    p = sub.add_parser(
        "iso230-3", help="ISO 230-3 thermal-test figures: drift per direction, ETVE, slope per K of each temperature",
        description="ISO 230-3:2020 figures of a thermal test (the tool at fixed poses read again and again: a "
                    "five-point test of a test mandrel, a tracker at fixed poses, the targets of a linear-axis duty "
                    "cycle) with the time t (s) of each reading and the temperatures logged with it. Per pose and "
                    "measured direction (ex ey ez: the displacements X, Y, Z in um; ea eb ec: the tilts A, B, C in "
                    "urad; converted from the file's '# units:' line): the range over the test, the largest drift "
                    "from the first reading and when, the drift at the end; the ETVE (the largest range of each "
                    "direction); and per temperature the least-squares slope (um/K, urad/K), the correlation r and "
                    "the temperature's range. Which columns are temperatures: the sensors of --machine when given; "
                    "else the file's '# sensor:' lines; else the columns named T_* (docs/thermal.md). Every other "
                    "column that is not a measurement-file column is the pose.",
        epilog="examples:\n  machinedsl iso230-3 spindle_warmup.csv\n"
               "  machinedsl iso230-3 spindle_warmup.csv --machine vmc3_thermal.machine --json\n"
               "  machinedsl iso230-3 etve.csv --plot etve.png\n\n"
               "in the CSV (before the header), when the temperature columns are not named T_*:\n"
               "  # sensor: spindle \"spindle housing\" unit degC\n"
               "  # sensor: bed unit degC\n"
               "  X,Y,Z,t,ex,ey,ez,ea,eb,spindle,bed",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("data", metavar="DATA.csv")
    p.add_argument("--machine", metavar="FILE.machine",
                   help="the machine whose sensors are the temperature columns (and whose axes and params the pose)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="write the drift of each direction against time, the "
                                                      "temperatures on a second axis")
    p.add_argument("--force", action="store_true", help="overwrite the plot file")
    p.set_defaults(run=run)


def run(args) -> int:
    from machinedsl import api
    from machinedsl.io import check_writable

    if args.plot:
        check_writable(args.plot, args.force)
    result = api.iso230_3(args.data, args.machine)
    if args.plot:
        result.write_plot(args.plot)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2, allow_nan=False))
        return 0
    print("\n".join(result.lines()))
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
