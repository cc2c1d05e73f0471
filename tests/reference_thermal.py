"""An independent reference for thermal tests: temperature profiles and thermal errors written out by hand, measured
through tests/reference.py's plain numpy 4×4 transforms (no machinedsl code).

The machine is tests/reference.py's ``vmc3`` (machines/vmc3.machine's geometry) with
- Z growing ``Z_GAIN`` µm per K of the spindle housing's temperature above 20 °C (a motion error of Z in z, at the
  head: the tool moves by it), and
- the X scale following the bed's temperature at ``X_PPM`` ppm/K (a motion error of X in x: ``X_PPM · 1e-3 · X ·
  (T_bed − 20)`` µm at X mm),
- constant squareness errors (µrad) of X–Y, X–Z, Y–Z.

An ISO 230-3-like test: ``POSES`` (five fixed poses) measured every ``STEP`` s over ``HOURS`` h, each cycle visiting the
five poses ``POSE_GAP`` s apart, noise ``NOISE`` µm on ex, ey, ez. A spindle warm-up and cool-down (exponential), the
bed drifting slowly (a sine plus a slope). With a lag, the housing follows the spindle's sensor through a first-order
lag of time constant ``tau`` (integrated here in fine steps from the continuous profile, not from the file's samples);
the file then carries the spindle's temperature and the error follows the housing's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tests import reference as ref

Z_GAIN = 1.2  # µm/K
X_PPM = 11.5  # ppm/K
SQUARENESS = {"EC0X": 12.0, "EB0Z": -8.0, "EA0Z": 6.0}  # µrad
NOISE = 0.5  # µm
STEP = 300.0  # s
HOURS = 8.0
POSE_GAP = 30.0  # s
POSES = ((-300.0, -200.0, -50.0), (300.0, -200.0, -300.0), (0.0, 0.0, -175.0), (-300.0, 200.0, -300.0),
         (300.0, 200.0, -50.0))

MACHINE_TEXT = """\
machine vmc3t "Three-axis vertical machining centre with temperature sensors" {
    units length mm, angle deg, error um, tilt urad

    param L = 120

    sensor T_spindle "spindle housing" unit degC
    sensor T_bed "machine bed" unit degC

    base bed
    linear Y: saddle on bed    along -y  range -250 .. 250
    linear X: table  on saddle along -x  range -400 .. 400
    linear Z: head   on bed    along +z  at (0, 0, 450) range -350 .. 0
    workpiece part on table at (0, 0, 80)
    tool tip on head at (0, 0, -L)

    errors {
        EC0X = const
        EB0Z = const
        EA0Z = const
    }
}
"""

Profile = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Day:
    """A test day's temperatures (°C) as functions of time (s): the spindle (its sensor) and the bed."""

    spindle: Profile
    bed: Profile


def warm_cool(rise: float, tau_up: float, on_until: float, tau_down: float, start: float = 20.0,
              again: tuple[float, float] | None = None) -> Profile:
    """A spindle run at constant speed from t = 0 to ``on_until`` s: ``start + rise (1 − e^(−t/tau_up))``, then an
    exponential cool-down (``tau_down``) back towards ``start``; ``again`` = (t_on, rise2): a second run from t_on."""

    def f(t):
        t = np.asarray(t, dtype=float)
        up = rise * (1 - np.exp(-np.minimum(t, on_until) / tau_up))
        down = np.where(t > on_until, np.exp(-(t - on_until) / tau_down), 1.0)
        out = start + up * down
        if again is not None:
            t_on, rise2 = again
            out = out + np.where(t > t_on, rise2 * (1 - np.exp(-np.maximum(t - t_on, 0.0) / tau_up)), 0.0)
        return out

    return f


def bed_drift(mean: float, amplitude: float, period: float, phase: float, slope: float) -> Profile:
    """A slow bed drift: ``mean + amplitude sin(2π t / period + phase) + slope t`` (°C, t in s)."""
    return lambda t: mean + amplitude * np.sin(2 * np.pi * np.asarray(t, dtype=float) / period + phase) + slope * t


DAY_ONE = Day(warm_cool(12.0, 3000.0, 4.5 * 3600, 3600.0), bed_drift(20.6, 1.4, 11 * 3600, -0.6, 1.5e-5))
DAY_TWO = Day(warm_cool(9.0, 2100.0, 2.5 * 3600, 2700.0, start=20.5, again=(5.0 * 3600, 7.0)),
              bed_drift(21.2, 1.0, 7 * 3600, 1.1, -2.0e-5))
