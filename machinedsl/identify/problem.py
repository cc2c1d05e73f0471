"""A fitting problem: a machine, its measurements as observations, and the model's predictions.

All residuals here have the instrument offsets projected out (docs/identify.md): r = P⊥ (y − ŷ).
Units: µm for positions and readings, µrad for angles.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.identify import blocked as blocked_design
from machinedsl.identify.design import DenseDesign, Design
from machinedsl.identify.linear import column_norms
from machinedsl.kinematics import points
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.kinematics.exact import ExactModel
from machinedsl.kinematics.lags import lagged
from machinedsl.measure import Measurements, Observations, hand_eye, observations
from machinedsl.measure.instrument import Placement, initial_placements
from machinedsl.measure.observations import Resolved, combine
from machinedsl.measure.readings import available_readings
from machinedsl.model import Machine, Parameter

#: observations per block when assembling the Jacobian (keeps temporaries in cache)
BLOCK = 2048


@dataclass
class Problem:
    """The machine, its measurements, and which parameters are free (``value is None``).

    The first-order and exact models share one evaluation context (``first_order.context``)."""

    machine: Machine
    meas: Measurements | list[Measurements] | tuple[Measurements, ...]
    first_order: FirstOrderModel | None = None
    placements: list[Placement] | None = None  # per station of the points files (None: the closed-form start)
    exact_model: ExactModel | None = None

    def __post_init__(self) -> None:
        self._linear_design: tuple[DenseDesign, np.ndarray] | None = None  # with its Gram matrix, once computed
        self._linear_basis: np.ndarray | None = None
        self._blocked: blocked_design.BlockedDesign | None = None
        self._start_prediction: np.ndarray | None = None
        self._nominal_poses: np.ndarray | None = None
        self._start_terms: np.ndarray | None = None
        #: the files, one instrument each; ``meas`` becomes their rows end to end (``concatenate``)
        self.parts: tuple[Measurements, ...] = tuple(self.meas) if isinstance(self.meas, (list, tuple)) else (self.meas,)
        self.meas = concatenate(self.parts, self.machine)
        if self.first_order is None:  # several tool points: each row's own (``kinematics.points``)
            self.first_order = points.first_order_for(self.machine, self.meas.inputs)
        elif points.uses_points(self.meas.inputs) and not isinstance(self.first_order, points.PointModels):
            raise MachineDSLError(f"{self.meas.path}: rows of several tool points (a point column) need the model "
                                  "of each point — this step models the first tool only (docs/identify.md)")

    @cached_property
    def obs(self) -> Observations:
        return self._combined[0]

    @cached_property
    def obs_file(self) -> np.ndarray:
        """(n_obs,) the file (index in ``parts``) of each observation."""
        return self._combined[1]

    @cached_property
    def _combined(self) -> tuple[Observations, np.ndarray]:
        resolved = self.resolved_parts
        return combine([observations(part, res) for part, res in zip(self.parts, resolved)],
                       [part.n_rows for part in self.parts])

    @cached_property
    def resolved_parts(self) -> list[Resolved | None]:
        """Each placed file's deviations (a points file's: ``ReadingKind.placed``): measured minus nominal at the
        current placements; None for a file of deviations. Stations are numbered across the files."""
        out: list[Resolved | None] = []
        placements: list[Placement] = []
        given = self.placements
        start = 0
        for part in self.parts:
            kind = part.placed_kind
            if kind is None:
                out.append(None)
                start += part.n_rows
                continue
            on_tool = _check_instrument(self.machine, part)
            stations = part.stations
            index = np.array([stations.index(s) for s in part.station.tolist()], dtype=int)
            nominal = self.nominal_poses()[start:start + part.n_rows]
            if on_tool:  # the target's placement, then the camera's (``measure.hand_eye``)
                out.append(_hand_eye_resolved(self.machine, part, nominal, index, given, len(placements), placements))
                start += part.n_rows
                continue
            if given is not None:
                mine = given[len(placements):len(placements) + len(stations)]
            elif part.registered:
                mine = [Placement(np.eye(3), np.zeros(3)) for _ in stations]
            else:
                mine = kind.initial_placements(part.readings[kind.name], index, len(stations), nominal[:, :3, 3])
            to_um = float(self.machine.units.length_to_um)
            values = kind.placed_values(part.readings[kind.name], index, mine, nominal, to_um)
            # the placement's columns at the nominal points: the same linearisation point as the model's design
            out.append(Resolved(values, nominal[:, :3, 3], index, stations, to_um, len(placements)))
            placements += mine
            start += part.n_rows
        self.placements = placements
        return out

    @cached_property
    def station_names(self) -> list[tuple[str, str]]:
        """(file, station) of every placement, in ``placements`` order (an instrument on the tool: its target's, then
        ``camera on BODY``)."""
        return [(part.path, s) for part, res in zip(self.parts, self.resolved_parts) if res is not None
                for s in res.stations + ((f"camera on {res.hand_eye}",) if res.hand_eye else ())]

    @cached_property
    def position_mask(self) -> np.ndarray:
        """(n_obs,) True for observations in µm (positions and readings), False for angles (µrad)."""
        return ~np.isin(self.obs.label.astype(str), ("ea", "eb", "ec"))

    @cached_property
    def noise_groups(self) -> np.ndarray:
        """(n_obs,) noise group of each observation (its own σ, estimated from the residual): per file, positions
        and angles apart."""
        kind = (~self.position_mask).astype(int)
        _, group = np.unique(self.obs_file * 2 + kind, return_inverse=True)
        return group.ravel().astype(int)

    @cached_property
    def given_sigma(self) -> np.ndarray:
        """(n_obs,) σ of each observation from a file's ``sigma`` column (µm, positions and readings), NaN where
        the file gives none (then it is estimated)."""
        sigma = self.meas.sigma[self.obs.row]
        return np.where(self.position_mask, sigma, np.nan)

    @cached_property
    def inputs(self) -> dict[str, np.ndarray]:
        """The machine's inputs at every row; a lagged sensor's column over each file's own rows in time order
        (``kinematics.lags``: a file is one record, its first row the lag's start)."""
        allowed = set(self.machine.inputs) | set(self.machine.sensor_names) | {"t", points.POINT}
        out = {k: v for k, v in self.meas.inputs.items() if k in allowed}
        files = np.repeat(np.arange(len(self.parts)), [p.n_rows for p in self.parts])
        return out | lagged(self.machine, self.meas.inputs, files, self.meas.path)

    @cached_property
    def free(self) -> list[int]:
        """Indices (in ``machine.parameters``) of the parameters to fit."""
        return [i for i, p in enumerate(self.machine.parameters) if p.value is None]

    @property
    def free_parameters(self) -> list[Parameter]:
        return [self.machine.parameters[i] for i in self.free]

    @cached_property
    def exact(self) -> ExactModel:
        return self.exact_model if self.exact_model is not None else self.first_order.context.exact

    def moved(self, placements: list[Placement]) -> Problem:
        """The same problem with other instrument placements (the models are shared, not rebuilt).

        Only the measured values move with the placements: the observations' rows and weights and the placement
        columns (at the nominal points) stay, so a linear design, its Gram matrix and basis are shared too."""
        out = Problem(self.machine, list(self.parts), self.first_order, placements, self.exact)
        out._nominal_poses, out._start_terms = self._nominal_poses, self._start_terms  # before ``out.obs`` needs them
        if self._linear_design is not None and _same_design(self.obs, out.obs):
            out._linear_design, out._linear_basis = self._linear_design, self._linear_basis
            out._start_prediction = self._start_prediction
        if self._blocked is not None and _same_design(self.obs, out.obs):
            out._blocked, out._start_prediction = self._blocked, self._start_prediction
            out.row_blocks = self._blocked.blocks
        return out

    @cached_property
    def blocked(self) -> bool:
        """Whether the fit evaluates the design in blocks of rows (module ``blocked``): a linear model whose design
        would exceed ``blocked.DESIGN_BUDGET``. Predictions then go in blocks of rows too."""
        return (bool(self.free) and not self.nonlinear.any()
                and blocked_design.over_budget(self.obs.n, len(self.free)))

    @cached_property
    def row_blocks(self) -> blocked_design.RowBlocks:
        return blocked_design.RowBlocks.of(self.obs, self.meas.n_rows)

    def operator(self, x: np.ndarray) -> tuple[Design, np.ndarray]:
        """The fit's projected design (:class:`~machinedsl.identify.design.Design`) and its raw column norms: the
        array of ``design(x)``, or for a ``blocked`` problem the :class:`~machinedsl.identify.blocked.BlockedDesign`
        (kept; the same whatever ``x``). The one place that chooses between them."""
        if not self.blocked:
            return self._dense_design(x)
        if self._blocked is None:
            self._blocked = blocked_design.blocked_design(self.obs, self.row_blocks, self.first_order, self.inputs,
                                                          self.free, self.noise_groups)
        return self._blocked, self._blocked.raw_norms

    def design_rows(self, x: np.ndarray, index: np.ndarray) -> np.ndarray:
        """(len(index), n_free) rows of ``jacobian(x)`` for observations ``index`` (a blocked problem: from those
        rows of the measurements only)."""
        if not self.blocked:
            return self.jacobian(x)[index]
        return self.operator(x)[0].rows(index)

    def nominal_poses(self) -> np.ndarray:
        """(n_rows, 4, 4) the nominal tool poses in the workpiece frame at the measured inputs (kept, and shared by
        ``moved``: they depend on neither the placements nor the parameter values)."""
        if self._nominal_poses is None:
            self._nominal_poses = self.exact.poses(self.inputs, errors=False)
        return self._nominal_poses

    def start_prediction(self) -> np.ndarray:
        """The first-order predicted observations at ``initial()`` (kept: they do not depend on the placements)."""
        if self._start_prediction is None and self.blocked:
            self._start_prediction = self.predict(self.initial(), exact=False)
        elif self._start_prediction is None:
            errors = self.first_order.error(self.inputs, self.values(self.initial()), self.start_terms())
            self._start_prediction = self.obs.predict(errors)
        return self._start_prediction

    def start_terms(self) -> np.ndarray:
        """(n_rows, K) each term's value at the measured poses at ``initial()`` (kept, shared by ``moved``)."""
        if self._start_terms is None:
            self._start_terms = self.first_order.term_values(self.inputs, self.values(self.initial()))
        return self._start_terms

    def term_values(self, x: np.ndarray) -> np.ndarray | None:
        """(n_rows, K) each term's value at the measured poses for free values ``x`` (file's error/tilt units), from
        what is kept: for a linear model, the values at ``initial()`` (zero: the known parameters' part) plus
        Σ_p basis_p · x_p over each term's free parameters (``pose_basis``). None for a nonlinear or ``blocked``
        problem (no kept basis): evaluate them."""
        if self.blocked or self.nonlinear.any() or not self.free:
            return None
        return self.start_terms() + self.first_order.free_term_values(self.pose_basis(x), self.free, x)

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

    def pose_basis(self, x: np.ndarray) -> np.ndarray:
        """(n_rows, n_free): ∂(term value)/∂(free parameter) at each measured pose (file's units); a linear model's
        is the same whatever ``x`` and is kept (the design and the prediction uncertainty share it)."""
        if self._linear_basis is not None:
            return self._linear_basis
        basis = self.first_order.basis(self.inputs, self.values(x))[:, self.free]
        if not self.nonlinear.any():
            self._linear_basis = basis
        return basis

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """(n_obs, n_free): ∂ prediction / ∂ free parameters, first order, offsets not projected.

        An observation sees w · column_term(pose) · basis_p(pose): the weights act on the K term columns
        once, the per-row basis of each parameter multiplies in after (no (rows, 6, P) array).
        """
        obs = self.obs
        if not self.free:
            return np.zeros((obs.n, 0))
        basis = self.pose_basis(x)
        term = self.first_order.term_index[self.free]
        cols = self.observed_columns
        out = np.empty((obs.n, len(self.free)))
        for lo in range(0, obs.n, BLOCK):
            hi = min(lo + BLOCK, obs.n)
            rows = obs.row[lo:hi]
            # consecutive rows (a component's observations of a points file) are a slice of the basis, not a copy
            consecutive = rows[-1] - rows[0] == hi - lo - 1 and np.all(np.diff(rows) == 1)
            np.take(cols[lo:hi], term, axis=1, out=out[lo:hi])
            out[lo:hi] *= basis[rows[0]:rows[-1] + 1] if consecutive else basis[rows]
        return out

    def design(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The Jacobian at ``x`` with the offsets projected out (read-only), and its raw column norms.

        A model linear in its parameters has one design matrix, whatever ``x``: it is computed once and kept
        (fit and diagnose share it).
        """
        design, norms = self._dense_design(x)
        return design.a, norms

    def _dense_design(self, x: np.ndarray) -> tuple[DenseDesign, np.ndarray]:
        if self._linear_design is not None:
            return self._linear_design
        a = self.jacobian(x)
        norms = column_norms(a)
        a = self.obs.project(a, copy=False)
        a.flags.writeable = False
        out = (DenseDesign(a), norms)
        if not self.nonlinear.any():
            self._linear_design = out
        return out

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
        """aᵀa of the design at ``x`` (kept with it for a linear model; a ``blocked`` problem's from its blocks)."""
        return self.operator(x)[0].gram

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

    def predict(self, x: np.ndarray, exact: bool = True, terms: np.ndarray | None = None) -> np.ndarray:
        """Predicted observations (offsets not included) at free values ``x``; ``terms``: the terms' values at the
        measured poses (``term_values(x)``), if the caller has them."""
        values = self.values(x)
        if self.blocked:
            return self.row_blocks.observed(lambda lo, hi: self._errors(values, exact, lo, hi))
        errors = (self.exact.error(self.inputs, values, nominal=self.nominal_poses(), term_values=terms) if exact
                  else self.first_order.error(self.inputs, values, terms))
        return self.obs.predict(errors)

    def _errors(self, values: dict[str, float], exact: bool, lo: int, hi: int) -> np.ndarray:
        """(hi − lo, 6) errors of rows lo..hi (µm, µrad); the nominal poses from those kept, else computed."""
        part = blocked_design.rows_of(self.inputs, lo, hi)
        if not exact:
            return self.first_order.error(part, values)
        nominal = self._nominal_poses[lo:hi] if self._nominal_poses is not None else None
        return self.exact.error(part, values, nominal=nominal)

    def residual(self, x: np.ndarray, exact: bool = True) -> np.ndarray:
        return self.obs.project(self.y - self.predict(x, exact), copy=False)


def _same_design(a: Observations, b: Observations) -> bool:
    """Whether two sets of observations have the same design: rows, weights and nuisance columns (values aside)."""
    return (np.array_equal(a.row, b.row) and np.array_equal(a.weight, b.weight) and len(a.groups) == len(b.groups)
            and all(np.array_equal(g.index, h.index) and np.array_equal(g.basis, h.basis)
                    for g, h in zip(a.groups, b.groups)))


def _hand_eye_resolved(machine: Machine, part: Measurements, nominal: np.ndarray, index: np.ndarray,
                       given: list[Placement] | None, first: int, placements: list[Placement]) -> Resolved:
    """An instrument on the tool: the tool's measured pose in the target's frame at the camera placement (given, or
    the closed-form hand–eye start) and the target's placement (given, or the rigid fit onto the nominal points);
    both appended to ``placements``."""
    if part.registered and given is None:
        raise MachineDSLError(f"{part.path}:{part.instrument_line}: an instrument on the tool ({part.instrument}) has "
                              "two unknown placements (the camera's, the target's) — leave out '# registered:'")
    readings = hand_eye.readings_matrices(part.points, part.quaternions)
    camera = given[first + 1] if given is not None else hand_eye.start_camera(nominal, readings)
    points, _ = hand_eye.tool_in_target(readings, camera)
    target = given[first] if given is not None else initial_placements(points, index, 1, nominal[:, :3, 3])[0]
    to_um = float(machine.units.length_to_um)
    values = hand_eye.camera_deviations(readings, nominal, camera, target, to_um)
    placements += [target, camera]
    return Resolved(values, nominal[:, :3, 3], index, part.stations, to_um, first, part.instrument,
                    nominal[:, :3, :3], hand_eye.camera_weights(nominal, camera, target, to_um))


def _check_instrument(machine: Machine, meas: Measurements) -> bool:
    """The instrument's body must be the workpiece or fixed to it (its placement then absorbs the fixed joints), or
    a tool body (an instrument on the tool: True) with orientations on every row, one station, not registered."""
    body = meas.instrument or machine.workpiece
    if body == machine.workpiece:
        return False
    where = f"{meas.path}:{meas.instrument_line}"
    if body in machine.tools:
        if len(meas.stations) != 1 or not np.isfinite(meas.quaternions[:, 0]).all():
            raise MachineDSLError(f"{where}: an instrument on the tool ({body}) reads the pose of a target fixed in the "
                                  "world: give x, y, z, qw, qx, qy, qz on every row, one target per file (no "
                                  "station column) (docs/identify.md)")
        return True
    a = {j.body for j in machine.chain_to(body)}
    b = {j.body for j in machine.chain_to(machine.workpiece)}
    moving = [j.axis for j in machine.chain_to(body) + machine.chain_to(machine.workpiece)
              if j.body in a ^ b and j.is_axis]
    if moving:
        raise MachineDSLError(f"{where}: the instrument on {body} moves relative to the workpiece (axes "
                              f"{', '.join(dict.fromkeys(moving))}) — measure from the workpiece body or one fixed to it")
    if meas.registered:
        raise MachineDSLError(f"{where}: a registered instrument must give its readings in the workpiece frame — "
                              f"write '# instrument: on {machine.workpiece}' or leave the placement to be fitted")
    return False


def concatenate(parts: tuple[Measurements, ...], machine: Machine) -> Measurements:
    """Several files' rows end to end, as one :class:`Measurements` (inputs a file lacks take their defaults: +1
    approach, t = 0, the params' values); line and station ids carry their file's number so that each file keeps
    its own offsets and placements."""
    if len(parts) == 1:
        return parts[0]
    keys = list(dict.fromkeys(k for part in parts for k in part.inputs))
    defaults = {p.name: p.value for p in machine.params} | {"t": 0.0}

    def column(part, key):
        if key in part.inputs:
            return part.inputs[key]
        return np.full(part.n_rows, 1.0 if key.startswith("dir_") else float(defaults.get(key, 0.0)))

    def ids(name):
        return np.concatenate([np.array([f"{k + 1}:{v}" for v in getattr(part, name).tolist()], dtype=object)
                               for k, part in enumerate(parts)])

    stack = np.concatenate
    readings = {}
    for kind in available_readings().values():
        if any(part.has(kind.name) for part in parts):
            readings[kind.name] = {name: stack([part.array(kind.name, name) for part in parts])
                                   for name in kind.fields}
    return Measurements(
        ", ".join(p.path for p in parts), {k: stack([column(p, k) for p in parts]) for k in keys}, readings,
        ids("line"), ids("run"), stack([p.file_lines for p in parts]), all(p.registered for p in parts),
        parts[0].units, tuple(dict.fromkeys(c for p in parts for c in p.columns)),
        tuple(w for p in parts for w in p.warnings), stack([p.sigma for p in parts]), ids("station"),
        parts[0].instrument, parts[0].instrument_line)
