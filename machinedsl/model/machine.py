"""The validated, immutable machine model: bodies in a kinematic tree, axes, params and error terms.

Everything here is plain data made by ``machinedsl.language``; the kinematics and identification
read it and never change it. Offsets (``at``) may contain params and stay sympy expressions;
directions are exact unit vectors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol

import sympy as sp

from machinedsl.errors import Location
from machinedsl.model.iso import split_iso_name
from machinedsl.model.kinds import JointKind, Side
from machinedsl.model.units import REFERENCE_TEMPERATURE, Units


class BoundModel(Protocol):
    """What the model reads of a bound term model (a ``machinedsl.terms.Basis``, made by the language from a term-model
    plugin): its parameters' names and units, whether its value uses the approach direction or the time, and the axes and
    sensors it names besides its variable (``basis(X * (T_bed - 20))``: X, T_bed). The
    model names this much and imports no plugin (docs/architecture.md)."""

    @property
    def param_names(self) -> tuple[str, ...]: ...

    @property
    def param_units(self) -> tuple[str, ...]: ...

    @property
    def uses_direction(self) -> bool: ...

    @property
    def uses_time(self) -> bool: ...

    @property
    def axes(self) -> frozenset[str]: ...

COMPONENTS = ("X", "Y", "Z", "A", "B", "C")
JOINT_KINDS = tuple(k.value for k in JointKind)


@dataclass(frozen=True)
class Param:
    """A named constant (``param L = 120``); a measurement column of that name overrides it per row."""

    name: str
    value: float
    location: Location | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Sensor:
    """A temperature the machine's errors may depend on (``sensor T_spindle "spindle housing" unit degC``).

    An input of the machine's functions like an axis position, with no default: a function whose terms use a sensor
    needs its value (docs/thermal.md). ``unit``: degC or K, the unit its values are given in (measurement columns,
    function arguments); ``range``: (low, high) in that unit, or None; ``reference``: the ISO 1 reference temperature
    (20 °C, 293.15 K) in that unit — a model of the sensor (``poly(1) of=T_spindle``) is a function of the deviation
    ``value - reference`` in K and vanishes at it. Its symbol in the derivation and the generated code is a real
    symbol named ``name``, standing for the value in ``unit``.
    """

    name: str
    label: str
    unit: str
    range: tuple[float, float] | None = None
    location: Location | None = field(default=None, compare=False)

    @property
    def reference(self) -> float:
        """The ISO 1 reference temperature, 20 °C, in the sensor's unit (20 or 293.15)."""
        return REFERENCE_TEMPERATURE[self.unit]

    @property
    def deviation_range(self) -> tuple[float, float] | None:
        """``range`` less ``reference`` (K): the range of the variable a model of the sensor sees, or None."""
        return None if self.range is None else (self.range[0] - self.reference, self.range[1] - self.reference)


@dataclass(frozen=True)
class Joint:
    """How ``body`` sits on ``parent``: nominal placement ``Trans(at)·Rot(turn)``, then the axis motion.

    ``turn`` holds (x|y|z, angle in the file's angle unit) pairs, applied intrinsically in order.
    ``direction`` is the unit vector (in the frame after the placement) in which the child moves
    (linear) or about which it turns (rotary) for increasing position.
    """

    kind: JointKind
    body: str
    parent: str | None
    at: tuple[sp.Expr, sp.Expr, sp.Expr] = (sp.Integer(0), sp.Integer(0), sp.Integer(0))
    turn: tuple[tuple[str, sp.Expr], ...] = ()
    axis: str | None = None
    direction: tuple[sp.Expr, sp.Expr, sp.Expr] | None = None
    range: tuple[float, float] | None = None
    location: Location | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", JointKind(self.kind))

    @property
    def is_axis(self) -> bool:
        return self.kind in (JointKind.LINEAR, JointKind.ROTARY)

    @property
    def is_linear(self) -> bool:
        return self.kind is JointKind.LINEAR

    @property
    def is_rotary(self) -> bool:
        return self.kind is JointKind.ROTARY