#: for the lag: a spindle whose sensor responds fast (minutes), the housing after it
LAG_DAY_ONE = Day(warm_cool(12.0, 600.0, 4.0 * 3600, 900.0), DAY_ONE.bed)
LAG_DAY_TWO = Day(warm_cool(9.0, 450.0, 2.0 * 3600, 700.0, start=20.5, again=(5.0 * 3600, 7.0)), DAY_TWO.bed)


def lagged(profile: Profile, tau: float, t_end: float, dt: float = 1.0) -> Profile:
    """The first-order lag τ dL/dt = T − L of ``profile``, L(0) = T(0), integrated with classical Runge–Kutta steps
    of ``dt`` s on the continuous profile; read back by linear interpolation."""
    grid = np.arange(0.0, t_end + 2 * dt, dt)
    out = np.empty(len(grid))
    out[0] = float(profile(np.array(0.0)))
    rate = lambda time, value: (float(profile(np.array(time))) - value) / tau  # noqa: E731
    for k in range(len(grid) - 1):
        y, t0 = out[k], grid[k]
        k1 = rate(t0, y)
        k2 = rate(t0 + dt / 2, y + dt / 2 * k1)
        k3 = rate(t0 + dt / 2, y + dt / 2 * k2)
        k4 = rate(t0 + dt, y + dt * k3)
        out[k + 1] = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return lambda t: np.interp(np.asarray(t, dtype=float), grid, out)


def errors(housing: Profile, bed: Profile, z_gain: float = Z_GAIN, x_ppm: float = X_PPM) -> ref.Errors:
    """The reference's errors: squareness, Z growth with the housing, X scale with the bed (module docstring)."""
    return ref.Errors(
        location={"X": ref.Small(ec=SQUARENESS["EC0X"]), "Z": ref.Small(eb=SQUARENESS["EB0Z"], ea=SQUARENESS["EA0Z"])},
        motion={"Z": lambda q, d, t: ref.Small(ez=z_gain * (float(housing(np.array(t))) - 20.0)),
                "X": lambda q, d, t: ref.Small(ex=x_ppm * 1e-3 * q * (float(bed(np.array(t))) - 20.0))},
    )


def rows(day: Day, lag_tau: float | None = None, seed: int = 0, hours: float = HOURS, z_gain: float = Z_GAIN,
         x_ppm: float = X_PPM) -> list[dict]:
    """The measured rows of one test day (columns X, Y, Z, t, T_spindle, T_bed, ex, ey, ez): the errors at the
    housing's temperature (the spindle's, or its lag by ``lag_tau`` s), noise ``NOISE`` µm, sensors as read;
    ``z_gain``, ``x_ppm``: the thermal errors' sizes (0: none, the temperatures logged all the same)."""
    rng = np.random.default_rng(seed)
    machine = ref.vmc3()
    t_end = hours * 3600.0
    housing = day.spindle if lag_tau is None else lagged(day.spindle, lag_tau, t_end + len(POSES) * POSE_GAP)
    errs = errors(housing, day.bed, z_gain, x_ppm)
    out = []
    for cycle in np.arange(0.0, t_end + 1e-9, STEP):
        for k, (x, y, z) in enumerate(POSES):
            t = float(cycle + k * POSE_GAP)
            e = ref.error(machine, {"X": x, "Y": y, "Z": z}, errs, t=t)[:3] + rng.normal(0.0, NOISE, 3)
            out.append({"X": x, "Y": y, "Z": z, "t": t, "T_spindle": float(day.spindle(np.array(t))),
                        "T_bed": float(day.bed(np.array(t))), "ex": e[0], "ey": e[1], "ez": e[2]})
    return out


COLUMNS = ["X", "Y", "Z", "t", "T_spindle", "T_bed", "ex", "ey", "ez"]


def write_day(path, day: Day, lag_tau: float | None = None, seed: int = 0, z_gain: float = Z_GAIN,
              x_ppm: float = X_PPM) -> None:
    """One test day's measurement file at ``path``."""
    ref.write_csv(path, COLUMNS, rows(day, lag_tau, seed, z_gain=z_gain, x_ppm=x_ppm))
