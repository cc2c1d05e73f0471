"""The results of the public API (:mod:`machinedsl.api`): frozen dataclasses of numbers, one serializer each.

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
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from machinedsl.identify.diagnose import Diagnosis, Scored
    from machinedsl.identify.evaluate import Evaluation
    from machinedsl.identify.fit import FitResult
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

    ``machine``: the fitted machine (the model with every fitted value known; held parameters at 0);
    ``model``: the machine that was fitted. ``symbols``, ``values``, ``std``, ``units``, ``status``: one entry per
    free parameter, values and 1σ standard errors in the parameter's own unit (``units``: µm, µrad, µm/mm, ...; std
    NaN where the data give none), status fitted | aliased | not observable | not determined. ``rms_before`` /
    ``rms_after``: µm, RMS of the measured values against the nominal machine / the fit (instrument offsets
    removed). ``residual``: µm (µrad for angles), one per measured value. ``sigma``: µm, the noise estimated from
    the fit. ``held_out``: the evaluation of the fitted machine on ``test`` data, if given (train files first).
    """

    machine: Machine = field(repr=False)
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

    @staticmethod
    def of(result: FitResult, held_out: Evaluation | None = None, original: str | None = None) -> FitReport:
        from machinedsl.language import with_values

        params = result.parameters
        return FitReport(
            with_values(result.machine, result.values()) if params else result.machine, result.machine,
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
        from machinedsl.identify.summary import fit_table

        out = fit_table(self.detail)
        if self.held_out is not None:
            out += [""] + side_by_side(self.held_out, len(self.detail.problem.parts))
        return out

    def fitted_text(self) -> str:
        """The machine file's text with the fitted values in ``[...]`` and the standard errors in comments
        (``machinedsl fit -o``): the file as read, every other byte kept."""
        from machinedsl.identify.fitted_file import fitted_text

        return fitted_text(self.detail, self.original)

    def plot(self) -> bytes | None:
        """The main plot (PNG): each fitted motion error over its axis with its ±2σ band; without one, the
        residuals before and after the fit."""
        from machinedsl.identify import figures
        from machinedsl.identify.plots import before_after_chart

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
        from machinedsl.identify.plots import evaluation_chart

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
    the machine's closing ``}`` (``Machine.extend`` takes a snippet or the candidate itself). ``fit``: the fit the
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

    def lines(self) -> list[str]:
        from machinedsl.identify.diagnose_text import diagnosis_lines

        return diagnosis_lines(self.detail)

    def figures(self) -> list:
        """Every figure of the diagnosis (``diagnose --plots``): objects with ``name`` (a file name), ``kind``,
        ``caption`` and ``png`` (bytes)."""
        from machinedsl.identify.report import diagnosis_figures

        return diagnosis_figures(self.detail)[0]

    def plot(self) -> bytes:
        """The main plot (PNG): the best candidates by ΔBIC, the significant ones in red."""
        from machinedsl.identify.plots import candidates_chart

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
        if groups:
            keys = [k for k in groups[0] if isinstance(groups[0][k], (str, int, float)) or groups[0][k] is None]
            tables.append(("groups", tuple(keys), tuple(tuple(g.get(k) for k in keys) for g in groups)))
        others = [s for s in d.candidates if not s.significant][:8]
        if others:
            tables.append(("best of the other candidates (not significant)", ("candidate", "p", "dBIC", "rms after (um)"),
                           tuple((s.candidate.label, s.p_value, s.delta_bic, s.rms_after) for s in others)))
        title = f"diagnosis of {d.fit.machine.name} against {d.fit.problem.meas.path}"
        return _Shown(title, tuple(lines), tuple(tables), self.plot(), "candidates")
