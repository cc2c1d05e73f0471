"""machinedsl: machine-tool error models from a small language, fitted to measurements, compiled to controllers.

The data flow: text --(language)--> Machine --(kinematics)--> closed-form error and Jacobians
--(identify)--> fitted values --(targets)--> compensation code.
"""

from machinedsl.errors import MachineDSLError, MachineFileError
from machinedsl.language import load_machine, parse_machine

__version__ = "0.1.0"

__all__ = ["MachineDSLError", "MachineFileError", "load_machine", "parse_machine", "__version__"]
