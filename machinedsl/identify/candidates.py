"""The candidate library of ``diagnose``: physical effects a model may be missing.

Every candidate is one statement a user can paste before the machine's closing brace
(``errors { EXX += backlash }``), with a kind and a sentence on its physical cause:

- every ISO 230-1/-7 term of every axis that the model lacks — motion errors, and the location
  errors that mean something (docs/conventions.md): the orientations of a linear axis; the two positions
  across a rotary axis, its two tilts and its zero offset. Never a translation of a linear axis or
  along a rotary axis's own direction (those only move the tool or workpiece placement), except on an arm;
- backlash on each axis's positioning;
- drift and thermal growth on each linear axis's positioning (when the data have time);
- cyclic errors of each linear axis at periods a caller lists (``library(..., periods=...)``); by default none:
  ``diagnose`` estimates the period, and thermal and drift time constants, from the data
  (:mod:`machinedsl.identify.continuous`);
- on a serial arm (``candidates_robot``): link lengths along the joints' own axes after the first, and each
  joint's deflection under the gravity moment of the links beyond it;
- on a machine with sensors (``candidates_sensors``): each component at the tool linear in each sensor, each linear
  axis's scale by each sensor, and (estimated by diagnose, ``sensor_lags``) a lag of each sensor at the tool;
- higher orders of the polynomial models already in the model (``EXX += legendre(4, first=4)`` on
  ``legendre(3)``: the next order alone, so nothing added duplicates what is there).

Plugins: a term-model plugin (entry-point group ``machinedsl.terms``) may define
``candidates(axis: AxisInfo, machine) -> list[tuple[term, ModelCall, cause]]``; its proposals join the library.
"""

from __future__ import annotations

from dataclasses import dataclass

from machinedsl.identify.candidates_robot import robot_proposals
from machinedsl.identify.candidates_sensors import sensor_of, sensor_proposals
from machinedsl.language import ast
from machinedsl.language.edit import call_text, errors_block, statement_text, term_statement
from machinedsl.model import Machine
from machinedsl.model.iso import split_iso_name
from machinedsl.terms import HIGHER_ORDER, available_models, kind_listing
from machinedsl.terms.call import ModelCall, Proposal
from machinedsl.terms.context import AxisContext, axis_info

#: a ``basis`` candidate's label up to this long is its name (an axis scale by a sensor); a longer one is named by kind
SHORT_NAME = 60


@dataclass(frozen=True)
class Candidate:
    """A proposed addition: ``term`` gets the model ``call`` (as data), as a new term (``=``) or ``+=``."""

    term: str
    axis: str
    component: str
    is_location: bool
    call: ModelCall
    kind: str
    cause: str
    new_term: bool
    #: how many hypotheses this one was picked from (a period found by searching a periodogram stands for
    #: every independent frequency searched): its weight in the multiple-testing correction
    searched: int = 1
    #: the sensor it is a function of (``of=S``, or a ``basis`` naming S), None for a geometric one
    sensor: str | None = None

    @property
    def op(self) -> str:
        return "=" if self.new_term else "+="

    @property
    def model(self) -> str:
        """The model as a file writes it, ``fourier(1, period=20)`` (printed from ``call``)."""
        return call_text(self.call)

    @property
    def statement(self) -> ast.ErrorsBlock:
        """The statement to add, as a syntax node (for ``machinedsl.language.extend``)."""
        return errors_block([term_statement(self.term, self.op, self.call)])

    @property
    def snippet(self) -> str:
        return statement_text(self.statement)

    @property
    def label(self) -> str:
        return f"{self.term} {self.op} {self.model}"

    @property
    def name(self) -> str:
        """The short name a person reads: the label, with a model of written-out expressions (``basis(...)``, often
        over 1000 characters) named by its kind and axis, ``ECA2 = gravity(A2)``; the full expression stays in
        ``label``, the JSON and ``diagnose --verbose``."""
        if self.call.name != "basis" or (self.kind != "gravity" and len(self.label) <= SHORT_NAME):
            return self.label
        what = "gravity" if self.kind == "gravity" else f"basis#{len(self.call.args)}"
        return f"{self.term} {self.op} {what}({self.axis})"


def _candidate(machine: Machine, proposal: Proposal, kind: str | None = None) -> Candidate:
    iso = split_iso_name(proposal.term, machine.axis_names)
    new = not any(t.name == proposal.term for t in machine.terms)
    return Candidate(proposal.term, iso.axis, iso.component, iso.is_location, proposal.call, kind or proposal.kind,
                     proposal.cause, new, sensor=sensor_of(proposal.call, machine))


def library(machine: Machine, duration: float = 0.0, periods: tuple[float, ...] | None = None) -> list[Candidate]:
    """Every candidate for ``machine`` (``duration``: time span of the data, s; 0 = no time candidates): what each
    installed term model proposes for each axis (``TermModel.candidates``), then a higher order of each term's
    models (``TermModel.next_order``)."""
    models = available_models()
    tried = periods if periods is not None else ()
    out: list[Candidate] = []
    for joint in machine.axes:
        if not machine.axis_side(joint.axis).acts:
            continue
        context = AxisContext(machine, joint, duration, tried)
        found = [p for model in models.values() for p in model.candidates(context)]
        found.sort(key=lambda p: kind_listing(p.kind))
        out += [_candidate(machine, p) for p in found]
    out += [_candidate(machine, p) for p in robot_proposals(machine)]  # serial arms: link lengths, gravity
    out += [_candidate(machine, p) for p in sensor_proposals(machine)]  # declared sensors: linear, axis scales
    for term in machine.terms:
        if term.placement:  # a fixed placement's constant error has no shape to grow
            continue
        if not machine.axis_side(term.axis).acts:
            continue
        info = axis_info(machine, machine.axis(term.axis), term.component)
        uses = [u for u in term.models if u.variable == term.axis]
        for name in dict.fromkeys(u.model for u in uses):
            own = [u for u in uses if u.model == name]
            proposed = models[name].next_order([ModelCall(u.model, u.args, u.kwargs) for u in own], info)
            if proposed is not None:
                index, call = proposed
                out.append(_candidate(machine, Proposal(
                    term.name, call, HIGHER_ORDER.name,
                    f"{term.name} has more shape along {term.axis} than {own[index].text} can follow: "
                    "a higher-order term (worn or bent guideway, pitch error of a longer wavelength)")))
    seen: set[str] = set()
    unique = []
    for c in out:
        if c.label not in seen:
            seen.add(c.label)
            unique.append(c)
    return unique
