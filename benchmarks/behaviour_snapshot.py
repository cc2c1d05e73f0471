"""One-off check that a refactor changes no outcome: fitted values of the shipped machines and diagnose outcomes.

    python benchmarks/behaviour_snapshot.py --record before.json   # before the change
    python benchmarks/behaviour_snapshot.py --compare before.json  # after it: exits 1 on any difference

Data are simulated with fixed seeds (the package's own simulator: this compares the package with itself,
it proves nothing about physics). Truths are made from the files' text (values pasted into a copy of the text,
then parsed once), so the script does not depend on the code it checks. Numbers must agree to 1e-12 relative
(or 1e-12 absolute near zero), strings exactly.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

import numpy as np

from machinedsl.identify.diagnose import diagnose
from machinedsl.identify.fit import fit
from machinedsl.language import parse_machine
from machinedsl.measure import parse_measurements
from machinedsl.measure.simulate import PlanOptions, simulate_csv

ROOT = Path(__file__).resolve().parent.parent
MACHINES = ROOT / "machines"
sys.path.insert(0, str(ROOT))
from tests.identify_helpers import m3_text, random_values  # noqa: E402

TOLERANCE = 1e-12


def paste(text: str, snippet: str) -> str:
    end = text.rstrip().rfind("}")
    return text[:end] + "    " + snippet + "\n" + text[end:]


def with_values_text(text: str, values: dict[str, float]) -> str:
    """Values written into the text of each fully-given free model (by the parse's locations)."""
    machine = parse_machine(text, "truth")
    lines = text.split("\n")
    edits: dict[int, list] = {}
    for term in machine.terms:
        for index, use in enumerate(term.models):
            own = [p for p in machine.parameters if p.term == term.name and p.model_index == index]
            if use.values is not None or not own or any(p.symbol not in values for p in own):
                continue
            loc = use.location
            numbers = ", ".join(repr(float(values[p.symbol])) for p in own)
            edits.setdefault(loc.line, []).append((loc.end_column, f" [{numbers}]"))
    for line, items in edits.items():
        body = lines[line - 1]
        for column, new in sorted(items, reverse=True):
            body = body[: column - 1] + new + body[column - 1:]
        lines[line - 1] = body
    return "\n".join(lines)


def fits() -> dict:
    out = {}
    for path in sorted(MACHINES.glob("*.machine")):
        text = path.read_text()
        model = parse_machine(text, path.name)
        truth = parse_machine(with_values_text(text, random_values(model, seed=5)), "truth")
        csv = simulate_csv(truth, "random", 1.0, 7, PlanOptions(points=200))
        result = fit(model, parse_measurements(csv, model, "random.csv"))
        out[path.stem] = result.to_json()
    return out


def _ca_head5_c_positioning_only() -> str:
    text = (MACHINES / "ca_head5.machine").read_text()
    return "\n".join(line for line in text.split("\n") if not re.match(r"\s+E[XYZAB]C = fourier", line))


CASES = {
    "xy squareness": (m3_text(), "errors { EC0X = const }", {"EC0X_v": 40.0}, "grid", {"points": 5}),
    "backlash": (m3_text(), "errors { EXX += backlash }", {"EXX_b": 6.0}, "iso230-2", {}),
    "thermal drift": (m3_text(), "errors { EXX += thermal(tau=1200) }", {"EXX_a": 0.02}, "runs", {"duration": 3600}),
    "lead-screw cyclic": (m3_text(), "errors { EXX += fourier(1, period=20) }", {"EXX_s1": 2.0, "EXX_c1": 1.0},
                          "iso230-2", {"axis": "X", "points": 41, "runs": 3}),
    "unlisted period": (m3_text(), "errors { EXX += fourier(1, period=13.7) }", {"EXX_s1": 1.5, "EXX_c1": -1.0},
                        "iso230-2", {"axis": "X", "points": 161, "runs": 2}),
    "higher order": (m3_text(), "errors { EXX += legendre(4, first=4) }", {"EXX_a4": 3.0}, "iso230-2",
                     {"axis": "X", "points": 41, "runs": 3}),
    "five-axis A zero": (_ca_head5_c_positioning_only(), "errors { EA0A = const }", {"EA0A_v": 30.0}, "random",
                         {"points": 300}),
    "robot joint offset": ((MACHINES / "kr5.machine").read_text(), "errors { EC0A2 = 0.005 }", {}, "random",
                           {"points": 200}),
    "control": (m3_text(), "", {}, "grid", {"points": 5}),
}


def diagnoses() -> dict:
    out = {}
    for name, (text, snippet, hidden, plan, options) in CASES.items():
        model = parse_machine(text, "model.machine")
        values = random_values(model, seed=3) | hidden
        truth_text = paste(text, snippet) if snippet else text
        truth = parse_machine(with_values_text(truth_text, values), "truth")
        csv = simulate_csv(truth, plan, 1.0, 1, PlanOptions(**options))
        d = diagnose(model, parse_measurements(csv, model, f"{plan}.csv"))
        out[name] = d.to_json()
    return out


def differences(a, b, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        found = [f"{where}: keys {sorted(set(a) ^ set(b))}"] if set(a) != set(b) else []
        return found + [d for k in a if k in b for d in differences(a[k], b[k], f"{where}.{k}")]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{where}[{i}]")]
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) and math.isnan(b):
            return []
        ok = abs(a - b) <= TOLERANCE * max(abs(a), abs(b), 1.0)
        return [] if ok else [f"{where}: {a!r} != {b!r}"]
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--record", type=Path)
    group.add_argument("--compare", type=Path)
    args = parser.parse_args()
    np.seterr(all="ignore")
    now = {"fit": fits(), "diagnose": diagnoses()}
    now = json.loads(json.dumps(now, default=float))
    if args.record:
        args.record.write_text(json.dumps(now, indent=1))
        print(f"recorded {args.record}")
        return 0
    found = differences(json.loads(args.compare.read_text()), now)
    for line in found[:40]:
        print(line)
    print(f"{len(found)} difference(s)")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
