"""A target's options: a frozen dataclass per target, each field carrying its help (as SymForce's backend configs).

A target names its options class in ``Target.Options``; ``machinedsl gen --target NAME --help`` lists the fields
and ``machinedsl gen --target NAME --FIELD VALUE`` sets them: the command line is generated from the fields
(name, type, default, help), so an option exists in exactly one place. A field made with ``option(...)`` is
settable from the command line unless ``cli=False`` (``values``: a mapping only the Python API passes). Checks of
a value live in the class's ``check`` (called on construction) and raise MachineDSLError naming the flag.
"""

from __future__ import annotations

import argparse
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import MISSING, Field, dataclass, field, fields

from machinedsl.errors import MachineDSLError


def option(default: object, help: str, *, flag: str | None = None, metavar: str | None = None,
           choices: tuple | None = None, cli: bool = True) -> object:
    """A dataclass field with its command-line description (``flag`` defaults to ``--field-name``)."""
    meta = {"help": help, "flag": flag, "metavar": metavar, "choices": choices, "cli": cli}
    return field(default=default, metadata=meta)


def flag_of(f: Field) -> str:
    """The command-line flag of a field: ``--runtime-params`` for ``runtime_params`` unless the field names one."""
    return f.metadata.get("flag") or "--" + f.name.replace("_", "-")


def _ints(text: str) -> tuple[int, ...]:
    """``24,20,16`` -> (24, 20, 16)."""
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give integers separated by commas, e.g. 24,20,16") from None


def _assignments(text: str) -> dict[str, float]:
    """``A=90,C=0`` -> {"A": 90.0, "C": 0.0}."""
    out: dict[str, float] = {}
    for item in text.split(","):
        name, eq, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            eq = ""
        if not eq or not name.strip():
            raise argparse.ArgumentTypeError(f"{text!r}: give NAME=VALUE pairs separated by commas, e.g. A=90,C=0")
    return out


#: how a field's type annotation reads from the command line (type -> parser, metavar)
READERS: dict[object, tuple[Callable[[str], object], str]] = {
    int: (int, "N"), float: (float, "X"), str: (str, "TEXT"),
    tuple[int, ...]: (_ints, "N,N,.."), Mapping[str, float]: (_assignments, "NAME=X,.."),
}


def _reader(annotation: object) -> tuple[Callable[[str], object], str]:
    """Parser and metavar for a type hint (``T | None`` reads as T)."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType) and len(args) == 1:
        annotation = args[0]
    if annotation in READERS:
        return READERS[annotation]
    raise TypeError(f"no command-line reader for an option of type {annotation!r}")  # pragma: no cover - plugin bug


def cli_fields(options_class: type) -> list[tuple[Field, object]]:
    """The fields settable from the command line, with their resolved type hints, in declaration order."""
    hints = typing.get_type_hints(options_class)
    return [(f, hints[f.name]) for f in fields(options_class) if f.metadata.get("cli", True)]


def add_arguments(parser: argparse.ArgumentParser | argparse._ArgumentGroup, options_class: type) -> None:
    """One command-line option per field (``--help`` text: the field's help and its default)."""
    for f, hint in cli_fields(options_class):
        default = f.default if f.default is not MISSING else None
        text = f.metadata.get("help", "")
        if hint is bool:
            parser.add_argument(flag_of(f), dest=f.name, action="store_true", default=default, help=text)
            continue
        read, metavar = _reader(hint)
        shown = "none" if default is None else (",".join(map(str, default)) if isinstance(default, tuple) else default)
        parser.add_argument(flag_of(f), dest=f.name, type=read, default=default, choices=f.metadata.get("choices"),
                            metavar=f.metadata.get("metavar") or metavar, help=f"{text} (default {shown})")


def from_arguments(options_class: type, namespace: argparse.Namespace) -> object:
    """The options object from parsed arguments (fields not on the command line keep their defaults)."""
    return options_class(**{f.name: getattr(namespace, f.name) for f, _ in cli_fields(options_class)})


def describe(options_class: type) -> list[str]:
    """One line per command-line option: flag, type, default, help (for documentation and tests)."""
    lines = []
    for f, hint in cli_fields(options_class):
        kind = "flag" if hint is bool else _reader(hint)[1]
        lines.append(f"{flag_of(f)} {kind} (default {f.default!r}): {f.metadata.get('help', '')}")
    return lines


def order_option() -> object:
    """The expansion order of a code target's error (a field of its own in every class that has one)."""
    return option(2, "2 adds the second-order terms of the chain to error() (remainder ~1e-6 um at 50 um / 50 urad), "
                     "1 is first order only (about 2.5x fewer operations, remainder ~1e-2 um)", choices=(1, 2))


def check_order(order: int) -> None:
    if order not in (1, 2):
        raise MachineDSLError(f"--order {order}: the error expansion is of order 1 or 2")


# ---- the options the built-in targets share -----------------------------------------------------------------------
@dataclass(frozen=True)
class Options:
    """What every target takes: error-parameter values overriding the file's (Python API only)."""

    values: Mapping[str, float] | None = option(None, "error-parameter values by symbol, overriding the file's",
                                                 cli=False)

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Refuse values out of range (MachineDSLError naming the flag); subclasses extend it."""


@dataclass(frozen=True)
class CodeOptions(Options):
    """The code targets (expressions printed in a language): parameters as arguments, expansion order."""

    runtime_params: bool = option(False, "error-model parameters as an argument of the generated functions "
                                         "(load the calibration at start-up)")
    order: int = order_option()

    def check(self) -> None:
        super().check()
        check_order(self.order)


@dataclass(frozen=True)
class COptions(CodeOptions):
    """C: the scalar type as well."""

    float32: bool = option(False, "single precision throughout (float, sinf, F literals)", flag="--float")


@dataclass(frozen=True)
class TableOptions(Options):
    """The table targets: the interpolation tolerance."""

    tol: float = option(0.5, "interpolation tolerance of the tables, um at the tool (urad for angular values)",
                        metavar="UM")

    def check(self) -> None:
        super().check()
        if not self.tol > 0:
            raise MachineDSLError(f"--tol {self.tol:g}: the tolerance must be positive (um)")
