"""machinedsl: machine-tool error models from a small language, fitted to measurements, compiled to controllers.

The data flow: text --(language)--> Machine --(kinematics)--> closed-form error and Jacobians
--(identify)--> fitted values --(targets)--> compensation code (the rooms and their order: docs/architecture.md).

The public API (a tour: docs/api.md) is :mod:`machinedsl.api`, re-exported here: ``machinedsl.load``,
``machinedsl.fit``, ``machinedsl.diagnose``, ... — each returns a frozen result whose ``to_dict()`` is the
command's ``--json``. Importing it is cheap: the API is imported when one of its names is first asked for, its
machinery when a function is called, so ``import machinedsl.model`` loads neither the API nor the parser.
"""

from __future__ import annotations

from machinedsl.errors import MachineDSLError, MachineFileError
from machinedsl.version import __version__

#: the names of :mod:`machinedsl.api` re-exported here
API = ("check", "compensate_gcode", "compensate_points", "demo", "derive", "diagnose", "evaluate", "example_text",
       "examples", "export_urdf",
       "extend", "fit", "fmt", "gen", "identify_axis", "import_urdf", "iso230_2", "iso230_3", "load", "models", "plan",
       "plan_iso230_3", "plans",
       "poses_gcode", "read_measurements", "report", "sensitivity", "simulate", "targets", "uncertainty")
#: the names of :mod:`machinedsl.language` and :mod:`machinedsl.model` re-exported here
LANGUAGE = ("load_machine", "parse_machine")

__all__ = ["Machine", "MachineDSLError", "MachineFileError", "__version__", *API, *LANGUAGE]


def __getattr__(name: str):
    """``machinedsl.fit`` and the other re-exported names, imported when first asked for."""
    if name in API:
        from machinedsl import api

        return getattr(api, name)
    if name in LANGUAGE:
        from machinedsl import language

        return getattr(language, name)
    if name == "Machine":
        from machinedsl.model import Machine

        return Machine
    raise AttributeError(f"module 'machinedsl' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
