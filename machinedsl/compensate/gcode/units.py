"""Program units (mm or inch, degrees) against the machine file's units, per axis."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from machinedsl.model import Machine

#: the axis letters of RS274/NGC, in the order a line writes them
GCODE_AXES = ("X", "Y", "Z", "A", "B", "C", "U", "V", "W")


@dataclass(frozen=True)
class ProgramUnits:
    """Axis names and kinds of a machine, and the factors between program and file units.

    ``length_per_mm``: file length units per mm; ``angle_per_deg``: file angle units per degree."""

    axes: tuple[str, ...]
    linear: tuple[bool, ...]
    length_per_mm: float
    angle_per_deg: float

    @classmethod
    def of(cls, machine: Machine) -> ProgramUnits:
        return cls(tuple(machine.axis_names), tuple(j.kind == "linear" for j in machine.axes),
                   1.0 / float(machine.units.factor("length")),
                   float(np.pi / 180) / float(machine.units.angle_to_rad))

    def per_program_unit(self, k: int, inch: bool) -> float:
        """File units per program unit of axis ``k`` (in G20 when ``inch``)."""
        if self.linear[k]:
            return (25.4 if inch else 1.0) * self.length_per_mm
        return self.angle_per_deg

    def to_file(self, k: int, value: float, inch: bool) -> float:
        """A program value of axis ``k`` in file units."""
        if self.linear[k]:
            return value * (25.4 if inch else 1.0) * self.length_per_mm
        return value * self.angle_per_deg

    def to_program(self, k: int, value: float, inch: bool) -> float:
        """A file value of axis ``k`` in program units."""
        return value / self.per_program_unit(k, inch)

    def length_to_file(self, value: float, inch: bool) -> float:
        """A program length (arc radius, centre offset) in the file's length unit."""
        return value * (25.4 if inch else 1.0) * self.length_per_mm

    def decimals(self, k: int, inch: bool) -> int:
        """Decimals written for axis ``k``: 1e-6 mm, 1e-7 in, 1e-6 deg."""
        return 7 if (self.linear[k] and inch) else 6
