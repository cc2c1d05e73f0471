"""Target ``linuxcnc-hal``: a HAL realtime component ``<name>_comp`` (halcompile .comp) around the generated C.

Pins (all float): one input per generated input, named as the input in lower case (``x``, ``c``, ``dir-y``,
``t``, ``t-spindle``, ``l``); the inputs that have a default start at it (a param such as the tool length ``l`` at
the file's value, ``dir-*`` at +1, ``t`` at 0); a sensor's pin has none, like an axis's: ``<name>_comp.hal`` nets it
to the signal ``<comp>-<pin>``, which the machine's sensor must drive (in the sensor's unit).
Outputs ``ex ey ez`` (µm), ``ea eb ec`` (µrad) and ``cmd-<axis>`` (compensated commands, file units).
Every error-model parameter is a HAL parameter (rw, lower case, e.g. ``exx-a1``), initialised to the file's values
and staged: ``setp load 1`` commits all of them at once on the next call (the ``--runtime-params`` form of the C is
always used). One function (``<name>-comp.0``) for the servo thread; no memory is allocated after load. Also
written: ``<name>_comp.hal`` (wiring to LinuxCNC's external offsets) and ``<name>_eoffset.ini`` (the INI settings),
with the sign convention in their comments.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from machinedsl.escape import c_comment, line_comment
from machinedsl.kinematics.lags import lag_inputs
from machinedsl.model import Machine
from machinedsl.targets.c import COMPONENT_NAMES, CTarget
from machinedsl.targets.code import SensorInput
from machinedsl.targets.identifiers import C99_KEYWORDS, C_LATER_KEYWORDS, C_LIBRARY_NAMES
from machinedsl.targets.lowering import Lowered
from machinedsl.targets.namer import Claim, Names, Rules, assign
from machinedsl.targets.options import COptions, Options, check_order, order_option
from machinedsl.targets.printers import float_literal

#: |velocity| (file length unit per s) above which the direction of travel of a direction-dependent axis flips
DIRECTION_HYSTERESIS = 0.001


def pin_name(name: str) -> str:
    """The C name halcompile turns into the HAL name (``dir_Y`` -> ``dir_y`` -> pin ``dir-y``)."""
    return name.lower()


def hal_name(name: str) -> str:
    """The HAL name of a pin's C name (``dir_y`` -> ``dir-y``; halcompile drops a trailing ``-``)."""
    return name.replace("_", "-").rstrip("-")


def hal_key(name: str) -> str:
    """When two names are one in a component: halcompile makes a pin ``a__b`` the C macro ``a_b``, pins are lower
    case by convention here, and a pin's macro hides any C name spelled like it."""
    return re.sub("_+", "_", name.lower())


#: names halcompile and the code it generates use (its reserved names, the function's ``period`` and ``fperiod``,
#: the instance pointer, the per-function parameters ``time`` and ``tmax``), beside C's keywords and library names
HALCOMPILE_NAMES = frozenset("""comp_id fperiod period rtapi_app_main rtapi_app_exit extra_setup extra_cleanup
    __comp_inst __comp_state inst data personality prefix extra_arg count names FUNCTION EXTRA_SETUP EXTRA_CLEANUP
    time tmax tmax_increased rtapi_math hal_float_t hal_bit_t hal_u32_t hal_s32_t fp nofp""".split())

HAL_RULES = Rules("a HAL component", fold=hal_key,
                  reserved=HALCOMPILE_NAMES | C99_KEYWORDS | C_LATER_KEYWORDS | C_LIBRARY_NAMES,
                  problem=lambda n: "starts with rtapi_ or hal_" if n.lower().startswith(("rtapi_", "hal_")) else None)


def pin_spelling(name: str) -> str:
    """The wanted C name of a pin for an input or parameter: lower case, ``__`` as ``_`` (halcompile's macro of a
    pin ``a__b`` is ``a_b``), no trailing ``_`` (halcompile drops it from the HAL name: ``k_`` and ``k`` would be
    one pin)."""
    return re.sub("_+", "_", pin_name(name)).rstrip("_")


def hal_names(machine: Machine, low: Lowered) -> Names:
    """Every name of the component from one namer: the documented pins first (``ex`` …, ``cmd_<axis>``, ``load``,
    ``commits``), then the input and parameter pins (lower case; a second ``l`` becomes ``l_2``), then the
    template's own C names (arrays, locals ``v_<name>``, helpers), which give way to any pin."""
    claims = [Claim(f"pin:{c}", c) for c in COMPONENT_NAMES]
    claims += [Claim(f"pin:cmd:{a}", f"cmd_{a.lower()}") for a in machine.axis_names]
    claims += [Claim("pin:load", "load"), Claim("pin:commits", "commits")]
    lagged = {lag.name for lag in low.lags}
    claims += [Claim(f"pin:in:{n}", pin_spelling(n)) for n in low.inputs if n not in lagged]
    claims += [Claim(f"pin:lag:{lag.name}", pin_spelling(lag.name.lstrip("_"))) for lag in low.lags]
    claims += [Claim(f"pin:param:{p}", pin_spelling(p)) for p in low.runtime_params]
    claims += [Claim(f"array:{a}", a) for a in ("in", "params", "out", "cmd")]
    claims += [Claim(f"own:{o}", o) for o in ("in_", "out_", "cmd_", "k_", "active_", "ready_", "lag_", "last_",
                                              "slope_")]
    claims += [Claim(f"own:{o}", f"{machine.name}_{o}") for o in ("real", "file_params", "error", "compensate")]
    functions = (low.error, low.nominal, low.compensate)
    statements = [n for f in functions for n in (*f.inputs, *(st.name for st in f.temporaries))]
    claims += [Claim(f"local:{n}", f"v_{n}") for n in dict.fromkeys(statements)]
    return assign(HAL_RULES, claims, "linuxcnc-hal")


