"""One self-contained HTML page: fit table, identifiability, where the model fails, ranked candidates,
before/after RMS, with every plot embedded as a base64 PNG (no outside files, no scripts, no network)."""

from __future__ import annotations

import base64
import math

import jinja2

from machinedsl import __version__
from machinedsl.identify.diagnose import Diagnosis
from machinedsl.identify.plots import before_after_chart, candidates_chart, residual_views
from machinedsl.resources import resource_dir

CAPTIONS = {
    "residuals_vs_axes.png": "Residuals after the fit against each axis position (colour: measured component).",
    "residuals_by_direction.png": "Residuals split by approach direction: a gap between the two is backlash.",
    "residuals_vs_time.png": "Residuals against time: a trend is drift or thermal growth.",
    "residuals_vs_params.png": "Residuals against params (e.g. tool length): a trend is an angular error.",
    "periodogram.png": "Periodogram of the residuals along each linear axis: a peak is a cyclic error.",
    "candidates.png": "Candidate effects ranked by how much they lower the BIC (red: significant).",
    "before_after.png": "Residuals against the nominal machine (offsets removed) and after fitting the model.",
}


def _number(value, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}g}"


def render_report(diagnosis: Diagnosis, title: str = "") -> str:
    """The HTML text of the report for a diagnosis (which carries its fit)."""
    fit = diagnosis.fit
    images = residual_views(fit.problem, fit.residual)
    images["candidates.png"] = candidates_chart(diagnosis)
    images["before_after.png"] = before_after_chart(fit.problem.y_projected, fit.residual,
                                                    ("nominal machine", "fitted model"))
    plots = [{"name": name, "caption": CAPTIONS.get(name, name),
              "data": base64.b64encode(data).decode("ascii")} for name, data in images.items()]
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(resource_dir("templates") / "report")),
                             autoescape=True, undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.filters["num"] = _number
    return env.get_template("report.html.j2").render(
        title=title or f"{fit.machine.name}: fit and diagnosis",
        version=__version__, fit=fit, diagnosis=diagnosis, d=diagnosis.to_json(), f=fit.to_json(),
        plots=plots, others=[s for s in diagnosis.candidates if not s.significant][:25])
