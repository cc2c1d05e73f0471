"""Plain-text report of a diagnosis (the ``diagnose`` command's output)."""

from __future__ import annotations

from machinedsl.identify.diagnose import Diagnosis

#: a statement longer than this (a gravity moment written out) is said by name; ``--verbose`` prints it whole
LONG_SNIPPET = 160


def diagnosis_lines(d: Diagnosis, top: int = 8, verbose: bool = False) -> list[str]:
    """The text of a diagnosis; candidates by their short names (``ECA2 = gravity(A2)``), the full expression of a
    long one only when ``verbose`` (the JSON always has it)."""
    fit = d.fit

    def name(c) -> str:
        return c.label if verbose else c.name

    out = [f"{fit.machine.name} against {fit.problem.meas.path}: {fit.n_values} values",
           f"rms after fitting the model {d.rms:.4g} um; " + (f"noise about {d.noise:.3g} um (from {d.noise_source})"
                                                              if fit.enough_data else "noise unknown"),
           f"verdict: {d.verdict}" + (f" ({', '.join(f.data for f in d.off_noise)}: residual not at its own noise)"
                                      if d.off_noise and not d.missing else "")]
    if len(d.files) > 1 or d.off_noise:
        width = max(len(f.data) for f in d.files)
        for f in d.files:
            out.append(f"  {f.data:<{width}}  rms {f.rms:.3g} um, noise {f.noise:.3g} um ({f.describe()}): "
                       + ("at its noise" if f.at_noise else f"NOT at its noise (p = {f.p_value:.2g})"))
    for line in d.where:
        out.append(f"  where it fails: {line}")
    if d.missing:
        out.append("")
        out.append("missing (best first; each passes p < 0.01 after Bonferroni, dBIC < -10, and size > 0.1 noise):")
        for k, s in enumerate(d.missing, start=1):
            c = s.candidate
            held = (f"; held out {s.heldout_rms[0]:.3g} -> {s.heldout_rms[1]:.3g} um" if s.heldout_rms else "")
            out.append(f"  {k}. {name(c)}  ({c.kind}; p = {s.p_value:.2g}, dBIC {s.delta_bic:.1f}, "
                       f"rms after a refit {s.rms_after:.3g} um{held})")
            out.append(f"     add:   {c.snippet}" if verbose or len(c.snippet) <= LONG_SNIPPET else
                       f"     add:   the statement of {c.name} ({len(c.snippet)} characters: --verbose or --json)")
            out.append(f"     cause: {c.cause}")
            if s.aliases:
                out.append(f"     these data cannot tell it from: {', '.join(s.aliases[:6])}")
            if s.group:
                apart = (f"; to tell them apart, measure: {s.separate_by} (machinedsl plan)" if s.separate_by
                         else "")
                out.append(f"     group (explain > 98 % of each other; named by the simplest reading): "
                           f"{', '.join(s.group[:6])}{apart}")
    if d.sensors:
        out.append("")
        out.append("what the sensors explain (gains from the refit with the missing effects added):")
        out += [f"  {f.text()}" for f in d.sensors]
    others = [s for s in d.candidates if not s.significant][:top]
    width = max([40] + [len(name(s.candidate)) + 1 for s in others] + [len(name(a.candidate)) + 1 for a in d.aliased[:6]])
    if others:
        out.append("")
        out.append(f"best of the other {len(d.candidates) - len(d.missing)} candidates (not significant):")
        for s in others:
            only = f"  {s.heldout} (held out {s.heldout_rms[0]:.3g} -> {s.heldout_rms[1]:.3g} um)" if s.heldout else ""
            out.append(f"  {name(s.candidate):<{width}} p = {s.p_value:<9.2g} dBIC {s.delta_bic:>8.1f}  "
                       f"rms -> {s.rms_after:.3g} um{only}")
    if d.aliased:
        out.append("")
        out.append(f"aliased with the model or invisible in these data ({len(d.aliased)}), e.g.:")
        for a in d.aliased[:6]:
            out.append(f"  {name(a.candidate):<{width}} {a.reason}")
    return out
