"""ISO 230-2:2014 positioning statistics of one axis from bidirectional runs.

For each target position P_i and approach direction (↑ positive, ↓ negative) over the n runs:
mean positional deviation x̄↑_i, x̄↓_i; estimator of the standard uncertainty (sample standard
deviation, n − 1) s↑_i, s↓_i; reversal value B_i = x̄↑_i − x̄↓_i; unidirectional repeatability
R↑_i = 4 s↑_i, R↓_i = 4 s↓_i; bidirectional repeatability R_i = max(2 s↑_i + 2 s↓_i + |B_i|, R↑_i, R↓_i);
mean bidirectional positional deviation x̄_i = (x̄↑_i + x̄↓_i) / 2. For the axis:

* A↑ = max(x̄↑ + 2s↑) − min(x̄↑ − 2s↑), A↓ likewise, A = max over both directions of (x̄ + 2s) − min (x̄ − 2s)
* R↑ = max R↑_i, R↓ = max R↓_i, R = max R_i
* B = max |B_i|, B̄ = mean B_i
* E↑ = max x̄↑ − min x̄↑, E↓ likewise, E = max(x̄↑, x̄↓) − min(x̄↑, x̄↓) over all targets (not max(E↑, E↓))
* M = max x̄_i − min x̄_i

Deviations are measured minus target (µm for a linear axis; the component's unit otherwise).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from machinedsl.errors import MachineDSLError

KEYS = ("A", "A_up", "A_down", "R", "R_up", "R_down", "B", "B_mean", "E", "E_up", "E_down", "M")


@dataclass(frozen=True)
class TargetStats:
    """Statistics at one target position (position in axis units, the rest in the deviation's unit)."""

    position: float
    n_up: int
    n_down: int
    mean_up: float
    mean_down: float
    s_up: float
    s_down: float
    B: float
    R_up: float
    R_down: float
    R: float
    mean: float


@dataclass(frozen=True)
class Iso2302Result:
    """The axis statistics (KEYS) and the per-target table."""

    A: float
    A_up: float
    A_down: float
    R: float
    R_up: float
    R_down: float
    B: float
    B_mean: float
    E: float
    E_up: float
    E_down: float
    M: float
    targets: tuple[TargetStats, ...]

    def as_dict(self) -> dict:
        out = {k: getattr(self, k) for k in KEYS}
        out["targets"] = [asdict(t) for t in self.targets]
        return out


def infer_directions(positions: np.ndarray, runs: np.ndarray | None) -> np.ndarray:
    """Approach direction of every row from the order of the targets within its run (+1 ↑, −1 ↓).

    A row moving to a larger target than the row before it in the same run approaches ↑; the first row
    of a run, and a row repeating the target before it (a reversal), take the direction of the next move."""
    positions = np.asarray(positions, dtype=float)
    runs = np.zeros(len(positions)) if runs is None else np.asarray(runs)
    out = np.zeros(len(positions))
    for run in dict.fromkeys(runs.tolist()):
        idx = np.flatnonzero(runs == run)
        steps = np.sign(np.diff(positions[idx]))
        if len(steps) == 0:
            raise MachineDSLError(f"run {run} has a single row: the approach direction is unknown (give dir_ column)")
        d = np.concatenate([[0.0], steps])
        # a row at the same target as the one before is a reversal (the usual overrun at the end of a
        # pass): it takes the direction of the next move; the first row takes the direction of the first move
        for k in range(len(d)):
            if d[k] == 0:
                later = d[k + 1:][d[k + 1:] != 0]
                d[k] = later[0] if len(later) else (d[k - 1] if k else 0.0)
        out[idx] = d
    if np.any(out == 0):
        raise MachineDSLError("cannot tell the approach direction of some rows (no move): give a dir_ column")
    return out


def statistics(positions: np.ndarray, deviations: np.ndarray, directions: np.ndarray,
               decimals: int = 6) -> Iso2302Result:
    """ISO 230-2 statistics from rows of (target position, deviation, approach direction ±1).

    Targets are grouped by position rounded to ``decimals``. Each target needs at least two values in
    each direction (ISO 230-2 asks for five runs)."""
    positions = np.asarray(positions, dtype=float)
    deviations = np.asarray(deviations, dtype=float)
    directions = np.asarray(directions, dtype=float)
    keys = np.round(positions, decimals)
    targets = []
    for p in np.unique(keys):
        at = keys == p
        up = deviations[at & (directions > 0)]
        down = deviations[at & (directions < 0)]
        if len(up) < 2 or len(down) < 2:
            raise MachineDSLError(f"target {p:g}: {len(up)} values approached up and {len(down)} down; ISO 230-2 "
                                  "needs repeated runs in both directions (at least 2 each, 5 by the standard)")
        mu, md = float(np.mean(up)), float(np.mean(down))
        su, sd = float(np.std(up, ddof=1)), float(np.std(down, ddof=1))
        b = mu - md
        ru, rd = 4 * su, 4 * sd
        targets.append(TargetStats(float(p), len(up), len(down), mu, md, su, sd, b, ru, rd,
                                   max(2 * su + 2 * sd + abs(b), ru, rd), (mu + md) / 2))
    if len(targets) < 2:
        raise MachineDSLError("ISO 230-2 needs at least two target positions")
    mu = np.array([t.mean_up for t in targets])
    md = np.array([t.mean_down for t in targets])
    su = np.array([t.s_up for t in targets])
    sd = np.array([t.s_down for t in targets])
    a_up = float(np.max(mu + 2 * su) - np.min(mu - 2 * su))
    a_down = float(np.max(md + 2 * sd) - np.min(md - 2 * sd))
    a = float(max(np.max(mu + 2 * su), np.max(md + 2 * sd)) - min(np.min(mu - 2 * su), np.min(md - 2 * sd)))
    b = np.array([t.B for t in targets])
    both = np.concatenate([mu, md])
    mean = np.array([t.mean for t in targets])
    return Iso2302Result(
        A=a, A_up=a_up, A_down=a_down,
        R=max(t.R for t in targets), R_up=max(t.R_up for t in targets), R_down=max(t.R_down for t in targets),
        B=float(np.max(np.abs(b))), B_mean=float(np.mean(b)),
        E=float(np.max(both) - np.min(both)), E_up=float(np.ptp(mu)), E_down=float(np.ptp(md)),
        M=float(np.ptp(mean)), targets=tuple(targets))


def plot(result: Iso2302Result, path, axis: str, unit: str = "um", position_unit: str = "mm") -> None:
    """The ISO 230-2 chart: x̄↑ and x̄↓ with their ±2s bands over the targets, and the values in the title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = np.array([t.position for t in result.targets])
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=100)
    for attr, s, label, colour in (("mean_up", "s_up", "x̄↑", "tab:red"), ("mean_down", "s_down", "x̄↓", "tab:blue")):
        m = np.array([getattr(t, attr) for t in result.targets])
        sd = np.array([getattr(t, s) for t in result.targets])
        ax.plot(p, m, "o-", color=colour, label=label)
        ax.fill_between(p, m - 2 * sd, m + 2 * sd, color=colour, alpha=0.15, label=f"{label} ± 2s")
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlabel(f"target position {axis} ({position_unit})")
    ax.set_ylabel(f"positional deviation ({unit})")
    ax.set_title(f"ISO 230-2, axis {axis}: A = {result.A:.2f}, R = {result.R:.2f}, B = {result.B:.2f}, "
                 f"E = {result.E:.2f}, M = {result.M:.2f} {unit}", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


#: the deviation column of an axis when none is named
COMPONENT_OF_AXIS = {"X": "ex", "Y": "ey", "Z": "ez", "A": "ea", "B": "eb", "C": "ec"}


def from_table(table, name: str, axis: str, component: str | None = None, run_column: str = "run") -> Iso2302Result:
    """The statistics of one axis from a table of runs (``measure.table.Table`` with the axis column of targets, the
    deviation column, optionally ``dir_<AXIS>`` (+1/-1; else inferred from the order of the targets within each
    run), a run column and a ``line`` column). ``name`` names the data in messages."""
    component = component or COMPONENT_OF_AXIS.get(axis.upper(), "ex")
    at = f"{name}:{table.header_line}" if table.header_line else name
    for column in (axis, component):
        if column not in table.columns:
            raise MachineDSLError(f"{at}: no column {column!r} (the header is {', '.join(table.header)})")
    if run_column != "run" and run_column not in table.labels:
        raise MachineDSLError(f"{at}: no run column {run_column!r}")
    rows = _rows(table, axis, component, name)
    runs = table.labels[run_column][rows] if run_column in table.labels else None
    positions = table.columns[axis][rows]
    dcol = f"dir_{axis}"
    if dcol in table.columns:
        directions = table.columns[dcol][rows]
        bad = np.flatnonzero(~np.isin(directions, (-1.0, 1.0)))
        if len(bad):
            raise MachineDSLError(f"{name}:{table.file_lines[rows][bad[0]]}: column {dcol} must hold +1 or -1")
    else:
        directions = _named(name, infer_directions, positions, runs)
    return _named(name, statistics, positions, table.columns[component][rows], directions)


def _rows(table, axis: str, component: str, name: str) -> np.ndarray:
    """The rows of one ISO 230-2 test: where the deviation is given (a file of several axes' lines, as
    ``simulate --plan iso230-2`` writes, gives each line's own component) and, with a ``line`` column naming the
    axis, that line's rows. Empty axis cells are refused."""
    given = np.isfinite(table.columns[component])
    lines = table.labels.get("line")
    if lines is not None and np.any(given & (lines == axis)):
        given &= lines == axis
    rows = np.flatnonzero(given)
    if not len(rows):
        raise MachineDSLError(f"{name}: no row gives {component}")
    empty = rows[~np.isfinite(table.columns[axis][rows])]
    if len(empty):
        raise MachineDSLError(f"{name}:{table.file_lines[empty[0]]}: column {axis}: empty cell — every row needs "
                              "its target position")
    return rows


def _named(name: str, function, *args):
    """``function(*args)``; a refusal of the data names the file it is about."""
    try:
        return function(*args)
    except MachineDSLError as err:
        raise MachineDSLError(f"{name}: {err}") from None
