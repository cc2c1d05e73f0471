"""Fitting, evaluating, simulating and compensating a machine whose errors follow its temperatures
(docs/thermal.md): measurement files with one column per sensor, data from the independent reference
(tests/reference.py: plain 4x4 transforms) and a thermal formula written out here."""

from __future__ import annotations

import numpy as np
import pytest

from machinedsl import api
from machinedsl.errors import MachineDSLError
from machinedsl.identify.fit import fit
from machinedsl.identify.fitted_file import fitted_text as write_fitted
from machinedsl.language import parse_machine
from machinedsl.measure import parse_measurements
from tests import reference as ref

MACHINE = """machine vmc3t "vmc3 with temperatures" {
    units length mm, angle deg, error um, tilt urad
    param L = 120
    sensor T_spindle "spindle housing" unit degC range 15 .. 60
    sensor T_bed "bed" unit degC range 15 .. 30
    base bed
    linear Y: saddle on bed    along -y  range -250 .. 250
    linear X: table  on saddle along -x  range -400 .. 400
    linear Z: head   on bed    along +z  at (0, 0, 450) range -350 .. 0
    workpiece part on table at (0, 0, 80)
    tool tip on head at (0, 0, -L)
    errors {
        EZZ += poly(1) of=T_spindle
        EXX += basis(X * (T_bed - 20))
    }
}
"""
#: the truth: Z grows 1.2 um per K of the spindle housing, X's scale follows the bed at 11.5 ppm/K
SPINDLE_UM_PER_K = 1.2
BED_PPM_PER_K = 11.5
POSES = [{"X": x, "Y": 50.0, "Z": -150.0} for x in (-350.0, -175.0, 0.0, 175.0, 350.0)]  # five fixed poses


def spindle(t: np.ndarray, hours: float = 8.0, rise: float = 14.0, tau: float = 2400.0) -> np.ndarray:
    """A warm-up then a cool-down of the spindle housing (degC): first-order rise over the first half, decay after."""
    half = hours * 3600.0 / 2
    up = 21.0 + rise * (1 - np.exp(-np.minimum(t, half) / tau))
    return np.where(t <= half, up, 21.0 + (up - 21.0) * np.exp(-(t - half) / tau))


def bed(t: np.ndarray, swing: float = 2.5, period: float = 9 * 3600.0, drift: float = 0.4) -> np.ndarray:
    """The bed following the shop (degC): a slow swing and a drift per hour."""
    return 19.0 + swing * np.sin(2 * np.pi * t / period) + drift * t / 3600.0


def thermal_errors(row) -> ref.Errors:
    """The reference's errors at one row: EZZ = 1.2 um/K (T_spindle - 20), EXX = 11.5e-6 X (T_bed - 20) in um."""
    grow = SPINDLE_UM_PER_K * (row["T_spindle"] - 20.0)
    scale = BED_PPM_PER_K * 1e-6 * 1e3 * (row["T_bed"] - 20.0)  # um per mm of X
    return ref.Errors(motion={"Z": lambda q, d, t: ref.Small(ez=grow), "X": lambda q, d, t: ref.Small(ex=scale * q)})


def warmup_rows(every: float = 300.0, hours: float = 8.0, profile=(spindle, bed)) -> list[dict]:
    """The five poses every ``every`` s over ``hours``, one line (one instrument set-up), ex ey ez read."""
    rows = []
    for t in np.arange(0.0, hours * 3600.0 + 1e-9, every):
        for k, pose in enumerate(POSES):
            moment = t + 10.0 * k  # 10 s from one pose to the next
            rows.append(pose | {"t": moment, "T_spindle": float(profile[0](np.array(moment))),
                                "T_bed": float(profile[1](np.array(moment))), "line": "five-point",
                                "measure": ("ex", "ey", "ez")})
    return rows


def measured(model, rows, noise: float, seed: int, name: str = "warmup.csv"):
    csv = ref.measurement_csv(ref.vmc3(), rows, thermal_errors, noise, seed)
    return parse_measurements(csv, model, name), csv


@pytest.mark.parametrize("noise, seed", [(0.1, 3), (0.5, 4)])
def test_fit_recovers_the_thermal_coefficients_within_their_uncertainty(noise, seed):
    model = parse_machine(MACHINE, "vmc3t.machine")
    meas, _ = measured(model, warmup_rows(), noise, seed)
    assert {"T_spindle", "T_bed"} <= set(meas.inputs)
    result = fit(model, meas)
    got = {r.parameter.symbol: r for r in result.parameters}
    truth = {"EZZ_c1": SPINDLE_UM_PER_K, "EXX_c1": BED_PPM_PER_K * 1e-3}  # um/K, um/(mm K)
    for symbol, value in truth.items():
        r = got[symbol]
        assert r.status == "fitted" and r.std is not None and r.std > 0
        assert abs(r.value - value) <= 3 * r.std, (symbol, r.value, value, r.std)
        assert r.std < 0.05 * abs(value)  # determined, not merely within a wide band
    assert 0.7 * noise < result.sigma < 1.3 * noise


