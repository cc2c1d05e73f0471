"""The machine model: frozen dataclasses made by the language, read by everything else."""

from machinedsl.model.machine import (
    COMPONENTS,
    ErrorTerm,
    Joint,
    JointKind,
    Machine,
    ModelUse,
    Param,
    Parameter,
    Sensor,
    Side,
)
from machinedsl.model.units import Units

__all__ = ["COMPONENTS", "ErrorTerm", "Joint", "JointKind", "Machine", "ModelUse", "Param", "Parameter", "Sensor", "Side",
           "Units"]
