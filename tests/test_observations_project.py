"""Observations.project: the nuisance span removed from observations whose groups are runs of rows (a station's
observations, one run per measured component), scattered, or unordered — the same as a plain least-squares fit of
the nuisance columns taken away."""

from __future__ import annotations

import numpy as np

from machinedsl.measure.observations import NuisanceGroup, Observations


def _observations(n: int, indices: list[np.ndarray], rng) -> Observations:
    groups = tuple(NuisanceGroup(f"g{k}", index, np.linalg.qr(rng.normal(size=(len(index), 3)))[0], ("a", "b", "c"))
                   for k, index in enumerate(indices))
    return Observations(np.arange(n), np.zeros((n, 6)), np.zeros(n), np.array(["ex"] * n), groups)


def _plain(x: np.ndarray, obs: Observations) -> np.ndarray:
    out = x.copy()
    for g in obs.groups:
        part = out[g.index]
        coef = np.linalg.lstsq(g.basis, part, rcond=None)[0]
        out[g.index] = part - g.basis @ coef
    return out


def test_runs_scattered_and_unordered_groups_lose_their_span():
    rng = np.random.default_rng(3)
    n = 300
    runs = np.concatenate([np.arange(0, 40), np.arange(100, 140), np.arange(200, 240)])  # three runs
    scattered = np.arange(41, 100, 2)
    unordered = rng.permutation(np.arange(240, 300))
    obs = _observations(n, [runs, scattered, unordered], rng)
    for x in (rng.normal(size=n), rng.normal(size=(n, 7))):
        expected = _plain(x, obs)
        got = obs.project(x)
        assert np.allclose(got, expected, rtol=0, atol=1e-12)
        assert not np.allclose(got, x)  # something was removed
        untouched = np.setdiff1d(np.arange(n), np.concatenate([runs, scattered, unordered]))
        assert np.array_equal(got[untouched], x[untouched])
        inplace = x.copy()
        assert obs.project(inplace, copy=False) is inplace and np.allclose(inplace, expected, rtol=0, atol=1e-12)
