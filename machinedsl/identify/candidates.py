"""The candidate library of ``diagnose``: physical effects a model may be missing.

Every candidate is one statement a user can paste before the machine's closing brace
(``errors { EXX += backlash }``), with a kind and a sentence on its physical cause:

- every ISO 230-1/-7 term of every axis that the model lacks — motion errors, and the location
  errors that mean something (DESIGN.md §2): the orientations of a linear axis; the two positions
  across a rotary axis, its two tilts and its zero offset. Never a translation of a linear axis or
  along a rotary axis's own direction (those only move the tool or workpiece placement);
- backlash on each axis's positioning;
- drift and thermal growth on each linear axis's positioning (when the data have time);
- cyclic errors of each linear axis over a range of periods (lead-screw pitches, fractions of the stroke);
- higher orders of the polynomial models already in the model (``EXX += legendre(4, first=4)`` on
  ``legendre(3)``: the next order alone, so nothing added duplicates what is there).

Plugins: a term-model plugin (entry-point group ``machinedsl.terms``) may define
``candidates(axis: AxisInfo, machine) -> list[tuple[term, ModelCall, cause]]``; its proposals join the library.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from machinedsl.language import ast
from machinedsl.language.edit import call_text, errors_block, statement_text, term_statement
from machinedsl.language.iso import describe
from machinedsl.model import Joint, Machine
from machinedsl.terms import AxisInfo, available_models
from machinedsl.terms.call import ModelCall

#: lead-screw pitches and other cycle lengths tried, mm (converted to the file's length unit)
PITCHES_MM = (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10, 12, 12.5, 16, 20, 25, 32, 40, 50, 64, 80, 100, 125, 160, 200)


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


def _own(joint: Joint) -> int:
    """0..2: the local direction an axis moves along / turns about (its largest component)."""
    d = [abs(float(c)) for c in joint.direction]
    return d.index(max(d))


def axis_info(machine: Machine, joint: Joint, component: str) -> AxisInfo:
    return AxisInfo(joint.axis, joint.kind, joint.range, machine.units.position_unit(joint.kind),
                    machine.units.term_unit(component in "XYZ"))


def _length_mm(machine: Machine) -> float:
    from machinedsl.model.units import FACTORS

    return float(FACTORS["length"][machine.units.length])


def _turn(machine: Machine) -> float:
    return 360.0 if machine.units.angle == "deg" else 6.283185307179586


def _fmt(value: float) -> str:
    return f"{value:.6g}"


def _round(value: float) -> float:
    """A number of a candidate's arguments: 6 significant digits, as it is shown."""
    return float(_fmt(value))


def _call(name: str, *args: float, **kwargs: float) -> ModelCall:
    return ModelCall(name, tuple(float(a) for a in args), tuple((k, _round(v)) for k, v in kwargs.items()))


