"""The results of the public API (:mod:`machinedsl.api`), every one of them: frozen dataclasses of numbers, one
serializer each. They wrap what the computation returns (``identify``, ``compensate``, ...) and lay it out
through :mod:`machinedsl.present`; the API makes them and nothing here imports the API.

``to_dict()`` is exactly what the command prints with ``--json`` (the command prints ``result.to_dict()``), so the
two cannot drift; ``lines()`` is the command's text output. In Jupyter a result shows itself as a table
(``_repr_markdown_`` / ``_repr_html_``) with its main plot. Units are named in each field's doc: positions and
deviations µm, angles µrad, parameter values in their own units (``units``), axis positions in the machine's.

The plots are drawn (matplotlib) only when a result is shown, never when it is made.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from machinedsl.identify.diagnose import Diagnosis, Scored
    from machinedsl.identify.evaluate import Evaluation
    from machinedsl.identify.fit import FitResult
    from machinedsl.identify.plan import Plan
    from machinedsl.model import Machine


# --- tables for notebooks -----------------------------------------------------------------------------------------

def _cell(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return "–" if not math.isfinite(value) else f"{value:.4g}"
    return str(value)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown table (``|`` in cells escaped)."""
    def line(cells):
        return "| " + " | ".join(_cell(c).replace("|", "\\|") for c in cells) + " |"

    return "\n".join([line(header), "|" + "|".join("---" for _ in header) + "|"] + [line(r) for r in rows])


def html_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """An HTML table, every cell escaped."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_cell(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _image(png: bytes | None, alt: str, markdown: bool) -> str:
    if not png:
        return ""
    data = base64.b64encode(png).decode("ascii")
    if markdown:
        return f"\n\n![{alt}](data:image/png;base64,{data})"
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}" style="max-width:100%"/>'


@dataclass(frozen=True)
class _Shown:
    """What a result shows in a notebook: a title, lines of text, tables (caption, header, rows), one plot."""

    title: str
    lines: tuple[str, ...]
    tables: tuple[tuple[str, tuple[str, ...], tuple[tuple, ...]], ...]
    plot: bytes | None
    plot_name: str

    def markdown(self) -> str:
        parts = [f"**{self.title}**", ""] + [f"- {line}" for line in self.lines]
        for caption, header, rows in self.tables:
            parts += ["", f"*{caption}*", "", markdown_table(header, rows)]
        return "\n".join(parts) + _image(self.plot, self.plot_name, markdown=True)

    def html(self) -> str:
        parts = [f"<p><b>{html.escape(self.title)}</b></p>",
                 "<ul>" + "".join(f"<li>{html.escape(line)}</li>" for line in self.lines) + "</ul>"]
        for caption, header, rows in self.tables:
            parts += [f"<p><i>{html.escape(caption)}</i></p>", html_table(header, rows)]
        return "".join(parts) + _image(self.plot, self.plot_name, markdown=False)


class _Notebook:
    """Mixin: ``_repr_markdown_`` and ``_repr_html_`` from ``_shown()``."""

    def _shown(self) -> _Shown:  # pragma: no cover - every result defines it
        raise NotImplementedError

    def _repr_markdown_(self) -> str:
        return self._shown().markdown()

    def _repr_html_(self) -> str:
        return self._shown().html()


# --- fit ----------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FitReport(_Notebook):
    """What ``machinedsl.fit`` found (``machinedsl fit --json`` is ``to_dict()``).

    ``model``: the machine that was fitted; ``machine`` (made when first asked for): the fitted machine, the model
    with every fitted value known (held parameters at 0). ``symbols``, ``values``, ``std``, ``units``, ``status``: one entry per
    free parameter, values and 1σ standard errors in the parameter's own unit (``units``: µm, µrad, µm/mm, ...; std
    NaN where the data give none), status fitted | aliased | not observable | not determined. ``rms_before`` /
    ``rms_after``: µm, RMS of the measured values against the nominal machine / the fit (instrument offsets
    removed). ``residual``: µm (µrad for angles), one per measured value. ``sigma``: µm, the noise estimated from
    the fit. ``held_out``: the evaluation of the fitted machine on ``test`` data, if given (train files first).
    """

    model: Machine = field(repr=False)
    symbols: tuple[str, ...]
    values: np.ndarray
    std: np.ndarray
    units: tuple[str, ...]
    status: tuple[str, ...]
    rms_before: float
    rms_after: float
    sigma: float
    n_values: int
    residual: np.ndarray = field(repr=False)
    detail: FitResult = field(repr=False)
    held_out: Evaluation | None = field(default=None, repr=False)
    original: str | None = field(default=None, repr=False)

    @cached_property
    def machine(self) -> Machine:
        """The fitted machine: the model with every fitted value known (held parameters at 0)."""
        from machinedsl.language import with_values

        return with_values(self.model, self.detail.values()) if self.detail.parameters else self.model

    @staticmethod
    def of(result: FitResult, held_out: Evaluation | None = None, original: str | None = None) -> FitReport:
        params = result.parameters
        return FitReport(
            result.machine,
            tuple(r.parameter.symbol for r in params), np.array([r.value for r in params], dtype=float),
            np.array([np.nan if r.std is None else r.std for r in params], dtype=float),
            tuple(r.parameter.unit for r in params), tuple(r.status for r in params),
            result.rms_before, result.rms_after, result.sigma, result.n_values, result.residual, result,
            held_out, original)

    def to_dict(self) -> dict:
        out = self.detail.to_json()
        if self.held_out is not None:
            files = self.held_out.to_json()["files"]
            n = len(self.detail.problem.parts)
            out["train"], out["test"] = files[:n], files[n:]
        return out

    def lines(self) -> list[str]:
        from machinedsl.identify.evaluate import side_by_side
        from machinedsl.present.summary import fit_table

        out = fit_table(self.detail)
        if self.held_out is not None:
            out += [""] + side_by_side(self.held_out, len(self.detail.problem.parts))
        return out

    def fitted_text(self) -> str:
        """The machine file's text with the fitted values in ``[...]`` and the standard errors in comments
        (``machinedsl fit -o``): the file as read, every other byte kept."""
        from machinedsl.identify.fitted_file import fitted_text

        return fitted_text(self.detail, self.original)

    def placements_text(self) -> str | None:
        """``FITTED.placements.json``'s text (``fit -o`` writes it beside the fitted file, ``placements_path``): the
        instruments' fitted placements, for ``evaluate --same-placement``; None when the data had none fitted."""
        from machinedsl.identify.placements_file import placements_document

        placements = self.to_dict().get("placements") or []
        return placements_document(self.model.name, placements) if placements else None

    @staticmethod
    def placements_path(fitted: str) -> str:
        """Where ``fit -o FITTED.machine`` writes the placements: ``FITTED.placements.json``."""
        from machinedsl.identify.placements_file import placements_path

        return placements_path(fitted)

    def plot(self) -> bytes | None:
        """The main plot (PNG): each fitted motion error over its axis with its ±2σ band; without one, the
        residuals before and after the fit."""
        from machinedsl.present import figures
        from machinedsl.present.plots import before_after_chart

        return figures.term_curves(self.detail) or before_after_chart(self.detail.problem.y_projected, self.residual,
                                                                       ("nominal machine", "fitted model"))

    def _shown(self) -> _Shown:
        d = self.detail
        lines = [f"{d.n_values} values; rms {self.rms_before:.4g} um before, {self.rms_after:.4g} um after the fit"
                 + (f" (sigma {self.sigma:.3g} um, dof {d.dof})" if d.enough_data else f" ({d.not_enough_data()})")]
        ident = d.identifiability
        lines.append(f"identifiability: rank {ident['rank']} of {ident['n_params']}")
        rows = tuple((r.parameter.term, r.parameter.model, r.parameter.name, r.value, r.std, r.parameter.unit,
                      r.status) for r in d.parameters)
        tables = [("parameters (1 std)", ("term", "model", "name", "value", "std", "unit", "status"), rows)]
        if self.held_out is not None:
            tables.append(_evaluation_table(self.held_out, len(d.problem.parts)))
        return _Shown(f"fit of {d.machine.name} to {d.problem.meas.path}", tuple(lines), tuple(tables), self.plot(),
                      "term curves")


