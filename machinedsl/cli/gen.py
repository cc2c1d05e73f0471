"""``machinedsl gen FILE --target NAME [target options]``: compensation code from templates (target plugins).

Each target owns its options (``Target.Options``, a frozen dataclass): the command line is built from its
fields once ``--target`` is known, so ``gen --target NAME --help`` lists exactly that target's options and files.
"""

from __future__ import annotations

import argparse
import textwrap
from pathlib import Path

from machinedsl.errors import MachineDSLError

ORDER = 30

EPILOG = """examples:
  machinedsl gen --list-targets
  machinedsl gen --target fanuc --help          # the options and files of one target
  machinedsl gen vmc3.fitted.machine --target c -o gen/c
  machinedsl gen vmc3.machine --target c --float --runtime-params -o gen/c
  machinedsl gen vmc3.fitted.machine --target fanuc --program 9100 -o gen/fanuc
  machinedsl gen trt_gear5.fitted.machine --target rt-buffer --grid 24,20,16 --at A=0,C=90 -o buffer

Error-parameter values come from the file (a fitted file has them all); a parameter without a value is an
error unless --runtime-params (code targets) makes the parameters an argument of the generated functions."""

DESCRIPTION = textwrap.fill(
    "Generate the error model and compensated commands of a machine as code for a target: python (numpy), c (C99), "
    "linuxcnc (rs274ngc subs), fanuc (Macro B), linuxcnc-hal (HAL component), controller tables, or any installed "
    "target plugin. Every target has options of its own: machinedsl gen --target NAME --help lists them.", 100)


def register(sub) -> None:
    # every argument is taken verbatim (no option prefix) and parsed in ``run`` once the target, and so the
    # target's options, are known
    p = sub.add_parser("gen", help="generate compensation code (python, c, linuxcnc, fanuc, ...)", add_help=False,
                       prefix_chars="\0", description=DESCRIPTION)
    p.add_argument("argv", nargs="*")
    p.set_defaults(run=run)


def build_parser(target=None) -> argparse.ArgumentParser:
    """The full ``gen`` command line; with a target, its options in a group of their own and its files."""
    epilog = EPILOG
    if target is not None:
        epilog = f"files of target {target.name}: {', '.join(target.files) or '(not declared)'}\n\n{EPILOG}"
    p = argparse.ArgumentParser(prog="machinedsl gen", description=DESCRIPTION, epilog=epilog, add_help=False,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-h", "--help", action="store_true",
                   help="show this help and exit (with --target NAME: that target's options too)")
    p.add_argument("file", metavar="FILE.machine", nargs="?")
    p.add_argument("--target", "-t", metavar="NAME", help="target name (see --list-targets)")
    p.add_argument("-o", "--output", metavar="DIR", default=".", help="output folder (default: .)")
    p.add_argument("--list-targets", action="store_true", help="list the installed targets and exit")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    if target is not None:
        from machinedsl.targets.options import add_arguments

        group = p.add_argument_group(f"options of target {target.name}", target.summary)
        add_arguments(group, target.Options)
    return p


def list_targets(targets: dict) -> int:
    width = max((len(n) for n in targets), default=0)
    for name, target in targets.items():
        print(f"{name:<{width}}  {target.summary}")
    return 0


def chosen_target(argv: list[str]):
    """The target named by ``--target`` in ``argv`` (None without one); an unknown name is refused."""
    first = argparse.ArgumentParser(add_help=False)
    first.add_argument("--target", "-t")
    name = first.parse_known_args(argv)[0].target
    if name is None:
        return None, {}
    from machinedsl import api

    targets = api.targets()
    if name not in targets:
        raise MachineDSLError(f"unknown target {name!r} — installed: {', '.join(targets)}")
    return targets[name], targets


def run(args) -> int:
    from machinedsl import api

    target, targets = chosen_target(args.argv)
    parser = build_parser(target)
    ns = parser.parse_args(args.argv)
    if ns.help:
        parser.print_help()
        return 0
    if ns.list_targets:
        return list_targets(api.targets())
    if not ns.file or target is None:
        raise MachineDSLError("give a machine file and --target NAME (machinedsl gen --list-targets shows the targets)")
    from machinedsl.targets.options import from_arguments

    result = api.gen(ns.file, target.name, from_arguments(target.Options, ns))
    for path in result.write(Path(ns.output), ns.force):
        print(f"wrote {path}")
    return 0
