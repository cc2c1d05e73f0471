"""``machinedsl models``: the installed error-term models and what their values mean."""

from __future__ import annotations

import argparse
import json
from importlib.metadata import entry_points

from machinedsl.terms import GROUP, available_models

ORDER = 90


def register(sub) -> None:
    p = sub.add_parser(
        "models", help="list the installed error-term models and what their values mean",
        description="List the error-term models installed (built-ins and plugins of the entry-point group "
                    f"'{GROUP}'): their arguments, parameters and the meaning of known values `[...]`. Every model "
                    "also takes of=AXIS, to make it a function of another axis.",
        epilog="example:\n  machinedsl models --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(run=run)


def run(args) -> int:
    models = available_models()
    origin = {ep.name: ep.value for ep in entry_points(group=GROUP)}
    rows = [{"name": name, "signature": m.signature, "summary": m.summary, "values": m.meaning,
             "keywords": list(m.keywords) + ["of"], "plugin": origin.get(name, "built-in")}
            for name, m in sorted(models.items())]
    if args.json:
        print(json.dumps(rows, indent=2, ensure_ascii=False))
        return 0
    print(f"error-term models ({len(rows)} installed; every model also takes of=AXIS):\n")
    for row in rows:
        print(f"  {row['signature']:<34} {row['summary']}")
        print(f"  {'':<34} values: {row['values']}")
        print(f"  {'':<34} from:   {row['plugin']}\n")
    return 0
