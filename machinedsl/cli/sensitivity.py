"""``machinedsl sensitivity FILE``: the influence Δ = ∂E/∂u · u of every error parameter over the workspace (seed 002)."""

from __future__ import annotations

import argparse
import json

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
    from machinedsl import api
    from machinedsl.io import check_writable

    if args.plot:
        check_writable(args.plot, args.force)
    result = api.sensitivity(args.file, args.values, args.over, args.grid)
    if args.plot:
        result.write_plot(args.plot)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
        return 0
    print("\n".join(result.lines(args.top)))
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
