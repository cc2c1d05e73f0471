"""Units of a machine file and their exact conversion factors (sympy numbers, so derived code stays exact)."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from machinedsl.model.kinds import JointKind

#: quantity -> unit name -> factor to the canonical unit (mm, rad, µm, µrad)
FACTORS: dict[str, dict[str, sp.Expr]] = {
    "length": {"mm": sp.Integer(1), "m": sp.Integer(1000), "in": sp.Rational(254, 10)},
    "angle": {"deg": sp.pi / 180, "rad": sp.Integer(1)},
    "error": {"um": sp.Integer(1), "mm": sp.Integer(1000), "nm": sp.Rational(1, 1000)},
    "tilt": {
        "urad": sp.Integer(1),
        "mrad": sp.Integer(1000),
        "rad": sp.Integer(10**6),
        "arcsec": sp.pi / 180 / 3600 * 10**6,
        "deg": sp.pi / 180 * 10**6,
    },
}
#: the units a sensor (a temperature) may be given in, and the ISO 1 reference temperature (20 °C) in each: a model of
#: a sensor is a function of the sensor's deviation from it, in K (docs/thermal.md)
REFERENCE_TEMPERATURE: dict[str, float] = {"degC": 20.0, "K": 293.15}
CANONICAL = {"length": "mm", "angle": "rad", "error": "um", "tilt": "urad"}
DEFAULTS = {"length": "mm", "angle": "deg", "error": "um", "tilt": "urad"}


@dataclass(frozen=True)
class Units:
    """The units a file is written in: axis positions and offsets (length, angle), term values (error, tilt)."""

    length: str = "mm"
    angle: str = "deg"
    error: str = "um"
    tilt: str = "urad"

    def factor(self, quantity: str) -> sp.Expr:
        """Exact factor from this file's unit of ``quantity`` to the canonical one (mm, rad, µm, µrad)."""
        return FACTORS[quantity][getattr(self, quantity)]

    @property
    def length_to_um(self) -> sp.Expr:
        return self.factor("length") * 1000

    @property
    def angle_to_rad(self) -> sp.Expr:
        return self.factor("angle")

    @property
    def error_to_um(self) -> sp.Expr:
        return self.factor("error")

    @property
    def tilt_to_urad(self) -> sp.Expr:
        return self.factor("tilt")

    def position_unit(self, kind: JointKind) -> str:
        """Unit of an axis position: length for linear axes, angle for rotary ones."""
        return self.length if kind is JointKind.LINEAR else self.angle

    def term_unit(self, translational: bool) -> str:
        return self.error if translational else self.tilt

    def line(self) -> str:
        """The ``units`` statement (and CSV ``# units:`` comment) for these units."""
        return f"length {self.length}, angle {self.angle}, error {self.error}, tilt {self.tilt}"
