"""Issue 17 item 9: a large problem's design evaluated in blocks of rows gives the dense path's fit.

The blocked path (``identify.blocked``) is forced on small problems (``DESIGN_BUDGET`` 0, a few rows per block)
and compared with the dense one on the same data, for the first-order and the exact fit: values, standard errors,
rms, σ, each file's noise, the placements and the written file, to 1e-9 relative. Data from tests/reference.py:
the several-files problem (vmc3's geometry: tracker grid, laser lines with their offsets, ballbar readings along u,
each with its own noise), a tracker in an instrument frame (one placement per station) with laser lines, and a
tracker grid whose rows give their own σ (weights that vary within a group) with laser lines.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from machinedsl.identify import blocked
from machinedsl.identify.fit import fit
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.language import parse_machine
from machinedsl.measure import parse_measurements
from machinedsl.results import FitReport
from tests import reference as ref
from tests.test_fit_several_files import ERRORS, MODEL, _ballbar, _laser, _tracker

NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
#: workpiece point = R · instrument point + t (mm), two stations
STATIONS = {"s1": ref.trans((1800.0, 250.0, -60.0)) @ ref.rot((0, 0, 1), np.radians(25)) @ ref.rot((1, 0, 0), 4e-4),
            "s2": ref.trans((-900.0, 1500.0, 30.0)) @ ref.rot((0, 0, 1), np.radians(-50))}


def _stations(rng) -> str:
    """Tool points of vmc3 with ERRORS, read by a tracker at two stations (σ 2 µm), in its own frame."""
    lines = ["# instrument: on part", "X,Y,Z,station,x,y,z"]
    for station, placement in STATIONS.items():
        for _ in range(60):
            q = {"X": rng.uniform(-400, 400), "Y": rng.uniform(-250, 250), "Z": rng.uniform(-350, 0)}
            p = ref.pose(ref.vmc3(), q, ERRORS)[:3, 3]
            local = (np.linalg.inv(placement) @ np.append(p, 1.0))[:3] + rng.normal(0.0, 2e-3, 3)
            lines.append(",".join([repr(float(q[a])) for a in "XYZ"] + [station] + [repr(float(v)) for v in local]))
    return "\n".join(lines) + "\n"


def _given_sigma(rng) -> str:
    """A tracker grid whose rows give their own σ (3 or 7 µm, so the weights vary within its offsets' groups)."""
    poses = [{"X": x, "Y": y, "Z": z} for x in np.linspace(-400, 400, 5) for y in np.linspace(-250, 250, 5)
             for z in np.linspace(-350, 0, 4)]
    sigma = np.where(np.arange(len(poses)) % 2, 3.0, 7.0)
    e = ref.errors_at(ref.vmc3(), poses, ERRORS)[:, :3] + rng.normal(0, 1, (len(poses), 3)) * sigma[:, None]
    lines = ["X,Y,Z,sigma,ex,ey,ez"]
    for q, s, v in zip(poses, sigma, e):
        lines.append(",".join(repr(float(c)) for c in [q["X"], q["Y"], q["Z"], s, *v]))
    return "\n".join(lines) + "\n"


def _files(machine, case: str):
    rng = np.random.default_rng(11)
    makers = {"offsets": (("tracker", _tracker), ("laser", _laser), ("ballbar", _ballbar)),
              "stations": (("stations", _stations), ("laser", _laser)),
              "given sigma": (("tracker", _given_sigma), ("laser", _laser))}[case]
    return [parse_measurements(make(rng), machine, f"{name}.csv") for name, make in makers]


def _fit(machine, files, exact: bool, monkeypatch, forced: bool):
    with monkeypatch.context() as m:
        if forced:
            m.setattr(blocked, "DESIGN_BUDGET", 0)
            m.setattr(blocked, "BLOCK_ROWS", 7)
        result = fit(machine, files, exact=exact, first_order=FirstOrderModel(machine))
    assert result.problem.blocked is forced
    if forced:  # no dense design, Jacobian or per-row basis was formed
        assert result.problem._linear_design is None and result.problem._linear_basis is None
    return result


def _close(a, b, what):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * float(np.max(np.abs(b), initial=0.0)), err_msg=what)


def _same_text(a: str, b: str):
    assert NUMBER.split(a) == NUMBER.split(b)
    _close([float(v) for v in NUMBER.findall(a)], [float(v) for v in NUMBER.findall(b)], "written file")


@pytest.mark.parametrize("exact", [False, True])
@pytest.mark.parametrize("case", ["offsets", "stations", "given sigma"])
def test_blocked_design_gives_the_dense_fit(case, exact, monkeypatch):
    machine = parse_machine(MODEL, "m3.machine")
    files = _files(machine, case)
    dense = _fit(machine, files, exact, monkeypatch, forced=False)
    rows = _fit(machine, files, exact, monkeypatch, forced=True)
    _close(rows.x, dense.x, "values")
    assert [r.status for r in rows.parameters] == [r.status for r in dense.parameters]
    assert all(r.std is not None for r in dense.parameters)
    _close([r.std for r in rows.parameters], [r.std for r in dense.parameters], "standard errors")
    _close([rows.rms_after, rows.sigma, rows.rms_before], [dense.rms_after, dense.sigma, dense.rms_before], "rms, σ")
    _close(rows.residual, dense.residual, "residual")
    a, b = rows.to_json(), dense.to_json()
    assert a["warnings"] == b["warnings"] and a["identifiability"]["rank"] == b["identifiability"]["rank"]
    assert len(b["files"]) == len(files)
    for f, g in zip(a["files"], b["files"]):
        _close([f[k] for k in sorted(g) if k != "data"], [g[k] for k in sorted(g) if k != "data"], f["data"])
    _close([a["prediction_uncertainty"]["measured"]["rms"], a["prediction_uncertainty"]["measured"]["max"]],
           [b["prediction_uncertainty"]["measured"]["rms"], b["prediction_uncertainty"]["measured"]["max"]],
           "prediction uncertainty")
    assert len(b["placements"]) == (2 if case == "stations" else 0)
    for p, q in zip(a["placements"], b["placements"]):
        for key in ("rotation_deg", "translation", "std_rotation_urad", "std_translation_um"):
            _close(p[key], q[key], key)
    _same_text(FitReport.of(rows, original=MODEL).fitted_text(), FitReport.of(dense, original=MODEL).fitted_text())