# --- evaluate -----------------------------------------------------------------------------------------------------

def _evaluation_table(e: Evaluation, n_train: int = 0):
    names = [("train" if k < n_train else "test") if n_train else "" for k in range(len(e.files))]
    rows = tuple(((f"{n}: " if n else "") + f.path, f.n_values, f.rms, f.rms_nominal, f.norm_mean, f.norm_std,
                  f.norm_max) for n, f in zip(names, e.files))
    return ("per file (um)", ("data", "values", "rms", "rms nominal", "|e| mean", "|e| std", "|e| max"), rows)


@dataclass(frozen=True)
class EvaluateReport(_Notebook):
    """A machine's known values against measurements, nothing of the machine fitted (``machinedsl evaluate
    --json`` is ``to_dict()``). One entry per file: ``paths``, ``rms`` and ``rms_nominal`` (µm, against the
    machine / the nominal machine, instrument offsets fitted), ``norm_mean``, ``norm_std``, ``norm_max`` (µm, of
    the position-error norm at rows measuring ex, ey, ez; NaN where there are none)."""

    machine: Machine = field(repr=False)
    paths: tuple[str, ...]
    rms: np.ndarray
    rms_nominal: np.ndarray
    norm_mean: np.ndarray
    norm_std: np.ndarray
    norm_max: np.ndarray
    warnings: tuple[str, ...]
    detail: Evaluation = field(repr=False)

    @staticmethod
    def of(e: Evaluation) -> EvaluateReport:
        files = e.files
        return EvaluateReport(e.machine, tuple(f.path for f in files), *(
            np.array([getattr(f, k) for f in files], dtype=float)
            for k in ("rms", "rms_nominal", "norm_mean", "norm_std", "norm_max")), e.warnings, e)

    def to_dict(self) -> dict:
        return self.detail.to_json()

    def lines(self) -> list[str]:
        return self.detail.lines()

    def plot(self) -> bytes:
        """The main plot (PNG): each file's rms against the machine and against the nominal machine."""
        from machinedsl.present.plots import evaluation_chart

        return evaluation_chart(self.paths, self.rms, self.rms_nominal)

    def _shown(self) -> _Shown:
        return _Shown(f"{self.machine.name}: held-out evaluation (instrument offsets fitted, nothing of the machine)",
                      tuple(f"warning: {w}" for w in self.warnings), (_evaluation_table(self.detail),), self.plot(),
                      "rms per file")


