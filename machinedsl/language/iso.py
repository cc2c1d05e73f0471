"""ISO 230-1 / 230-7 error-term names, as the language reads them (the model owns them: ``machinedsl.model.iso``)."""

from machinedsl.model.iso import COMPONENT_WORDS, IsoName, describe, split_iso_name

__all__ = ["COMPONENT_WORDS", "IsoName", "describe", "split_iso_name"]