@dataclass(frozen=True)
class ModelUse:
    """One model in a term's sum, bound to its arguments: ``legendre(3)``, ``poly(2, of=Y) [0.1, 0.2]``.

    ``variable`` is the axis whose position the model is a function of (the term's own axis
    unless ``of=`` says otherwise), or a sensor (``of=T_spindle``: ``Machine.sensor(variable)``; the model is then a
    function of the sensor's deviation from its reference, K). ``values`` are known parameter values, or None when fitted.
    ``args``/``kwargs`` are the model's arguments as written (numbers; ``of=`` not among them), ``text``
    the use printed canonically. ``origin`` indexes the syntax node it was built from
    (statement, term, model) so structural edits can find it; it, like ``location``, is not part of
    the meaning (equality ignores both).
    """

    model: str
    basis: BoundModel  # a machinedsl.terms.Basis
    variable: str
    values: tuple[float, ...] | None = None
    text: str = ""
    location: Location | None = field(default=None, compare=False)
    args: tuple[float, ...] = ()
    kwargs: tuple[tuple[str, float], ...] = ()
    origin: tuple[int, int, int] | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class ErrorTerm:
    """An ISO 230-1/-7 error term: ``E`` + component + [``0``] + axis, the sum of its models.

    Translational components (X, Y, Z) are in the file's error unit (µm by default), rotational
    ones (A, B, C) in its tilt unit (µrad by default). A location error of a fixed placement
    (``EX0tip``: the tool, the workpiece, a ``fixed`` body or the base) has ``placement`` True and
    the body's name in ``axis``; it is a constant inserted right after the body's placement P.
    """

    name: str
    axis: str
    component: str
    is_location: bool
    models: tuple[ModelUse, ...]
    location: Location | None = field(default=None, compare=False)
    placement: bool = False
    #: the declared size of error to expect (``within``), in the term's unit (error unit for X Y Z, tilt unit
    #: for A B C); None: not declared
    tolerance: float | None = None

    @property
    def index(self) -> int:
        """0..5: position in the error vector (δx, δy, δz, εx, εy, εz)."""
        return COMPONENTS.index(self.component)

    @property
    def translational(self) -> bool:
        return self.component in "XYZ"

    @property
    def kind(self) -> str:
        return "location" if self.is_location else "motion"


@dataclass(frozen=True)
class Parameter:
    """One scalar of an error model: fitted when ``value`` is None, known otherwise."""

    term: str
    model_index: int
    model: str
    name: str
    symbol: str
    unit: str
    value: float | None

    @property
    def known(self) -> bool:
        return self.value is not None