def test_fitted_machine_predicts_another_day_and_is_written_with_its_sensors(tmp_path):
    model = parse_machine(MACHINE, "vmc3t.machine")
    meas, _ = measured(model, warmup_rows(), 0.2, 5)
    result = fit(model, meas)
    # another day: a shorter warm-up, a colder shop (the fitted relation extrapolates in time, not in temperature)
    other = (lambda t: spindle(t, hours=6.0, rise=10.0, tau=1800.0), lambda t: bed(t, swing=1.5, drift=-0.2))
    day2 = ref.measurement_csv(ref.vmc3(), warmup_rows(600.0, 6.0, other), thermal_errors, 0.2, 6)
    (tmp_path / "day2.csv").write_text(day2)
    fitted_text = write_fitted(result)
    assert "sensor T_spindle" in fitted_text and "poly(1) of=T_spindle [" in fitted_text
    path = tmp_path / "fitted.machine"
    path.write_text(fitted_text)
    report = api.evaluate(str(path), str(tmp_path / "day2.csv"))
    assert report.rms[0] < 0.4, report.rms  # the noise (0.2 um) and the day's unknown offsets


def test_a_missing_or_bad_sensor_column_is_refused_located():
    model = parse_machine(MACHINE, "vmc3t.machine")
    _, csv = measured(model, warmup_rows(3600.0, 1.0), 0.1, 1)
    header = csv.splitlines()[1]
    assert "T_spindle" in header.split(",")
    without = "\n".join(",".join(c for k, c in enumerate(line.split(",")) if k != header.split(",").index("T_bed"))
                        if not line.startswith("#") else line for line in csv.splitlines()) + "\n"
    with pytest.raises(MachineDSLError, match=r"^w.csv:2:1: column 'T_bed' is missing — machine vmc3t declares "
                                              r"sensor T_bed \(degC\)"):
        parse_measurements(without, model, "w.csv")
    k = header.split(",").index("T_spindle")
    column = sum(len(c) + 1 for c in header.split(",")[:k]) + 1

    def with_cell(text: str) -> str:
        lines = csv.splitlines()
        cells = lines[3].split(",")
        cells[k] = text
        lines[3] = ",".join(cells)
        return "\n".join(lines) + "\n"

    row_column = sum(len(c) + 1 for c in with_cell("x").splitlines()[3].split(",")[:k]) + 1
    assert column > 1
    with pytest.raises(MachineDSLError, match=rf"^w.csv:4:{row_column}: column T_spindle: not a number: 'warm'"):
        parse_measurements(with_cell("warm"), model, "w.csv")
    with pytest.raises(MachineDSLError, match=rf"^w.csv:4:{row_column}: column T_spindle: 'nan' is not a finite"):
        parse_measurements(with_cell("nan"), model, "w.csv")
    with pytest.raises(MachineDSLError, match=rf"^w.csv:4:{row_column}: column T_spindle: empty cell"):
        parse_measurements(with_cell(""), model, "w.csv")


def test_simulate_takes_the_temperatures_from_the_poses_file(tmp_path):
    known = MACHINE.replace("poly(1) of=T_spindle", f"poly(1) of=T_spindle [{SPINDLE_UM_PER_K}]").replace(
        "basis(X * (T_bed - 20))", f"basis(X * (T_bed - 20)) [{BED_PPM_PER_K * 1e-3}]")
    truth = tmp_path / "truth.machine"
    truth.write_text(known)
    rows = warmup_rows(1800.0, 2.0)
    header = "X,Y,Z,t,T_spindle,T_bed,line,ex,ey,ez"
    lines = [f"{r['X']},{r['Y']},{r['Z']},{r['t']},{r['T_spindle']!r},{r['T_bed']!r},five-point,,," for r in rows]
    poses = tmp_path / "poses.csv"
    poses.write_text("\n".join([header, *lines]) + "\n")
    out = api.simulate(str(truth), poses=str(poses), noise=0.0, seed=1)
    model = parse_machine(known, "truth.machine")
    meas = parse_measurements(out.text, model, "sim.csv")
    expected = ref.errors_at(ref.vmc3(), rows, thermal_errors)
    offsets = meas.values - expected  # one unknown instrument offset per line and component
    assert np.ptp(offsets, axis=0)[:3].max() < 1e-6
    assert np.allclose(meas.inputs["T_spindle"], [r["T_spindle"] for r in rows])
    # a poses file without a sensor's column, or with an empty cell, is refused located
    poses.write_text("\n".join([header.replace(",T_bed", ""), *[",".join(line.split(",")[:5] + line.split(",")[6:])
                                                                for line in lines]]) + "\n")
    with pytest.raises(MachineDSLError, match=r"poses.csv:1:1: column 'T_bed' is missing"):
        api.simulate(str(truth), poses=str(poses), noise=0.0)
    broken = lines[:]
    cells = broken[2].split(",")
    cells[4] = ""
    broken[2] = ",".join(cells)
    poses.write_text("\n".join([header, *broken]) + "\n")
    column = len(",".join(cells[:4])) + 2
    with pytest.raises(MachineDSLError, match=rf"poses.csv:4:{column}: column T_spindle: empty"):
        api.simulate(str(truth), poses=str(poses), noise=0.0)
    # a plan of poses alone gives no temperatures: refused, saying where they come from
    with pytest.raises(MachineDSLError, match=r"depend on the sensors T_spindle, T_bed: give their values over time "
                                              r"with --temperatures"):
        api.simulate(str(truth), plan="grid")


