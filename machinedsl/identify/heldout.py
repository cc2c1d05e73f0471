"""Held-out check of a proposal: k-fold cross-validation over time, stations or lines (k = ``K_FOLDS``).

A candidate that passes the score test lowers the training fit by construction; it is proposed only if it also
lowers the error on data the fit did not see. On a machine with sensors and data over time, folds are blocks of time
(``time_blocks``: each file cut into k stretches, so a fold tests a part of the test the fit did not see). Otherwise
folds are whole stations, else whole lines, when the data have at least k of them (a held-out line keeps its own
offsets, fitted on it alone: the offsets are projected out line by line), else rows (every component of a row in
the same fold) by a fixed shuffle. Per fold the model's kept columns, the effects chosen so far and the candidate
are fitted by least squares to the other folds, and the held-out residual is summed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from machinedsl.identify.problem import Problem

K_FOLDS = 5


def folds(problem: Problem, k: int = K_FOLDS) -> np.ndarray:
    """(n_obs,) the fold of every observation."""
    meas, obs = problem.meas, problem.obs
    if problem.machine.sensors and "t" in meas.inputs and np.ptp(meas.inputs["t"]) > 0:
        return time_blocks(problem, k)[obs.row]
    for ids in (meas.station, meas.line if meas.has_lines else None):
        if ids is None:
            continue
        names, first, code = np.unique(ids.astype(str), return_index=True, return_inverse=True)
        if len(names) >= k:
            order = np.argsort(np.argsort(first))  # the lines in file order, dealt round the folds
            return (order[code] % k)[obs.row]
    by_row = np.random.default_rng(0).permutation(meas.n_rows) % k
    return by_row[obs.row]


def time_blocks(problem: Problem, k: int = K_FOLDS) -> np.ndarray:
    """(n_rows,) the fold of every row by time: each file's rows in time order cut into ``k`` blocks of (nearly)
    equal size, block f in fold f — a fold holds out a stretch of the test, so a thermal effect must predict a part
    of the test it was not fitted to."""
    out = np.zeros(problem.meas.n_rows, dtype=int)
    t = problem.meas.inputs["t"]
    start = 0
    for part in problem.parts:
        rows = np.arange(start, start + part.n_rows)
        rank = np.argsort(np.argsort(t[rows], kind="stable"), kind="stable")
        out[rows] = np.minimum(rank * k // max(part.n_rows, 1), k - 1)
        start += part.n_rows
    return out


@dataclass
class HeldOut:
    """The design of the model (offsets projected out, columns scaled) and the data it fits; ``fold`` per value.
    The Gram matrices of the whole and of each fold are computed once."""

    x: np.ndarray  # (n_obs, p)
    y: np.ndarray  # (n_obs,)
    fold: np.ndarray
    _parts: list | None = None

    @classmethod
    def of(cls, columns: np.ndarray, y: np.ndarray, fold: np.ndarray) -> HeldOut:
        return cls(_scaled(columns), y, fold)

    def with_columns(self, columns: np.ndarray) -> HeldOut:
        """The same with more (offset-projected) columns."""
        return HeldOut(np.hstack([self.x, _scaled(columns)]), self.y, self.fold)

    def _fold_parts(self) -> list:
        if self._parts is None:
            x, y = self.x, self.y
            whole = (x.T @ x, x.T @ y)
            self._parts = [whole] + [(x[s].T @ x[s], x[s].T @ y[s], s)
                                     for s in (self.fold == f for f in np.unique(self.fold))]
        return self._parts

    def rms(self, extra=None) -> float:
        """RMS of the held-out residuals over all folds, µm. ``extra``: (n_obs, k) columns added to the model, or a
        function of the training mask giving them (a candidate whose value is re-estimated on each training set)."""
        (gram, rhs), *folds = self._fold_parts()
        sse = 0.0
        for gram_f, rhs_f, s in folds:
            c = extra(~s) if callable(extra) else extra
            g, b = gram - gram_f, rhs - rhs_f
            xf = self.x[s]
            if c is not None:
                c = _scaled(c)
                xc, cf = self.x.T @ c, c[s]
                g = np.block([[g, xc - xf.T @ cf], [(xc - xf.T @ cf).T, c.T @ c - cf.T @ cf]])
                b = np.concatenate([b, c.T @ self.y - cf.T @ self.y[s]])
                xf = np.hstack([xf, cf])
            lam, v = np.linalg.eigh(g)
            keep = lam > 1e-10 * max(float(lam.max(initial=0.0)), 1e-300)
            beta = v[:, keep] @ ((v[:, keep].T @ b) / lam[keep])
            e = self.y[s] - xf @ beta
            sse += float(e @ e)
        return float(np.sqrt(sse / max(len(self.y), 1)))


def _scaled(columns: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(columns, axis=0)
    return columns / np.where(norms > 0, norms, 1.0)