@dataclass(frozen=True)
class Machine:
    """A machine: its tree of joints (one per body), params and error terms, in file order.

    ``sensors`` are inputs like the axis positions (docs/thermal.md): ``used_sensors`` those some term depends on,
    which every evaluated or generated function takes, without a default.
    ``syntax`` is the syntax tree it was built from (``machinedsl.language.ast.MachineNode``), kept so that
    structural edits (``machinedsl.language.extend``, ``with_values``) rebuild from data, never from text.
    ``source`` and ``path`` are the file it was read from; ``edits`` the structural edits made since, in order
    (``("extend", "with_values")``; empty for a machine as its file states it), so that what is made from an edited
    machine names what it was derived from (``machinedsl.language.provenance``), never the file alone.
    Source, path, syntax, edits and the locations inside are not part of the meaning: equality ignores them.
    """

    name: str
    title: str
    units: Units
    params: tuple[Param, ...]
    joints: tuple[Joint, ...]
    terms: tuple[ErrorTerm, ...]
    #: the declared sensors (temperatures), file order (docs/thermal.md)
    sensors: tuple[Sensor, ...] = ()
    source: str = field(default="", repr=False, compare=False)
    path: str = field(default="<string>", compare=False)
    syntax: object = field(default=None, repr=False, compare=False)
    edits: tuple[str, ...] = field(default=(), repr=False, compare=False)

    # ---- the tree -------------------------------------------------------------------------
    @cached_property
    def _joint_by_body(self) -> dict[str, Joint]:
        return {j.body: j for j in self.joints}

    def joint(self, body: str) -> Joint:
        return self._joint_by_body[body]

    @cached_property
    def base(self) -> str:
        return next(j.body for j in self.joints if j.kind is JointKind.BASE)

    @cached_property
    def tool(self) -> str:
        return next(j.body for j in self.joints if j.kind is JointKind.TOOL)

    @cached_property
    def tools(self) -> tuple[str, ...]:
        """Every tool body (tool point) in file order; the first is ``tool``, the one compensated. A measurement
        file's ``point`` column names one per row (docs/language.md, docs/identify.md)."""
        return tuple(j.body for j in self.joints if j.kind is JointKind.TOOL)

    @cached_property
    def workpiece(self) -> str:
        return next(j.body for j in self.joints if j.kind is JointKind.WORKPIECE)

    def chain_to(self, body: str) -> tuple[Joint, ...]:
        """The joints from the base (excluded) down to ``body`` (included)."""
        chain: list[Joint] = []
        joint = self.joint(body)
        while joint.parent is not None:
            chain.append(joint)
            joint = self.joint(joint.parent)
        return tuple(reversed(chain))

    @cached_property
    def axes(self) -> tuple[Joint, ...]:
        """The axis joints in machine order (the order of the file)."""
        return tuple(j for j in self.joints if j.is_axis)

    @cached_property
    def axis_names(self) -> tuple[str, ...]:
        return tuple(j.axis for j in self.axes if j.axis)

    def axis(self, name: str) -> Joint:
        return next(j for j in self.axes if j.axis == name)

    def side(self, body: str) -> Side:
        """Which chain a body is on (``Side``)."""
        on_tool = any(j.body == body for j in self.chain_to(self.tool))
        on_work = any(j.body == body for j in self.chain_to(self.workpiece))
        if on_tool and on_work:
            return Side.COMMON
        if on_tool:
            return Side.TOOL
        if on_work:
            return Side.WORKPIECE
        return Side.COMMON if body == self.base else Side.NONE

    def axis_side(self, axis: str) -> Side:
        """The side of an axis, or of a fixed placement's body (the site of a placement error such as EX0tip)."""
        return self.side(self.axis(axis).body if axis in self.axis_names else axis)

    @cached_property
    def placement_bodies(self) -> tuple[str, ...]:
        """Bodies placed without an axis (base, fixed, workpiece, tool) whose name is no axis's: the sites
        a placement error (``EX0tip``) may name, in file order."""
        return tuple(j.body for j in self.joints if not j.is_axis and j.body not in self.axis_names)

    def children(self, body: str) -> tuple[Joint, ...]:
        return tuple(j for j in self.joints if j.parent == body)

    # ---- terms and parameters ---------------------------------------------------------------
    def term(self, name: str) -> ErrorTerm:
        return next(t for t in self.terms if t.name == name)

    def is_placement_offset(self, term: str) -> bool:
        """True for a location error that only shifts a placement (docs/conventions.md, "which location
        errors mean something"): a translation of a linear axis, or along a rotary axis's own direction. ``term`` may
        also be a name not in the file (e.g. a candidate), as long as its axis exists."""
        iso = split_iso_name(term, self.axis_names)
        if iso is None or not iso.is_location or iso.component not in "XYZ" or iso.axis not in self.axis_names:
            return False
        axis = self.axis(iso.axis)
        return axis.is_linear or abs(float(axis.direction[COMPONENTS.index(iso.component)])) == 1.0

    @cached_property
    def parameters(self) -> tuple[Parameter, ...]:
        """Every error-model parameter in term order, with unique symbol names (``EXX_a1``)."""
        out: list[Parameter] = []
        for term in self.terms:
            seen: set[str] = set()
            for index, use in enumerate(term.models):
                clash = any(n in seen for n in use.basis.param_names)
                prefix = f"{term.name}_{use.model}{index + 1}_" if clash else f"{term.name}_"
                for k, (pname, unit) in enumerate(zip(use.basis.param_names, use.basis.param_units)):
                    value = use.values[k] if use.values is not None else None
                    out.append(Parameter(term.name, index, use.model, pname, prefix + pname, unit, value))
                seen.update(use.basis.param_names)
        return tuple(out)

    @cached_property
    def direction_axes(self) -> tuple[str, ...]:
        """Axes whose approach direction some model uses (``dir_<AXIS>`` inputs), in machine order."""
        used = {use.variable for t in self.terms for use in t.models if use.basis.uses_direction}
        return tuple(a for a in self.axis_names if a in used)

    @cached_property
    def uses_time(self) -> bool:
        return any(use.basis.uses_time for t in self.terms for use in t.models)

    # ---- sensors ------------------------------------------------------------------------------
    @cached_property
    def sensor_names(self) -> tuple[str, ...]:
        """Every declared sensor's name, file order."""
        return tuple(s.name for s in self.sensors)

    def sensor(self, name: str) -> Sensor:
        return next(s for s in self.sensors if s.name == name)

    @cached_property
    def used_sensors(self) -> tuple[str, ...]:
        """The sensors some term's value depends on (a model ``of=`` it, or a ``basis`` naming it), file order:
        inputs of the machine's functions, required (no default: docs/thermal.md)."""
        used = {use.variable for t in self.terms for use in t.models}
        used |= {name for t in self.terms for use in t.models for name in use.basis.axes}
        return tuple(s for s in self.sensor_names if s in used)

    @cached_property
    def inputs(self) -> tuple[str, ...]:
        """Inputs of every evaluated or generated function: axes, ``dir_<AXIS>``, ``t``, the used sensors (their
        values in their declared unit, degC or K), then params."""
        names = list(self.axis_names)
        names += [f"dir_{a}" for a in self.direction_axes]
        if self.uses_time:
            names.append("t")
        names += list(self.used_sensors)
        names += [p.name for p in self.params]
        return tuple(names)

    @cached_property
    def param_values(self) -> dict[str, float]:
        return {p.name: p.value for p in self.params}
