"""Target ``linuxcnc-config``: a complete LinuxCNC 2.9 configuration that runs the machine as a simulator with the
volumetric compensation live (the ``linuxcnc-hal`` component on the servo thread, through external offsets).

Written: ``<name>.ini`` (trivkins, one joint per axis in XYZABCUVW order, the machine's axis names and ranges as
soft limits, external offsets on every compensated axis), ``<name>_sim.hal`` (motion controller, joints looped
back, estop and tool-change loopbacks), ``<name>_comp.hal`` and ``<name>_comp.comp`` (the ``linuxcnc-hal``
target's files), ``<name>.tbl`` (tool table) and ``README.md`` (how to run it, and how to drop the component
into an existing configuration instead). A machine with sensors also gets ``<name>_sensors.hal``: a simulated
temperature per sensor (``siggen``: a slow sine about the middle of the sensor's range, or its reference temperature
without one) driving the signal the component's sensor pin is netted to; a real machine nets its sensors there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from machinedsl.errors import MachineDSLError
from machinedsl.escape import html_comment, line_comment
from machinedsl.model import Machine
from machinedsl.targets.code import CodeTarget
from machinedsl.targets.hal import HalOptions, HalTarget
from machinedsl.targets.options import option
from machinedsl.targets.printers import float_literal

#: LinuxCNC's axis letters, in the order trivkins numbers joints here
AXIS_LETTERS = "XYZABCUVW"
LINEAR_UNITS = {"mm": "mm", "in": "inch"}
ANGULAR_UNITS = {"deg": "degree", "rad": "radian"}


@dataclass(frozen=True)
class ConfigOptions(HalOptions):
    """The component's options, and the simulator's motion settings (per axis, in the file's units)."""

    servo_period: int = option(1_000_000, "servo thread period, ns")
    linear_velocity: float = option(50.0, "maximum velocity of each linear axis, length unit/s")
    linear_acceleration: float = option(500.0, "maximum acceleration of each linear axis, length unit/s^2")
    angular_velocity: float = option(90.0, "maximum velocity of each rotary axis, angle unit/s")
    angular_acceleration: float = option(900.0, "maximum acceleration of each rotary axis, angle unit/s^2")
    offset_av_ratio: float = option(0.1, "share of velocity and acceleration reserved for the external offsets")
    limit_margin: float = option(1.0, "soft limits of linear axes beyond the machine's range (room for the "
                                      "offsets at the ends), length unit")
    sim_sensors: Mapping[str, float] | None = option(None, "simulated sensors held at these values (each in its "
                                                           "unit) instead of a slow sine, e.g. --sim-sensors "
                                                           "T_spindle=31.5,T_bed=22", metavar="NAME=X,..")

    def check(self) -> None:
        super().check()
        positive = {"--servo-period": self.servo_period, "--linear-velocity": self.linear_velocity,
                    "--linear-acceleration": self.linear_acceleration, "--angular-velocity": self.angular_velocity,
                    "--angular-acceleration": self.angular_acceleration}
        for flag, value in positive.items():
            if not value > 0 or value != value or value == float("inf"):
                raise MachineDSLError(f"{flag} {value}: must be a positive finite number")
        if not 0 < self.offset_av_ratio < 1:
            raise MachineDSLError(f"--offset-av-ratio {self.offset_av_ratio}: must be between 0 and 1 (exclusive)")
        if not 0 <= self.limit_margin < float("inf"):
            raise MachineDSLError(f"--limit-margin {self.limit_margin}: must be a finite number >= 0")
        for name, value in (self.sim_sensors or {}).items():
            if not math.isfinite(value):
                raise MachineDSLError(f"--sim-sensors {name}={value}: a temperature is a finite number")


#: the period of a simulated temperature, s (a slow warm-up and cool-down)
SIM_PERIOD = 600.0


@dataclass(frozen=True)
class SimSensor:
    """A simulated sensor: ``siggen`` instance ``name`` whose sine (``offset`` ± ``amplitude``, the sensor's unit,
    ``frequency`` Hz) drives ``signal``, the signal of the component's pin ``pin``."""

    sensor: str
    unit: str
    name: str
    signal: str
    pin: str
    offset: str
    amplitude: str
    frequency: str


def sim_sensors(machine: Machine, ctx: dict, held: Mapping[str, float] | None = None) -> list[SimSensor]:
    """One ``siggen`` per sensor pin of the component: the middle of the sensor's range ± a quarter of it, else its
    reference temperature (20 °C) ± 2 K, one period every ``SIM_PERIOD`` s; a sensor in ``held`` stays at that value
    (``--sim-sensors``; a name that is no sensor the component reads is refused)."""
    held = dict(held or {})
    pins = {p.sensor.name for p in ctx["sensor_pins"]}
    unknown = sorted(set(held) - pins)
    if unknown:
        raise MachineDSLError(f"--sim-sensors: {', '.join(unknown)} is not a sensor the compensation of "
                              f"{machine.name} reads (it reads: {', '.join(sorted(pins)) or 'none'})")
    out = []
    for p in ctx["sensor_pins"]:
        sensor = machine.sensor(p.sensor.name)
        if sensor.name in held:
            offset, amplitude = float(held[sensor.name]), 0.0
        elif sensor.range is not None:
            low, high = (float(v) for v in sensor.range)
            offset, amplitude = (low + high) / 2, (high - low) / 4
        else:
            offset, amplitude = float(sensor.reference), 2.0
        out.append(SimSensor(sensor.name, sensor.unit, f"{ctx['hal_comp']}-sim-{p.pin}", p.signal, p.pin,
                             float_literal(offset), float_literal(amplitude), float_literal(1.0 / SIM_PERIOD)))
    return out


@dataclass(frozen=True)
class Axis:
    """One LinuxCNC axis and its joint, as the INI states it."""

    letter: str
    joint: int
    kind: str  # LINEAR / ANGULAR
    low: str  # soft limits of the axis and its joint: the range widened by ConfigOptions.limit_margin
    high: str
    home: str
    velocity: str
    acceleration: str
    compensated: bool


def config_axes(machine: Machine, compensated: list[str], sim: ConfigOptions) -> list[Axis]:
    """The machine's axes as LinuxCNC axes, joints numbered in XYZABCUVW order; refuses what LinuxCNC cannot name."""
    bad = [a for a in machine.axis_names if a not in AXIS_LETTERS]
    if bad:
        raise MachineDSLError(f"{machine.name}: cannot generate linuxcnc-config: axes {', '.join(bad)} are not "
                              f"LinuxCNC axis letters ({', '.join(AXIS_LETTERS)}) — rename them in the machine file")
    unbounded = [a for a in machine.axis_names if machine.axis(a).range is None]
    if unbounded:
        raise MachineDSLError(f"{machine.name}: cannot generate linuxcnc-config: axes {', '.join(unbounded)} have "
                              f"no range; LinuxCNC needs their limits — write `range LO .. HI` on them")
    out = []
    for k, letter in enumerate(sorted(machine.axis_names, key=AXIS_LETTERS.index)):
        joint = machine.axis(letter)
        linear = joint.is_linear
        low, high = (float(v) for v in joint.range)
        margin = sim.limit_margin if joint.is_linear else 0.0
        out.append(Axis(
            letter=letter, joint=k, kind="LINEAR" if linear else "ANGULAR",
            low=float_literal(low - margin), high=float_literal(high + margin),
            home=float_literal(min(max(0.0, low), high)),
            velocity=float_literal(sim.linear_velocity if linear else sim.angular_velocity),
            acceleration=float_literal(sim.linear_acceleration if linear else sim.angular_acceleration),
            compensated=letter in compensated))
    return out


def units(machine: Machine) -> tuple[str, str]:
    """LinuxCNC's names of the file's length and angle units (refused when LinuxCNC has none)."""
    u = machine.units
    if u.length not in LINEAR_UNITS or u.angle not in ANGULAR_UNITS:
        raise MachineDSLError(f"{machine.name}: cannot generate linuxcnc-config: LinuxCNC works in "
                              f"{' or '.join(LINEAR_UNITS)} and {' or '.join(ANGULAR_UNITS)}, the file in "
                              f"{u.length} / {u.angle} — write `units length mm, angle deg`")
    return LINEAR_UNITS[u.length], ANGULAR_UNITS[u.angle]


class LinuxCNCConfig(CodeTarget):
    name = "linuxcnc-config"
    summary = ("complete LinuxCNC simulator configuration (INI, HAL, tool table) with the compensation component "
               "live through external offsets; README on dropping it into an existing configuration")
    template_folder = "linuxcnc-config"
    identifier_language = "c"
    keeps_state = True  # the linuxcnc-hal component: a lag of a sensor is its state
    Options = ConfigOptions
    files = ("{name}.ini", "{name}_sim.hal", "{name}_comp.hal", "{name}_comp.comp", "{name}.tbl", "README.md",
             "{name}_sensors.hal")  # the last only for a machine with sensors

    def render(self, machine: Machine, options: ConfigOptions) -> dict[str, str]:
        hal = HalTarget()
        ctx = hal.hal_context(machine, options)
        linear_units, angular_units = units(machine)
        axes = config_axes(machine, ctx["linear"], options)
        ctx.update(
            banner_md=self.banner(machine, "<!-- ", " -->", escape=html_comment),
            banner_tbl=self.banner(machine, ";", escape=line_comment),
            config_axes=axes,
            coordinates="".join(a.letter for a in axes),
            linear_units=linear_units,
            angular_units=angular_units,
            servo_period=options.servo_period,
            offset_av_ratio=float_literal(options.offset_av_ratio),
            max_linear_velocity=float_literal(options.linear_velocity),
            limit_margin=float_literal(options.limit_margin),
            sim_sensors=sim_sensors(machine, ctx, options.sim_sensors),
        )
        files = hal.component_files(ctx)  # the eoffset INI settings are in the INI itself
        env = self.environment()
        files[f"{machine.name}.ini"] = env.get_template("machine.ini.j2").render(ctx)
        files[f"{machine.name}_sim.hal"] = env.get_template("sim.hal.j2").render(ctx)
        files[f"{machine.name}.tbl"] = env.get_template("tool.tbl.j2").render(ctx)
        files["README.md"] = env.get_template("README.md.j2").render(ctx)
        if ctx["sim_sensors"]:
            files[f"{machine.name}_sensors.hal"] = env.get_template("sensors.hal.j2").render(ctx)
        return files