def library(machine: Machine, duration: float = 0.0, periods: tuple[float, ...] | None = None) -> list[Candidate]:
    """Every candidate for ``machine`` (``duration``: time span of the data, s; 0 = no time candidates)."""
    present = {t.name: t for t in machine.terms}
    out: list[Candidate] = []

    def add(term: str, joint: Joint, component: str, location: bool, model: ModelCall, kind: str, cause: str) -> None:
        new = term not in present
        out.append(Candidate(term, joint.axis, component, location, model, kind, cause, new))

    for joint in machine.axes:
        if machine.axis_side(joint.axis) not in ("tool", "workpiece"):
            continue
        axis = joint.axis
        d = _own(joint)
        own_t, own_r = "XYZ"[d], "ABC"[d]
        span = (joint.range[1] - joint.range[0]) if joint.range else None
        if joint.kind == "linear":
            for comp in "XYZABC":
                term = f"E{comp}{axis}"
                if term in present:
                    continue
                if comp in "XYZ":
                    model = _call("legendre", 3) if comp == own_t and joint.range else (
                        _call("legendre", 2) if joint.range else _call("poly", 2))
                else:
                    model = _call("poly", 1)
                add(term, joint, comp, False, model, "motion error", _motion_cause(machine, term, axis, comp, own_t))
            for comp in "ABC":
                term = f"E{comp}0{axis}"
                if term not in present:
                    add(term, joint, comp, True, _call("const"), "squareness", _location_cause(term, axis, comp, "linear"))
        else:
            turn = _turn(machine)
            for comp in "XYZABC":
                term = f"E{comp}{axis}"
                if term not in present:
                    add(term, joint, comp, False, _call("fourier", 1, period=turn), "motion error",
                        _motion_cause(machine, term, axis, comp, own_r))
            # translations along the axis's own direction only shift a placement (one rule, in the model)
            for comp in [c for c in "XYZ" if not machine.is_placement_offset(f"E{c}0{axis}")] + list("ABC"):
                term = f"E{comp}0{axis}"
                if term not in present:
                    add(term, joint, comp, True, _call("const"), "location error", _location_cause(term, axis, comp, "rotary"))
        pos = f"E{own_t if joint.kind == 'linear' else own_r}{axis}"
        pos_comp = own_t if joint.kind == "linear" else own_r
        if not _has_model(present.get(pos), "backlash"):
            add(pos, joint, pos_comp, False, _call("backlash"), "backlash",
                f"lost motion when {axis} reverses: play in the drive (ball-screw nut, bearings, gears) or an "
                "uncompensated reversal error")
        if joint.kind != "linear":
            continue
        if duration > 0:
            for tau in (duration / 3, duration):
                if not _has_model(present.get(pos), "thermal"):
                    add(pos, joint, pos_comp, False, _call("thermal", tau=tau), "thermal",
                        f"{axis} positioning error grows with position and with time: thermal expansion of the {axis} "
                        "drive (ball screw) as it warms up")
            if not _has_model(present.get(pos), "drift"):
                add(pos, joint, pos_comp, False, _call("drift"), "drift",
                    f"the reading along {axis} drifts in time: warm-up of the machine structure or of the set-up")
                add(pos, joint, pos_comp, False, _call("drift", tau=duration / 3), "drift",
                    f"the reading along {axis} settles in time: warm-up of the machine structure or of the set-up")
        if span:
            scale = 1.0 / _length_mm(machine)
            tried = periods if periods is not None else tuple(p * scale for p in PITCHES_MM)
            for period in tried:
                if period < span / 1.5:
                    add(pos, joint, pos_comp, False, _call("fourier", 1, period=period), "cyclic",
                        f"a cyclic error of period {_fmt(period)} {machine.units.length} on {axis}: lead-screw pitch "
                        "error or drunkenness (once per screw turn), or an encoder/scale interpolation error")
    for term in machine.terms:
        if term.placement:  # a fixed placement's constant error has no shape to grow
            continue
        highest: dict[str, tuple[int, str]] = {}  # family -> (highest order, the use's text)
        for use in term.models:
            if (use.model in ("legendre", "poly") and use.variable == term.axis
                    and int(use.args[0]) > highest.get(use.model, (0, ""))[0]):
                highest[use.model] = (int(use.args[0]), use.text)
        joint = machine.axis(term.axis)
        if machine.axis_side(term.axis) not in ("tool", "workpiece"):
            continue
        for family, (order, text) in highest.items():
            if family == "legendre" and joint.range is None:
                continue
            n = order + 1
            add(term.name, joint, term.component, False, _call(family, n, first=n), "higher order",
                f"{term.name} has more shape along {term.axis} than {text} can follow: "
                "a higher-order term (worn or bent guideway, pitch error of a longer wavelength)")
    out += _plugin_candidates(machine, present)
    seen: set[str] = set()
    unique = []
    for c in out:
        if c.label not in seen:
            seen.add(c.label)
            unique.append(c)
    return unique


