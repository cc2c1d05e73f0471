"""Generated code reads the present inputs only: a term model whose value needs its variable's history
(``TermModel.history``: ``lag(tau=T) of=SENSOR``, a state through time) is refused at the model's place in the file,
except by a target that keeps a state (``CodeTarget.keeps_state``: c, python, the HAL component).

docs/thermal.md, "The lag": compensate from a sensor on the lagging body itself (``poly(1) of=T_housing``), or keep
the lag's state in the controller and give it as that sensor.
"""

from __future__ import annotations

from machinedsl.errors import Diagnostic, Location, MachineFileError
from machinedsl.model import Machine
from machinedsl.terms import available_models


def refuse_history(machine: Machine, target: str) -> None:
    """Raise, located at the first model of ``machine`` whose value needs a history, that ``target`` cannot
    generate it; nothing when there is none."""
    models = available_models()
    for term in machine.terms:
        for use in term.models:
            model = models.get(use.model)
            if model is None or not model.history:
                continue
            where = use.location or term.location or Location(machine.path, 1, 1)
            raise MachineFileError([Diagnostic(
                where, f"cannot generate {target} code: {term.name} uses {use.text}, whose value needs the history of "
                       f"{use.variable} (a state through time), and generated code reads the present inputs only",
                "generate c, python or linuxcnc-hal (they keep the lag as a state), compensate from a sensor on "
                "the lagging body itself (e.g. `poly(1) of=T_housing`), or keep the lag in the controller and give it "
                "as that sensor (docs/thermal.md, \"The lag\")")])
