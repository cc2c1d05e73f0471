"""The temperatures a rewritten program is compensated for (``compensate --gcode --sensors T_spindle=31.2,...``).

A machine whose error terms depend on sensors (docs/thermal.md) has no error without their values: the rewritten
program holds the correction at the temperatures the user gives, for the whole program, and says so before its first
move. Nothing is assumed: every sensor a term uses must be given, within its declared range; a lag of a sensor
depends on the temperatures' history, which a program written beforehand cannot know — those machines are
compensated at run time by the HAL component (``machinedsl gen --target linuxcnc-hal``), which reads the sensors.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from machinedsl.errors import MachineDSLError
from machinedsl.kinematics.lags import lag_inputs
from machinedsl.model import Machine

#: 0 K in each unit a sensor may declare
ABSOLUTE_ZERO = {"degC": -273.15, "K": 0.0}
RUN_TIME = "compensate at run time with the HAL component, which reads the sensors (machinedsl gen --target linuxcnc-hal)"


def held_temperatures(machine: Machine, given: Mapping[str, float] | None) -> dict[str, float]:
    """The value (its declared unit) of every sensor the machine's terms use, from ``given``; refused with what is
    wrong: an unknown name, a value that is not finite, below absolute zero or outside the sensor's range, a used
    sensor not given, a lag (its history is unknown). A machine without sensor terms takes none."""
    given = dict(given or {})
    names = machine.sensor_names
    for name, value in given.items():
        if name not in names:
            declared = ", ".join(names) if names else "none"
            raise MachineDSLError(f"--sensors {name}={value:g}: machine {machine.name} has no sensor {name} "
                                  f"(it declares: {declared})")
        sensor = machine.sensor(name)
        if not math.isfinite(value) or value < ABSOLUTE_ZERO[sensor.unit]:
            raise MachineDSLError(f"--sensors {name}={value:g}: not a temperature in {sensor.unit}")
        if sensor.range is not None and not sensor.range[0] <= value <= sensor.range[1]:
            raise MachineDSLError(f"--sensors {name}={value:g} {sensor.unit} is outside the sensor's range "
                                  f"{sensor.range[0]:g} .. {sensor.range[1]:g} {sensor.unit}: the model is not "
                                  "known there")
    lags = lag_inputs(machine)
    if lags:
        raise MachineDSLError(f"a term of {machine.name} lags sensor {lags[0].sensor} (lag(tau={lags[0].tau:g})): "
                              "its value depends on the temperatures' history, which a program written now cannot "
                              f"know; {RUN_TIME}")
    missing = [s for s in machine.used_sensors if s not in given]
    if missing:
        what = ", ".join(f"{s} ({machine.sensor(s).unit})" for s in missing)
        example = ",".join(f"{s}=20" for s in missing)
        raise MachineDSLError(f"the error terms of {machine.name} depend on {what}: give the temperatures the "
                              f"program will run at, --sensors {example} (the correction is held at them), or "
                              f"{RUN_TIME}")
    return {name: float(given[name]) for name in machine.used_sensors}


def temperature_note(machine: Machine, held: Mapping[str, float], upper: bool = False) -> str:
    """The comment line before the first move: the temperatures the program is compensated for. ``upper``: in
    ISO 840 characters (Fanuc: upper case, no comma)."""
    values = ", ".join(f"{name} = {value:g} {machine.sensor(name).unit}" for name, value in held.items())
    text = f"compensated for the temperatures {values}: run it at those - docs/thermal.md"
    if upper:
        from machinedsl.compensate.gcode.fanuc import iso

        return f"({iso(text.replace(',', ' -'))})"
    return f"({text})"