def periodogram_candidates(problem, residual, present: list[Candidate]) -> list[Candidate]:
    """Per linear axis, the strongest period of the residuals of its own component along it (Lomb–Scargle), as a
    cyclic candidate — unless a listed period lies within the periodogram's resolution of it already.

    ``problem``: the fit's :class:`~machinedsl.identify.problem.Problem`; ``residual``: µm per observation.
    """
    machine, meas, obs = problem.machine, problem.meas, problem.obs
    out = []
    listed = {(c.term, c.axis): [] for c in present}
    for c in present:
        period = c.call.keyword("period")
        if c.call.name == "fourier" and c.call.args == (1.0,) and period is not None:
            listed[(c.term, c.axis)].append(period)
    for joint in machine.axes:
        if joint.kind != "linear" or not joint.range or machine.axis_side(joint.axis) not in ("tool", "workpiece"):
            continue
        comp = "XYZ"[_own(joint)]
        term = f"E{comp}{joint.axis}"
        sel = problem.moving(joint.axis) & np.isin(obs.label, [f"e{comp.lower()}", "e"])
        q, r = meas.inputs[joint.axis][obs.row[sel]], residual[sel]
        span = float(np.ptp(q)) if len(q) else 0.0
        p_min = max(PITCHES_MM[0] / _length_mm(machine), 2.5 * span / max(len(np.unique(q)) - 1, 1))
        p_max = span / 1.5
        if len(q) < 12 or p_min >= p_max:
            continue
        period, searched = _strongest_period(q, r, p_min, p_max, span)
        near = [p for p in listed.get((term, joint.axis), []) if abs(1 / p - 1 / period) < 0.5 / span]
        if near:
            continue
        out.append(Candidate(term, joint.axis, comp, False, _call("fourier", 1, period=float(f"{period:.4g}")),
                             "cyclic", f"a cyclic error of period {period:.4g} {machine.units.length} on {joint.axis}, "
                             "the strongest in the residuals' periodogram: lead-screw pitch error, or an encoder/"
                             "scale interpolation error", term not in {t.name for t in machine.terms}, searched))
    return out


def _strongest_period(q, r, p_min: float, p_max: float, span: float) -> tuple[float, int]:
    """The period (file units) of the highest periodogram peak between ``p_min`` and ``p_max``, and how many
    independent frequencies that search covered.

    Few points (lines of targets): Lomb–Scargle on the points themselves. Many (a tracker's thousands): their
    means in bins of ``p_min``/8 on a uniform grid, and the FFT of that (Lomb–Scargle would take seconds)."""
    searched = max(int(span * (1 / p_min - 1 / p_max)), 1)
    if len(q) <= 4000:
        from scipy.signal import lombscargle

        f = np.arange(1 / p_max, 1 / p_min, 1 / (4 * span))
        power = lombscargle(q, r - r.mean(), 2 * np.pi * f, normalize=True)
        return float(1 / f[int(np.argmax(power))]), searched
    width = p_min / 8
    which = np.minimum(((q - q.min()) / width).astype(int), int(span / width))
    count = np.bincount(which)
    means = np.divide(np.bincount(which, r - r.mean()), count, out=np.zeros(len(count)), where=count > 0)
    spectrum = np.abs(np.fft.rfft(means, n=4 * len(means))) ** 2
    f = np.fft.rfftfreq(4 * len(means), d=width)
    inside = (f >= 1 / p_max) & (f <= 1 / p_min)
    return float(1 / f[inside][int(np.argmax(spectrum[inside]))]), searched


def _has_model(term, name: str) -> bool:
    return term is not None and any(u.model == name for u in term.models)


def _motion_cause(machine: Machine, term: str, axis: str, comp: str, own: str) -> str:
    from machinedsl.language.iso import split_iso_name

    iso = split_iso_name(term, machine.axis_names)
    what = describe(term, iso, machine.axis(axis).kind)
    if machine.axis(axis).kind == "linear":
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


def _plugin_candidates(machine: Machine, present: dict) -> list[Candidate]:
    out = []
    for model in available_models().values():
        hook = getattr(model, "candidates", None)
        if not callable(hook):
            continue
        for joint in machine.axes:
            info = axis_info(machine, joint, "X")
            for term, call, cause in hook(info, machine) or ():
                comp = term[1]
                out.append(Candidate(term, joint.axis, comp, term[2:3] == "0" and term[3:] == joint.axis, call,
                                     f"plugin {model.name}", cause, term not in present))
    return out
