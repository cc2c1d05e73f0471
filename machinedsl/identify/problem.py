"""A fitting problem: a machine, its measurements as observations, and the model's predictions.

All residuals here have the instrument offsets projected out (DESIGN.md §4): r = P⊥ (y − ŷ).
Units: µm for positions and readings, µrad for angles.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.identify.linear import column_norms
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.kinematics.exact import ExactModel
from machinedsl.measure import Measurements, Observations, observations
from machinedsl.measure.instrument import Placement, deviations, initial_placements
from machinedsl.measure.observations import Resolved
from machinedsl.model import Machine, Parameter

#: observations per block when assembling the Jacobian (keeps temporaries in cache)
BLOCK = 2048


@dataclass
class Problem:
    """The machine, its measurements, and which parameters are free (``value is None``)."""

    machine: Machine
    meas: Measurements
    first_order: FirstOrderModel | None = None
    placements: list[Placement] | None = None  # per station of a points file (None: the closed-form start)
    exact_model: ExactModel | None = None

    def __post_init__(self) -> None:
        if self.first_order is None:
            self.first_order = FirstOrderModel(self.machine)
        self._linear_design: tuple[np.ndarray, np.ndarray] | None = None
        self._linear_gram: np.ndarray | None = None

    @cached_property
    def obs(self) -> Observations:
        return observations(self.meas, self.resolved)

    @cached_property
    def resolved(self) -> Resolved | None:
        """A points file's deviations: measured minus nominal at the current placements (module
        ``measure.instrument``); None for a file of deviations."""
        meas = self.meas
        if not meas.has_points:
            return None
        _check_instrument(self.machine, meas)
        stations = meas.stations
        index = np.array([stations.index(s) for s in meas.station.tolist()], dtype=int)
        nominal = self.exact.poses(self.inputs, errors=False)
        placements = self.placements
        if placements is None:
            if meas.registered:
                placements = [Placement(np.eye(3), np.zeros(3)) for _ in stations]
            else:
                placements = initial_placements(meas.points, index, len(stations), nominal[:, :3, 3])
        self.placements = placements
        to_um = float(self.machine.units.length_to_um)
        values, _ = deviations(meas.points, meas.quaternions, index, placements, nominal, to_um)
        # the placement's columns at the nominal points: the same linearisation point as the model's design
        return Resolved(values, nominal[:, :3, 3], index, stations, to_um)

    @cached_property
    def position_mask(self) -> np.ndarray:
        """(n_obs,) True for observations in µm (positions and readings), False for angles (µrad)."""
        return ~np.isin(self.obs.label.astype(str), ("ea", "eb", "ec"))

    @cached_property
    def noise_groups(self) -> np.ndarray:
        """(n_obs,) noise group of each observation (its own σ, estimated from the residual): positions and
        angles apart."""
        return (~self.position_mask).astype(int) if self.position_mask.any() else np.zeros(self.obs.n, dtype=int)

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
        return self.exact_model if self.exact_model is not None else ExactModel(self.machine)

    def moved(self, placements: list[Placement]) -> Problem:
        """The same problem with other instrument placements (the models are shared, not rebuilt)."""
        return Problem(self.machine, self.meas, self.first_order, placements, self.exact)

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
    def observed_columns(self) -> np.ndarray:
        """(n_obs, K): w · column_k at each observation's row, for every term k (one per term, not per parameter)."""
        return self.obs.design(self.first_order.columns(self.inputs))

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """(n_obs, n_free): ∂ prediction / ∂ free parameters, first order, offsets not projected.

        An observation sees w · column_term(pose) · basis_p(pose): the weights act on the K term columns
        once, the per-row basis of each parameter multiplies in after (no (rows, 6, P) array).
        """
        obs = self.obs
        if not self.free:
            return np.zeros((obs.n, 0))
        basis = self.first_order.basis(self.inputs, self.values(x))[:, self.free]
        term = self.first_order.term_index[self.free]
        cols = self.observed_columns
        out = np.empty((obs.n, len(self.free)))
        for lo in range(0, obs.n, BLOCK):
            hi = min(lo + BLOCK, obs.n)
            np.multiply(basis[obs.row[lo:hi]], cols[lo:hi][:, term], out=out[lo:hi])
        return out

    def design(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The Jacobian at ``x`` with the offsets projected out (read-only), and its raw column norms.

        A model linear in its parameters has one design matrix, whatever ``x``: it is computed once and kept
        (fit and diagnose share it).
        """
        if self._linear_design is not None:
            return self._linear_design
        a = self.jacobian(x)
        norms = column_norms(a)
        a = self.obs.project(a, copy=False)
        a.flags.writeable = False
        if not self.nonlinear.any():
            self._linear_design = (a, norms)
        return a, norms

    @cached_property
    def repeats(self) -> np.ndarray:
        """(n_obs,) group number: observations of the same line, component and inputs (all but time) share one."""
        meas, obs = self.meas, self.obs
        if obs.n == 0:
            return np.zeros(0, dtype=int)
        _, line_code = np.unique(meas.line[obs.row].astype(str), return_inverse=True)
        _, label_code = np.unique(obs.label.astype(str), return_inverse=True)
        keys = [line_code.ravel(), label_code.ravel()]
        keys += [np.round(meas.inputs[k][obs.row], 9) for k in sorted(meas.inputs) if k != "t"]
        order = np.lexsort(keys[::-1])
        sorted_keys = np.column_stack([k[order] for k in keys])
        new = np.concatenate([[True], np.any(sorted_keys[1:] != sorted_keys[:-1], axis=1)])
        group = np.empty(obs.n, dtype=int)
        group[order] = np.cumsum(new) - 1
        return group

    def gram(self, x: np.ndarray) -> np.ndarray:
        """aᵀa of ``design(x)`` (kept with it for a linear model)."""
        a = self.design(x)[0]
        if self._linear_design is not None:
            if self._linear_gram is None:
                self._linear_gram = a.T @ a
            return self._linear_gram
        return a.T @ a

    def moving(self, axis: str) -> np.ndarray:
        """(n_obs,) mask: observations on lines along which ``axis`` moves (all of them when there are no lines)."""
        meas, obs = self.meas, self.obs
        if not meas.has_lines:
            return np.ones(obs.n, dtype=bool)
        q = meas.inputs[axis][obs.row]
        lines = meas.line[obs.row]
        mask = np.zeros(obs.n, dtype=bool)
        for line in dict.fromkeys(lines):
            sel = lines == line
            if np.ptp(q[sel]) > 0:
                mask |= sel
        return mask

    def predict(self, x: np.ndarray, exact: bool = True) -> np.ndarray:
        """Predicted observations (offsets not included) at free values ``x``."""
        values = self.values(x)
        errors = self.exact.error(self.inputs, values) if exact else self.first_order.error(self.inputs, values)
        return self.obs.predict(errors)

    def residual(self, x: np.ndarray, exact: bool = True) -> np.ndarray:
        return self.obs.project(self.y - self.predict(x, exact))


def _check_instrument(machine: Machine, meas: Measurements) -> None:
    """The instrument's body must be the workpiece or fixed to it (its placement then absorbs the fixed joints)."""
    body = meas.instrument or machine.workpiece
    if body == machine.workpiece:
        return
    a = {j.body for j in machine.chain_to(body)}
    b = {j.body for j in machine.chain_to(machine.workpiece)}
    moving = [j.axis for j in machine.chain_to(body) + machine.chain_to(machine.workpiece)
              if j.body in a ^ b and j.is_axis]
    where = f"{meas.path}:{meas.instrument_line}"
    if moving:
        raise MachineDSLError(f"{where}: the instrument on {body} moves relative to the workpiece (axes "
                              f"{', '.join(dict.fromkeys(moving))}) — measure from the workpiece body or one fixed to it")
    if meas.registered:
        raise MachineDSLError(f"{where}: a registered instrument must give its readings in the workpiece frame — "
                              f"write '# instrument: on {machine.workpiece}' or leave the placement to be fitted")
