"""One self-contained HTML page: fit table, identifiability, where the model fails, ranked candidates,
before/after RMS, with every plot embedded as a base64 PNG (no outside files, no scripts, no network)."""

from __future__ import annotations

import base64
import math
import re
from dataclasses import dataclass

import jinja2
import numpy as np

from machinedsl.identify.diagnose import Diagnosis
from machinedsl.present import figures
from machinedsl.present.plots import before_after_chart, candidates_chart, residual_views
from machinedsl.present.thermal import thermal_section
from machinedsl.resources import resource_dir
from machinedsl.version import __version__

CAPTIONS = {
    "residuals_vs_axes.png": "Residuals after the fit against each axis position (colour: measured component).",
    "residuals_by_direction.png": "Residuals split by approach direction: a gap between the two is backlash.",
    "residuals_vs_time.png": "Residuals against time: a trend is drift or thermal growth.",
    "residuals_vs_params.png": "Residuals against params (e.g. tool length): a trend is an angular error.",
    "periodogram.png": "Periodogram of the residuals along each linear axis: a peak is a cyclic error.",
    "candidates.png": "Candidate effects ranked by how much they lower the BIC (red: significant).",
    "before_after.png": "Residuals against the nominal machine (offsets removed) and after fitting the model.",
}
#: the data-plot kind of each residual view (tests and readers find figures by it)
KINDS = {"periodogram.png": "periodogram", "candidates.png": "candidates", "before_after.png": "before-after"}


def _file_names(text: str) -> str:
    """``text`` with every path in it (``machine temperature (/tmp/run/laserX.csv)``) cut to its file name, so a
    table's headings fit the page."""
    return re.sub(r"(?<![\w.])(?:/[^/\s()]+)+/([^/\s()]+)", r"\1", str(text))


def _number(value, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}g}"


@dataclass(frozen=True)
class Figure:
    """One figure of a diagnosis: its data-plot kind, file name, caption and PNG bytes."""

    kind: str
    name: str
    caption: str
    png: bytes


def _numbers(fit, circles, lines, thermal=None) -> dict:
    return {
        "circles": [{"line": c.line, "run": c.run, "G": c.G, "centre_um": c.centre, "radius_offset_um": c.radius_offset}
                    for c in circles],
        "iso230_2": [{"axis": line.axis, "where": line.where, **line.result.as_dict()} for line in lines],
        "locations": figures.location_rows(fit),
        "thermal": thermal.to_dict() if thermal is not None else None,
    }


def diagnosis_figures(diagnosis: Diagnosis, history: list | None = None) -> tuple[list[Figure], dict]:
    """Every figure of a diagnosis, the machine's first (term curves, volumetric map, ballbar polar plot, ISO 230-2
    chart, the loop's history, the ISO 230-3 drift against time and the sensors), then the residual views; and the
    numbers they show ({"circles": [...], "iso230_2": [{axis, where, A, …}], "locations": [...], "thermal": {sensors,
    relations, poses, etve} or None}). The report embeds them; ``diagnose --plots`` writes them."""
    fit = diagnosis.fit
    circles = figures.circle_deviations(fit)
    lines = figures.iso230_2_lines(fit)
    thermal = thermal_section(fit)
    candidates = [
        ("term-curves", "term_curves.png", "Each fitted motion error over its axis range, with its ±2σ band from the "
         "covariance of the fit; ticks at the bottom: the measured positions.", figures.term_curves(fit)),
        ("volumetric-map", "volumetric_map.png", "Predicted position error of the tool relative to the workpiece over "
         "slices of the work volume: before compensation (left) and what remains after it, the 2σ uncertainty of the "
         f"model's prediction (right), each on its own colour scale; the fit leaves {fit.rms_after:.3g} µm rms "
         "unexplained.",
         figures.volumetric_map(fit)),
        ("polar", "polar.png", "Ballbar circles (ISO 230-4): radial deviation, magnified around the nominal circle, "
         "measured (solid) and predicted by the model (dashed) in both directions; G is the circular deviation "
         "(max − min after removing the least-squares centre); steps at the quadrant changes are reversal spikes.",
         figures.polar_plot(circles)),
        ("iso230-2", "iso230_2.png", "ISO 230-2 positioning of each axis: mean deviation ± 2s per target in both "
         "approach directions, with A, B, E, M and R.", figures.iso230_2_chart(lines, fit.machine.units.length)),
        ("history", "history.png", "The loop: the rms each model leaves on these data (per file when there are "
         "several, each against its own noise), and what each step added.",
         figures.history_chart(list(history or []), noise_lines(diagnosis))),
        ("thermal-drift", "thermal_drift.png", "ISO 230-3: the drift of each measured direction at each pose read over "
         "time (the reading less the pose's first; solid: measured, dashed: the fitted model), each sensor's "
         "temperature on the right axis.", thermal.png if thermal is not None else None),
    ]
    images = residual_views(fit.problem, fit.residual)
    images["candidates.png"] = candidates_chart(diagnosis)
    images["before_after.png"] = before_after_chart(fit.problem.y_projected, fit.residual,
                                                    ("nominal machine", "fitted model"))
    candidates += [(KINDS.get(name, "residuals"), name, CAPTIONS.get(name, name), data) for name, data in images.items()]
    return [Figure(*c) for c in candidates if c[3] is not None], _numbers(fit, circles, lines, thermal)


