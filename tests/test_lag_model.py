"""The lag model (docs/thermal.md, "The lag"): the first-order lag of a sensor over time-ordered rows, exact for a
sensor linear between rows, and what refuses it (an axis as its variable, a missing tau, code generation)."""

from __future__ import annotations

import numpy as np
import pytest

from machinedsl import api
from machinedsl.errors import MachineDSLError
from machinedsl.kinematics.lags import first_order_lag
from machinedsl.language import parse_machine
from tests import reference_thermal as rt


def test_first_order_lag_follows_a_ramp_exactly():
    """Between rows the lag is exact for a linear sensor: a ramp from equilibrium, against the closed form
    L(t) = T(t) − s τ (1 − e^(−t/τ)), whatever the rows' spacing."""
    tau, s = 600.0, 0.004
    t = np.array([0.0, 7.0, 300.0, 301.0, 1800.0, 5000.0])
    value = 20.0 + s * t
    expected = value - s * tau * (1 - np.exp(-t / tau))
    order = np.array([3, 0, 5, 1, 4, 2])  # rows in any order: the lag follows t
    got = first_order_lag(t[order], value[order], tau)
    assert np.allclose(got, expected[order], atol=1e-12)


def test_lag_of_an_axis_is_refused_at_the_model():
    text = rt.MACHINE_TEXT.replace("EA0Z = const\n", "EA0Z = const\n        EZZ = lag(tau=60)\n")
    with pytest.raises(MachineDSLError) as err:
        parse_machine(text, "m.machine")
    assert "m.machine:20:" in str(err.value) and "lag is a model of a sensor" in str(err.value)


def test_code_targets_without_a_state_refuse_a_lag_at_the_model():
    """rs274ngc and Macro B keep no state (c, python and linuxcnc-hal keep the lag: tests/test_thermal_codegen.py)."""
    text = rt.MACHINE_TEXT.replace("EA0Z = const\n", "EA0Z = const\n        EZZ = lag(tau=2400) of=T_spindle [1.2]\n")
    machine = parse_machine(text, "m.machine")
    for target in ("linuxcnc", "fanuc"):
        with pytest.raises(MachineDSLError) as err:
            api.gen(machine, target)
        message = str(err.value)
        assert "m.machine:20:" in message and "lag" in message and "history" in message, message


def test_lag_without_tau_says_diagnose_estimates_it():
    text = rt.MACHINE_TEXT.replace("EA0Z = const\n", "EA0Z = const\n        EZZ = lag of=T_spindle\n")
    with pytest.raises(MachineDSLError) as err:
        parse_machine(text, "m.machine")
    assert "m.machine:20:" in str(err.value) and "tau=" in str(err.value) and "diagnose" in str(err.value)


def test_an_evaluated_machine_lags_its_sensor_over_the_rows_given():
    """The machine's functions given rows directly take them as one record in time order: the error of a known gain
    on a lagged ramp, against plain 4×4 transforms with the closed-form lag (tests/reference.py)."""
    from machinedsl.kinematics.exact import ExactModel

    text = rt.MACHINE_TEXT
    for term in ("EC0X", "EB0Z", "EA0Z"):
        text = text.replace(f"{term} = const", f"{term} = const [0]")
    text = text.replace("EA0Z = const [0]\n", "EA0Z = const [0]\n        EZZ = lag(tau=600) of=T_spindle [1.5]\n")
    machine = parse_machine(text)
    tau, s = 600.0, 0.004
    t = np.array([3000.0, 0.0, 700.0, 100.0])
    spindle = 20.0 + s * t
    housing = spindle - s * tau * (1 - np.exp(-t / tau))
    q = {"X": np.full(4, 150.0), "Y": np.full(4, -80.0), "Z": np.full(4, -100.0)}
    got = ExactModel(machine).error({**q, "t": t, "T_spindle": spindle})
    for k in range(4):
        errs = rt.ref.Errors(motion={"Z": lambda z, d, time, k=k: rt.ref.Small(ez=1.5 * (housing[k] - 20.0))})
        want = rt.ref.error(rt.ref.vmc3(), {a: float(v[k]) for a, v in q.items()}, errs)
        assert np.allclose(got[k], want, atol=1e-9), (k, got[k], want)
