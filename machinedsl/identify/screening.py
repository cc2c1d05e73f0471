"""Score hundreds of candidate effects against a residual without forming their projected columns.

A candidate j adds design columns C_j (n_obs × k_j, raw column norms S_j). What it can explain is
measured in the complement of the instrument offsets, the fitted model and the effects chosen so
far (projector P). Per candidate only W_j (k_j × d_j) and z_j (d_j) are kept: B_j = P C_j S⁻¹ W_j is an
orthonormal basis of the d_j directions j adds, z_j = B_jᵀ r, so j explains ‖z_j‖² of the residual r.

- **first pass** (``Screen.open``): with Q an orthonormal basis of the fitted model (``ModelSpan``),
  G_j = S⁻¹(C_jᵀ P_off C_j − M_jᵀ M_j)S⁻¹, M_j = Qᵀ P_off C_j; W_j from its eigenvectors above
  ``ALIAS_TOL``², z_j = W_jᵀ S⁻¹ C_jᵀ r. None above: aliased.
- **adding an effect** with orthonormal columns B (``Screen.remove``): Y = Bᵀ B_j, what is left of j has
  Gram I − YᵀY in j's own orthonormal coordinates; W_j and z_j are updated from it.

Each is one pass over the candidates' columns, generated batch by batch by one compiled function per
batch; no n × (all candidates) matrix exists. With Q orthonormal to working precision, the Gram
differences agree with explicit projection to ~2e-15 (measured on the 500-candidate benchmark),
against the ``ALIAS_TOL``² = 1e-12 that decides aliasing; candidates near that line, or nearly taken
whole by an added effect, are recomputed from explicitly projected columns all the same.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from dataclasses import dataclass, replace
from functools import cache

import numpy as np
import sympy as sp

from machinedsl.identify.candidates import Candidate
from machinedsl.identify.problem import Problem
from machinedsl.kinematics.chain import axis_symbol
from machinedsl.kinematics.evaluate import compile_groups
from machinedsl.language.expressions import axis_expression
from machinedsl.terms import DIRECTION, TIME, Q, available_models, param_symbol
from machinedsl.terms.context import AxisInfo, axis_info, variable_units

#: a direction of a candidate (columns scaled to norm 1) shorter than this outside the model is aliased
ALIAS_TOL = 1e-6
#: a candidate with a direction within this factor of ALIAS_TOL² either way (Gram differences are good to
#: ~1e-14) is recomputed from explicitly projected columns, as precise as a projection ...
DOUBT = 10.0
#: ... and so is one that an added effect takes all but this fraction of a direction from
TAKEN = 1e-2
#: a basis function whose values at the measured rows stay below this fraction of its size over the measured span
#: (SWEEP points) is zero there — a cycle sampled at its zeros, seen only through rounding — not a direction
UNSEEN = 1e-9
SWEEP = 1025
#: columns per batch of generated candidate columns (n_obs × this many floats at a time)
BATCH_COLUMNS = 128
#: from the second pass on (a forward step), the basis functions at every row are kept up to this many bytes
KEEP_BYTES = 512 * 2**20


@cache
def basis_expressions(model: str, args: tuple, kwargs: tuple, info) -> tuple[sp.Expr, ...]:
    """The basis functions of a linear model, in the placeholders ``Q``, ``DIRECTION``, ``TIME``."""
    basis = available_models()[model].bind(args, dict(kwargs), info)
    if not basis.linear:
        raise ValueError("nonlinear candidate models are not supported")
    return linear_basis(basis.expression, basis.n_params)


def linear_basis(expression: sp.Expr, n_params: int) -> tuple[sp.Expr, ...]:
    """f_0..f_(n-1) of an expression linear in its parameters, Σ p_k f_k.

    Read off the terms p_k · f_k when the expression is written so (the built-in models are); else the
    value at the k-th unit vector (exact, but sympy re-simplifies the whole expression each time).
    """
    params = [param_symbol(k) for k in range(n_params)]
    found: dict[sp.Symbol, list[sp.Expr]] = {p: [] for p in params}
    for term in sp.Add.make_args(expression):
        factors = sp.Mul.make_args(term)
        own = [f for f in factors if f in found]
        if len(own) != 1 or any(f.has(*params) for f in factors if f is not own[0]):
            break
        found[own[0]].append(sp.Mul(*[f for f in factors if f is not own[0]]))
    else:
        return tuple(sp.Add(*found[p]) for p in params)
    return tuple(expression.xreplace({q: sp.Integer(int(q == p)) for q in params}) for p in params)


def candidate_expressions(problem: Problem, cand: Candidate) -> tuple[sp.Expr, ...]:
    """A candidate's basis functions in the placeholders ``Q``, ``DIRECTION``, ``TIME`` of its axis, less those
    its term already fits (``EXX += legendre(4)`` on ``legendre(3)`` adds P4 only)."""
    machine = problem.machine
    call = cand.call
    info = axis_info(machine, machine.axis(cand.axis), cand.component)
    references = tuple((s.name, s.reference) for s in machine.sensors)
    if call.of is not None:  # a model of a sensor: its variable is the sensor's deviation from its reference (K)
        sensor = machine.sensor(call.of)
        info = AxisInfo(sensor.name, "sensor", sensor.deviation_range, "K", info.term_unit, sensor.reference,
                        references)
    elif references:
        info = replace(info, references=references)
    args = call.args
    if available_models()[call.name].axis_expressions:  # syntax nodes of axis expressions (basis)
        info = replace(info, variable_units=variable_units(machine.axes, machine.sensor_names, machine.units))
        params = {p.name: p.value for p in machine.params}
        args = tuple(axis_expression(a, params, machine.axis_names + machine.sensor_names,
                                     machine.units.angle_to_rad) for a in args)
    exprs = basis_expressions(call.name, args, tuple(sorted(call.kwargs)), info)
    if call.of is not None:
        deviation = sp.Symbol(call.of, real=True) - sp.Rational(repr(info.reference))
        return tuple(e.xreplace({Q: deviation}) for e in exprs)
    present = set() if cand.new_term else _fitted_functions(machine.term(cand.term), cand.axis)
    return tuple(e for e in exprs if e not in present)


@dataclass(frozen=True)
class NumericShape:
    """A candidate's basis functions as its model computes them in numpy (``TermModel.shape``), for a call the model
    makes from one estimated value (``TermModel.at``): no sympy binding or compilation for hundreds of cycles."""

    model: object
    value: float
    width: int

    def __len__(self) -> int:
        return self.width

    def __call__(self, q: np.ndarray, direction: np.ndarray, t: np.ndarray, *axes: np.ndarray) -> np.ndarray:
        return self.model.shape(self.value, q, t)


def numeric_shape(machine, cand: Candidate) -> NumericShape | None:
    """The numeric basis of ``cand`` when its model gives one and its term fits nothing of the same model already
    (so nothing is to be left out of it), else None."""
    model = available_models().get(cand.call.name)
    if model is None or not model.estimates or cand.call.kwargs != ((model.estimates, cand.call.keyword(
            model.estimates)),) or model.at(cand.call.keyword(model.estimates)) != cand.call:
        return None
    if not cand.new_term and any(u.model == model.name for u in machine.term(cand.term).models):
        return None
    value = float(cand.call.keyword(model.estimates))
    return NumericShape(model, value, len(model.shape(value, np.zeros(1), np.zeros(1))))


def _compiled(exprs: list, placeholders: list) -> list:
    """[(column indices, fn(q, dir, t, *axes))] for a list of a batch's candidates' bases: the numeric ones as they
    are, the symbolic ones compiled together over ``placeholders``."""
    parts, flat, where, at = [], [], [], 0
    for e in exprs:
        if isinstance(e, NumericShape):
            parts.append((list(range(at, at + len(e))), e))
        else:
            flat += list(e)
            where += list(range(at, at + len(e)))
        at += len(e)
    return [([where[i] for i in idx], fn) for idx, fn in compile_groups(flat, placeholders, _gains_from_cse)
            ] + parts if flat else parts


def _fitted_functions(term, axis: str) -> frozenset:
    """The basis functions of ``axis`` that a term's free linear models already fit."""
    return frozenset(f for use in term.models if use.variable == axis and use.values is None and use.basis.linear
                     for f in _linear_basis_of(use.basis))


