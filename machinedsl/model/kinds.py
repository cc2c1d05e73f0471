"""The kind of a joint and the side of a body, as enums (``str`` values, as the language and ``--json`` spell them)."""

from __future__ import annotations

from enum import StrEnum


class JointKind(StrEnum):
    """What a joint is: the base, an axis (linear, rotary), a rigid link, or the workpiece / tool body."""

    BASE = "base"
    LINEAR = "linear"
    ROTARY = "rotary"
    FIXED = "fixed"
    WORKPIECE = "workpiece"
    TOOL = "tool"


class Side(StrEnum):
    """Which chain a body is on: the tool's, the workpiece's, both (``common``: the base and what carries both)
    or neither (``none``)."""

    TOOL = "tool"
    WORKPIECE = "workpiece"
    COMMON = "common"
    NONE = "none"

    @property
    def acts(self) -> bool:
        """True on exactly one of the two chains: only there does a body's motion or error move the tool
        relative to the workpiece."""
        return self in (Side.TOOL, Side.WORKPIECE)
