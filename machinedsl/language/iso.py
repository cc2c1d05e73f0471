"""ISO 230-1 / 230-7 error-term names: ``E`` + component + [``0``] + axis (EXX, EC0X, EX0A2, EBA3)."""

from __future__ import annotations

import re
from dataclasses import dataclass

_SHAPE = re.compile(r"^E([XYZABC])(0?)([A-Za-z_][A-Za-z0-9_]*)$")

COMPONENT_WORDS = {
    "X": "x", "Y": "y", "Z": "z", "A": "about x", "B": "about y", "C": "about z",
}


@dataclass(frozen=True)
class IsoName:
    component: str
    is_location: bool
    axis: str


def split_iso_name(name: str, axes: tuple[str, ...]) -> IsoName | None:
    """Read ``name`` against the machine's axes; None if it is not E + component + [0] + a name.

    A ``0`` after the component marks a location error unless the name without it is itself an
    axis (an axis named ``0X`` cannot exist, so ``EC0X`` is always the location error of X).
    """
    match = _SHAPE.match(name)
    if match is None:
        # EX0 or E0X style mistakes, or something else entirely
        return None
    component, zero, rest = match.groups()
    if zero and rest in axes:
        return IsoName(component, True, rest)
    if not zero and rest in axes:
        return IsoName(component, False, rest)
    return IsoName(component, bool(zero), rest)  # ISO-shaped, but the axis part names no axis


def describe(term: str, iso: IsoName, axis_kind: str) -> str:
    """A short physical reading of a term, e.g. 'positioning of X', 'squareness/orientation of X about z'."""
    comp, axis = iso.component, iso.axis
    if axis_kind not in ("linear", "rotary"):  # a fixed placement (EX0tip)
        if comp in "XYZ":
            return f"placement of {axis} in {COMPONENT_WORDS[comp]}"
        return f"placement of {axis} {COMPONENT_WORDS[comp]}"
    if iso.is_location:
        if comp in "XYZ":
            return f"position of {axis} in {COMPONENT_WORDS[comp]}"
        return f"orientation of {axis} {COMPONENT_WORDS[comp]}"
    if axis_kind == "linear":
        if comp in "XYZ":
            return f"{'positioning' if comp == _own_direction(axis) else 'straightness'} of {axis} in {comp.lower()}"
        return f"angular error of {axis} {COMPONENT_WORDS[comp]}"
    if comp in "XYZ":
        return f"radial/axial motion of {axis} in {comp.lower()}"
    return f"{'angular positioning' if comp == axis[:1] else 'tilt'} of {axis} {COMPONENT_WORDS[comp]}"


def _own_direction(axis: str) -> str:
    return axis[:1].upper()