@cache
def _linear_basis_of(basis) -> tuple[sp.Expr, ...]:
    return linear_basis(basis.expression, basis.n_params)


def _gains_from_cse(expr: sp.Expr) -> bool:
    """Polynomials of high order share their powers (legendre(30): 8x faster with cse); sines gain nothing."""
    return not expr.has(sp.Piecewise) and any(p.exp.is_Integer and p.exp > 2 for p in expr.atoms(sp.Pow))


def _visible(gram: np.ndarray) -> np.ndarray:
    """(k, d) W with Wᵀ gram W = I over the directions of ``gram`` above ``ALIAS_TOL``² (none: d = 0)."""
    lam, v = np.linalg.eigh(gram)
    keep = lam > ALIAS_TOL**2
    return v[:, keep] / np.sqrt(lam[keep])


@dataclass(frozen=True)
class ModelSpan:
    """An orthonormal basis Q = Q₁ W (n_obs × d) of the fitted model's kept columns, offsets projected out.

    Two passes of an eigen-decomposition of a Gram matrix (like CholeskyQR2): Q₁ from the design matrix's
    Gram is orthonormal only to ε·κ²; W from Q₁ᵀQ₁ makes Q orthonormal to working precision, which the
    screen's Gram differences need. Q is never formed: Qᵀx = Wᵀ(Q₁ᵀx).
    """

    q1: np.ndarray  # (n_obs, d)
    w: np.ndarray  # (d, d)

    @classmethod
    def of(cls, a: np.ndarray, kept: tuple[int, ...], gram: np.ndarray | None = None) -> ModelSpan:
        """``a``: (n_obs, P) the projected design matrix, ``gram`` its aᵀa if known; ``kept``: the fitted columns."""
        if not kept:
            return cls(np.zeros((a.shape[0], 0)), np.zeros((0, 0)))
        k = list(kept)
        gram = (a.T @ a if gram is None else gram)[np.ix_(k, k)]
        s = np.sqrt(np.clip(np.diag(gram), 1e-300, None))
        w = _visible(gram / np.outer(s, s))
        t = np.zeros((a.shape[1], w.shape[1]))
        t[k] = w / s[:, None]
        q1 = a @ t  # no copy of the kept columns
        return cls(q1, _visible(q1.T @ q1))

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """Qᵀ x for x (n_obs, ...)."""
        return self.w.T @ (self.q1.T @ x)

    def expand(self, coefficients: np.ndarray) -> np.ndarray:
        """Q c: the model-span vectors with these coefficients."""
        return self.q1 @ (self.w @ coefficients)

    def remove(self, x: np.ndarray) -> np.ndarray:
        """x − Q Qᵀ x: the part of x outside the model's span."""
        return x - self.expand(self.coefficients(x))


