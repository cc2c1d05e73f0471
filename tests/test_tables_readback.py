"""Controller tables read back by small readers and interpolated as each controller does.

The model side is computed here from the exact model (not from the table code): the error along an
axis's own motion with the other axes at 0, and the full volumetric error.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from conftest import MACHINES
from scipy.interpolate import RegularGridInterpolator

from machinedsl.compensate.values import random_values
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.kinematics.exact import ExactModel
from machinedsl.kinematics.transforms import np_rotvec
from machinedsl.language import load_machine
from machinedsl.targets import available_targets
from machinedsl.targets.tables import TableWarning
from machinedsl.targets.tables_linuxcnc import LinuxCNCComp

TOL = 0.5
NAMES = ("linuxcnc-comp", "isg", "siemens", "fanuc-pitch", "fanuc-grid")


@pytest.fixture(scope="module")
def setups():
    out = {}
    for name in ("vmc3", "trt_gear5"):
        machine = load_machine(MACHINES / f"{name}.machine")
        out[name] = (machine, random_values(machine, seed=21), ExactModel(machine))
    return out


def _render(target: str, machine, values, **extra):
    t = available_targets()[target]
    return t.render(machine, t.Options(tol=TOL, values=values, **extra))


def _along(exact, machine, values, axis, q, direction=1.0):
    """Model error along the axis's own motion (others at 0) in its command unit (mm or deg), and µm or µrad at
    the tool per command unit; the motion's direction by finite differences of the nominal pose."""
    def inputs(qq):
        d = {a: np.zeros_like(qq) for a in machine.axis_names}
        d[axis] = qq
        for a in machine.direction_axes:
            d[f"dir_{a}"] = np.full(qq.shape, direction)
        return d

    h = 1e-4
    e = exact.error(inputs(q), values)
    p0, p1 = exact.poses(inputs(q), errors=False), exact.poses(inputs(q + h), errors=False)
    if machine.axis(axis).kind == "linear":
        rate = (p1[..., :3, 3] - p0[..., :3, 3]) / h  # mm per mm
        return np.sum(e[..., :3] / 1000.0 * rate, -1) / np.sum(rate * rate, -1), 1000.0 * np.linalg.norm(rate, axis=-1)
    rate = np_rotvec(p1[..., :3, :3] @ np.swapaxes(p0[..., :3, :3], -1, -2)) / h  # rad per deg
    return np.sum(e[..., 3:] * 1e-6 * rate, -1) / np.sum(rate * rate, -1), 1e6 * np.linalg.norm(rate, axis=-1)


def test_targets_are_plugins():
    found = available_targets()
    for name in NAMES:
        assert name in found


@pytest.mark.parametrize("comp_type", [0, 1])
@pytest.mark.parametrize("name", ["vmc3", "trt_gear5"])
def test_linuxcnc_comp(setups, name, comp_type):
    machine, values, exact = setups[name]
    files = _render("linuxcnc-comp", machine, values, comp_type=comp_type)
    ini = files["comp.ini"]
    assert f"COMP_FILE_TYPE = {comp_type}" in ini and "mm" in ini and "spacing" in ini
    rng = np.random.default_rng(1)
    for axis in machine.axis_names:
        assert f"COMP_FILE = {axis}.comp" in ini
        rows = np.array([[float(v) for v in line.split()] for line in files[f"{axis}.comp"].splitlines()])
        assert rows.shape[1] == 3 and 2 <= len(rows) <= 256
        nominal = rows[:, 0]
        assert np.all(np.diff(nominal) > 0)
        lo, hi = machine.axis(axis).range
        assert nominal[0] == pytest.approx(lo) and nominal[-1] == pytest.approx(hi)
        q = rng.uniform(lo, hi, 60)
        for column, direction in ((1, 1.0), (2, -1.0)):
            table = np.interp(q, nominal, rows[:, column])  # LinuxCNC: linear between nominal points
            error = (table - q) if comp_type == 0 else -table  # type 0: actual positions; type 1: trims
            model, per_unit = _along(exact, machine, values, axis, q, direction)
            assert np.max(np.abs(error - model) * per_unit) < TOL, axis
            assert np.max(np.abs(model) * per_unit) > 1.0  # there is something to compensate


