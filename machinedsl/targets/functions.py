"""What a term's functions become in a target's language: the target prints its own, a term model defines the rest.

A term model declares the functions its value uses (``Basis.functions``) and may define some of them in more
elementary ones (``TermModel.definitions``: ``tanh(x) = 1 - 2/(exp(2x) + 1)``). A code target declares the
functions its language prints (``CodeTarget.functions``). Before lowering, every term's value is written with
the target's functions: a function the target lacks is replaced by the definition of the model that uses it; one
that no model defines is refused at the model's place in the file. Nothing here names a model or a language.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import sympy as sp

from machinedsl.errors import Diagnostic, Location, MachineFileError
from machinedsl.model import ErrorTerm, Machine
from machinedsl.terms import available_models
from machinedsl.terms.base import function_names

Definition = Callable[..., sp.Expr]


def _definitions(term: ErrorTerm) -> dict[str, Definition]:
    """The definitions the models of ``term`` give (the first model that defines a function wins)."""
    models = available_models()
    out: dict[str, Definition] = {}
    for use in term.models:
        model = models.get(use.model)
        for name, definition in (model.definitions if model is not None else {}).items():
            out.setdefault(name, definition)
    return out


def _refusal(machine: Machine, term: ErrorTerm, function: str, target: str, printable: frozenset[str],
             why: str) -> MachineFileError:
    use = next((u for u in term.models if function in u.basis.functions), None)
    where = (use.location if use is not None else None) or term.location or Location(machine.path, 1, 1)
    model = use.model if use is not None else term.name
    shown = ", ".join(sorted(printable - {"Piecewise"}))
    return MachineFileError([Diagnostic(where, f"cannot generate {target} code: {term.name} uses {model}, whose "
                                               f"value needs {function}, {why} (it prints {shown})")])


def written_with(value: sp.Expr, definitions: Mapping[str, Definition], printable: frozenset[str]) -> sp.Expr:
    """``value`` with every function outside ``printable`` replaced by its definition (repeatedly: a definition
    may use another defined function); the functions left over are the caller's to refuse."""
    for _ in range(len(definitions) + 1):
        missing = {n for n in function_names(value) - printable if n in definitions}
        if not missing:
            return value
        value = value.replace(lambda e, missing=missing: isinstance(e, sp.Function) and type(e).__name__ in missing,
                              lambda e: definitions[type(e).__name__](*e.args))
    return value


def term_values_for(machine: Machine, values: Mapping[str, sp.Expr], printable: frozenset[str] | None,
                    target: str) -> dict[str, sp.Expr]:
    """Each term's value (by term name) written with the functions ``printable`` in the target (None: any
    function); refuses, located at the model, a function the target lacks and no model of the term defines."""
    if printable is None:
        return dict(values)
    out: dict[str, sp.Expr] = {}
    for name, value in values.items():
        needed = function_names(value) - printable
        if needed:
            term = machine.term(name)
            value = written_with(value, _definitions(term), printable)
            left = sorted(function_names(value) - printable)
            if left:
                why = ("which the target lacks and no model of the term defines" if left[0] in needed
                       else "whose definition uses a function the target lacks")
                raise _refusal(machine, term, left[0] if left[0] in needed else sorted(needed)[0], target,
                               printable, why)
        out[name] = value
    return out


__all__ = ["Definition", "function_names", "term_values_for", "written_with"]
