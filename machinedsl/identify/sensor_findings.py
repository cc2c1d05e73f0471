"""Which sensor explains what: diagnose's missing effects grouped by the sensor each is a function of, with the
fitted relation (µm or µrad per K, or per mm and K for an axis scale) from the refit with all of them added.

docs/thermal.md, "Diagnosis with sensors".
"""

from __future__ import annotations

from dataclasses import dataclass

from machinedsl.model import Machine


@dataclass(frozen=True)
class SensorEffect:
    """One missing effect of a sensor: the candidate (``label``, on ``term``, of ``kind``), its fitted gain in
    ``unit`` (None when the refit did not determine it) and, for a lag, the time constant ``tau`` (s)."""

    label: str
    term: str
    kind: str
    gain: float | None
    unit: str
    tau: float | None = None

    def to_json(self) -> dict:
        return {"candidate": self.label, "term": self.term, "kind": self.kind, "gain": self.gain, "unit": self.unit,
                "tau_s": self.tau}

    def text(self) -> str:
        gain = f"{self.gain:.4g} {self.unit}" if self.gain is not None else "gain not determined"
        lag = f", lagged by {self.tau:.4g} s ({self.tau / 60:.3g} min)" if self.tau is not None else ""
        return f"{self.term}: {gain}{lag} ({self.label})"


@dataclass(frozen=True)
class SensorFinding:
    """A declared sensor and the missing effects it explains (none: it explains nothing the data show)."""

    sensor: str
    label: str
    unit: str
    effects: tuple[SensorEffect, ...]

    def to_json(self) -> dict:
        return {"sensor": self.sensor, "label": self.label, "unit": self.unit,
                "explains": [e.to_json() for e in self.effects]}

    def text(self) -> str:
        who = f"{self.sensor} ({self.label})" if self.label else self.sensor
        if not self.effects:
            return f"{who}: explains none of the missing effects"
        return f"{who} explains " + "; ".join(e.text() for e in self.effects)


def sensor_findings(machine: Machine, missing: list, refit) -> tuple[SensorFinding, ...]:
    """One finding per declared sensor of ``machine``: the candidates of ``missing`` that are functions of it
    (``Candidate.sensor``), with their gains from ``refit`` (the fit of the machine with all of ``missing`` added)."""
    out = []
    for sensor in machine.sensors:
        effects = tuple(_effect(c, refit) for c in missing if c.sensor == sensor.name)
        out.append(SensorFinding(sensor.name, sensor.label, sensor.unit, effects))
    return tuple(out)


def _effect(candidate, refit) -> SensorEffect:
    """The fitted gain of ``candidate``'s model in the refit: the last use of its model (and sensor) in its term."""
    call = candidate.call
    gain, unit = None, ""
    if refit is not None:
        term = refit.machine.term(candidate.term)
        index = max((k for k, u in enumerate(term.models) if u.model == call.name
                     and (u.variable == candidate.sensor or candidate.sensor in u.basis.axes)), default=None)
        found = [r for r in refit.parameters if r.parameter.term == candidate.term
                 and r.parameter.model_index == index]
        if found:
            gain, unit = float(found[0].value), found[0].parameter.unit
            if found[0].status != "fitted":
                gain = None
    return SensorEffect(candidate.label, candidate.term, candidate.kind, gain, unit, call.keyword("tau"))
