"""``machinedsl sensitivity FILE``: the influence Δ = ∂E/∂u · u of every error parameter over the workspace (seed 002)."""

from __future__ import annotations

import argparse
import json

from machinedsl.errors import MachineDSLError
from machinedsl.language import load_machine

ORDER = 75


def register(sub) -> None:
    p = sub.add_parser(
        "sensitivity", help="influence of every error parameter over the workspace, ranked (seed 002)",
        description="For every error parameter u: the influence Δ = ∂E/∂u · u on each error component (ex, ey, ez "
                    "in um; ea, eb, ec in urad) over the workspace — the largest |Δ| and the RMS — ranked by the "
                    "largest position influence, and the sensitivity ∂E/∂u. Points: a grid over the axis ranges "
                    "(--grid N per axis) or --over PLAN.csv (axis columns, optional dir_<AXIS>, t, params). "
                    "Values: the file's, then --values FILE.json; a parameter without a value gets a typical "
                    "magnitude (its term alone peaks at 10 um or 10 urad over the stroke), marked 'typical'.",
        epilog="examples:\n  machinedsl sensitivity machines/ca_head5.machine\n"
               "  machinedsl sensitivity fitted.machine --over points.csv --json --plot influence.png",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", metavar="FILE.machine")
    p.add_argument("--over", metavar="PLAN.csv", help="points to evaluate at (default: a grid over the axis ranges)")
    p.add_argument("--grid", type=int, default=None,
                   help="grid points per axis (default: as many as fit in about 20 000 points, 3 to 21)")
    p.add_argument("--values", metavar="FILE.json", help="error-parameter values by symbol")
    p.add_argument("--top", type=int, default=0, help="print only the first N rows (default: all)")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="write a bar chart of the largest influences")
    p.add_argument("--force", action="store_true", help="overwrite the plot file")
    p.set_defaults(run=run)


def run(args) -> int:
    from machinedsl.compensate.sensitivity import as_json, influences, plot
    from machinedsl.compensate.values import load_values
    from machinedsl.io import check_writable

    machine = load_machine(args.file)
    values = load_values(machine, args.values)
    if args.plot:
        check_writable(args.plot, args.force)
    if args.grid is not None and not 2 <= args.grid <= 50:
        raise MachineDSLError("--grid must be between 2 and 50")
    inputs = None
    if args.over:
        from machinedsl.measure.table import read_table

        table = read_table(args.over)
        allowed = set(machine.axis_names) | {f"dir_{a}" for a in machine.axis_names} | {"t"} | {p.name for p in machine.params}
        missing = [a for a in machine.axis_names if a not in table.columns]
        if missing or table.n_rows == 0:
            raise MachineDSLError(f"{args.over}: needs rows and a column for every axis (missing: {', '.join(missing)})")
        inputs = {k: v for k, v in table.columns.items() if k in allowed}
    from machinedsl.compensate.sensitivity import default_grid_size

    grid = args.grid or default_grid_size(machine)
    rows = influences(machine, values, inputs, grid)
    n_points = len(next(iter(inputs.values()))) if inputs else grid ** len(machine.axis_names)
    if args.plot:
        plot(rows, args.plot, f"{machine.name}: influence of each error parameter over {n_points} points")
    if args.json:
        print(json.dumps(as_json(machine, rows, n_points), indent=2))
        return 0
    shown = rows[: args.top] if args.top > 0 else rows
    print(f"{machine.name}: influence Δ = ∂E/∂u · u over {n_points} points, ranked by max |Δ position|")
    print("  max |Δ| per component (ex ey ez um, ea eb ec urad); source: file/given value, or typical = "
          "a value making the term peak at 10 um / 10 urad")
    print(f"  {'rank':>4} {'parameter':<14} {'value':>11} {'unit':<10} {'source':<8} {'|dpos|':>8} {'|drot|':>8}  "
          + " ".join(f"{c:>7}" for c in ("ex", "ey", "ez", "ea", "eb", "ec")))
    for rank, r in enumerate(shown, start=1):
        print(f"  {rank:>4} {r.symbol:<14} {r.value:>11.4g} {r.unit:<10} {r.source:<8} {r.max_position:8.3f} "
              f"{r.max_orientation:8.3f}  " + " ".join(f"{v:7.3f}" for v in r.max)
              + ("  (nonlinear model: linearised, not an error size)" if not r.linear else ""))
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