# --- diagnose -----------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class DiagnoseReport(_Notebook):
    """What the model misses (``machinedsl diagnose --json`` is ``to_dict()``).

    ``verdict``: "missing effect", "consistent with noise" or why the data cannot tell. ``rms``: µm after fitting
    the model; ``noise``: µm, the measurement noise estimated (NaN when the data cannot tell). ``missing``: the
    candidate effects that pass the stopping rule, best first; ``snippets``: their statements, each pasteable before
    the machine's closing ``}`` (``machinedsl.extend`` takes a snippet or the candidate itself). ``fit``: the fit the
    diagnosis is of."""

    verdict: str
    rms: float
    noise: float
    snippets: tuple[str, ...]
    missing: tuple[Scored, ...] = field(repr=False)
    fit: FitReport = field(repr=False)
    detail: Diagnosis = field(repr=False)

    @staticmethod
    def of(d: Diagnosis, original: str | None = None) -> DiagnoseReport:
        return DiagnoseReport(d.verdict, d.rms, d.noise, tuple(s.candidate.snippet for s in d.missing), d.missing,
                              FitReport.of(d.fit, original=original), d)

    def to_dict(self) -> dict:
        return self.detail.to_json()

    def lines(self, verbose: bool = False) -> list[str]:
        """The text ``diagnose`` prints; ``verbose``: long candidates' full expressions, not their short names."""
        from machinedsl.present.diagnose_text import diagnosis_lines

        return diagnosis_lines(self.detail, verbose=verbose)

    def figures(self) -> list:
        """Every figure of the diagnosis (``diagnose --plots``): objects with ``name`` (a file name), ``kind``,
        ``caption`` and ``png`` (bytes)."""
        from machinedsl.present.report import diagnosis_figures

        return diagnosis_figures(self.detail)[0]

    def plot(self) -> bytes:
        """The main plot (PNG): the best candidates by ΔBIC, the significant ones in red."""
        from machinedsl.present.plots import candidates_chart

        return candidates_chart(self.detail)

    def _shown(self) -> _Shown:
        d = self.detail
        data = self.to_dict()
        lines = [f"verdict: {self.verdict}", f"rms {self.rms:.4g} um; noise "
                 + (f"{self.noise:.3g} um (from {d.noise_source})" if math.isfinite(self.noise) else "unknown")]
        lines += [f"where it fails: {w}" for w in d.where]
        tables = [("missing (paste the snippet before the machine's closing brace)",
                   ("term", "model", "kind", "snippet", "p", "dBIC", "rms after (um)"),
                   tuple((s.candidate.term, s.candidate.model, s.candidate.kind, s.candidate.snippet, s.p_value,
                          s.delta_bic, s.rms_after) for s in d.missing))]
        groups = data.get("groups")
        if groups:  # candidates these data cannot tell apart, named by the simplest reading
            keys = list(dict.fromkeys(k for g in groups for k in g))
            tables.append(("groups (effects these data cannot tell apart)", tuple(keys),
                           tuple(tuple(", ".join(map(str, v)) if isinstance(v, (list, tuple)) else v
                                       for v in (g.get(k) for k in keys)) for g in groups)))
        others = [s for s in d.candidates if not s.significant][:8]
        if others:
            tables.append(("best of the other candidates (not significant)", ("candidate", "p", "dBIC", "rms after (um)"),
                           tuple((s.candidate.label, s.p_value, s.delta_bic, s.rms_after) for s in others)))
        title = f"diagnosis of {d.fit.machine.name} against {d.fit.problem.meas.path}"
        return _Shown(title, tuple(lines), tuple(tables), self.plot(), "candidates")


# --- check --------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CheckReport:
    """A valid machine, described: ``lines()`` is what ``machinedsl check`` prints (``path``: the file's name there)."""

    machine: Machine

    def lines(self, path: str | None = None) -> list[str]:
        from machinedsl.present.describe import machine_notes, sensor_lines, term_lines, tree_lines

        machine = self.machine
        out = [f"{machine.name}: {machine.title}" if machine.title else machine.name,
               f"  file:   {path or machine.path}", f"  units:  {machine.units.line()}"]
        if machine.params:
            out.append("  params: " + ", ".join(f"{p.name} = {p.value:g}" for p in machine.params))
        out += [f"  inputs: {', '.join(machine.inputs)}", "", "tree (tool relative to workpiece):"]
        out += tree_lines(machine)
        n_params = len(machine.parameters)
        n_known = sum(p.known for p in machine.parameters)
        out += ["", f"error terms: {len(machine.terms)} terms, {n_params} parameters ({n_params - n_known} to fit, "
                    f"{n_known} known)"]
        out += term_lines(machine) or ["  (none)"]
        if machine.sensors:
            out += ["", f"sensors: {len(machine.sensors)} (temperatures; docs/thermal.md)"] + sensor_lines(machine)
        notes = machine_notes(machine, path)
        out += ["", *notes] if notes else []
        out += ["", "OK: no problems found."]
        return out

    def _repr_markdown_(self) -> str:
        return "```\n" + "\n".join(self.lines()) + "\n```"


# --- derive -------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class DeriveReport(_Notebook):
    """The closed-form first-order error (``machinedsl derive --format json`` is ``to_dict()``).

    ``error``: six sympy expressions ex, ey, ez (µm), ea, eb, ec (µrad) in the axis positions, params and the error
    terms (with ``expand``: the terms' model parameters); ``frame``: workpiece or tool. ``derivation``: the
    kinematics' own object (``term_values``, ``columns``, ``nominal``); ``jacobian``: the 6 × n pose Jacobian
    (dx, dy, dz in the length unit, wx, wy, wz in rad, per unit of each axis); ``tw``: seed 000's TW matrices
    per body (``frame="tool"`` only)."""

    machine: Machine = field(repr=False)
    frame: str
    error: tuple = field(repr=False)
    derivation: Any = field(repr=False)
    jacobian: Any = field(repr=False)
    tw: dict | None = field(default=None, repr=False)
    expand: bool = False

    def to_dict(self) -> dict:
        from machinedsl.kinematics.derive import COMPONENT_NAMES

        m, d = self.machine, self.derivation
        out = {
            "machine": m.name,
            "frame": self.frame,
            "units": {"position_error": "um", "orientation_error": "urad", "length": m.units.length,
                      "angle": m.units.angle, "terms": {"translational": m.units.error, "rotational": m.units.tilt}},
            "inputs": list(m.inputs),
            "error": {name: str(e) for name, e in zip(COMPONENT_NAMES, self.error)},
            "terms": {name: str(v) for name, v in d.term_values.items()},
            "columns": {name: [str(c) for c in col] for name, col in d.columns.items()},
            "nominal": {"position": [str(d.nominal[i, 3]) for i in range(3)], "rotation": _strings(d.nominal[:3, :3])},
            "pose_jacobian": {"axes": list(m.axis_names), "rows": ["dx", "dy", "dz", "wx", "wy", "wz"],
                              "matrix": _strings(self.jacobian)},
        }
        if self.tw is not None:
            out["tw"] = {body: _strings(t) for body, t in self.tw.items()}
        return out

    def latex_lines(self) -> list[str]:
        """``derive --format latex``."""
        import sympy as sp

        from machinedsl.kinematics.derive import COMPONENT_NAMES

        out = [f"e_{name[1]} = {sp.latex(e)} \\\\" for name, e in zip(COMPONENT_NAMES, self.error)]
        out += [f"TW[M_{{{body}}}^t] = {sp.latex(t)} \\\\" for body, t in (self.tw or {}).items()]
        return out

    def lines(self) -> list[str]:
        """``derive`` (text)."""
        from machinedsl.kinematics.derive import COMPONENT_NAMES

        m, d = self.machine, self.derivation
        frame = "workpiece frame" if self.frame == "workpiece" else "tool frame"
        out = [f"{m.name}: first-order error of the tool relative to the workpiece, {frame}",
               f"  position error ex, ey, ez in um; orientation error ea, eb, ec in urad; axis positions in "
               f"{m.units.length} / {m.units.angle}; terms in {m.units.error} / {m.units.tilt}", ""]
        out += [f"{name} = {e}" for name, e in zip(COMPONENT_NAMES, self.error)]
        if not self.expand:
            out += ["", "terms:"] + [f"  {name} = {value}" for name, value in d.term_values.items()]
        out += ["", "nominal tool position in the workpiece frame:"]
        out += [f"  {axis} = {value}" for axis, value in zip("xyz", d.nominal[:3, 3])]
        if self.tw is not None:
            out += ["", "TW matrices (differential motion of each body's frame -> tool frame, seed 000 eq. 2):"]
            out += [f"  TW[{body}] = {t.tolist()}" for body, t in self.tw.items()]
        return out

    def _shown(self) -> _Shown:
        from machinedsl.kinematics.derive import COMPONENT_NAMES

        rows = tuple((name, str(e)) for name, e in zip(COMPONENT_NAMES, self.error))
        return _Shown(f"{self.machine.name}: first-order error, {self.frame} frame",
                      ("ex, ey, ez in um; ea, eb, ec in urad",), (("error", ("component", "expression"), rows),),
                      None, "")


