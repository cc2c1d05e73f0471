"""docs/thermal.md's worked ISO 230-3 test runs as written: its machine, its truth (the same with the values the page
names), its temperature profile and its commands, in a fresh folder; the fitted relation comes back within 4 standard
errors of the truth's values."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

from machinedsl.cli import main

DOC = (Path(__file__).resolve().parent.parent / "docs" / "thermal.md").read_text(encoding="utf-8")


def test_the_worked_iso230_3_test_runs_as_written(tmp_path, monkeypatch, capsys):
    machine = re.search(r"```\n(machine vmc3t .*?\n})\n```", DOC, re.S).group(1)
    section = DOC[DOC.index("### A worked ISO 230-3 test"):]
    truth = machine
    for model, values in re.findall(r"`(E\w\w \+= [^`\[]+?) (\[[^`]+\])`", section[:section.index("```")]):
        assert model in truth, model
        truth = truth.replace(model, f"{model} {values}")
    assert truth.count("[") == 2
    profile = re.search(r"```csv\n(.*?)```", section, re.S).group(1)
    commands = re.search(r"```sh\n(.*?)```", section, re.S).group(1).strip().splitlines()
    monkeypatch.chdir(tmp_path)
    Path("vmc3t.machine").write_text(machine + "\n")
    Path("vmc3t_truth.machine").write_text(truth + "\n")
    Path("profile.csv").write_text(profile)
    for command in commands:
        argv = shlex.split(command)
        assert argv[0] == "machinedsl"
        assert main(argv[1:]) == 0, command
    capsys.readouterr()
    assert Path("warmup.png").stat().st_size > 20000 and "Temperatures (ISO 230-3)" in Path("report.html").read_text()
    assert main(["fit", "vmc3t.machine", "warmup.csv", "--json"]) == 0
    fitted = {p["symbol"]: p for p in json.loads(capsys.readouterr().out)["parameters"]}
    for symbol, value in (("EZZ_c1", 1.2), ("EXX_c1", 0.0115)):
        assert abs(fitted[symbol]["value"] - value) < 4 * fitted[symbol]["std"], fitted[symbol]
