"""``machinedsl models``: the installed error-term models and what their values mean."""

from __future__ import annotations

import argparse
import json

ORDER = 90


def register(sub) -> None:
    p = sub.add_parser(
        "models", help="list the installed error-term models and what their values mean",
        description="List the error-term models installed (built-ins and plugins of the entry-point group "
                    "'machinedsl.terms'): their arguments, parameters and the meaning of known values `[...]`. Every model "
                    "also takes of=AXIS, to make it a function of another axis.",
        epilog="example:\n  machinedsl models --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(run=run)


def run(args) -> int:
    from machinedsl import api

    result = api.models()
    if args.json:
        print(json.dumps(result.to_dict(), indent=2, ensure_ascii=False))
        return 0
    print("\n".join(result.lines()))
    return 0