@dataclass(frozen=True)
class SensorPin:
    """A sensor's input pin: the sensor (name, label, unit), the pin's HAL name and the signal the wiring nets it to
    (``<comp>-<pin>``: whatever drives that signal is the sensor's value, in its unit)."""

    sensor: SensorInput
    pin: str
    signal: str


@dataclass(frozen=True)
class LagState:
    """A lagged sensor the component keeps per servo period: its output pin (the lagged value), the sensor's pin, name
    and unit, and the time constant (s, a C literal)."""

    pin: str
    sensor_pin: str
    sensor: str
    unit: str
    tau: str


@dataclass(frozen=True)
class HalOptions(Options):
    """The component always takes its parameters as HAL parameters (runtime) and computes in double."""

    order: int = order_option()

    def check(self) -> None:
        super().check()
        check_order(self.order)


class HalTarget(CTarget):
    name = "linuxcnc-hal"
    keeps_state = True  # called every servo period: a lag of a sensor is its state (docs/codegen.md)
    summary = "LinuxCNC HAL component <name>_comp (.comp for halcompile) + HAL/INI wiring to external offsets"
    template_folder = "linuxcnc-hal"
    Options = HalOptions
    files = ("{name}_comp.comp", "{name}_comp.hal", "{name}_eoffset.ini")

    def hal_context(self, machine: Machine, options: HalOptions) -> dict:
        """What the component and its wiring are rendered from (shared with ``linuxcnc-config``)."""
        options = COptions(values=options.values, order=options.order, runtime_params=True, float32=False)
        ctx = self.c_context(machine, options, naming=lambda low: hal_names(machine, low))
        spelled = ctx["spelled"]
        lags = lag_inputs(machine)
        lagged = {lag.name for lag in lags}
        pinned = [n for n in ctx["inputs"] if n not in lagged]  # the lags come last in in[], from the state
        pin = {n: spelled[f"pin:in:{n}"] for n in pinned}
        comp = f"{machine.name}_comp"
        hal_comp = comp.replace("_", "-")
        defaults = ctx["input_defaults"]
        axes = ctx["axes"]
        directions = [(n[4:], hal_name(pin[n])) for n in pinned if n.startswith("dir_") and n[4:] in axes]
        linear = [a for a in axes if a in ctx["compensated_axes"]]
        sensors = [s.name for s in ctx["sensors"]]
        ctx.update(
            comp=comp,
            hal_comp=hal_comp,
            banner_c=self.banner(machine, "// ", escape=c_comment),
            banner_hal=self.banner(machine, "# ", escape=line_comment),
            # an axis or a sensor (docs/thermal.md) has no default: its pin is read, never assumed
            input_pins=[(pin[n], n, None if n in axes or n in sensors else float_literal(defaults.get(n, 0.0)))
                        for n in pinned],
            lag_states=[LagState(spelled[f"pin:lag:{lag.name}"], pin[lag.sensor], lag.sensor,
                                 machine.sensor(lag.sensor).unit, float_literal(lag.tau)) for lag in lags],
            defaulted_pins=[(hal_name(pin[n]), n, float_literal(defaults[n])) for n in pinned
                            if n not in axes and n not in sensors and not n.startswith("dir_")],
            sensor_doc={s.name: f"sensor {s.name}, {s.unit}" for s in ctx["sensors"]},
            sensor_pins=[SensorPin(s, hal_name(pin[s.name]), f"{hal_comp}-{hal_name(pin[s.name])}")
                         for s in ctx["sensors"]],
            param_pins=[(spelled[f"pin:param:{p}"], p, v) for p, v in zip(ctx["runtime_params"], ctx["defaults"])],
            command_pins=[(spelled[f"pin:cmd:{a}"], a) for a in axes],
            output_pins=[(spelled[f"pin:{c}"], c, unit) for c, unit in ctx["components"]],
            own={k[len("own:"):]: v for k, v in spelled.spelling.items() if k.startswith("own:")},
            arrays={k[len("array:"):]: v for k, v in spelled.spelling.items() if k.startswith("array:")},
            load=spelled["pin:load"],
            commits=spelled["pin:commits"],
            pin_names={n: hal_name(pin[n]) for n in pinned},
            command_hal={a: hal_name(spelled[f"pin:cmd:{a}"]) for a in axes},
            linear=linear,
            direction_axes=directions,
            direction_set=[a for a, _ in directions],
            dir_hysteresis=float_literal(DIRECTION_HYSTERESIS),
            chain_names={kind: ",".join(f"{hal_comp}-{kind}-{a.lower()}" for a in linear)
                         for kind in ("offset", "hold", "counts")},
            dir_names={kind: ",".join(f"{hal_comp}-{kind}-{a.lower()}" for a, _ in directions)
                       for kind in ("vel", "sense", "bit", "sign")},
        )
        return ctx

    def component_files(self, ctx: dict) -> dict[str, str]:
        """The component's source and its HAL wiring, from :meth:`hal_context`."""
        env = self.environment()
        return {f"{ctx['name']}_comp.comp": env.get_template("comp.comp.j2").render(ctx),
                f"{ctx['name']}_comp.hal": env.get_template("comp.hal.j2").render(ctx)}

    def render(self, machine: Machine, options: HalOptions) -> dict[str, str]:
        ctx = self.hal_context(machine, options)
        files = self.component_files(ctx)
        files[f"{machine.name}_eoffset.ini"] = self.environment().get_template("eoffset.ini.j2").render(ctx)
        return files
