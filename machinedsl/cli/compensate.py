"""``machinedsl compensate FILE``: corrected commands for points (--points) or a rewritten G-code program (--gcode)."""

from __future__ import annotations

import argparse
import math
import sys

ORDER = 60

EPILOG = """examples:
  machinedsl compensate fitted.machine --points intended.csv -o commands.csv
  machinedsl compensate fitted.machine --points intended.csv -o commands.csv --orientation
  machinedsl compensate fitted.machine --gcode part.ngc -o part_comp.ngc --tol 0.5
  machinedsl compensate fitted.machine --gcode part.ngc -o part_comp.ngc --start X=0,Y=0,Z=-300
  machinedsl compensate fitted.machine --gcode part.ngc -o part_comp.ngc --g28 X=0,Y=0,Z=0
  machinedsl compensate fitted.machine --gcode part.ngc -o part_comp.ngc --tool-table tool.tbl --parameters sim.var
  machinedsl compensate fitted.machine --gcode part.ngc -o part_comp.ngc --interpreter own --start X=0,Y=0,Z=0
  machinedsl compensate vmc3t.fitted.machine --gcode part.ngc -o part_comp.ngc --sensors T_spindle=31.5,T_bed=20.4
  machinedsl compensate fitted.machine --gcode O1001.nc -o O1001c.nc --dialect fanuc --parameters offsets.csv --tool-table t.csv

The error values come from the machine file (known values, e.g. a file written by `machinedsl fit -o`)
and --values FILE.json ({"EXX_a1": 2.5, ...}, term units). Every parameter needs a value."""


def register(sub) -> None:
    p = sub.add_parser(
        "compensate", help="corrected axis commands for points, or a compensated G-code program",
        description="Compensate the machine's modelled errors. --points IN.csv (axis columns of intended "
                    "positions, optional dir_<AXIS>, t and param columns; # comment lines) writes the corrected "
                    "commands: by default the position through the linear axes (exact model, fixed-point "
                    "iteration to 1e-6 um); --orientation corrects position and orientation over all axes "
                    "(damped Jacobian pseudo-inverse, seed 000 eq. 33-35) and reports the poses where it had to "
                    "limit the correction. --gcode IN.nc rewrites G0/G1/G2/G3 moves with corrected absolute "
                    "targets, splitting arcs and long moves so that the path stays within --tol um.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", metavar="FILE.machine")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--points", metavar="IN.csv", help="intended positions (axis columns by name)")
    src.add_argument("--gcode", metavar="IN.nc", help="G-code program to rewrite")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output file (.csv or .nc)")
    p.add_argument("--inverse-errors", action="store_true",
                   help="with --points: seed 001's offline compensation, the chain with every error transform "
                        "inverted (eq. 11), solved for the axis commands")
    p.add_argument("--single-step", action="store_true",
                   help="with --orientation: one pseudo-inverse step q' = q - J+ e (seed 000 eq. 35's dosage), "
                        "no iteration")
    p.add_argument("--orientation", action="store_true",
                   help="correct position and orientation over all axes (default: position, through the linear axes)")
    p.add_argument("--model", choices=("exact", "first-order"), default="exact",
                   help="model of the actual pose (default: exact)")
    p.add_argument("--values", metavar="FILE.json", help="error-parameter values by symbol (override the file's)")
    p.add_argument("--tol", type=float, default=0.5, help="G-code: path tolerance, um (default 0.5)")
    p.add_argument("--start", metavar="X=..,Y=..", type=_name_values("--start", axes=True), default={},
                   help="G-code: axis positions where the program starts, mm and degrees (an axis is unknown "
                        "until the program or this option gives it; a move that needs an unknown one is refused)")
    p.add_argument("--g28", metavar="X=..,Y=..", type=_name_values("--g28", axes=True), default={},
                   help="G-code: the G28 reference position, mm and degrees (LinuxCNC parameters 5161..5169); "
                        "without it an axis is unknown after G28")
    p.add_argument("--interpreter", choices=("auto", "linuxcnc", "own"), default="auto",
                   help="G-code: who reads the program (default auto: LinuxCNC's interpreter where it is installed, "
                        "which expands subroutines, parameters, cycles and offsets; own: the plain subset, see "
                        "docs/compensation.md)")
    p.add_argument("--dialect", choices=("auto", "fanuc", "haas", "linuxcnc"), default="auto",
                   help="G-code: the program's dialect (default auto: fanuc when a line is a program number such as "
                        "O1001 or the program calls M98/M99, else linuxcnc). fanuc and haas are read by the own "
                        "Fanuc/Haas reader, which expands M98 subprograms and G68 and keeps G54../G43 H for the "
                        "controller: see docs/compensation.md, \"Fanuc and Haas programs\"")
    p.add_argument("--tool-table", metavar="FILE",
                   help="G-code: LinuxCNC's tool table for the interpreter (tool lengths of G43, diameters of G41); "
                        "fanuc/haas: a CSV H,length_mm[,wear_mm]")
    p.add_argument("--parameters", metavar="FILE",
                   help="G-code: LinuxCNC's parameter file for the interpreter (work offsets, G28/G30 positions); "
                        "without it every parameter is 0. fanuc/haas: a CSV register,X_mm,Y_mm,Z_mm with rows G54.., "
                        "G54.1 P<n>, EXT, G28 (reference position), M6 (tool-change position), G73/G83 (peck retract d)")
    p.add_argument("--sensors", metavar="NAME=..,NAME=..", type=_name_values("--sensors", axes=False), default={},
                   help="G-code, a machine whose terms depend on sensors: the temperatures the program will run at "
                        "(each sensor's unit), held for the whole program and said before its first move, e.g. "
                        "T_spindle=31.5,T_bed=20.4 (docs/thermal.md)")
    p.add_argument("--force", action="store_true", help="overwrite the output file")
    p.set_defaults(run=run)


