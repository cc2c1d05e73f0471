"""machinedsl: machine-tool error models from a small language, fitted to measurements, compiled to controllers.

The data flow: text --(language)--> Machine --(kinematics)--> closed-form error and Jacobians
--(identify)--> fitted values --(targets)--> compensation code.

The public API (a tour: docs/api.md) is :mod:`machinedsl.api`, re-exported here: ``machinedsl.load``,
``machinedsl.fit``, ``machinedsl.diagnose``, ... — each returns a frozen result whose ``to_dict()`` is the
command's ``--json``.
"""

from machinedsl.api import diagnose, evaluate, fit, load, read_measurements
from machinedsl.errors import MachineDSLError, MachineFileError
from machinedsl.language import load_machine, parse_machine
from machinedsl.model import Machine

__version__ = "0.1.0"

__all__ = ["Machine", "MachineDSLError", "MachineFileError", "__version__", "diagnose", "evaluate", "fit", "load",
           "load_machine", "parse_machine", "read_measurements"]