def _strings(matrix) -> list[list[str]]:
    return [[str(matrix[i, j]) for j in range(matrix.cols)] for i in range(matrix.rows)]


# --- plan ---------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PlanResult:
    """What ``plan`` proposes (``machinedsl plan``; ``to_dict`` is the ``--json`` output): every field of the
    :class:`~machinedsl.identify.plan.Plan` it holds reads through (``tests``, ``chosen``, ``rows``,
    ``expected_std``, ``poses_text()``, ``gcode_text()``, ...)."""

    plan: Plan

    def __getattr__(self, name: str):
        if name == "plan":  # not yet set (copy, unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.plan, name)

    def to_dict(self) -> dict:
        from machinedsl.identify.fit import finite

        return finite({"machine": self.machine, "data": list(self.data), "target_um": self.target_um,
                "planned_for": "every parameter (the file gives all values)" if self.all_free else "free parameters",
                "tests": [c.to_dict() for c in self.tests], "rows": self.rows, "goals_met": self.goals_met,
                "expected_std": dict(self.expected_std), "effect_std_um": dict(self.effect_std_um),
                "unidentifiable": dict(self.unidentifiable),
                "unidentified": {"before": list(self.unidentified_before), "after": list(self.unidentified_after)},
                "groups": {"before": [g.to_dict() for g in self.groups_before],
                           "after": [g.to_dict() for g in self.groups_after]},
                "catalogue": self.n_catalogue,
                "catalogue_short": self.short})

    def lines(self) -> list[str]:
        """The plain-text report of ``machinedsl plan``."""
        out = [f"plan for {self.machine}" + (f" after {', '.join(self.data)}" if self.data else "") +
               f": {len(self.tests)} of {self.n_catalogue} standard tests, {self.rows} rows"]
        if self.all_free:
            out.append("  (the file gives every value: planned for re-identifying all of them)")
        for k, c in enumerate(self.tests, start=1):
            t = c.test
            out.append(f"  {k}. {t.name}  ({t.instrument}, sigma {t.sigma:g} um, {t.n_rows} rows)")
            if c.identifies:
                out.append(f"     identifies: {', '.join(c.identifies)}")
            if c.separates:
                out.append(f"     tells apart: {', '.join(c.separates)}" +
                           (f" (together with {', '.join(c.together)})" if c.together else ""))
        for before, after in zip(self.groups_before, self.groups_after):
            out.append(f"  group {before.name} / {', '.join(before.members)}: separation {before.separation:.3g} -> "
                       f"{after.separation:.3g} sigma")
            out.append(f"     {after.finding()}")
        if self.unidentified_before:
            out.append(f"  unidentified by the data: {', '.join(self.unidentified_before)}; after the plan: "
                       f"{', '.join(self.unidentified_after) or 'none'}")
        if self.expected_std:
            out.append(f"expected standard errors after the plan (target: effect <= {self.target_um:g} um):")
            for name, std in self.expected_std.items():
                out.append(f"  {name:<16} {std:.3g}   (effect {self.effect_std_um[name]:.3g} um)")
        if self.unidentifiable:
            out.append("no standard test identifies (the kinematics, not the plan):")
            out += [f"  {name}: {why}" for name, why in self.unidentifiable.items()]
        if self.short:
            out.append("no choice of tests of the catalogue meets every goal (see above)")
        elif not self.goals_met:
            out.append("not every goal is met within the chosen tests (--max-tests raises the number)")
        return out


# --- simulate -----------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SimulateReport(_Notebook):
    """Virtual measurements (``machinedsl simulate``): ``text`` is the CSV, ``n_rows`` its data rows; ``plan``,
    ``noise`` (µm, µrad for angles), ``seed`` as asked. ``measurements(machine)`` reads it for a model."""

    text: str = field(repr=False)
    n_rows: int
    plan: str
    noise: float
    seed: int
    #: the noise of each row is its ``sigma`` cell (a planned file's); ``noise`` only where a row gives none
    noise_per_row: bool = False

    @property
    def noise_text(self) -> str:
        """How the noise was drawn, in words (µm)."""
        if self.noise_per_row:
            return f"noise: each row's sigma ({self.noise:g} um where a row has none)"
        return f"noise {self.noise:g} um"

    def measurements(self, machine):
        """The data read for ``machine`` (a model to fit), as ``read_measurements`` would."""
        from machinedsl.inputs import read_measurements

        return read_measurements(self.text, machine, name=f"<simulated {self.plan}>")

    def write(self, path, force: bool = False) -> str:
        from machinedsl.io import atomic_write

        atomic_write(path, self.text, force)
        return f"wrote {path}: {self.n_rows} rows, plan {self.plan}, {self.noise_text}, seed {self.seed}"

    def _shown(self) -> _Shown:
        head = tuple(line for line in self.text.splitlines()[:8])
        return _Shown(f"simulated {self.plan}: {self.n_rows} rows, {self.noise_text}, seed {self.seed}", head,
                      (), None, "")


