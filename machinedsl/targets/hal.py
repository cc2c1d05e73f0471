"""Target ``linuxcnc-hal``: a HAL realtime component ``<name>_comp`` (halcompile .comp) around the generated C.

Pins (all float): one input per generated input, named as the input in lower case (``x``, ``c``, ``dir-y``,
``t``, ``l``); outputs ``ex ey ez`` (µm), ``ea eb ec`` (µrad) and ``cmd-<axis>`` (compensated commands, file
units). Every error-model parameter is a HAL parameter (rw, lower case, e.g. ``exx-a1``), initialised to the
file's values, read at every call: a calibration changes at run time with ``setp`` (the ``--runtime-params``
form of the C is always used). One function (``<name>-comp.N``) for the servo thread; no memory is allocated
after load. Also written: ``<name>_comp.hal`` (wiring to LinuxCNC's external offsets) and
``<name>_eoffset.ini`` (the INI settings), with the sign convention in their comments.
"""

from __future__ import annotations

from dataclasses import dataclass

from machinedsl.model import Machine
from machinedsl.targets.c import CTarget
from machinedsl.targets.escape import c_comment, line_comment
from machinedsl.targets.options import COptions, Options, check_order, order_option


def pin_name(name: str) -> str:
    """The C name halcompile turns into the HAL name (``dir_Y`` -> ``dir_y`` -> pin ``dir-y``)."""
    return name.lower()


@dataclass(frozen=True)
class HalOptions(Options):
    """The component always takes its parameters as HAL parameters (runtime) and computes in double."""

    order: int = order_option()

    def check(self) -> None:
        super().check()
        check_order(self.order)


class HalTarget(CTarget):
    name = "linuxcnc-hal"
    summary = "LinuxCNC HAL component <name>_comp (.comp for halcompile) + HAL/INI wiring to external offsets"
    template_folder = "linuxcnc-hal"
    Options = HalOptions
    files = ("{name}_comp.comp", "{name}_comp.hal", "{name}_eoffset.ini")

    def render(self, machine: Machine, options: HalOptions) -> dict[str, str]:
        options = COptions(values=options.values, order=options.order, runtime_params=True, float32=False)
        ctx = self.c_context(machine, options, prefix="v_")
        ctx.update(
            comp=f"{machine.name}_comp",
            hal_comp=f"{machine.name}_comp".replace("_", "-"),
            banner_c=self.banner(machine, "// ", escape=c_comment),
            banner_hal=self.banner(machine, "# ", escape=line_comment),
            input_pins=[(pin_name(n), n) for n in ctx["inputs"]],
            param_pins=[(pin_name(p), p, v) for p, v in zip(ctx["runtime_params"], ctx["defaults"])],
            command_pins=[(f"cmd_{a.lower()}", a) for a in ctx["axes"]],
            linear=[a for a in ctx["axes"] if a in ctx["compensated_axes"]],
        )
        env = self.environment()
        return {f"{machine.name}_comp.comp": env.get_template("comp.comp.j2").render(ctx),
                f"{machine.name}_comp.hal": env.get_template("comp.hal.j2").render(ctx),
                f"{machine.name}_eoffset.ini": env.get_template("eoffset.ini.j2").render(ctx)}