def test_linuxcnc_comp_warns_beyond_256_points(setups):
    machine, values, _ = setups["vmc3"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        files = available_targets()["linuxcnc-comp"].render(machine, LinuxCNCComp.Options(tol=0.0005, values=values))
    assert any(issubclass(w.category, TableWarning) and "256" in str(w.message) for w in caught)
    assert all(len(files[f"{a}.comp"].splitlines()) <= 256 for a in machine.axis_names)


def _read_csv(text):
    lines = [line for line in text.splitlines() if not line.startswith("#")]
    header = lines[0].split(",")
    return header, [line.split(",") for line in lines[1:]]


@pytest.mark.parametrize("name", ["vmc3", "trt_gear5"])
def test_isg_volumetric(setups, name):
    machine, values, exact = setups[name]
    files = _render("isg", machine, values)
    assert all("mm" in t and "rad" in t for t in files.values())
    units = machine.units
    tables = {}
    for fname, text in files.items():
        m = re.fullmatch(r"ISG_(\w+?)(_neg)?\.csv", fname)
        if m.group(1) == "location":
            continue
        header, rows = _read_csv(text)
        data = np.array(rows, dtype=float)
        assert header[0] == m.group(1) and all(re.fullmatch(r"E[XYZABC]" + m.group(1), h) for h in header[1:])
        tables[(m.group(1), -1.0 if m.group(2) else 1.0)] = (header, data)
    _, loc_rows = _read_csv(files["ISG_location.csv"])
    location = {r[0]: float(r[1]) * (1000.0 if r[2] == "mm" else 1e6) for r in loc_rows}
    rng = np.random.default_rng(2)
    n = 80
    inputs = {j.axis: rng.uniform(*j.range, n) for j in machine.axes}
    for a in machine.direction_axes:
        inputs[f"dir_{a}"] = rng.choice([-1.0, 1.0], n)
    term_values = np.zeros((n, len(machine.terms)))
    names = [t.name for t in machine.terms]
    for (axis, direction), (header, data) in tables.items():
        rows = inputs.get(f"dir_{axis}", np.ones(n)) == direction
        for c, term in enumerate(header[1:], start=1):
            factor = 1000.0 if term[1] in "XYZ" else 1e6  # mm -> µm, rad -> µrad (the file's units here)
            term_values[rows, names.index(term)] = np.interp(inputs[axis][rows], data[:, 0], data[:, c]) * factor
    for term, value in location.items():
        term_values[:, names.index(term)] = value
    assert units.error == "um" and units.tilt == "urad"
    rebuilt = np.einsum("nik,nk->ni", FirstOrderModel(machine).columns(inputs), term_values)
    model = exact.error(inputs, values)
    assert np.max(np.abs(model[:, :3])) > 10.0
    assert np.max(np.linalg.norm(rebuilt[:, :3] - model[:, :3], axis=-1)) < TOL
    assert np.max(np.linalg.norm(rebuilt[:, 3:] - model[:, 3:], axis=-1)) < TOL


def test_siemens(setups):
    machine, values, exact = setups["vmc3"]
    (text,) = _render("siemens", machine, values).values()
    assert "%_N_COMP_VMC3_MPF" in text and text.rstrip().endswith("M17")
    get = lambda pattern: {m.group(1): float(m.group(2)) for m in re.finditer(pattern, text)}  # noqa: E731
    step = get(r"\$AA_ENC_COMP_STEP\[0,(\w+)\]=(\S+)")
    low = get(r"\$AA_ENC_COMP_MIN\[0,(\w+)\]=(\S+)")
    rng = np.random.default_rng(3)
    for axis in machine.axis_names:
        pts = sorted((int(m.group(1)), float(m.group(2))) for m in re.finditer(rf"\$AA_ENC_COMP\[0,(\d+),{axis}1\]=(\S+)", text))
        table = np.array([v for _, v in pts])
        grid = low[f"{axis}1"] + step[f"{axis}1"] * np.arange(len(table))
        q = rng.uniform(*machine.axis(axis).range, 50)
        model, per_unit = _along(exact, machine, values, axis, q)
        # Siemens LEC: a positive value moves the axis negative, so the value is the error itself
        assert np.max(np.abs(np.interp(q, grid, table) - model) * per_unit) < TOL
    tables = {int(m.group(1)): (m.group(2), m.group(3)) for m in
              re.finditer(r"\$AN_CEC_INPUT_AXIS\[(\d+)\]=(\w+)1\n\$AN_CEC_OUTPUT_AXIS\[\d+\]=(\w+)1", text)}
    assert len(tables) >= 3
    for t, (source, target) in tables.items():
        table = np.array([float(m.group(2)) for m in re.finditer(rf"\$AN_CEC\[{t},(\d+)\]=(\S+)", text)])
        cstep = float(re.search(rf"\$AN_CEC_STEP\[{t}\]=(\S+)", text).group(1))
        cmin = float(re.search(rf"\$AN_CEC_MIN\[{t}\]=(\S+)", text).group(1))
        q = rng.uniform(*machine.axis(source).range, 50)
        inputs = {a: np.zeros_like(q) for a in machine.axis_names}
        inputs[source] = q
        # the error along the output axis's motion (a unit vector in vmc3: commands map 1:1 onto the tool)
        k = "XYZ".index(target)
        error_mm = exact.error(inputs, values)[:, k] / 1000.0
        correction = np.interp(q, cmin + cstep * np.arange(len(table)), table)
        assert np.max(np.abs(correction + error_mm)) * 1000.0 < TOL


@pytest.mark.parametrize("name", ["vmc3", "trt_gear5"])
def test_fanuc_pitch(setups, name):
    machine, values, exact = setups[name]
    files = _render("fanuc-pitch", machine, values, unit_um=0.1, unit_deg=1e-5)
    tape = files["fanuc_pitch.prm"]
    assert "incremental" in files["fanuc_pitch.txt"]
    param = {(int(m.group(1)), int(m.group(2))): int(m.group(3)) for m in re.finditer(r"N(36\d\d)A(\d+)P(-?\d+)", tape)}
    data = {int(m.group(1)) - 10000: int(m.group(2)) for m in re.finditer(r"N(1\d{4})P(-?\d+)", tape)}
    rng = np.random.default_rng(4)
    for number, axis in enumerate(machine.axis_names, start=1):
        ref, first, last = param[(3620, number)], param[(3621, number)], param[(3622, number)]
        mag, interval = param[(3623, number)], param[(3624, number)]
        rotary = machine.axis(axis).kind == "rotary"
        detect = 1e-5 if rotary else 1e-4  # deg or mm
        values_ = np.array([data[n] for n in range(first, last + 1)])
        assert np.all(np.abs(values_) <= 127)
        full_turn = rotary and machine.axis(axis).range[1] - machine.axis(axis).range[0] == 360
        if full_turn:
            assert values_.sum() == 0  # one revolution adds up to zero
        # cumulative compensation at each point: zero at the reference point, increments in between
        cum = np.concatenate([[0], np.cumsum(values_[1:])])
        cum = (cum - cum[ref - first]) * detect * mag
        pos = (np.arange(first, last + 1) - ref) * interval * detect
        if full_turn:
            pos = np.concatenate([pos, [pos[0] + 360.0]])
            cum = np.concatenate([cum, [cum[0]]])
        lo, hi = machine.axis(axis).range
        q = rng.uniform(lo, hi, 60)
        table = np.interp(q, pos, cum)  # interpolated pitch error compensation
        def mean(x, axis=axis):
            return (_along(exact, machine, values, axis, x, 1.0)[0] + _along(exact, machine, values, axis, x, -1.0)[0]) / 2

        model = -(mean(q) - mean(np.zeros(1)))
        per_unit = _along(exact, machine, values, axis, q)[1]
        assert np.max(np.abs(table - model) * per_unit) < TOL, axis


@pytest.mark.parametrize("name", ["vmc3", "trt_gear5"])
def test_fanuc_grid_compensated_residual(setups, name):
    machine, values, exact = setups[name]
    (text,) = _render("fanuc-grid", machine, values).values()
    header, rows = _read_csv(text)
    linear = [j.axis for j in machine.axes if j.kind == "linear"]
    assert header == [f"i{a}" for a in linear] + linear + [f"d{a}" for a in linear]
    data = np.array(rows, dtype=float)
    d = len(linear)
    axes = [np.unique(data[:, d + c]) for c in range(d)]
    shape = tuple(len(a) for a in axes)
    assert np.prod(shape) == len(data)
    order = np.lexsort([data[:, c] for c in reversed(range(d))])
    vectors = data[order, 2 * d:].reshape(shape + (d,))
    interp = RegularGridInterpolator(axes, vectors, method="linear")  # trilinear
    rng = np.random.default_rng(5)
    n = 100
    intended = {a: np.zeros(n) for a in machine.axis_names}
    for a in linear:
        intended[a] = rng.uniform(*machine.axis(a).range, n)
    commands = dict(intended)
    delta = interp(np.stack([intended[a] for a in linear], axis=-1))
    for c, a in enumerate(linear):
        commands[a] = intended[a] + delta[:, c]
    before = np.linalg.norm(exact.error(intended, values)[:, :3], axis=-1)
    reached = exact.poses(commands, values)[:, :3, 3]
    residual = np.linalg.norm(reached - exact.nominal_position(intended), axis=-1) * 1000.0
    assert before.max() > 10.0
    assert residual.max() < TOL
