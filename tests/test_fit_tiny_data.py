"""Issue 17 item 7: fit and diagnose on 1-10 rows say "not enough data to judge", never NaN (JSON included)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from tests import reference as ref
from tests.conftest import MACHINES


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "machinedsl", *args], capture_output=True, text=True)


def _no_nan(text: str):
    def refuse(name):
        raise AssertionError(f"non-finite number {name} in the JSON")
    return json.loads(text, parse_constant=refuse)


@pytest.mark.parametrize("rows", [1, 3, 10])
def test_tiny_data_never_gives_nan(tmp_path, rows):
    rng = np.random.default_rng(rows)
    poses = [{"X": rng.uniform(-400, 400), "Y": rng.uniform(-250, 250), "Z": rng.uniform(-350, 0)} for _ in range(rows)]
    e = ref.errors_at(ref.vmc3(), poses, ref.Errors(location={"X": ref.Small(ec=40.0)}))
    data = tmp_path / "tiny.csv"
    ref.write_csv(data, ["X", "Y", "Z", "ex", "ey", "ez"],
                  [q | {"ex": v[0], "ey": v[1], "ez": v[2]} for q, v in zip(poses, e)])
    machine = str(MACHINES / "vmc3.machine")
    fit_json = _no_nan(_cli("fit", machine, str(data), "--json").stdout)
    diag_json = _no_nan(_cli("diagnose", machine, str(data), "--json").stdout)
    text = _cli("fit", machine, str(data))
    assert text.returncode == 0 and not re.search(r"\bnan\b", text.stdout.lower())
    n_values = 3 * rows
    assert fit_json["enough_data"] is False and fit_json["sigma"] is None
    expected = f"not enough data to judge ({n_values} values for"
    assert expected in text.stdout
    assert diag_json["verdict"].startswith(expected) and diag_json["noise"] is None
    assert "consistent with noise" not in _cli("diagnose", machine, str(data)).stdout