def test_compensate_takes_the_sensor_values_as_inputs():
    known = MACHINE.replace("poly(1) of=T_spindle", f"poly(1) of=T_spindle [{SPINDLE_UM_PER_K}]").replace(
        "basis(X * (T_bed - 20))", f"basis(X * (T_bed - 20)) [{BED_PPM_PER_K * 1e-3}]")
    model = parse_machine(known, "truth.machine")
    points = {"X": [300.0, -200.0], "Y": [0.0, 100.0], "Z": [-100.0, -300.0], "T_spindle": [35.0, 20.0],
              "T_bed": [22.0, 18.0]}
    report = api.compensate_points(model, points)
    # the corrected commands put the reference machine's tool where it was intended
    for k in range(2):
        intended = ref.nominal_position(ref.vmc3(), {a: points[a][k] for a in "XYZ"})
        row = {a: points[a][k] for a in points}
        commanded = {a: float(report.commands[a][k]) for a in "XYZ"}
        actual = ref.pose(ref.vmc3(), commanded, thermal_errors(row))[:3, 3]
        assert np.linalg.norm(actual - intended) * 1e3 < 1e-3  # um
    assert report.before_um.max() > 10  # the temperatures moved the tool (um)
    with pytest.raises(MachineDSLError, match=r"no column for sensor T_bed"):
        api.compensate_points(model, {k: v for k, v in points.items() if k != "T_bed"})


def test_diagnose_and_report_read_the_temperatures(tmp_path):
    model = parse_machine(MACHINE, "vmc3t.machine")
    _, csv = measured(model, warmup_rows(1800.0), 0.3, 8)
    (tmp_path / "warm.csv").write_text(csv)
    (tmp_path / "vmc3t.machine").write_text(MACHINE)
    d = api.diagnose(str(tmp_path / "vmc3t.machine"), str(tmp_path / "warm.csv"))
    assert d.verdict.startswith("consistent with noise"), d.verdict  # the thermal model explains the data
    from machinedsl.present.figures import sensor_state

    state = sensor_state(d.detail.fit)
    expected = np.mean(parse_measurements(csv, model, "warm.csv").inputs["T_spindle"])
    assert abs(state["T_spindle"] - expected) < 1e-9
    page = api.report(str(tmp_path / "vmc3t.machine"), str(tmp_path / "warm.csv"))
    assert "<html" in page.html.lower()


def test_temperatures_below_absolute_zero_are_refused_and_odd_ones_warned():
    model = parse_machine(MACHINE, "vmc3t.machine")
    rows = warmup_rows(3600.0, 2.0)
    _, csv = measured(model, rows, 0.1, 2)
    header = csv.splitlines()[1].split(",")
    k = header.index("T_bed")

    def with_column(values) -> str:
        lines = csv.splitlines()
        for i in range(2, len(lines)):
            cells = lines[i].split(",")
            cells[k] = values(i, cells[k])
            lines[i] = ",".join(cells)
        return "\n".join(lines) + "\n"

    cold = with_column(lambda i, v: "-300" if i == 4 else v)
    column = sum(len(c) + 1 for c in cold.splitlines()[4].split(",")[:k]) + 1
    with pytest.raises(MachineDSLError, match=rf"^w.csv:5:{column}: column T_bed: -300 degC is below absolute zero"):
        parse_measurements(cold, model, "w.csv")
    kelvin = parse_measurements(with_column(lambda i, v: repr(float(v) + 273.15)), model, "w.csv")
    assert any("every value of T_bed is above 200 degC — are they in K?" in w for w in kelvin.warnings)
    assert any("with T_bed outside its range 15 .. 30 degC" in w for w in kelvin.warnings)
    plain = parse_measurements(csv, model, "w.csv")
    assert not any("T_bed" in w or "T_spindle" in w for w in plain.warnings), plain.warnings
