"""``machinedsl fmt FILE.machine``: print a machine file in canonical layout, keeping every comment."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from machinedsl.errors import MachineDSLError
from machinedsl.io import atomic_write

ORDER = 15

EPILOG = """examples:
  machinedsl fmt machines/vmc3.machine                 # print the canonical layout
  machinedsl fmt my.machine -o tidy.machine            # write it to a new file (--force to overwrite)
  machinedsl fmt --in-place my.machine other.machine   # rewrite the files themselves
  machinedsl fmt --check machines/*.machine            # exit 1 if any file is not in canonical layout

exit codes: 0 formatted (or already canonical), 1 --check found a file to reformat, 2 bad input."""


def register(sub) -> None:
    p = sub.add_parser(
        "fmt", help="print a .machine file in canonical layout (comments kept)",
        description="Print a machine file in canonical layout: 4-space indentation, one statement per line, "
                    "errors blocks, aligned axis columns and comments, normalised spacing. Every comment is "
                    "kept; the result is checked to parse to the same model before anything is written.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("files", nargs="+", metavar="FILE.machine")
    where = p.add_mutually_exclusive_group()
    where.add_argument("-o", "--output", metavar="OUT", help="write the result to OUT (one input file only)")
    where.add_argument("--in-place", action="store_true", help="rewrite each input file (only if it changes)")
    where.add_argument("--check", action="store_true",
                       help="write nothing; exit 1 if a file is not in canonical layout")
    p.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    p.set_defaults(run=run)


def _raw_text(path: str) -> str | None:
    """The file exactly as stored (BOM, CRLF and all), or None when it is not UTF-8 (never canonical)."""
    try:
        return Path(path).read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError):
        return None


def run(args) -> int:
    from machinedsl import api

    if args.output and len(args.files) != 1:
        raise MachineDSLError("-o takes exactly one input file")
    to_reformat = []
    for path in args.files:
        formatted = api.fmt(Path(path))
        changed = _raw_text(path) != formatted
        if args.check:
            if changed:
                to_reformat.append(path)
        elif args.in_place:
            if changed:
                atomic_write(path, formatted, force=True)  # --in-place is the explicit request to overwrite
                print(f"reformatted {path}", file=sys.stderr)
        elif args.output:
            atomic_write(args.output, formatted, force=args.force)
        else:
            sys.stdout.write(formatted)
    for path in to_reformat:
        print(f"{path}: not in canonical layout (machinedsl fmt --in-place {path} rewrites it)", file=sys.stderr)
    return 1 if to_reformat else 0