# --- gen ----------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class GenReport(_Notebook):
    """Generated files (``machinedsl gen``): ``files`` maps each file name to its text; ``target`` the target's
    name. ``write(folder)`` writes them all (nothing if any would be overwritten without ``force``)."""

    machine: Machine = field(repr=False)
    target: str
    files: dict = field(repr=False)

    def write(self, folder, force: bool = False) -> list[str]:
        from machinedsl.io import atomic_write, check_writable

        folder = Path(folder)
        _check_name_lengths(self.machine, folder, self.files)
        for name in sorted(self.files):
            check_writable(folder / name, force)  # refuse before writing anything
        return [str(atomic_write(folder / name, self.files[name], force=force)) for name in sorted(self.files)]

    def _shown(self) -> _Shown:
        rows = tuple((name, text.count("\n")) for name, text in sorted(self.files.items()))
        return _Shown(f"{self.machine.name}: target {self.target}", (), (("files", ("file", "lines"), rows),), None, "")


def _check_name_lengths(machine: Machine, folder: Path, names) -> None:
    """Refuse, at the machine's name, file names longer than the file system takes (255 bytes here), before
    anything is written: a long machine name is kept as it is (it is also the prefix of every identifier)."""
    import os

    from machinedsl.errors import Diagnostic, Location, MachineFileError

    try:
        limit = os.pathconf(folder if folder.is_dir() else ".", "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    longest = max(names, key=lambda n: len(n.encode("utf-8")), default="")
    if len(longest.encode("utf-8")) > limit:
        at = machine.source.find(f"machine {machine.name}")
        line = machine.source.count("\n", 0, at) + 1 if at >= 0 else 1
        column = at - machine.source.rfind("\n", 0, at) + len("machine ") if at >= 0 else 1
        raise MachineFileError([Diagnostic(Location(machine.path, line, column),
                                           f"the machine name is {len(machine.name)} characters: the file "
                                           f"{longest[:40]}... would be longer than the {limit} bytes a file name "
                                           "can have here — shorten the machine name")])


# --- iso230-2, sensitivity ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Iso2302Report(_Notebook):
    """ISO 230-2:2014 statistics of one axis (``machinedsl iso230-2 --json`` is ``to_dict()``): ``A``, ``R``,
    ``B``, ``E``, ``M`` and their per-direction values in the deviation's unit (µm for a linear axis); per target
    ``positions`` (axis unit), ``mean_up``, ``mean_down``, ``s_up``, ``s_down``."""

    axis: str
    component: str
    A: float
    R: float
    B: float
    E: float
    M: float
    positions: np.ndarray
    mean_up: np.ndarray
    mean_down: np.ndarray
    s_up: np.ndarray
    s_down: np.ndarray
    detail: Any = field(repr=False)
    spec: Any = field(default=None, repr=False)  # the instrument's specification (measure.spec.InstrumentSpec)
    uncertainty: tuple = ()  # one budget per result (compensate.iso230_2_budget.Budget)
    decisions: tuple = ()  # ISO 14253-1 decisions against the tolerances given

    @staticmethod
    def of(result, axis: str, component: str, spec=None, uncertainty: tuple = (), decisions: tuple = ()
           ) -> Iso2302Report:
        t = result.targets
        return Iso2302Report(axis, component, result.A, result.R, result.B, result.E, result.M,
                             *(np.array([getattr(x, k) for x in t], dtype=float)
                               for k in ("position", "mean_up", "mean_down", "s_up", "s_down")), result,
                             spec, tuple(uncertainty), tuple(decisions))

    def to_dict(self) -> dict:
        out = self.detail.as_dict()
        if self.uncertainty:
            out["uncertainty"] = {"k": self.uncertainty[0].k, "instrument": self.spec.to_dict(),
                                  "results": {b.result: b.to_dict() for b in self.uncertainty}}
        if self.decisions:
            out["decisions"] = [d.to_dict() for d in self.decisions]
        return out

    def budget_lines(self, unit: str = "um") -> list[str]:
        """The uncertainty budget as text: one row per result, a column per contribution (standard, µm)."""
        if not self.uncertainty:
            return []
        names = [n for n, _ in self.uncertainty[0].contributions]
        width = max(len(n) for n in names)
        head = f"  {'contribution':<{width}} " + " ".join(f"{b.result:>8}" for b in self.uncertainty)
        out = [f"uncertainty ({unit}; standard, then expanded U with k = 2): {self.spec.describe()}", head]
        for name in names:
            cells = []
            for b in self.uncertainty:
                found = dict(b.contributions)
                cells.append(f"{found[name]:8.3f}" if name in found else f"{'-':>8}")
            out.append(f"  {name:<{width}} " + " ".join(cells))
        out.append(f"  {'combined u':<{width}} " + " ".join(f"{b.combined:8.3f}" for b in self.uncertainty))
        out.append(f"  {'U (k = 2)':<{width}} " + " ".join(f"{b.expanded:8.3f}" for b in self.uncertainty))
        out += [f"  {b.result} = {b.value:.3f} ± {b.expanded:.3f} {unit}, dominant: {b.dominant}" for b in self.uncertainty]
        out += [f"  defaults used: {d}" for d in self.spec.defaults]
        out += [f"  {d.line(unit)}" for d in self.decisions]
        return out

    def lines(self) -> list[str]:
        from machinedsl.compensate.iso230_2 import KEYS

        r = self.detail
        out = [f"ISO 230-2:2014, axis {self.axis}, deviation {self.component}, {len(r.targets)} targets",
               f"  {'target':>10} {'x_up':>8} {'x_down':>8} {'s_up':>7} {'s_down':>7} {'B_i':>8} {'R_i':>7}"]
        out += [f"  {t.position:10.3f} {t.mean_up:8.3f} {t.mean_down:8.3f} {t.s_up:7.3f} {t.s_down:7.3f} "
                f"{t.B:8.3f} {t.R:7.3f}" for t in r.targets]
        out.append("  " + "  ".join(f"{k} = {getattr(r, k):.3f}" for k in KEYS))
        return out + self.budget_lines()

    def write_plot(self, path, unit: str = "um", position_unit: str = "mm") -> None:
        """The ISO 230-2 chart as a PNG file."""
        from machinedsl.compensate.iso230_2 import plot

        plot(self.detail, path, self.axis, unit, position_unit)

    def plot(self) -> bytes:
        import tempfile

        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "iso230_2.png"
            self.write_plot(path)
            return path.read_bytes()

    def _shown(self) -> _Shown:
        from machinedsl.compensate.iso230_2 import KEYS

        r = self.detail
        rows = tuple((t.position, t.mean_up, t.mean_down, t.s_up, t.s_down, t.B, t.R) for t in r.targets)
        return _Shown(f"ISO 230-2, axis {self.axis}, deviation {self.component}",
                      ("  ".join(f"{k} = {getattr(r, k):.3f}" for k in KEYS),),
                      (("targets", ("target", "x_up", "x_down", "s_up", "s_down", "B_i", "R_i"), rows),), self.plot(),
                      "ISO 230-2 chart")


@dataclass(frozen=True)
class ThermalPlanReport:
    """A planned ISO 230-3 test (``machinedsl plan --iso230-3 TEST``; docs/thermal.md): ``text`` the planned file,
    ``test``, ``n_rows`` readings at ``n_poses`` fixed poses every ``interval`` s over ``duration`` s, the
    ``components`` read, σ (µm, µrad) and the ``notes`` for the operator (the file's comment lines)."""

    text: str = field(repr=False)
    test: str
    n_rows: int
    n_poses: int
    duration: float
    interval: float
    components: tuple[str, ...]
    sigma: float
    sensors: tuple[str, ...]
    notes: tuple[str, ...]

    def to_dict(self) -> dict:
        return {"test": self.test, "n_rows": self.n_rows, "n_poses": self.n_poses, "duration_s": self.duration,
                "interval_s": self.interval, "components": list(self.components), "sigma": self.sigma,
                "sensors": list(self.sensors), "notes": list(self.notes)}

    def lines(self) -> list[str]:
        return [f"ISO 230-3 {self.test}: {self.n_rows} readings at {self.n_poses} pose{'s' if self.n_poses > 1 else ''}"
                f" every {self.interval:g} s over {self.duration / 3600:.2f} h, reading {' '.join(self.components)} "
                f"(sigma {self.sigma:g}); temperature columns: {', '.join(self.sensors) or 'none'}"] + [
                    f"  {note}" for note in self.notes]

    def write(self, path, force: bool = False) -> None:
        from machinedsl.io import atomic_write

        atomic_write(path, self.text, force)


@dataclass(frozen=True)
class Iso2303Report(_Notebook):
    """ISO 230-3 thermal-test figures of one file (``machinedsl iso230-3 --json`` is ``to_dict()``; docs/thermal.md):
    per pose and measured direction the drift over the test (``range``, ``max_drift``, ``end_drift``; µm or µrad) and
    its relation to each temperature (slope per K, correlation); ``etve``: direction -> its largest range over the
    poses; ``temperatures`` the columns taken for temperatures and the rule that named them (``sensors_from``)."""

    data: str
    detail: Any = field(repr=False)  # compensate.iso230_3.Iso2303Result

    @property
    def etve(self) -> dict[str, float]:
        return {c: v for c, v, _ in self.detail.etve}

    @property
    def temperatures(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.detail.temperatures)

    @property
    def sensors_from(self) -> str:
        return self.detail.sensors_from

    def to_dict(self) -> dict:
        return {"data": self.data, **self.detail.as_dict()}

    def lines(self) -> list[str]:
        r = self.detail
        names = ", ".join(self.temperatures) or "no temperature column"
        out = [f"ISO 230-3:2020 thermal test, {self.data}: {r.n_rows} readings at {len(r.poses)} "
               f"pose{'s' if len(r.poses) != 1 else ''} over {r.duration / 3600:.2f} h; temperatures ({r.sensors_from}): "
               f"{names}"]
        if r.temperatures:
            out.append(f"  {'temperature':<14} {'unit':>5} {'start':>8} {'end':>8} {'min':>8} {'max':>8} {'range K':>8}"
                       "  label")
            out += [f"  {t.name:<14} {t.unit:>5} {t.start:8.3f} {t.end:8.3f} {t.min:8.3f} {t.max:8.3f} {t.range:8.3f}"
                    f"  {t.label}" for t in r.temperatures]
        for i, pose in enumerate(r.poses, start=1):
            out.append(f"pose {i} ({pose.describe()}; file line {pose.line}): {pose.n} readings, "
                       f"{pose.t_start / 3600:.2f} .. {pose.t_end / 3600:.2f} h")
            head = f"  {'dir':<3} {'':>4} {'unit':>4} {'range':>9} {'max drift':>10} {'at h':>6} {'end drift':>10}"
            head += "".join(f"  {t + ' /K':>12} {'r':>6}" for t in self.temperatures)
            out.append(head)
            for d in pose.drifts:
                row = (f"  {d.direction:<3} {d.component:>4} {d.unit:>4} {d.range:9.3f} {d.max_drift:10.3f} "
                       f"{d.t_max_drift / 3600:6.2f} {d.end_drift:10.3f}")
                row += "".join(f"  {_maybe(x.slope, 12)} {_maybe(x.correlation, 6)}" for x in d.relations)
                out.append(row)
        out.append("ETVE (largest range of each direction over the test): " + ", ".join(
            f"{DIRECTION_NAMES[c]} {v:.3f} {UNITS_SHOWN[c]}" + (f" (pose {p + 1})" if len(r.poses) > 1 else "")
            for c, v, p in r.etve))
        return out

    def write_plot(self, path) -> None:
        """The drift of each direction against time with the temperatures on a second axis, as a PNG file."""
        Path(path).write_bytes(self.plot())

    def plot(self) -> bytes:
        from machinedsl.present.thermal import drift_chart

        return drift_chart(self.detail, f"ISO 230-3 thermal test: {Path(self.data).name}")

    def _shown(self) -> _Shown:
        r = self.detail
        rows = tuple((i + 1, pose.describe(), d.direction, d.unit, d.range, d.max_drift, d.end_drift)
                     for i, pose in enumerate(r.poses) for d in pose.drifts)
        return _Shown(f"ISO 230-3 thermal test, {self.data}", tuple(self.lines()[:1]) + (self.lines()[-1],),
                      (("drift per pose and direction", ("pose", "where", "dir", "unit", "range", "max drift",
                                                         "end drift"), rows),), self.plot(), "ISO 230-3 drift chart")


#: ISO 230-3's name of each direction, and its unit as shown
DIRECTION_NAMES = {"ex": "X", "ey": "Y", "ez": "Z", "ea": "A", "eb": "B", "ec": "C"}
UNITS_SHOWN = {"ex": "um", "ey": "um", "ez": "um", "ea": "urad", "eb": "urad", "ec": "urad"}


def _maybe(value: float | None, width: int) -> str:
    """A number, or '-' where there is none (a temperature that did not change has no slope)."""
    return f"{'-':>{width}}" if value is None else f"{value:{width}.3f}"


@dataclass(frozen=True)
class SensitivityReport(_Notebook):
    """The influence Δ = ∂E/∂u · u of every error parameter over ``n_points`` points (``machinedsl sensitivity
    --json`` is ``to_dict()``), ranked by the largest position influence: per parameter ``symbols``, ``values``
    (its unit), ``max_position`` (µm), ``max_orientation`` (µrad), ``max`` ((P, 6): largest |Δ| of ex, ey, ez in µm
    and ea, eb, ec in µrad)."""

    machine: Machine = field(repr=False)
    n_points: int
    symbols: tuple[str, ...]
    values: np.ndarray
    max_position: np.ndarray
    max_orientation: np.ndarray
    max: np.ndarray
    rows: tuple = field(repr=False)

    @staticmethod
    def of(machine: Machine, rows: list, n_points: int) -> SensitivityReport:
        return SensitivityReport(machine, n_points, tuple(r.symbol for r in rows),
                                 np.array([r.value for r in rows], dtype=float),
                                 np.array([r.max_position for r in rows], dtype=float),
                                 np.array([r.max_orientation for r in rows], dtype=float),
                                 np.array([r.max for r in rows], dtype=float).reshape(len(rows), 6), tuple(rows))

    def to_dict(self) -> dict:
        from machinedsl.compensate.sensitivity import as_json

        return as_json(self.machine, list(self.rows), self.n_points)

    def lines(self, top: int = 0) -> list[str]:
        shown = self.rows[:top] if top > 0 else self.rows
        out = [f"{self.machine.name}: influence Δ = ∂E/∂u · u over {self.n_points} points, ranked by max |Δ position|",
               "  max |Δ| per component (ex ey ez um, ea eb ec urad); source: file/given value, or typical = "
               "a value making the term peak at 10 um / 10 urad",
               f"  {'rank':>4} {'parameter':<14} {'value':>11} {'unit':<10} {'source':<8} {'|dpos|':>8} {'|drot|':>8}  "
               + " ".join(f"{c:>7}" for c in ("ex", "ey", "ez", "ea", "eb", "ec"))]
        for rank, r in enumerate(shown, start=1):
            out.append(f"  {rank:>4} {r.symbol:<14} {r.value:>11.4g} {r.unit:<10} {r.source:<8} {r.max_position:8.3f} "
                       f"{r.max_orientation:8.3f}  " + " ".join(f"{v:7.3f}" for v in r.max)
                       + ("  (nonlinear model: linearised, not an error size)" if not r.linear else ""))
        return out

    def write_plot(self, path) -> None:
        """A bar chart of the largest influences as a PNG file."""
        from machinedsl.compensate.sensitivity import plot

        plot(list(self.rows), path, f"{self.machine.name}: influence of each error parameter over {self.n_points} points")

    def _shown(self) -> _Shown:
        rows = tuple((r.symbol, r.value, r.unit, r.source, r.max_position, r.max_orientation) for r in self.rows[:30])
        return _Shown(f"{self.machine.name}: influence of each error parameter over {self.n_points} points", (),
                      (("largest influences", ("parameter", "value", "unit", "source", "|dpos| um", "|drot| urad"),
                        rows),), None, "")


# --- compensation -------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PointsReport(_Notebook):
    """Corrected commands for intended positions (``machinedsl compensate --points``): ``commands`` by axis (the
    machine's units); ``before_um`` / ``after_um``: position-error norm per point at the intended and at the
    corrected commands (µm; for the inverse-error method, of the targets). ``text``: the output CSV (every input
    column and comment kept); ``summary``: what the command prints."""

    commands: dict = field(repr=False)
    before_um: np.ndarray
    after_um: np.ndarray
    text: str = field(repr=False)
    summary: tuple[str, ...]
    detail: Any = field(repr=False)

    def write(self, path, force: bool = False) -> str:
        from machinedsl.io import atomic_write

        atomic_write(path, self.text, force)
        return f"wrote {path}"

    def lines(self) -> list[str]:
        return list(self.summary)

    def _shown(self) -> _Shown:
        axes = list(self.commands)
        rows = tuple(tuple(float(self.commands[a][k]) for a in axes) + (float(self.before_um[k]), float(self.after_um[k]))
                     for k in range(min(len(self.before_um), 20)))
        return _Shown("corrected commands", self.summary, (("first points", (*axes, "before (um)", "after (um)"), rows),),
                      None, "")


@dataclass(frozen=True)
class GcodeReport(_Notebook):
    """A compensated G-code program (``machinedsl compensate --gcode``): ``text`` (None when it was streamed into
    ``output``), ``moves`` and ``segments`` (straight moves written), ``largest_correction_um`` (µm), ``tol_um``."""

    text: str | None = field(repr=False)
    moves: int
    segments: int
    largest_correction_um: float
    tol_um: float
    output: str | None = None
    #: FILE:LINE messages of corrected commands beyond an axis range (one per axis and range end), and how many
    #: commands there were
    beyond_range: tuple[str, ...] = ()
    beyond_range_count: int = 0

    def write(self, path, force: bool = False) -> str:
        from machinedsl.io import atomic_write

        atomic_write(path, self.text, force)
        return f"wrote {path}"

    def lines(self) -> list[str]:
        out = [f"{self.moves} moves -> {self.segments} moves (lines and arcs) within {self.tol_um:g} um "
               f"(largest correction {self.largest_correction_um:.2f} um)"]
        return out + ([f"wrote {self.output}"] if self.output else [])

    def warnings(self) -> list[str]:
        """The corrected commands beyond an axis range: one line per axis and range end."""
        return list(self.beyond_range)

    def _shown(self) -> _Shown:
        return _Shown("compensated G-code", tuple(self.lines()), (), None, "")


# --- small ones ---------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ModelsReport(_Notebook):
    """The installed error-term models (``machinedsl models --json`` is ``to_dict()``: a list, as the command has
    always printed, one ``{name, signature, summary, values, keywords, plugin}`` per model)."""

    rows: tuple = field(repr=False)

    def to_dict(self) -> list:
        return [dict(r) for r in self.rows]

    def lines(self) -> list[str]:
        out = [f"error-term models ({len(self.rows)} installed; every model also takes of=AXIS):", ""]
        for row in self.rows:
            out += [f"  {row['signature']:<34} {row['summary']}", f"  {'':<34} values: {row['values']}",
                    f"  {'':<34} from:   {row['plugin']}", ""]
        return out

    def _shown(self) -> _Shown:
        rows = tuple((r["signature"], r["summary"], r["values"], r["plugin"]) for r in self.rows)
        return _Shown("error-term models", (), (("models", ("model", "summary", "values", "from"), rows),), None, "")


@dataclass(frozen=True)
class IdentifyAxisReport(_Notebook):
    """A rotary joint's location errors from a measured circle (``machinedsl identify-axis --json`` is
    ``to_dict()``); ``statements``: the DSL statements to paste; ``detail``: the circle fit itself."""

    joint: str
    statements: str = field(repr=False)
    data: dict = field(repr=False)
    warnings: tuple[str, ...]
    detail: Any = field(repr=False)

    def to_dict(self) -> dict:
        return self.data

    def _shown(self) -> _Shown:
        return _Shown(f"identify-axis {self.joint}", tuple(self.statements.splitlines()), (), None, "")


@dataclass(frozen=True)
class ReportPage(_Notebook):
    """The HTML report (``machinedsl report``): ``html`` the self-contained page, ``diagnosis`` what it shows."""

    html: str = field(repr=False)
    diagnosis: DiagnoseReport = field(repr=False)

    def write(self, path, force: bool = False) -> str:
        from machinedsl.io import atomic_write

        atomic_write(path, self.html, force)
        d = self.diagnosis
        noise = f"{d.noise:.3g} um" if math.isfinite(d.noise) else "unknown"
        return f"wrote {path}: {d.verdict}; rms {d.rms:.3g} um, noise {noise}"

    def _shown(self) -> _Shown:
        return self.diagnosis._shown()


# --- robots -------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class UrdfImport(_Notebook):
    """A robot's URDF chain as a machine (``machinedsl import-urdf``): ``text`` the ``.machine`` file, ``machine``
    it parsed, ``base`` / ``tool`` the chain's end links, ``mangled`` the (URDF name, machine name) pairs renamed."""

    text: str = field(repr=False)
    machine: Machine = field(repr=False)
    base: str
    tool: str
    mangled: tuple[tuple[str, str], ...]

    def lines(self) -> list[str]:
        m = self.machine
        out = [f"name: URDF '{u}' -> {n}" for u, n in self.mangled
               if n in m.axis_names or any(j.body == n for j in m.joints)]
        return out + [f"{self.base} -> {self.tool}: {len(m.axis_names)} axes ({', '.join(m.axis_names)}), "
                      f"{len(m.terms)} error terms"]

    def _shown(self) -> _Shown:
        return _Shown(f"{self.base} -> {self.tool}", tuple(self.lines()), (), None, "")


@dataclass(frozen=True)
class UrdfExport(_Notebook):
    """A fitted robot's location errors folded into its URDF (``machinedsl export-urdf``): ``text`` the URDF,
    ``changed`` the joints whose origins were rewritten, ``registration`` (4 × 4, length unit) the base link's
    placement in the instrument frame and ``tool_point`` the tool point in the tool link (neither is in a URDF),
    ``not_exported`` the motion errors a URDF cannot hold."""

    text: str = field(repr=False)
    changed: tuple[str, ...]
    registration: np.ndarray
    tool_point: np.ndarray
    not_exported: tuple[str, ...]

    def lines(self) -> list[str]:
        out = [f"origins rewritten: {', '.join(self.changed) or 'none'}",
               f"base registration (instrument -> base link, not in the URDF): {_pose(self.registration)}",
               f"tool point (tool link -> point, not in the URDF): {_pose(self.tool_point)}"]
        if self.not_exported:
            out.append(f"not exported (motion errors, which a URDF cannot hold): {', '.join(self.not_exported)}")
        return out

    def _shown(self) -> _Shown:
        return _Shown("URDF export", tuple(self.lines()), (), None, "")


def _pose(t: np.ndarray) -> str:
    from machinedsl.robots.export import rpy_of

    rpy = ", ".join(f"{np.degrees(a):.6g}" for a in rpy_of(t[:3, :3]))
    return f"xyz ({', '.join(f'{v:.6g}' for v in t[:3, 3])}) mm, rpy ({rpy}) deg"
