"""The report's section on temperatures (ISO 230-3): a five-point-style test at five fixed poses every 5 minutes over
8 hours of a spindle warm-up and cool-down with a drifting bed, made by the independent reference (tests/reference.py:
plain 4x4 transforms, the thermal formulas written out here). The report shows the fitted relation (µm per K) within
its uncertainty of the truth, the error before and after at each of the five poses (checked against numpy on the
same columns), and the drift chart with the sensors on a second axis."""

from __future__ import annotations

import base64
import io
import re
from pathlib import Path

import numpy as np
import reference as ref
from matplotlib.image import imread
from test_sensors_language import HEAD, THERMAL

from machinedsl.cli import main

GEOMETRIC = HEAD + """    errors X { EXX = legendre(2) }
}
"""
POSES = [(0.0, 0.0, -175.0), (-320.0, -200.0, -300.0), (320.0, -200.0, -50.0), (320.0, 200.0, -300.0),
         (-320.0, 200.0, -50.0)]
NOISE = 0.2
SLOPE_Z, SCALE_X = 1.2, 11.5e-6  # um/K of the spindle housing; 1/K of the bed (steel)


def temperatures(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The spindle runs 4 h then stops; the bed drifts 0.8 K and breathes with the shop."""
    on = np.minimum(t, 4 * 3600)
    spindle = 20 + 9 * (1 - np.exp(-on / 2400)) * np.where(t <= 4 * 3600, 1.0, np.exp(-(t - 4 * 3600) / 3000))
    bed = 20.3 + 0.8 * t / 28800 + 0.3 * np.sin(t / 5000)
    return spindle, bed


def thermal_csv(path: Path, seed: int = 11) -> dict:
    """Five fixed poses read one after the other every 5 minutes for 8 h: ex ey ez with an unknown offset per pose
    (each pose its own line) and noise; returns the measured values by pose and component."""
    rng = np.random.default_rng(seed)
    machine = ref.vmc3()
    cycles = np.arange(0.0, 8 * 3600 + 1, 300.0)
    lines = ["# units: length mm, angle deg, error um, tilt urad", "X,Y,Z,t,T_spindle,T_bed,line,ex,ey,ez"]
    measured: dict = {}
    offsets = rng.normal(0, 10, (len(POSES), 3))
    for c in cycles:
        for k, (x, y, z) in enumerate(POSES):
            t = c + 10.0 * k
            spindle, bed = (float(v[0]) for v in temperatures(np.array([t])))
            motion = {"Z": lambda q, d, tt, s=spindle: ref.Small(ez=SLOPE_Z * (s - 20.0)),
                      "X": lambda q, d, tt, b=bed: ref.Small(ex=SCALE_X * q * 1e3 * (b - 20.0))}
            e = ref.error(machine, {"X": x, "Y": y, "Z": z}, ref.Errors(motion=motion))[:3]
            e = e + offsets[k] + rng.normal(0, NOISE, 3)
            measured.setdefault(k, []).append(e)
            lines.append(f"{x:g},{y:g},{z:g},{t:g},{spindle:.6f},{bed:.6f},pose {k + 1},{e[0]:.6f},{e[1]:.6f},{e[2]:.6f}")
    path.write_text("\n".join(lines) + "\n")
    return {k: np.array(v) for k, v in measured.items()}


def _report(tmp_path: Path, model: str, data: Path) -> str:
    machine = tmp_path / "model.machine"
    machine.write_text(model)
    out = tmp_path / "report.html"
    assert main(["report", str(machine), str(data), "-o", str(out), "--force"]) == 0
    return out.read_text()


def _table(html: str, name: str) -> str:
    start = html.index(f'data-table="{name}"')
    return html[start:html.index("</table>", start)]


def test_the_section_shows_the_relation_the_errors_at_each_pose_and_the_drift(tmp_path, capsys):
    data = tmp_path / "warmup.csv"
    measured = thermal_csv(data)
    html = _report(tmp_path, THERMAL, data)
    capsys.readouterr()
    assert "<h2>Temperatures (ISO 230-3)</h2>" in html and "T_spindle, T_bed" in html
    # the fitted relation, within 4 of its standard errors of the truth: 1.2 um/K and 11.5 ppm/K = 0.0115 um/(mm K)
    relations = _table(html, "thermal-relations")
    rows = re.findall(r"<td>(\w+)</td><td><code>[^<]*</code></td><td>([\w, ]+)</td><td>(\w+)</td>\s*"
                      r'<td class="n" data-value="([-0-9.e]+)">[^<]*± ([0-9.e-]+)</td>', relations)
    found = {symbol: (sensor, float(value), float(std)) for _, sensor, symbol, value, std in rows}
    assert set(found) == {"EZZ_c1", "EXX_c1"}, relations
    assert found["EZZ_c1"][0] == "T_spindle" and found["EXX_c1"][0] == "T_bed"
    assert abs(found["EZZ_c1"][1] - SLOPE_Z) < 4 * found["EZZ_c1"][2]
    assert abs(found["EXX_c1"][1] - SCALE_X * 1e3) < 4 * found["EXX_c1"][2]
    # before and after at each of the five poses: before is the measured drift about its mean (the pose's offset
    # removed), computed here with numpy; after is what the fit leaves, about the noise
    poses = _table(html, "thermal-poses")
    cells = re.findall(r'<td class="n">(\d+)</td><td>([^<]*)</td><td>(e[xyz])</td><td class="n">(\d+)</td>\s*'
                       r'<td class="n" data-before="([0-9.e-]+)">[^<]*</td>\s*<td class="n" data-after="([0-9.e-]+)">',
                       poses)
    assert len(cells) == 15, poses
    for pose, where, component, n, before, after in cells:
        k = int(pose) - 1
        x, y, z = POSES[k]
        assert where == f"Y {y:g}, X {x:g}, Z {z:g}" and int(n) == 97
        e = measured[k][:, "xyz".index(component[1])]
        assert abs(float(before) - np.sqrt(np.mean((e - e.mean()) ** 2))) < 1e-5 * (1 + float(before))
        assert 0.5 * NOISE < float(after) < 1.5 * NOISE, (pose, component, after)
    ez_before = {int(p): float(b) for p, _, c, _, b, _ in cells if c == "ez"}
    assert min(ez_before.values()) > 10 * NOISE  # the warm-up shows at every pose before compensation
    # the drift chart: an embedded PNG that decodes, wide enough to read
    png = re.search(r'<figure data-plot="thermal-drift"><img alt="thermal_drift.png" src="data:image/png;base64,'
                    r'([^"]+)"', html)
    assert png is not None
    image = imread(io.BytesIO(base64.b64decode(png.group(1))), format="png")
    assert image.shape[1] >= 1000 and image.shape[0] >= 600 and image[..., :3].std() > 0.05


def test_without_sensor_terms_the_section_says_so(tmp_path, capsys):
    data = tmp_path / "warmup.csv"
    thermal_csv(data)
    html = _report(tmp_path, GEOMETRIC, data)
    capsys.readouterr()
    assert "<h2>Temperatures (ISO 230-3)</h2>" in html
    assert "No term of the model uses a sensor" in html and 'data-table="thermal-relations"' not in html
    poses = _table(html, "thermal-poses")
    after = [float(a) for a in re.findall(r'data-after="([0-9.e-]+)"', poses)]
    assert max(after) > 10 * NOISE  # the warm-up is left in the residual: the drift is not explained
    assert 'data-plot="thermal-drift"' in html


def test_a_machine_without_sensors_has_no_section(tmp_path, capsys):
    from conftest import MACHINES

    data = tmp_path / "grid.csv"
    assert main(["simulate", str(MACHINES / "vmc3.machine"), "--plan", "grid", "--points", "3", "-o", str(data)]) == 0
    html = _report(tmp_path, (MACHINES / "vmc3.machine").read_text(), data)
    capsys.readouterr()
    assert "Temperatures (ISO 230-3)" not in html and "thermal-drift" not in html


def test_the_section_renders_in_headless_chromium(tmp_path, capsys):
    """The report with the temperature section in a real browser: every image decodes (the drift chart among them)
    and the section's tables are in the page it renders."""
    from conftest import require_tool
    from test_report import PROBE, _chromium

    chromium = require_tool("chromium")
    data = tmp_path / "warmup.csv"
    thermal_csv(data)
    html = _report(tmp_path, THERMAL, data)
    capsys.readouterr()
    probe = tmp_path / "probe.html"
    probe.write_text(html.replace("</body>", PROBE + "\n</body>"))
    dom = _chromium(chromium, "--virtual-time-budget=5000", "--dump-dom", probe.as_uri())
    found = re.search(r"IMAGES (\d+) DECODED (\d+)", dom.stdout)
    assert found, dom.stderr[-2000:]
    n_images = len(re.findall(r"<img ", html))
    assert int(found.group(1)) == n_images == int(found.group(2)) and 'alt="thermal_drift.png"' in dom.stdout
    assert "Temperatures (ISO 230-3)" in dom.stdout and 'data-table="thermal-poses"' in dom.stdout
