"""What the code targets (python, c, linuxcnc, fanuc, linuxcnc-hal) share: the lowering, names, layout helpers."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from machinedsl.errors import Diagnostic, Location, MachineFileError
from machinedsl.escape import c_comment
from machinedsl.model import Machine
from machinedsl.targets.base import Target, banner_lines
from machinedsl.targets.history import refuse_history
from machinedsl.targets.identifiers import check_identifiers
from machinedsl.targets.lowering import IRFunction, Lowered, lower
from machinedsl.targets.options import CodeOptions

#: what the generated files call the expansion of error() (``--order``); the compensated command is always
#: first order plus one fixed-point iteration (lowering.py)
ERROR_ORDER = {1: "first-order", 2: "second-order"}
COMPONENTS = (("ex", "um"), ("ey", "um"), ("ez", "um"), ("ea", "urad"), ("eb", "urad"), ("ec", "urad"))


@dataclass(frozen=True)
class Printed:
    """One function printed: ``lines`` are its statements (without indentation), ``reads`` the inputs it uses."""

    name: str
    reads: tuple[str, ...]
    lines: tuple[str, ...]
    operations: int


def reads(function: IRFunction, names: tuple[str, ...]) -> tuple[str, ...]:
    """The names among ``names`` (inputs, runtime parameters) the function reads, in their order."""
    used = {name for st in function.statements for name in st.names_read}
    return tuple(n for n in names if n in used)


def compensation_note(low: Lowered) -> str:
    """One line on what the compensated command corrects."""
    plan = low.plan
    if not plan.axes:
        return "this machine has no linear axes to correct with: the commands come back unchanged"
    held = f"; {', '.join(plan.held)} held (orientation is not corrected)" if plan.held else ""
    return f"moves {', '.join(plan.axes)} to correct the position error{held}"


def input_location(machine: Machine, name: str) -> Location | None:
    """Where an input of the generated functions is declared: its axis (also for ``dir_<AXIS>``), its sensor or its
    param."""
    axis = name.removeprefix("dir_")
    for joint in machine.joints:
        if joint.axis == axis:
            return joint.location
    found = next((s.location for s in machine.sensors if s.name == name), None)
    return found or next((p.location for p in machine.params if p.name == name), None)


@dataclass(frozen=True)
class SensorInput:
    """A sensor as generated code documents it: ``name`` (the input), ``label`` and ``unit`` (degC or K, as
    declared: the value the code takes is in it)."""

    name: str
    label: str
    unit: str


def sensor_inputs(machine: Machine, low: Lowered) -> list[SensorInput]:
    """The sensors the generated functions take (``low.sensors``), as declared."""
    return [SensorInput(s.name, s.label, s.unit) for s in machine.sensors if s.name in low.sensors]


def sensor_term_uses(machine: Machine) -> list[tuple[str, str, Location | None]]:
    """(term name, sensor, where) for every model of a term whose value depends on a sensor (``of=`` it, or a
    ``basis`` naming it), file order; ``where`` is the model's place in the file (else the term's)."""
    names = set(machine.sensor_names)
    out: list[tuple[str, str, Location | None]] = []
    for term in machine.terms:
        for use in term.models:
            hit = [use.variable] if use.variable in names else sorted(names & set(use.basis.axes))
            out += [(term.name, s, use.location or term.location) for s in hit]
    return out


def refuse_sensor_terms(machine: Machine, target: str, why: str) -> None:
    """A target that cannot read sensors (a table fixed at generation) refuses every sensor-driven term, at the
    model's place in the file, naming the term and the sensor (MachineFileError, exit 2)."""
    uses = sensor_term_uses(machine)
    if uses:
        raise MachineFileError([Diagnostic(where or Location(machine.path, 1, 1),
                                           f"cannot generate {target}: term {term} depends on sensor {sensor} "
                                           f"({machine.sensor(sensor).label or 'a temperature'}, "
                                           f"{machine.sensor(sensor).unit}), and {why}",
                                           "generate a code target that reads the sensors (c, python, linuxcnc-hal, "
                                           "linuxcnc, fanuc: docs/codegen.md) or remove the term")
                                for term, sensor, where in uses])


def name_location(machine: Machine, name: str) -> Location:
    """Where a name generated code takes from the file is defined: its axis, sensor or param, else its body, else the
    machine statement (the file's first line)."""
    found = input_location(machine, name)
    if found is None:
        found = next((j.location for j in machine.joints if j.body == name and j.location is not None), None)
    return found or Location(machine.path, 1, 1)


def refuse_input(machine: Machine, name: str, message: str) -> MachineFileError:
    """A located one-line refusal about one input (FILE:LINE:COL: message), to be raised by the caller."""
    return MachineFileError([Diagnostic(input_location(machine, name) or Location(machine.path, 1, 1), message)])


class CodeTarget(Target):
    """A target that prints the three lowered functions; subclasses say how."""

    Options = CodeOptions
    degrees = False  # rs274ngc and Macro B: trigonometry in degrees
    #: the language whose identifiers the machine's names become (None: names only appear in strings)
    identifier_language: str | None = None
    #: the sympy functions (by class name) the target's language prints; a term model defines any other its
    #: value uses (``TermModel.definitions``), else generating is refused at the model (None: it prints all)
    functions: frozenset[str] | None = None

    #: True: the generated code keeps a state through time (the HAL component, called every servo period), so a lag
    #: of a sensor is generated; else it is refused at the model (``targets.history``)
    keeps_state = False

    def lowered(self, machine: Machine, options: CodeOptions) -> Lowered:
        if not self.keeps_state:
            refuse_history(machine, self.name)  # a lag's state: the generated functions read the present inputs only
        self.check_names(machine)
        return lower(machine, options, degrees=self.degrees, functions=self.functions, target=self.name)

    def check_names(self, machine: Machine) -> None:
        """Refuse names from the machine file that are keywords or reserved in the target language.

        The message names the spelling that would work; renaming in the file keeps the generated code's
        inputs the same as the file's (a silently mangled name would not be).
        """
        if self.identifier_language is None:
            return
        problems = check_identifiers(machine, self.identifier_language)
        if problems:
            raise MachineFileError([Diagnostic(name_location(machine, name), f"cannot generate {self.name} code: {p}",
                                               "rename it in the machine file" + (f", e.g. to {r}" if r else ""))
                                    for name, p, r in problems])

    @staticmethod
    def banner(machine: Machine, prefix: str, suffix: str = "", escape: Callable[[str], str] = c_comment) -> str:
        """The banner as comment lines ``prefix + escape(line) + suffix`` (``escape``: the language's rule)."""
        return "\n".join(f"{prefix}{escape(line)}{suffix}" for line in banner_lines(machine))

    def context(self, machine: Machine, options: CodeOptions, low: Lowered) -> dict:
        """What every template gets: machine facts, inputs, parameters, units."""
        return {
            "name": machine.name,
            "NAME": machine.name.upper(),
            "title": machine.title,
            "inputs": list(low.inputs),
            "axes": list(machine.axis_names),
            "runtime_params": list(low.runtime_params),
            "param_defaults": list(low.param_defaults),
            "input_defaults": dict(low.input_defaults),
            "length": machine.units.length,
            "angle": machine.units.angle,
            "compensated_axes": list(low.plan.axes),
            "held_axes": list(low.plan.held),
            "components": COMPONENTS,
            "compensation_note": compensation_note(low),
            "error_order": ERROR_ORDER[options.order],
            "sensors": sensor_inputs(machine, low),
        }
