"""A fitting problem: a machine, its measurements as observations, and the model's predictions.

All residuals here have the instrument offsets projected out (DESIGN.md §4): r = P⊥ (y − ŷ).
Units: µm for positions and readings, µrad for angles.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.kinematics.exact import ExactModel
from machinedsl.measure import Measurements, Observations, observations
from machinedsl.model import Machine, Parameter

#: rows per block when evaluating design matrices
BLOCK = 2048


@dataclass
class Problem:
    """The machine, its measurements, and which parameters are free (``value is None``)."""

    machine: Machine
    meas: Measurements
    first_order: FirstOrderModel | None = None

    def __post_init__(self) -> None:
        if self.first_order is None:
            self.first_order = FirstOrderModel(self.machine)

    @cached_property
    def obs(self) -> Observations:
        return observations(self.meas)

    @cached_property
    def inputs(self) -> dict[str, np.ndarray]:
        allowed = set(self.machine.inputs) | {"t"}
        return {k: v for k, v in self.meas.inputs.items() if k in allowed}

    @cached_property
    def free(self) -> list[int]:
        """Indices (in ``machine.parameters``) of the parameters to fit."""
        return [i for i, p in enumerate(self.machine.parameters) if p.value is None]

    @property
    def free_parameters(self) -> list[Parameter]:
        return [self.machine.parameters[i] for i in self.free]

    @cached_property
    def exact(self) -> ExactModel:
        return ExactModel(self.machine)

    @cached_property
    def y(self) -> np.ndarray:
        return self.obs.value

    @cached_property
    def y_projected(self) -> np.ndarray:
        return self.obs.project(self.y)

    def values(self, x: np.ndarray) -> dict[str, float]:
        """Parameter values by symbol: the free ones from ``x``, the known ones from the file."""
        return {self.machine.parameters[i].symbol: float(v) for i, v in zip(self.free, x)}

    def initial(self) -> np.ndarray:
        """Start values: 0 for linear models, the model's ``initial`` for nonlinear ones (sines)."""
        out = np.zeros(len(self.free))
        for k, i in enumerate(self.free):
            p = self.machine.parameters[i]
            basis = self.machine.term(p.term).models[p.model_index].basis
            if not basis.linear and basis.initial is not None:
                out[k] = basis.initial[basis.param_names.index(p.name)]
        return out

    @cached_property
    def nonlinear(self) -> np.ndarray:
        """Mask over the free parameters of those in nonlinear models."""
        out = np.zeros(len(self.free), dtype=bool)
        for k, i in enumerate(self.free):
            p = self.machine.parameters[i]
            out[k] = not self.machine.term(p.term).models[p.model_index].basis.linear
        return out

    @cached_property
    def _row_order(self) -> tuple[np.ndarray, np.ndarray]:
        order = np.argsort(self.obs.row, kind="stable")
        return order, self.obs.row[order]

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """(n_obs, n_free): ∂ prediction / ∂ free parameters, first order, offsets not projected.

        Evaluated in blocks of rows, so the (rows, 6, P) design matrix never exists for all rows at once.
        """
        obs = self.obs
        if not self.free:
            return np.zeros((obs.n, 0))
        values = self.values(x)
        out = np.empty((obs.n, len(self.free)))
        order, rows_sorted = self._row_order
        n_rows = self.meas.n_rows
        for start in range(0, n_rows, BLOCK):
            lo, hi = np.searchsorted(rows_sorted, [start, start + BLOCK])
            if hi <= lo:
                continue
            block = {k: v[start:start + BLOCK] for k, v in self.inputs.items()}
            d = self.first_order.design_matrix(block, values)[..., self.free]
            out[order[lo:hi]] = obs.pick(d, order[lo:hi], start)
        return out

    def predict(self, x: np.ndarray, exact: bool = True) -> np.ndarray:
        """Predicted observations (offsets not included) at free values ``x``."""
        values = self.values(x)
        errors = self.exact.error(self.inputs, values) if exact else self.first_order.error(self.inputs, values)
        return self.obs.predict(errors)

    def residual(self, x: np.ndarray, exact: bool = True) -> np.ndarray:
        return self.obs.project(self.y - self.predict(x, exact))
