"""``machinedsl gen FILE --target NAME``: compensation code from templates (target plugins)."""

from __future__ import annotations

import argparse
from pathlib import Path

from machinedsl.errors import MachineDSLError
from machinedsl.io import atomic_write, check_writable
from machinedsl.language import load_machine
from machinedsl.targets import GenOptions, available_targets

ORDER = 30

EPILOG = """examples:
  machinedsl gen --list-targets
  machinedsl gen vmc3.fitted.machine --target c -o gen/c
  machinedsl gen vmc3.machine --target c --float --runtime-params -o gen/c
  machinedsl gen vmc3.fitted.machine --target fanuc --program 9100 -o gen/fanuc

Error-parameter values come from the file (a fitted file has them all); a parameter without a value is an
error unless --runtime-params makes the parameters an argument of the generated functions."""


def register(sub) -> None:
    p = sub.add_parser("gen", help="generate compensation code (python, c, linuxcnc, fanuc, ...)",
                       description="Generate the error model and compensated commands of a machine as code for a "
                                   "target: python (numpy), c (C99), linuxcnc (rs274ngc subs), fanuc (Macro B), "
                                   "linuxcnc-hal (HAL component) or any installed target plugin.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", metavar="FILE.machine", nargs="?")
    p.add_argument("--target", "-t", metavar="NAME", help="target name (see --list-targets)")
    p.add_argument("-o", "--output", metavar="DIR", default=".", help="output folder (default: .)")
    p.add_argument("--float", dest="float32", action="store_true", help="single precision throughout (C targets)")
    p.add_argument("--runtime-params", action="store_true",
                   help="error-model parameters as an argument of the generated functions (load calibration at start-up)")
    p.add_argument("--program", type=int, default=9100, metavar="N", help="Fanuc program number O<N> (default 9100)")
    p.add_argument("--tol", type=float, default=0.5, metavar="UM", help="table targets: interpolation tolerance, um")
    p.add_argument("--order", type=int, choices=(1, 2), default=2,
                   help="code targets: 2 (default) adds the second-order terms of the chain (remainder ~1e-6 um at "
                        "50 um / 50 urad), 1 is first order only (about 2.5x fewer operations, remainder ~1e-2 um)")
    p.add_argument("--list-targets", action="store_true", help="list the installed targets and exit")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.set_defaults(run=run)


def list_targets() -> int:
    targets = available_targets()
    width = max((len(n) for n in targets), default=0)
    for name, target in targets.items():
        print(f"{name:<{width}}  {target.summary}")
    return 0


def run(args) -> int:
    if args.list_targets:
        return list_targets()
    if not args.file or not args.target:
        raise MachineDSLError("give a machine file and --target NAME (machinedsl gen --list-targets shows the targets)")
    targets = available_targets()
    if args.target not in targets:
        raise MachineDSLError(f"unknown target {args.target!r} — installed: {', '.join(targets)}")
    if not 1 <= args.program <= 9999:
        raise MachineDSLError(f"--program {args.program}: a Fanuc program number is 1 .. 9999")
    machine = load_machine(args.file)
    options = GenOptions(float32=args.float32, runtime_params=args.runtime_params, program=args.program, tol=args.tol,
                         order=args.order)
    files = targets[args.target].render(machine, options)
    folder = Path(args.output)
    for name in sorted(files):
        check_writable(folder / name, args.force)  # refuse before writing anything
    for name in sorted(files):
        path = atomic_write(folder / name, files[name], force=args.force)
        print(f"wrote {path}")
    return 0
