"""Error-term models, found through the ``machinedsl.terms`` entry-point group."""

from __future__ import annotations

from functools import cache
from importlib.metadata import entry_points

from machinedsl.terms.base import DIRECTION, TIME, AxisInfo, Basis, ModelArgumentError, Q, TermModel, param_symbol

GROUP = "machinedsl.terms"


@cache
def available_models() -> dict[str, TermModel]:
    """Installed term models by name: the built-ins and any outside plugin, all via entry points.

    A checkout that was never installed has no entry points; then the built-ins are used directly.
    """
    found: dict[str, TermModel] = {}
    for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
        cls = ep.load()
        model = cls() if isinstance(cls, type) else cls
        found[model.name or ep.name] = model
    if "const" not in found:
        from machinedsl.terms import builtin

        for cls in (builtin.Const, builtin.Poly, builtin.Legendre, builtin.Fourier, builtin.Sines,
                    builtin.Spline, builtin.Backlash, builtin.Drift, builtin.Thermal):
            found.setdefault(cls.name, cls())
    return found


__all__ = ["DIRECTION", "GROUP", "Q", "TIME", "AxisInfo", "Basis", "ModelArgumentError", "TermModel",
           "available_models", "param_symbol"]