def _model_labels(machine) -> list[str]:
    return [f"{term.name} {use.model}" + (f" of {use.variable}" if use.variable != term.axis else "")
            for term in machine.terms for use in term.models]


def _file_name(path) -> str:
    return str(path).rsplit("/", 1)[-1]


def noise_lines(diagnosis: Diagnosis) -> list[figures.FileNoiseLine]:
    """Each file's own noise (µm) as the diagnosis found it; one file without a per-file figure: the noise."""
    if diagnosis.files:
        return [figures.FileNoiseLine(_file_name(f.data), f.noise) for f in diagnosis.files]
    return [figures.FileNoiseLine(_file_name(diagnosis.fit.problem.meas.path), diagnosis.noise)]


def file_rms(result) -> tuple[float, ...]:
    """The rms (µm) of a fit's residual over each of its files' observations, in the files' order."""
    problem = result.problem
    r = np.asarray(result.residual, dtype=float)
    return tuple(float(np.sqrt(np.mean(r[problem.obs_file == k] ** 2))) if np.any(problem.obs_file == k)
                 else float("nan") for k in range(len(problem.parts)))


def history_steps(machines: list, meas_of, final_fit) -> list[figures.HistoryStep]:
    """The loop's steps: each earlier model fitted to the same data (``meas_of(machine)`` reads them for it), then
    the final fit; what each added to the one before it (term and model), rms before and after (µm), overall and
    per file."""
    from machinedsl.identify.fit import fit

    return steps_of([fit(m, meas_of(m)) for m in machines] + [final_fit])


def steps_of(results: list, names: list[str] | None = None) -> list[figures.HistoryStep]:
    """The loop's steps from its fits, oldest first (each a ``FitResult`` of the same data); ``names``: the model
    files' names (default: each machine's path)."""
    steps: list[figures.HistoryStep] = []
    before: list[str] = []
    for k, result in enumerate(results):
        labels = _model_labels(result.machine)
        added = tuple(label for label in labels if label not in before) if k else ()
        name = names[k] if names else (result.machine.path or result.machine.name)
        steps.append(figures.HistoryStep(_file_name(name), added, result.rms_before, result.rms_after,
                                         file_rms(result)))
        before = labels
    return steps


def render_report(diagnosis: Diagnosis, title: str = "", history: list | None = None, budget=None) -> str:
    """The HTML text of the report for a diagnosis (which carries its fit); ``history``: the loop's earlier
    steps (figures.HistoryStep, oldest first) to tell its story; ``budget``: the fit's uncertainty budget
    (``identify.budget.FitBudget``), shown as a table and a map."""
    fit = diagnosis.fit
    shown, numbers = diagnosis_figures(diagnosis, history)
    extra = _uncertainty_figure(fit, budget) if budget is not None else None
    shown = list(shown) + ([extra] if extra is not None else [])
    plots = [{"kind": f.kind, "name": f.name, "caption": f.caption, "data": base64.b64encode(f.png).decode("ascii")}
             for f in shown]
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(resource_dir("templates") / "report")),
                             autoescape=True, undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.filters["num"] = _number
    env.filters["files"] = _file_names
    return env.get_template("report.html.j2").render(
        title=title or f"{fit.machine.name}: fit and diagnosis",
        version=__version__, fit=fit, diagnosis=diagnosis, d=diagnosis.to_json(), f=fit.to_json(),
        plots=plots, numbers=numbers, history=list(history or []),
        budget=budget.to_dict() if budget is not None else None,
        others=[s for s in diagnosis.candidates if not s.significant][:25])


def _uncertainty_figure(fit, budget) -> Figure | None:
    from machinedsl.present.uncertainty_figure import uncertainty_map

    poses = fit.problem.exact.poses(budget.box_inputs, errors=False)
    png = uncertainty_map(budget, poses[:, :3, 3])
    return Figure("uncertainty-map", "uncertainty_map.png", "The compensated machine's expanded uncertainty (k = 2) at "
                  "poses over the axis ranges: every contribution of the budget combined (the fit's residual, each "
                  "instrument's scale, the temperature), coloured from 0 to its largest value.", png) if png else None
