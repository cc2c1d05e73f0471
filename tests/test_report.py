"""The HTML report in a real headless chromium: every embedded plot decodes, the page is not blank, no console errors."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.image import imread

from tests.conftest import require_tool
from tests.identify_helpers import m3_text, machine_from, random_values, simulate, statement, truth_of

PROBE = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 100 && i.naturalHeight > 100; });
  var p = document.createElement('p'); p.id = 'probe';
  p.textContent = 'IMAGES ' + imgs.length + ' DECODED ' + ok.length;
  document.body.appendChild(p);
});
</script>"""


def _chromium(binary: str, *args: str) -> subprocess.CompletedProcess:
    flags = ["--headless", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
             "--no-first-run", f"--user-data-dir={tempfile.mkdtemp()}", "--enable-logging=stderr", "--v=0"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        flags.append("--no-sandbox")
    return subprocess.run([binary, *flags, *args], capture_output=True, text=True, timeout=180)


def _report(tmp_path: Path) -> Path:
    text = m3_text()
    values = random_values(machine_from(text), seed=3)
    values["EXX_b"] = 6.0
    truth = truth_of(text, values, (statement("EXX", "+=", "backlash"),))
    _, csv = simulate(truth, machine_from(text), "iso230-2", noise=1.0, seed=1)
    (tmp_path / "m3.machine").write_text(text)
    (tmp_path / "iso.csv").write_text(csv)
    out = tmp_path / "report.html"
    proc = subprocess.run([sys.executable, "-m", "machinedsl", "report", str(tmp_path / "m3.machine"),
                           str(tmp_path / "iso.csv"), "-o", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out


def test_report_is_self_contained(tmp_path: Path):
    html = _report(tmp_path).read_text()
    images = re.findall(r'<img[^>]*src="([^"]*)"', html)
    assert len(images) >= 5 and all(src.startswith("data:image/png;base64,") for src in images)
    assert "<script" not in html and "http://" not in html and "https://" not in html
    assert "EXX" in html and "errors { EXX += backlash }" in html and "Verdict: missing effect" in html


def test_report_renders_in_headless_chromium(tmp_path: Path):
    chromium = require_tool("chromium")
    report = _report(tmp_path)
    # 1. every image decodes in the browser (a probe script appended to a copy of the page)
    probe = tmp_path / "probe.html"
    probe.write_text(report.read_text().replace("</body>", PROBE + "\n</body>"))
    dom = _chromium(chromium, "--virtual-time-budget=5000", "--dump-dom", probe.as_uri())
    found = re.search(r"IMAGES (\d+) DECODED (\d+)", dom.stdout)
    assert found, dom.stderr[-2000:]
    n_images = len(re.findall(r"<img ", report.read_text()))
    assert int(found.group(1)) == n_images and int(found.group(2)) == n_images
    # 2. a screenshot of the report itself is not blank: white page with coloured plot marks
    shot = tmp_path / "shot.png"
    run = _chromium(chromium, "--window-size=1200,4000", f"--screenshot={shot}", report.as_uri())
    assert shot.exists(), run.stderr[-2000:]
    pixels = imread(str(shot))[..., :3]
    assert pixels.shape[0] >= 3000
    spread = pixels.max(axis=-1) - pixels.min(axis=-1)
    assert (spread > 0.3).mean() > 0.002  # coloured pixels: the plots' markers and lines
    assert (pixels.mean(axis=-1) < 0.5).mean() > 0.001  # dark pixels: text
    assert np.std(pixels) > 0.05
    # 3. no console errors while loading the report
    console = [line for line in (run.stderr + dom.stderr).splitlines() if "CONSOLE" in line]
    assert not [line for line in console if re.search(r"error|uncaught|failed", line, re.I)], console


def test_report_shows_the_prediction_uncertainty_of_the_fit(tmp_path: Path):
    """The uncertainty of what the model predicts (issue 13 item 6) is in the report, with the numbers `fit --json`
    gives for the same model and data (checked against the scatter of refits in tests/test_fit_heldout.py)."""
    import json

    html = _report(tmp_path).read_text()
    proc = subprocess.run([sys.executable, "-m", "machinedsl", "fit", str(tmp_path / "m3.machine"),
                           str(tmp_path / "iso.csv"), "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    u = json.loads(proc.stdout)["prediction_uncertainty"]
    for where, label in (("measured", "at the measured poses"), ("box", "over the axis-range box")):
        row = re.search(rf"predicted position error \(1σ\) {label}</th><td class=\"n\">rms ([^ ]+) µm</td>"
                        r"<td>max ([^ ]+) µm", html)
        assert row, label
        assert float(row.group(1)) == float(f"{u[where]['rms']:.3g}")
        assert float(row.group(2)) == float(f"{u[where]['max']:.3g}")
        assert 0 < u[where]["rms"] <= u[where]["max"]
