"""The machine model: frozen dataclasses made by the language, read by everything else."""

from machinedsl.model.machine import (
    COMPONENTS,
    ErrorTerm,
    Joint,
    Machine,
    ModelUse,
    Param,
    Parameter,
)
from machinedsl.model.units import Units

__all__ = ["COMPONENTS", "ErrorTerm", "Joint", "Machine", "ModelUse", "Param", "Parameter", "Units"]
