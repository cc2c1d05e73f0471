"""Sensitivity Δ = ∂E/∂u · u (seed 002), checked against values worked out by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import MACHINES

from machinedsl.cli import main
from machinedsl.compensate.sensitivity import influences
from machinedsl.language import load_machine, parse_machine

# X positioning as legendre(1) over -400..400: value a1 · q/400 (P1(s) − P1(0), s = q/400); X moves the table
# along -x, so the tool moves +x relative to the part and EXX acts on ex one to one (functional convention).
TEXT = """machine line3 {
    base bed
    linear Y: saddle on bed    along -y  range -200 .. 200
    linear X: table  on saddle along -x  range -400 .. 400
    linear Z: head   on bed    along +z  at (0, 0, 300) range -200 .. 0
    workpiece part on table
    tool tip on head at (0, 0, -100)
    errors { EXX = legendre(1) [20]
             EYY = poly(1) [0.012]
             EC0X = const }
}
"""


def test_hand_example():
    machine = parse_machine(TEXT, "line3.machine")
    rows = influences(machine, per_axis=5)
    by = {r.symbol: r for r in rows}
    # EXX_a1 = 20 um: Δex = 20 · q/400 at q in {-400, -200, 0, 200, 400} -> max 20, RMS 20·sqrt(0.5)
    assert by["EXX_a1"].max[0] == pytest.approx(20.0)
    assert by["EXX_a1"].rms[0] == pytest.approx(20.0 * np.sqrt(0.5))
    assert by["EXX_a1"].max[1:] == pytest.approx((0, 0, 0, 0, 0))
    assert by["EXX_a1"].sensitivity[0] == pytest.approx(1.0)  # um of ex per um of a1 at the stroke end
    # EYY_c1 = 0.012 um/mm: Δey = 0.012 · Y, Y in {-200..200}: max 2.4 um, RMS 2.4·sqrt(0.5)
    assert by["EYY_c1"].max[1] == pytest.approx(2.4)
    assert by["EYY_c1"].rms[1] == pytest.approx(2.4 * np.sqrt(0.5))
    # EC0X has no value: typical magnitude 10 urad. It turns the X guideway and the part it carries about z, so
    # seen from the part the Y motion is out of square: Δex = 10e-6 · Y (mm) -> 2 um at Y = ±200; Δec = 10 urad
    assert by["EC0X_v"].source == "typical" and by["EC0X_v"].value == pytest.approx(10.0)
    assert by["EC0X_v"].max[0] == pytest.approx(2.0, rel=1e-9)
    assert by["EC0X_v"].max[1] == pytest.approx(0.0, abs=1e-12)
    assert by["EC0X_v"].max[5] == pytest.approx(10.0)
    assert [r.symbol for r in rows] == ["EXX_a1", "EYY_c1", "EC0X_v"]


def test_cli_json_plot_and_over(tmp_path, capsys):
    path = tmp_path / "line3.machine"
    path.write_text(TEXT)
    png = tmp_path / "s.png"
    assert main(["sensitivity", str(path), "--grid", "5", "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["points"] == 125
    assert out["parameters"][0]["symbol"] == "EXX_a1"
    assert out["parameters"][0]["max"][0] == pytest.approx(20.0)
    assert png.read_bytes()[:4] == b"\x89PNG"
    plan = tmp_path / "plan.csv"
    plan.write_text("# two points\nX,Y,Z\n100,0,0\n-200,50,-10\n")
    assert main(["sensitivity", str(path), "--over", str(plan), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    first = {p["symbol"]: p for p in out["parameters"]}
    assert first["EXX_a1"]["max"][0] == pytest.approx(10.0)  # 20 · 200/400
    assert main(["sensitivity", str(path)]) == 0
    assert "typical" in capsys.readouterr().out


def test_shipped_five_axis_runs():
    machine = load_machine(MACHINES / "ca_head5.machine")
    rows = influences(machine)
    assert len(rows) == len(machine.parameters)
    assert all(r.source == "typical" for r in rows)
    # angular errors act through the lever arms of the head: every angular term moves the tool somewhere
    assert all(r.max_position > 0 for r in rows if r.term[1] in "ABC")


def test_nonlinear_frequency_ranked_after_error_sizes():
    text = TEXT.replace("EXX = legendre(1) [20]", "EXX = sines(1) [5, 0.01, 0]")
    machine = parse_machine(text, "s.machine")
    rows = influences(machine, per_axis=5)
    by = {r.symbol: r for r in rows}
    assert by["EXX_a1"].linear and not by["EXX_b1"].linear and not by["EXX_phi1"].linear
    # amplitude 5 um: Δex = 5 sin(0.01 q) at q = ±400, ±200, 0 -> max 5 |sin(2)| (|sin 2| > |sin 4|)
    assert by["EXX_a1"].max[0] == pytest.approx(5 * abs(np.sin(2.0)))
    assert [r.linear for r in rows] == sorted((r.linear for r in rows), reverse=True)
