"""diagnose on the command line: JSON contract, plots, snippet pasted and refit through the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from machinedsl.identify.fitted_file import append_statement
from tests.identify_helpers import m3_text, machine_from, random_values, simulate, statement, truth_of


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "machinedsl", *args], capture_output=True, text=True)


def _backlash_data(tmp_path: Path) -> tuple[Path, Path]:
    text = m3_text()
    values = random_values(machine_from(text), seed=3)
    values["EXX_b"] = 6.0
    truth = truth_of(text, values, (statement("EXX", "+=", "backlash"),))
    _, csv = simulate(truth, machine_from(text), "iso230-2", noise=1.0, seed=1)
    model, data = tmp_path / "m3.machine", tmp_path / "iso.csv"
    model.write_text(text)
    data.write_text(csv)
    return model, data


def test_diagnose_json_plots_and_the_loop_through_the_cli(tmp_path: Path):
    model, data = _backlash_data(tmp_path)
    proc = _cli("diagnose", str(model), str(data), "--json", "--plots", str(tmp_path / "plots"))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    for key in ("rms", "noise", "verdict", "missing", "candidates", "aliased"):
        assert key in out
    first = out["missing"][0]
    assert set(first) >= {"term", "model", "snippet", "rms_after", "p_value", "delta_bic", "aliases"}
    assert first["snippet"] == "errors { EXX += backlash }"
    assert all("significant" in c for c in out["candidates"])
    pngs = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert {"residuals_vs_axes.png", "residuals_by_direction.png", "residuals_vs_time.png", "periodogram.png",
            "candidates.png"} <= set(pngs)
    for name in pngs:
        assert (tmp_path / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # paste the snippet before the closing brace, refit: the rms falls to the noise
    fixed = tmp_path / "m3_fixed.machine"
    fixed.write_text(append_statement(model.read_text(), first["snippet"]))
    refit = json.loads(_cli("fit", str(fixed), str(data), "--json").stdout)
    assert refit["rms_after"] <= 1.25 * 1.0
    again = json.loads(_cli("diagnose", str(fixed), str(data), "--json").stdout)
    assert again["verdict"] == "consistent with noise" and again["missing"] == []
    # plots are not overwritten without --force
    proc = _cli("diagnose", str(model), str(data), "--plots", str(tmp_path / "plots"))
    assert proc.returncode == 2 and "--force" in proc.stderr


def test_diagnose_text_names_the_cause_and_where(tmp_path: Path):
    model, data = _backlash_data(tmp_path)
    proc = _cli("diagnose", str(model), str(data))
    assert proc.returncode == 0, proc.stderr
    assert "verdict: missing effect" in proc.stdout
    assert "add:   errors { EXX += backlash }" in proc.stdout
    assert "approach direction of X" in proc.stdout and "cause:" in proc.stdout
