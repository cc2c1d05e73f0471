"""Virtual measurements of a machine with known error values (the "truth" is the machine file).

The truth is the file's known values: every model with ``[...]`` values or a bare number; models
without values count as zero. Measurements are computed with the exact forward model
(:class:`~machinedsl.kinematics.exact.ExactModel`, not the first-order one), then every measured
line gets an unknown instrument offset (per measured component; for readings along u the
instrument's reference position and the zero of its reading), then Gaussian noise.

Plans (what a metrologist would measure) are the entries of :data:`PLAN_REGISTRY`: a plan is one
:class:`Plan` there (its name, its help text, the function that lays out its rows, whether its rows
carry time) and nothing else; ``simulate --plan`` and its help are built from that registry.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.kinematics.exact import ExactModel
from machinedsl.measure.readings import Truth, reading
from machinedsl.measure.readings.errors import MEASURED
from machinedsl.model import Machine

#: standard deviation of the simulated instrument offsets, µm
OFFSET_SIZE = 10.0


@dataclass(frozen=True)
class PlanOptions:
    """Plan settings: ``points`` per axis / line / circle, ``runs``, ``duration`` (s), ``axis``, ``radius``."""

    points: int | None = None
    runs: int = 5
    duration: float = 3600.0
    axis: str | None = None
    radius: float | None = None
    registered: bool = False
    reading: str | None = None  # the reading kind to simulate at the plan's poses (None: the plan's own readings)


@dataclass(frozen=True)
class PlanRows:
    """What a plan measures: inputs per row, which components (mask (n, 6)) or a direction u (n, 3)."""

    inputs: dict[str, np.ndarray]
    mask: np.ndarray
    u: np.ndarray | None
    line: np.ndarray
    run: np.ndarray
    directions: tuple[str, ...]


def _rest(machine: Machine, axis: str) -> float:
    joint = machine.axis(axis)
    if joint.range is None:
        return 0.0
    lo, hi = joint.range
    return 0.0 if lo <= 0 <= hi else 0.5 * (lo + hi)


def _span(machine: Machine, axis: str) -> tuple[float, float]:
    joint = machine.axis(axis)
    if joint.range is not None:
        return joint.range
    return (-180.0, 180.0) if joint.is_rotary else (-100.0, 100.0)


def _linear_axes(machine: Machine) -> list[str]:
    return [j.axis for j in machine.axes if j.is_linear]


def _base_inputs(machine: Machine, n: int) -> dict[str, np.ndarray]:
    return {a: np.full(n, _rest(machine, a)) for a in machine.axis_names}


def _components(n: int, names: tuple[str, ...]) -> np.ndarray:
    mask = np.zeros((n, 6), dtype=bool)
    for name in names:
        mask[:, MEASURED.index(name)] = True
    return mask


def _need_linear(machine: Machine, plan: str, count: int = 1) -> list[str]:
    axes = _linear_axes(machine)
    if len(axes) < count:
        raise MachineDSLError(f"plan {plan} needs {count} linear ax{'es' if count > 1 else 'is'}; {machine.name} "
                              f"has {len(axes)} — use --plan random")
    return axes


def plan_grid(machine: Machine, opt: PlanOptions, rng: np.random.Generator) -> PlanRows:
    axes = _need_linear(machine, "grid")
    k = opt.points or 5
    grids = np.meshgrid(*[np.linspace(*_span(machine, a), k) for a in axes], indexing="ij")
    n = grids[0].size
    inputs = _base_inputs(machine, n)
    for a, g in zip(axes, grids):
        inputs[a] = g.ravel()
    return PlanRows(inputs, _components(n, ("ex", "ey", "ez")), None, np.full(n, "grid", dtype=object),
                    np.full(n, "1", dtype=object), ())


def plan_random(machine: Machine, opt: PlanOptions, rng: np.random.Generator) -> PlanRows:
    n = opt.points or 200
    inputs = {a: rng.uniform(*_span(machine, a), n) for a in machine.axis_names}
    return PlanRows(inputs, _components(n, ("ex", "ey", "ez")), None, np.full(n, "random", dtype=object),
                    np.full(n, "1", dtype=object), ())


def measured_component(machine: Machine, axis: str) -> str:
    """ex, ey or ez: the workpiece-frame component along which a linear axis moves the tool."""
    exact = ExactModel(machine)
    base = _base_inputs(machine, 2)
    base[axis] = base[axis] + np.array([0.0, 1.0])
    base.update({s.name: np.full(2, s.reference) for s in machine.sensors})  # the nominal machine: any temperature
    p = exact.nominal_position(base)
    return MEASURED[int(np.argmax(np.abs(p[1] - p[0])))]


def irregular_targets(lo: float, hi: float, m: int, rng: np.random.Generator) -> np.ndarray:
    """ISO 230-2 targets: about evenly spread, each moved by a random part of a step (never regular)."""
    step = (hi - lo) / (m - 1)
    inner = lo + step * np.arange(m) + rng.uniform(-0.35, 0.35, m) * step
    inner[0], inner[-1] = lo + 0.02 * step, hi - 0.02 * step
    return np.sort(np.clip(inner, lo, hi))


def plan_iso230_2(machine: Machine, opt: PlanOptions, rng: np.random.Generator) -> PlanRows:
    axes = [opt.axis] if opt.axis else _need_linear(machine, "iso230-2")
    if opt.axis and (opt.axis not in machine.axis_names or not machine.axis(opt.axis).is_linear):
        raise MachineDSLError(f"--axis {opt.axis}: not a linear axis of {machine.name} "
                              f"({', '.join(_linear_axes(machine))})")
    m = opt.points or 11
    blocks = []
    for axis in axes:
        targets = irregular_targets(*_span(machine, axis), m, rng)
        component = measured_component(machine, axis)
        for run in range(1, opt.runs + 1):
            for direction, order in ((1.0, targets), (-1.0, targets[::-1])):
                blocks.append((axis, component, run, direction, order))
    n = sum(len(b[4]) for b in blocks)
    inputs = _base_inputs(machine, n)
    dirs = {f"dir_{a}": np.ones(n) for a in axes}
    mask = np.zeros((n, 6), dtype=bool)
    line = np.empty(n, dtype=object)
    run = np.empty(n, dtype=object)
    start = 0
    for axis, component, r, direction, order in blocks:
        s = slice(start, start + len(order))
        inputs[axis][s] = order
        dirs[f"dir_{axis}"][s] = direction
        mask[s, MEASURED.index(component)] = True
        line[s] = axis
        run[s] = str(r)
        start += len(order)
    inputs.update(dirs)
    return PlanRows(inputs, mask, None, line, run, tuple(axes))


def plan_diagonals(machine: Machine, opt: PlanOptions, rng: np.random.Generator) -> PlanRows:
    return diagonal_rows(machine, opt, ExactModel(machine))


def diagonal_rows(machine: Machine, opt: PlanOptions, exact: ExactModel) -> PlanRows:
    """The body diagonals of the linear-axis box, both ways, read along each (``exact``: the machine's model)."""
    axes = _need_linear(machine, "diagonals", 2)[:3]
    k = opt.points or 21
    spans = [_span(machine, a) for a in axes]
    corners = [np.array(c) for c in np.ndindex(*(2,) * len(axes)) if c[0] == 0]
    rows = []
    for number, c in enumerate(corners, start=1):
        start = np.array([spans[i][c[i]] for i in range(len(axes))])
        end = np.array([spans[i][1 - c[i]] for i in range(len(axes))])
        s = np.linspace(0.0, 1.0, k)
        path = start + s[:, None] * (end - start)
        for direction, order in ((1.0, path), (-1.0, path[::-1])):
            rows.append((number, direction, order, np.sign(end - start) * direction))
    n = sum(len(r[2]) for r in rows)
    inputs = _base_inputs(machine, n)
    dirs = {f"dir_{a}": np.ones(n) for a in axes}
    line = np.empty(n, dtype=object)
    run = np.empty(n, dtype=object)
    at = 0
    for number, direction, order, signs in rows:
        s = slice(at, at + len(order))
        for i, a in enumerate(axes):
            inputs[a][s] = order[:, i]
            dirs[f"dir_{a}"][s] = signs[i] if signs[i] != 0 else 1.0
        line[s] = f"diagonal {number}"
        run[s] = "forward" if direction > 0 else "backward"
        at += len(order)
    inputs.update(dirs)
    p = exact.nominal_position(inputs)
    u = np.zeros((n, 3))
    for number in {r[0] for r in rows}:
        sel = line == f"diagonal {number}"
        first = np.flatnonzero(sel)[0]
        d = p[first + k - 1] - p[first]
        u[sel] = d / np.linalg.norm(d)
    return PlanRows(inputs, np.zeros((n, 6), dtype=bool), u, line, run, tuple(axes))


def plan_circles(machine: Machine, opt: PlanOptions, rng: np.random.Generator) -> PlanRows:
    axes = _need_linear(machine, "circles", 2)[:3]
    pairs = [(axes[i], axes[(i + 1) % len(axes)]) for i in range(len(axes) if len(axes) > 2 else 1)]
    k = opt.points or 36
    exact = ExactModel(machine)
    blocks = []
    for a, b in pairs:
        (la, ha), (lb, hb) = _span(machine, a), _span(machine, b)
        radius = opt.radius or 0.4 * min(ha - la, hb - lb)
        ca, cb = 0.5 * (la + ha), 0.5 * (lb + hb)
        theta = 2 * np.pi * (np.arange(k) + 0.5) / k
        for sense in (1.0, -1.0):
            th = theta * sense
            blocks.append((a, b, ca + radius * np.cos(th), cb + radius * np.sin(th),
                           -np.sign(np.sin(th)) * sense, np.sign(np.cos(th)) * sense, (ca, cb), sense))
    n = sum(len(blk[2]) for blk in blocks)
    inputs = _base_inputs(machine, n)
    dirs = {f"dir_{a}": np.ones(n) for a in axes}
    line = np.empty(n, dtype=object)
    run = np.empty(n, dtype=object)
    centres = _base_inputs(machine, n)
    at = 0
    for a, b, qa, qb, da, db, (ca, cb), sense in blocks:
        s = slice(at, at + len(qa))
        inputs[a][s], inputs[b][s] = qa, qb
        centres[a][s], centres[b][s] = ca, cb
        dirs[f"dir_{a}"][s] = np.where(da == 0, 1.0, da)
        dirs[f"dir_{b}"][s] = np.where(db == 0, 1.0, db)
        line[s] = f"circle {a}{b}"
        run[s] = "ccw" if sense > 0 else "cw"
        at += len(qa)
    inputs.update(dirs)
    d = exact.nominal_position(inputs) - exact.nominal_position(centres)
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    return PlanRows(inputs, np.zeros((n, 6), dtype=bool), u, line, run, tuple(axes))


def plan_runs(machine: Machine, opt: PlanOptions, rng: np.random.Generator) -> PlanRows:
    axes = _need_linear(machine, "runs")
    k = opt.points or 3
    grids = np.meshgrid(*[np.linspace(*_span(machine, a), k) for a in axes], indexing="ij")
    m = grids[0].size
    n = m * opt.runs
    inputs = _base_inputs(machine, n)
    for a, g in zip(axes, grids):
        inputs[a] = np.tile(g.ravel(), opt.runs)
    run = np.repeat([str(r) for r in range(1, opt.runs + 1)], m).astype(object)
    return PlanRows(inputs, _components(n, ("ex", "ey", "ez")), None, np.full(n, "runs", dtype=object), run, ())


@dataclass(frozen=True)
class Plan:
    """One measurement plan: ``name`` (``--plan NAME``), ``help`` (what it measures, for ``simulate --help``),
    ``rows`` (lays out the rows), ``timed`` (rows carry a time column ``t``; the others are one moment) and
    ``over_duration`` (the rows are spread over ``--duration`` seconds rather than 2 s apart)."""

    name: str
    help: str
    rows: Callable[[Machine, PlanOptions, np.random.Generator], PlanRows]
    timed: bool = False
    over_duration: bool = False


PLAN_REGISTRY: dict[str, Plan] = {plan.name: plan for plan in (
    Plan("grid", "laser tracker on a 3-D grid over the linear axes (rotary axes at 0): ex, ey, ez. --points per "
                 "axis (5). One line: one zero offset per component.", plan_grid),
    Plan("iso230-2", "ISO 230-2 bidirectional positioning lines along each linear axis (--axis one): irregular "
                     "targets (--points, 11), --runs runs (5) each way, one component per line (the axis's own "
                     "direction); columns dir_<AXIS>, run, line, t.", plan_iso230_2, timed=True),
    Plan("diagonals", "ISO 230-6 body diagonals of the linear-axis box, both ways: readings e along ux, uy, uz "
                      "(--points per diagonal, 21). Each diagonal is a line.", plan_diagonals),
    Plan("circles", "ballbar circles in each plane of two linear axes, CCW then CW (--points per circle, 36; "
                    "--radius, 40 % of the shorter stroke): radial readings e along u, dir_ from the motion. Each "
                    "circle is a line (centre and length offsets).", plan_circles),
    Plan("random", "random poses of every axis over its range: ex, ey, ez (--points, 200).", plan_random),
    Plan("runs", "a small grid (--points per axis, 3) measured --runs times over --duration seconds (3600): drift "
                 "and thermal growth. Columns t and run.", plan_runs, timed=True, over_duration=True),
)}
PLANS = tuple(PLAN_REGISTRY)


def _times(n: int, opt: PlanOptions, plan: Plan) -> np.ndarray:
    """Seconds since the start: points measured one after the other over ``duration`` (or 2 s apart)."""
    if plan.over_duration or n < 2:
        return np.linspace(0.0, opt.duration, n) if n > 1 else np.zeros(n)
    return 2.0 * np.arange(n)


def _offsets(rows: PlanRows, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Per-row instrument offsets: (n, 6) for component rows, (n,) for readings along u."""
    n = len(rows.line)
    comp = np.zeros((n, 6))
    along = np.zeros(n)
    for line in dict.fromkeys(rows.line):
        sel = rows.line == line
        comp[sel] = rng.normal(0.0, OFFSET_SIZE, 6)
        if rows.u is not None:
            centre = rng.normal(0.0, OFFSET_SIZE, 3)
            along[sel] = -rows.u[sel] @ centre + rng.normal(0.0, OFFSET_SIZE)
    return comp, along


def simulate_csv(machine: Machine, plan: str, noise: float = 1.0, seed: int = 0,
                 options: PlanOptions | None = None, truth_name: str = "", temperatures=None) -> str:
    """CSV text of simulated measurements (see module docstring); ``noise`` σ in µm (µrad). ``temperatures`` (a
    :class:`machinedsl.measure.temperatures.Profile`, for a timed plan): the sensors' values at each row's time,
    inputs of the truth and written as one column per sensor."""
    if plan not in PLAN_REGISTRY:
        raise MachineDSLError(f"unknown plan {plan!r} — plans: {', '.join(PLANS)}")
    if noise < 0 or not np.isfinite(noise):
        raise MachineDSLError(f"--noise must be ≥ 0 (µm), not {noise:g}")
    opt = options or PlanOptions()
    if opt.points is not None and opt.points < 2:
        raise MachineDSLError("--points must be at least 2")
    if opt.runs < 1:
        raise MachineDSLError("--runs must be at least 1")
    rng = np.random.default_rng(seed)
    chosen = PLAN_REGISTRY[plan]
    rows = chosen.rows(machine, opt, rng)
    n = len(rows.line)
    t = _times(n, opt, chosen)
    inputs = dict(rows.inputs)
    if chosen.timed:
        inputs["t"] = t
    sensors: dict[str, np.ndarray] = {}
    if temperatures is not None:
        if not chosen.timed:
            raise MachineDSLError(f"--temperatures: plan {plan} has no times — use a timed plan "
                                  f"({', '.join(p.name for p in PLAN_REGISTRY.values() if p.timed)}) or --poses of "
                                  "a timed plan (machinedsl plan --iso230-3 TEST)")
        if opt.reading is not None:
            raise MachineDSLError("--temperatures with --reading: the temperature columns are written for the plan's "
                                  "own readings only")
        sensors = temperatures.at(t, tuple(f"plan {plan}, row {i + 1}" for i in range(n)))
        inputs.update(sensors)
    missing = [s for s in machine.sensor_names if s not in inputs]
    if missing:  # a plan that does not say the temperatures cannot simulate a machine that reads them
        raise MachineDSLError(f"plan {plan} gives no temperatures, and machine {machine.name} declares sensor"
                              f"{'s' if len(missing) > 1 else ''} {', '.join(missing)} — give their values over "
                              "time with --temperatures PROFILE.csv, or simulate a planned file whose columns give "
                              "them (--poses FILE; docs/thermal.md)")
    if opt.reading is not None:
        return _reading_csv(machine, plan, opt.reading, rows, inputs, rng, noise, seed, truth_name)
    errors = ExactModel(machine).error(inputs)
    comp_off, along_off = _offsets(rows, rng)
    if opt.registered:
        comp_off[:], along_off[:] = 0.0, 0.0
    out = io.StringIO()
    out.write(f"# units: length {machine.units.length}, angle {machine.units.angle}, error um, tilt urad\n")
    if opt.registered:
        out.write("# registered: yes\n")
    out.write(f"# simulated by machinedsl: plan {plan}, noise {noise:g} um, seed {seed}, truth {truth_name or machine.name}\n")
    timed = chosen.timed
    names = list(machine.axis_names) + [f"dir_{a}" for a in rows.directions] + (["t"] if timed else []) + ["run", "line"]
    if rows.u is None:
        measured = [c for k, c in enumerate(MEASURED) if rows.mask[:, k].any()]
        names += measured
    else:
        names += ["ux", "uy", "uz", "e"]
    out.write(",".join(names + list(sensors)) + "\n")
    noisy = rng.normal(0.0, noise, (n, 6)) if noise > 0 else np.zeros((n, 6))
    for i in range(n):
        cells = [_num(inputs[a][i]) for a in machine.axis_names]
        cells += [_num(inputs[f"dir_{a}"][i]) for a in rows.directions]
        cells += ([_num(t[i])] if timed else []) + [str(rows.run[i]), str(rows.line[i])]
        if rows.u is None:
            for c in measured:
                k = MEASURED.index(c)
                cells.append(_num(errors[i, k] + comp_off[i, k] + noisy[i, k]) if rows.mask[i, k] else "")
        else:
            u = rows.u[i]
            value = float(u @ errors[i, :3]) + along_off[i] + noisy[i, 0]
            cells += [_num(u[0]), _num(u[1]), _num(u[2]), _num(value)]
        cells += [_num(v[i]) for v in sensors.values()]
        out.write(",".join(cells) + "\n")
    return out.getvalue()


def _reading_csv(machine: Machine, plan: str, name: str, rows: PlanRows, inputs: dict[str, np.ndarray],
                 rng: np.random.Generator, noise: float, seed: int, truth_name: str) -> str:
    """CSV text of the readings of kind ``name`` (an installed :class:`~machinedsl.measure.readings.ReadingKind`) at
    the plan's poses: the kind simulates its own cells from the exact errors and nominal poses."""
    kind = reading(name)
    exact = ExactModel(machine)
    truth = Truth(exact.error(inputs), exact.poses(inputs, errors=False), inputs, np.asarray(rows.line),
                  float(machine.units.length_to_um))
    cells = kind.simulate(truth, rng, noise)
    out = io.StringIO()
    out.write(f"# units: length {machine.units.length}, angle {machine.units.angle}, error um, tilt urad\n")
    out.write(f"# simulated by machinedsl: plan {plan}, reading {name}, noise {noise:g} um, seed {seed}, "
              f"truth {truth_name or machine.name}\n")
    names = list(machine.axis_names) + [f"dir_{a}" for a in rows.directions]
    names += ["t"] if "t" in inputs else []
    names += list(machine.sensor_names)
    out.write(",".join(names + ["run", "line"] + list(cells)) + "\n")
    for i in range(len(rows.line)):
        row = [_num(inputs[c][i]) for c in names] + [str(rows.run[i]), str(rows.line[i])]
        row += [_num(v[i]) if np.isfinite(v[i]) else "" for v in cells.values()]
        out.write(",".join(row) + "\n")
    return out.getvalue()


def _num(value: float) -> str:
    value = float(value)
    return "0" if value == 0 else f"{value:.12g}"


def fill_poses_csv(machine: Machine, poses, noise: float = 1.0, seed: int = 0, truth_name: str = "",
                   temperatures=None) -> str:
    """A planned measurement file (:class:`machinedsl.measure.poses.Poses`) with its value cells filled from the truth
    ``machine``: the exact error, an unknown instrument offset per line (per component; for readings along u a
    reference position and a zero), Gaussian noise of each row's ``sigma`` (µm; ``noise`` where a row gives none).
    ``temperatures`` (a :class:`machinedsl.measure.temperatures.Profile`): the sensors' values at each row's ``t``,
    inputs of the truth and written in the sensors' columns (added after the others where the plan has none)."""
    if noise < 0 or not np.isfinite(noise):
        raise MachineDSLError(f"--noise must be ≥ 0 (µm), not {noise:g}")
    rng = np.random.default_rng(seed)
    n = poses.n_rows
    inputs = dict(poses.inputs)
    sensors: dict[str, np.ndarray] = {}
    if temperatures is not None:
        if "t" not in inputs:
            raise MachineDSLError(f"{poses.path}: no column t — --temperatures gives each reading the temperatures at "
                                  "its time: a timed plan (machinedsl plan --iso230-3 TEST)")
        given = [name for name in temperatures.values if name in inputs]
        if given:  # the plan's own readings and a profile: never one silently over the other
            raise MachineDSLError(f"{poses.path}: column {given[0]} gives the temperatures and so does "
                                  f"--temperatures {temperatures.path} — give them once (empty the column or leave "
                                  "out --temperatures)")
        sensors = temperatures.at(inputs["t"], poses.where)
        inputs.update(sensors)
    errors = ExactModel(machine).error(inputs)
    along_u = np.isfinite(poses.u[:, 0])
    comp = np.zeros((n, 6))
    along = np.zeros(n)
    for line in dict.fromkeys(poses.line):
        sel = poses.line == line
        comp[sel] = rng.normal(0.0, OFFSET_SIZE, 6)
        centre = rng.normal(0.0, OFFSET_SIZE, 3)
        along[sel] = -np.nan_to_num(poses.u[sel]) @ centre + rng.normal(0.0, OFFSET_SIZE)
    sigma = np.where(np.isfinite(poses.sigma), poses.sigma, noise)
    shake = rng.normal(0.0, 1.0, (n, 6)) * sigma[:, None]
    value = {c: errors[:, k] + comp[:, k] + shake[:, k] for k, c in enumerate(MEASURED)}
    value["e"] = np.einsum("ij,ij->i", np.nan_to_num(poses.u), errors[:, :3]) + along + shake[:, 0]
    out = io.StringIO()
    for c in poses.comments:
        if not c.lstrip().startswith("# planned"):
            out.write(c + "\n")
    out.write(f"# simulated by machinedsl: poses, noise {noise:g} um where no sigma, seed {seed}, "
              f"truth {truth_name or machine.name}\n")
    header = list(poses.header) + [s for s in sensors if s not in poses.header]
    out.write(",".join(header) + "\n")
    labels = {"line": poses.line, "run": poses.run}
    for i in range(n):
        cells = []
        for c in header:
            if c in sensors:
                cells.append(_num(sensors[c][i]))
            elif c in labels:
                cells.append(str(labels[c][i]))
            elif c in poses.inputs:
                cells.append(_num(poses.inputs[c][i]))
            elif c == "sigma":
                cells.append(_num(poses.sigma[i]) if np.isfinite(poses.sigma[i]) else "")
            elif c in ("ux", "uy", "uz"):
                cells.append(_num(poses.u[i, "xyz".index(c[1])]) if along_u[i] else "")
            elif c == "e":
                cells.append(_num(value["e"][i]) if along_u[i] else "")
            elif c in MEASURED:
                cells.append("" if along_u[i] else _num(value[c][i]))
            else:
                cells.append("")
        out.write(",".join(cells) + "\n")
    return out.getvalue()
