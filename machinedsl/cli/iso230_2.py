"""``machinedsl iso230-2 DATA.csv --axis X``: ISO 230-2:2014 positioning statistics from bidirectional runs."""

from __future__ import annotations

import argparse
import json

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.measure.columns import LABELS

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
    from machinedsl.compensate.iso230_2 import KEYS, infer_directions, plot, statistics
    from machinedsl.io import check_writable
    from machinedsl.measure.table import read_table

    table = read_table(args.data, label_columns=tuple(dict.fromkeys((*LABELS, args.run_column))), empty=True)
    component = args.component or COMPONENTS.get(args.axis.upper(), "ex")
    at = f"{args.data}:{table.header_line}"
    for name in (args.axis, component):
        if name not in table.columns:
            raise MachineDSLError(f"{at}: no column {name!r} (the header is {', '.join(table.header)})")
    if args.plot:
        check_writable(args.plot, args.force)
    if args.run_column != "run" and args.run_column not in table.labels:
        raise MachineDSLError(f"{at}: no run column {args.run_column!r}")
    rows = _rows(table, args.axis, component, f"{args.data}")
    runs = table.labels[args.run_column][rows] if args.run_column in table.labels else None
    positions = table.columns[args.axis][rows]
    dcol = f"dir_{args.axis}"
    if dcol in table.columns:
        directions = table.columns[dcol][rows]
        bad = np.flatnonzero(~np.isin(directions, (-1.0, 1.0)))
        if len(bad):
            raise MachineDSLError(f"{args.data}:{table.file_lines[rows][bad[0]]}: column {dcol} must hold +1 or -1")
    else:
        directions = _named(args.data, infer_directions, positions, runs)
    result = _named(args.data, statistics, positions, table.columns[component][rows], directions)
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


def _rows(table, axis: str, component: str, name: str) -> np.ndarray:
    """The rows of one ISO 230-2 test: where the deviation is given (a file of several axes' lines, as
    ``simulate --plan iso230-2`` writes, gives each line's own component) and, with a ``line`` column naming the
    axis, that line's rows. Empty axis cells are refused."""
    given = np.isfinite(table.columns[component])
    lines = table.labels.get("line")
    if lines is not None and np.any(given & (lines == axis)):
        given &= lines == axis
    rows = np.flatnonzero(given)
    if not len(rows):
        raise MachineDSLError(f"{name}: no row gives {component}")
    empty = rows[~np.isfinite(table.columns[axis][rows])]
    if len(empty):
        raise MachineDSLError(f"{name}:{table.file_lines[empty[0]]}: column {axis}: empty cell — every row needs "
                              "its target position")
    return rows


def _named(name: str, function, *args):
    """``function(*args)``; a refusal of the data names the file it is about."""
    try:
        return function(*args)
    except MachineDSLError as err:
        raise MachineDSLError(f"{name}: {err}") from None
