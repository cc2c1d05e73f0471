"""A model call as data: ``fourier(1, period=20)`` is ``ModelCall("fourier", (1.0,), (("period", 20.0),))``.

What diagnose proposes (a :class:`Proposal`, from a model's ``candidates``) and what a model's next-order
proposal returns. The text a user sees is printed from it (``machinedsl.language.edit.call_text``); nothing
reads such text back.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ModelCall:
    """A model ``name`` with positional ``args`` and keyword arguments ``kwargs`` (numbers, in file units).

    A model that takes expressions of the axes (``TermModel.axis_expressions``: ``basis``) has syntax nodes
    (``machinedsl.language.ast`` expressions) as its positional ``args``. ``of``: the variable written after the
    arguments (``poly(1) of=T_spindle``: a sensor), None for the term's own axis."""

    name: str
    args: tuple = ()
    kwargs: tuple[tuple[str, float], ...] = ()
    of: str | None = None

    def keyword(self, key: str) -> float | None:
        """The value of keyword ``key``, or None."""
        return dict(self.kwargs).get(key)


@dataclass(frozen=True)
class Proposal:
    """An addition a term model proposes to diagnose: ``term`` gets ``call``; ``kind`` groups it (motion error,
    squareness, location error, backlash, thermal, drift, cyclic, or a plugin's own word), ``cause`` says in a
    sentence what physical effect it would be."""

    term: str
    call: ModelCall
    kind: str
    cause: str