@dataclass(frozen=True)
class _Batch:
    members: tuple[int, ...]  # candidate indices, all of one axis
    first: int  # first column (in all candidates' columns)
    width: int
    axis: str
    parts: tuple  # [(column indices, fn(q, dir, t))] from compile_groups


def _evaluate(parts, width: int, args: tuple[np.ndarray, ...]) -> np.ndarray:
    """(width, len(args[0])): the compiled basis functions of ``parts`` at the points ``args``."""
    out = np.empty((width, len(args[0])))
    for idx, fn in parts:
        for i, v in zip(idx, fn(*args)):
            out[i] = v
    return out


class CandidateColumns:
    """The design columns of many candidates (offsets not projected), generated in batches.

    ``term_columns``: (n_obs, K) the observed effect of one unit of each term's value; ``term_index``
    names each candidate's term there. Candidates whose model cannot be read or bound are left out
    with a warning in ``skipped``.
    """

    def __init__(self, problem: Problem, term_columns: np.ndarray, term_index: dict[str, int],
                 cands: list[Candidate], extra: dict[str, np.ndarray] | None = None):
        self.problem = problem
        #: inputs by name at every row beyond the machine's own (a lagged sensor of a candidate: ``candidates_sensors``)
        self.extra = dict(extra or {})
        self.term_columns = term_columns
        self._term_rows = np.ascontiguousarray(term_columns.T)  # (K, n_obs)
        exprs, kept, self.skipped = [], [], []
        for cand in cands:
            try:
                exprs.append(numeric_shape(problem.machine, cand) or candidate_expressions(problem, cand))
                kept.append(cand)
            except (ValueError, KeyError, TypeError) as err:
                self.skipped.append(f"candidate {cand.label} skipped: {err}")
        self.candidates = tuple(kept)
        self.widths = np.array([len(e) for e in exprs], dtype=int)
        self.starts = np.concatenate([[0], np.cumsum(self.widths)]).astype(int)
        self.term_of = np.array([term_index[c.term] for c in kept], dtype=int)
        self.batches = tuple(self._batches(exprs))
        self._kept: dict[int, np.ndarray] = {}

    def _batches(self, exprs: list[tuple[sp.Expr, ...]]) -> Iterator[_Batch]:
        """Runs of candidates of one axis, about ``BATCH_COLUMNS`` columns each, one compiled function apiece."""
        members: list[int] = []
        for j in range(len(exprs) + 1):
            width = int(self.starts[j] - self.starts[members[0]]) if members else 0
            if members and (j == len(exprs) or width + len(exprs[j]) > BATCH_COLUMNS
                            or self.candidates[j].axis != self.candidates[members[0]].axis):
                yield _Batch(tuple(members), int(self.starts[members[0]]), width, self.candidates[members[0]].axis,
                             tuple(_compiled([exprs[i] for i in members], self._placeholders)))
                members = []
            if j < len(exprs):
                members.append(j)

    @property
    def width(self) -> int:
        return int(self.starts[-1])

    @property
    def _placeholders(self) -> list[sp.Symbol]:
        """The inputs of the compiled basis functions: ``Q``, ``DIRECTION``, ``TIME`` of the candidate's axis, then
        every axis position by its own symbol (a model of several axes, ``basis(cos(A2 + A3))``)."""
        machine = self.problem.machine
        return [Q, DIRECTION, TIME, *(axis_symbol(a) for a in machine.axis_names),
                *(sp.Symbol(n, real=True) for n in self._named())]

    def _named(self) -> list[str]:
        """The inputs besides the axes that candidates may name: the declared sensors in the data, then ``extra``."""
        inputs = self.problem.meas.inputs
        return [s for s in self.problem.machine.sensor_names if s in inputs] + list(self.extra)

    def _inputs(self, axis: str) -> tuple[np.ndarray, ...]:
        """(position, approach direction, time) of every row, for the placeholders of an axis's models, then every
        axis's position."""
        inputs, n = self.problem.meas.inputs, self.problem.meas.n_rows
        named = {**inputs, **self.extra}
        return (inputs[axis], inputs.get(f"dir_{axis}", np.ones(n)), inputs.get("t", np.zeros(n)),
                *(inputs[a] for a in self.problem.machine.axis_names), *(named[k] for k in self._named()))

    def _sweep(self, axis: str) -> tuple[np.ndarray, ...]:
        """``SWEEP`` points across the measured span of the axis (and of time, and of every axis), both approach
        directions."""
        q, _, t, *others = self._inputs(axis)
        direction = np.where(np.arange(SWEEP) % 2 == 0, 1.0, -1.0)
        return (np.linspace(q.min(), q.max(), SWEEP), direction, np.linspace(t.min(), t.max(), SWEEP),
                *(np.linspace(o.min(), o.max(), SWEEP) for o in others))

    def _per_row(self, parts, width: int, axis: str) -> np.ndarray:
        """(width, n_rows): the basis functions of ``parts`` at every row; those that are zero at every row but
        for rounding (sin 2πk) are exactly zero."""
        out = _evaluate(parts, width, self._inputs(axis))
        size = np.max(np.abs(_evaluate(parts, width, self._sweep(axis))), axis=1)
        out[np.max(np.abs(out), axis=1) <= UNSEEN * size] = 0.0
        return out

    def _fill(self, b: int, out: np.ndarray, keep: bool) -> np.ndarray:
        """Batch ``b``'s columns, transposed (width, n_obs), written into ``out``."""
        batch, obs = self.batches[b], self.problem.obs
        per_row = self._kept.get(b)
        if per_row is None:
            per_row = self._per_row(batch.parts, batch.width, batch.axis)
            if keep:
                self._kept[b] = per_row
        cols = out[:batch.width]
        for i in range(batch.width):  # row by row: faster than one np.take(axis=1), and no new array
            np.take(per_row[i], obs.row, out=cols[i])
        for j in batch.members:
            cols[self.starts[j] - batch.first:self.starts[j + 1] - batch.first] *= self._term_rows[self.term_of[j]]
        return cols

    def generate(self, keep: bool = False) -> Iterator[tuple[_Batch, np.ndarray]]:
        """Each batch with its columns, transposed: (width, n_obs); an array is reused once the caller asks for
        the next batch.

        The next batch is generated in a second thread while the caller works on this one (numpy and BLAS
        release the GIL: the basis functions and the products overlap on two cores).
        ``keep``: keep the basis functions at every row for the next pass (within ``KEEP_BYTES``); the first pass
        does not, as most diagnoses make no other (and fresh memory is not free)."""
        keep = keep and self.width * self.problem.meas.n_rows * 8 <= KEEP_BYTES
        width = max((b.width for b in self.batches), default=0)
        free: queue.Queue = queue.Queue()
        for _ in range(2):
            free.put(np.empty((width, self.problem.obs.n)))
        full: queue.Queue = queue.Queue()
        stop = threading.Event()

        def produce() -> None:
            try:
                for b in range(len(self.batches)):
                    out = free.get()
                    if stop.is_set():
                        return
                    full.put((b, self._fill(b, out, keep)))
            except BaseException as err:  # handed to the caller's thread
                full.put((None, err))

        worker = threading.Thread(target=produce, daemon=True)
        worker.start()
        try:
            for _ in range(len(self.batches)):
                b, cols = full.get()
                if b is None:
                    raise cols
                yield self.batches[b], cols
                free.put(cols.base if cols.base is not None else cols)
        finally:
            stop.set()
            free.put(np.empty((0, 0)))  # wakes a producer waiting for a buffer
            worker.join()

    def columns(self, j: int) -> np.ndarray:
        """(n_obs, k_j): one candidate's columns."""
        cand = self.candidates[j]
        numeric = numeric_shape(self.problem.machine, cand)
        exprs = [numeric] if numeric is not None else [candidate_expressions(self.problem, cand)]
        per_row = self._per_row(_compiled(exprs, self._placeholders), int(self.widths[j]), cand.axis)
        return self.term_columns[:, [self.term_of[j]]] * per_row.T[self.problem.obs.row]


