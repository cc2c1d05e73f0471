"""What a term model sees of its axis: :class:`AxisInfo` when it is bound (``TermModel.bind``), and
:class:`AxisContext` when it proposes candidates to ``diagnose`` (``TermModel.candidates``) — the machine, the
joint, the time span of the data, the cycle lengths to try — with the sentences of the physical causes of the motion
and location errors it may propose. Part of the plugin API: a
term-model plugin imports it from here, never from ``identify``."""

from __future__ import annotations

from dataclasses import dataclass

from machinedsl.model import Joint, Machine
from machinedsl.model.iso import describe, split_iso_name


@dataclass(frozen=True)
class AxisInfo:
    """What a model may know about the variable it is a function of (an axis, or a sensor), and the term it
    contributes to.

    For an axis (kind "linear" | "rotary") the model's variable ``Q`` is the axis position (``position_unit``: the
    file's length or angle unit; ``range`` the axis range). For a sensor (kind "sensor", ``poly(1) of=T_spindle``:
    docs/thermal.md) ``Q`` is the sensor's deviation from the ISO 1 reference temperature (20 °C), in K:
    ``position_unit`` is "K", ``range`` the sensor's range less ``reference``, and ``reference`` (20 for a degC
    sensor, 293.15 for a K one) what the language subtracts from the sensor's value to make ``Q``.
    ``references``: (name, value) of every sensor of the machine at its reference, for a model whose arguments are
    expressions of several variables (``basis(X * (T_bed - 20))``: it vanishes with every axis at 0 and every sensor
    at its reference); axes are 0 there. ``variable_units``: (name, unit) of every variable such a model may use: an
    axis's position unit, "K" for a sensor (its deviation from the reference), so that it can state its
    coefficients' units (``basis(X * (T_bed - 20))``: um/mm/K).
    """

    name: str
    kind: str  # "linear" | "rotary" | "sensor"
    range: tuple[float, float] | None
    position_unit: str  # e.g. "mm" or "deg"; "K" for a sensor
    term_unit: str  # e.g. "um" or "urad"
    reference: float = 0.0
    references: tuple[tuple[str, float], ...] = ()
    variable_units: tuple[tuple[str, str], ...] = ()

    @property
    def is_sensor(self) -> bool:
        return self.kind == "sensor"


def _own(joint: Joint) -> int:
    """0..2: the local direction an axis moves along / turns about (its largest component)."""
    d = [abs(float(c)) for c in joint.direction]
    return d.index(max(d))


def own_component(joint: Joint) -> str:
    """The component an axis moves in: X/Y/Z for a linear axis, A/B/C for a rotary one."""
    return ("XYZ" if joint.is_linear else "ABC")[_own(joint)]


def axis_info(machine: Machine, joint: Joint, component: str) -> AxisInfo:
    return AxisInfo(joint.axis, joint.kind, joint.range, machine.units.position_unit(joint.kind),
                    machine.units.term_unit(component in "XYZ"))


def variable_units(joints, sensor_names, units) -> tuple[tuple[str, str], ...]:
    """(name, unit) of every axis (its position unit in the file) and sensor ("K": a model sees its deviation from
    the reference) of a machine: ``AxisInfo.variable_units``."""
    return (tuple((j.axis, units.position_unit(j.kind)) for j in joints)
            + tuple((name, "K") for name in sensor_names))


def _fmt(value: float) -> str:
    return f"{value:.6g}"


def _round(value: float) -> float:
    """A number of a candidate's arguments: 6 significant digits, as it is shown."""
    return float(_fmt(value))


@dataclass(frozen=True)
class AxisContext:
    """What a term model's ``candidates`` hook sees of one axis: the machine, the joint, the time span of the data
    (s; 0 = no time column), and the cycle lengths to try (file length unit)."""

    machine: Machine
    joint: Joint
    duration: float
    periods: tuple[float, ...]

    @property
    def own(self) -> str:
        """The component the axis moves in: X/Y/Z for a linear axis, A/B/C for a rotary one."""
        return own_component(self.joint)

    @property
    def positioning(self) -> str:
        """The axis's positioning term, ``EXX`` or ``ECC``."""
        return f"E{self.own}{self.joint.axis}"

    @property
    def span(self) -> float | None:
        """The axis's stroke (file units), or None without a range."""
        return (self.joint.range[1] - self.joint.range[0]) if self.joint.range else None

    @property
    def turn(self) -> float:
        """One turn in the file's angle unit."""
        return 360.0 if self.machine.units.angle == "deg" else 6.283185307179586

    def missing(self, term: str) -> bool:
        """Whether the machine lacks ``term`` altogether."""
        return not any(t.name == term for t in self.machine.terms)

    def has(self, term: str, model: str) -> bool:
        """Whether ``term`` uses ``model`` already."""
        return any(t.name == term and any(u.model == model for u in t.models) for t in self.machine.terms)

    def info(self, component: str) -> AxisInfo:
        return axis_info(self.machine, self.joint, component)

    @staticmethod
    def number(value: float) -> float:
        """A candidate's argument as it is shown (6 significant digits)."""
        return _round(value)

    def motion_cause(self, component: str) -> str:
        return _motion_cause(self.machine, f"E{component}{self.joint.axis}", self.joint.axis, component, self.own)

    def location_cause(self, component: str) -> str:
        return _location_cause(f"E{component}0{self.joint.axis}", self.joint.axis, component, self.joint.kind)


def _motion_cause(machine: Machine, term: str, axis: str, comp: str, own: str) -> str:
    iso = split_iso_name(term, machine.axis_names)
    what = describe(term, iso, machine.axis(axis).kind)
    if machine.axis(axis).is_linear:
        if comp in "XYZ":
            why = "the guideway is not straight" if comp != own else "pitch error of the drive or scale"
        else:
            why = "the carriage tilts as it moves (guideway not flat or twisted); the error grows with the lever arm"
    else:
        why = "the rotary axis wobbles or runs out as it turns (bearing error, once-per-turn)"
    return f"{what} is not in the model: {why}"


def _location_cause(term: str, axis: str, comp: str, kind: str) -> str:
    about = {"A": "x", "B": "y", "C": "z"}.get(comp)
    if kind == "linear":
        return (f"the {axis} guideway is turned about {about} relative to the axis that carries it: "
                "out-of-squareness (assembly, re-levelling, or a crash)")
    if comp in "XYZ":
        return f"the {axis} axis line is offset in {comp.lower()} from where the model puts it (ISO 230-7 location error)"
    return (f"the {axis} axis is turned about {about} from its nominal line, or its zero is off "
            "(ISO 230-7 location error; for a joint about its own direction: the mastering/encoder zero)")
