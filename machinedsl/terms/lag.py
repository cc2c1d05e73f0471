"""``lag(tau=T) of=SENSOR``: an error proportional to a sensor's temperature lagged by a first-order lag.

A spindle housing warms after the spindle it carries: the error follows the housing, the file carries the spindle's
sensor. ``EZZ += lag(tau=2400) of=T_spindle`` is ``g (L − T_ref)``, L the first-order lag of T_spindle with time
constant τ (s) over the time-ordered rows of each file, starting in equilibrium with the sensor at the file's first
row, T_ref the reference (20 °C), g the gain (the term's unit per K). docs/thermal.md, "The lag".

The value depends on the history, so the language binds it to a derived input (``machinedsl.kinematics.lags``); a code
target that reads the sensors' present values only refuses it (``machinedsl.targets.history``). ``diagnose`` proposes
it with τ estimated from the data (``machinedsl.identify.sensor_lags``).
"""

from __future__ import annotations

import sympy as sp

from machinedsl.terms.base import AxisInfo, Basis, ModelArgumentError, TermModel, param_symbol
from machinedsl.terms.builtin import _exact, _positive
from machinedsl.terms.kinds import CandidateKind

#: the model's name (its uses are lags: ``machinedsl.kinematics.lags``)
LAG_MODEL = "lag"


def lag_name(sensor: str, tau: float) -> str:
    """The input name of ``sensor`` lagged by ``tau`` s: ``_lag_T_spindle_2400`` (``.`` written ``p``), a name no file
    can give (the language refuses names starting with ``_``)."""
    text = f"{float(tau):.10g}".replace(".", "p").replace("+", "").replace("-", "m")
    return f"_lag_{sensor}_{text}"


#: the kinds of a proposal of a sensor's effect: linear in it or an axis scale by it (``sensor``), or its lag
#: (``sensor lag``, a reading one step less simple: a group of both is named by the linear one)
SENSOR = CandidateKind("sensor", rank=5, listing=8)
SENSOR_LAG = CandidateKind("sensor lag", rank=6, listing=9)


class Lag(TermModel):
    name = LAG_MODEL
    signature = "lag(tau=T) of=SENSOR"
    summary = "proportional to a sensor lagged by a first-order lag of time constant T (s): a housing after its spindle"
    meaning = ("lag(tau=T) of=S [g] = g (L - T_ref), tau dL/dt = S - L over each file's time-ordered rows, L = S at "
               "the first row; T_ref = 20 degC (293.15 K)")
    keywords = ("tau",)
    kinds = (SENSOR, SENSOR_LAG)
    history = True

    def bind(self, args, kwargs, axis: AxisInfo) -> Basis:
        if axis.kind != "sensor":
            raise ModelArgumentError(f"lag is a model of a sensor, and {axis.name} is an axis",
                                     "write lag(tau=2400) of=SENSOR, SENSOR a declared sensor")
        if "tau" not in kwargs:
            raise ModelArgumentError("lag needs its time constant tau= (s)",
                                     "write lag(tau=2400) of=SENSOR; `machinedsl diagnose` estimates it from the data "
                                     "(docs/thermal.md, \"The lag\")")
        self.expect(args, kwargs, 0, required=("tau",))
        tau = _positive(kwargs["tau"], self)
        state = sp.Symbol(lag_name(axis.name, float(kwargs["tau"])), real=True)
        return Basis(self.name, ("g",), (f"{axis.term_unit}/K",), param_symbol(0) * (state - _exact(axis.reference)),
                     uses_time=True, description=f"g (lag of {axis.name} over {float(tau):g} s - {axis.reference:g})")