def _name_values(option: str, axes: bool):
    """An argparse type: ``X=10,Y=0`` -> {"X": 10.0, "Y": 0.0} (axes: letters, upper-cased) or
    ``T_spindle=31.5,T_bed=20.4`` (sensors: names as declared); finite numbers, each name once."""
    example = "X=0,Y=0,Z=-300" if axes else "T_spindle=31.5,T_bed=20.4"

    def parse(text: str) -> dict[str, float]:
        out = {}
        for item in filter(None, (part.strip() for part in text.split(","))):
            name, sep, value = item.partition("=")
            name = name.strip().upper() if axes else name.strip()
            try:
                number = float(value)
            except ValueError:
                number = float("nan")
            if not sep or not (name.isalpha() if axes else name.isidentifier()) or not math.isfinite(number) \
                    or name in out:
                raise argparse.ArgumentTypeError(f"{item!r}: write {'AXIS' if axes else 'SENSOR'}=NUMBER once "
                                                 f"each, e.g. {example}")
            out[name] = number
        return out

    parse.__name__ = option
    return parse


def run(args) -> int:
    from machinedsl import api
    from machinedsl.errors import MachineDSLError
    from machinedsl.io import check_writable

    if args.gcode:
        result = api.compensate_gcode(args.file, args.gcode, args.values, tol=args.tol, model=args.model,
                                      orientation=args.orientation, start=args.start, g28=args.g28,
                                      output=args.output, force=args.force, interpreter=args.interpreter,
                                      tool_table=args.tool_table, parameters=args.parameters,
                                      dialect=args.dialect, sensors=args.sensors)
        for warning in result.warnings():
            print(f"warning: {warning}", file=sys.stderr)
        print("\n".join(result.lines()))
        return 0
    if args.sensors:
        raise MachineDSLError("--sensors is for --gcode: with --points give each point's temperatures as columns "
                              "named after the sensors (docs/thermal.md)")
    check_writable(args.output, args.force)
    result = api.compensate_points(args.file, args.points, args.values, orientation=args.orientation,
                                   model=args.model, single_step=args.single_step, inverse_errors=args.inverse_errors)
    print("\n".join(result.lines() + [result.write(args.output, args.force)]))
    return 0