@dataclass
class Screen:
    """Per candidate j: W_j such that B_j = P C_j S⁻¹ W_j is an orthonormal basis of what j adds to the current
    model, and z_j = B_jᵀ r (µm). ‖z_j‖² is what j explains; W_j has no columns when j adds nothing."""

    source: CandidateColumns
    scale: list[np.ndarray]  # raw column norms per candidate
    w: list[np.ndarray]
    z: list[np.ndarray]
    active: list[int]  # candidates still in play (not aliased, not chosen)

    @classmethod
    def open(cls, source: CandidateColumns, model: ModelSpan, r: np.ndarray, progress=None) -> Screen:
        """First pass: offsets and the ``model``'s span projected out; ``r`` lies in their complement.

        ``progress(done, total)`` is called per batch of candidates."""
        obs = source.problem.obs
        n_cand = len(source.candidates)
        screen = cls(source, [np.zeros(0)] * n_cand, [np.zeros((0, 0))] * n_cand, [np.zeros(0)] * n_cand, [])
        held: list[tuple[int, np.ndarray, np.ndarray]] = []  # candidates near the alias threshold
        for batch, ct in source.generate():
            if progress:
                progress(batch.members[0], n_cand)
            norms = np.sqrt(np.einsum("ij,ij->i", ct, ct))
            score = r @ ct.T
            obs.project(ct.T, copy=False)  # in place through the transposed view
            m = model.coefficients(ct.T)
            doubtful = []
            for j in batch.members:
                lo, hi = source.starts[j] - batch.first, source.starts[j + 1] - batch.first
                screen.scale[j] = norms[lo:hi]
                sj = screen._divisor(j)
                gram = (ct[lo:hi] @ ct[lo:hi].T - m[:, lo:hi].T @ m[:, lo:hi]) / np.outer(sj, sj)
                lam = np.linalg.eigvalsh(gram)
                if np.any((lam > ALIAS_TOL**2 / DOUBT) & (lam < ALIAS_TOL**2 * DOUBT)):
                    doubtful.append((j, lo, hi))
                else:
                    screen.w[j] = _visible(gram)
                    screen.z[j] = screen.w[j].T @ (score[lo:hi] / sj)
            for j, lo, hi in doubtful:  # copied out of the reused batch array, projected together below
                held.append((j, ct[lo:hi].T.copy(), m[:, lo:hi]))
        if held:  # one product for all of them: the model basis is read once, not once per candidate
            projected = np.hstack([c for _, c, _ in held]) - model.expand(np.hstack([mj for _, _, mj in held]))
            at = 0
            for j, c, _ in held:
                screen._set_explicit(j, projected[:, at:at + c.shape[1]], r)
                at += c.shape[1]
        screen.active = [j for j in range(n_cand) if screen.adds(j)]
        return screen

    def _divisor(self, j: int) -> np.ndarray:
        return np.where(self.scale[j] > 0, self.scale[j], 1.0)

    def _set_explicit(self, j: int, projected: np.ndarray, r: np.ndarray) -> None:
        """W_j and z_j from candidate j's columns with everything current projected out (n_obs × k_j)."""
        scaled = projected / self._divisor(j)
        self.w[j] = _visible(scaled.T @ scaled)
        self.z[j] = self.w[j].T @ (scaled.T @ r)

    def adds(self, j: int) -> int:
        """How many directions candidate j adds to the current model."""
        return self.w[j].shape[1]

    def explained(self, j: int) -> float:
        """‖part of r that candidate j explains‖², µm²."""
        return float(self.z[j] @ self.z[j])

    def _projected(self, columns: np.ndarray, model: ModelSpan, chosen: list[np.ndarray]) -> np.ndarray:
        """(n_obs, k) raw candidate columns with offsets, model and the chosen effects projected out (in place
        for the offsets)."""
        c = model.remove(self.source.problem.obs.project(columns, copy=False))
        for b in chosen:
            c -= b @ (b.T @ c)
        return c

    def orthonormal(self, j: int, model: ModelSpan, chosen: list[np.ndarray]) -> np.ndarray:
        """(n_obs, d): explicit orthonormal columns of candidate j in the current complement."""
        scaled = self._projected(self.source.columns(j), model, chosen) / self._divisor(j)
        return scaled @ _visible(scaled.T @ scaled)

    def remove(self, basis: np.ndarray, r: np.ndarray, model: ModelSpan, chosen: list[np.ndarray]) -> dict[int, float]:
        """Project the orthonormal columns ``basis`` (n_obs × d) out of every active candidate; ``r`` is the
        residual before, ``chosen`` the bases of the effects chosen before. Returns, per active candidate, the
        fraction of its directions ``basis`` explained. Candidates left with no direction drop out.

        Done in each candidate's orthonormal coordinates (Y = basisᵀ B_j, what is left has Gram I − YᵀY);
        a candidate that ``basis`` nearly takes whole is recomputed from its explicitly projected columns."""
        beta = basis.T @ r
        r_after = r - basis @ beta
        fraction: dict[int, float] = {}
        active = set(self.active)
        for batch, ct in self.source.generate(keep=True):
            x_all = basis.T @ ct.T
            for j in batch.members:
                if j not in active:
                    continue
                lo, hi = self.source.starts[j] - batch.first, self.source.starts[j + 1] - batch.first
                y = (x_all[:, lo:hi] / self._divisor(j)) @ self.w[j]
                fraction[j] = float(np.sum(y * y)) / self.adds(j)
                left = np.eye(self.adds(j)) - y.T @ y
                if np.linalg.eigvalsh(left)[0] < TAKEN:
                    self._set_explicit(j, self._projected(ct[lo:hi].T, model, [*chosen, basis]), r_after)
                else:
                    u = _visible(left)
                    self.w[j] = self.w[j] @ u
                    self.z[j] = u.T @ (self.z[j] - y.T @ beta)
        self.active = [j for j in self.active if self.adds(j)]
        return fraction
