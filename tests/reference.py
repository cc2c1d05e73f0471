"""An independent reference for test data: plain numpy 4×4 transforms, sharing no code with machinedsl.

Physics tests must not check the package against itself, so their measured data come from here. A machine is
written out by hand (``vmc3()``, ``trt_gear5()``, ``ca_head5()``, ``kr5()`` below restate the shipped files), as two chains of
joints from the base: one to the tool, one to the workpiece. The rules are DESIGN.md §2, implemented again:

- a joint is ``P · L · Tr(q·u) · E(q)`` (linear) or ``P · L · E(q) · Rot(u, q)`` (rotary), with P = Trans(at)·Rot(turns);
- a small transform is the exact ``Tr(δ) · Rot(ε)`` (ε a rotation vector);
- on the workpiece chain, L and E enter as their inverses (the functional sign convention);
- the tool's pose relative to the workpiece is ``T_bw⁻¹ · T_bt``; the position error is measured minus nominal in
  the workpiece frame (µm), the orientation error ω (µrad) with ``R_actual = Rot(ω) · R_nominal``.

A named fixed placement (``fixed(at, name="tip")``) takes a constant location error ``Errors.location["tip"]`` right
after its placement. Errors are given as plain Python functions: ``Errors(location={"X": Small(ec=35)}, motion={"X": f})`` where
``f(q, direction, t)`` returns a :class:`Small` (µm, µrad) at the axis position q (mm or deg), the approach direction
(+1/-1) and the time t (s).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

UM = 1e-3  # mm per µm
URAD = 1e-6  # rad per µrad


# --- 4×4 building blocks -----------------------------------------------------------------------------------------

def trans(v) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = v
    return t


def rot(axis, angle_rad: float) -> np.ndarray:
    """Rotation by ``angle_rad`` about the unit ``axis`` (Rodrigues), as a 4×4."""
    u = np.asarray(axis, dtype=float)
    u = u / np.linalg.norm(u)
    k = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    r = np.eye(3) + np.sin(angle_rad) * k + (1 - np.cos(angle_rad)) * (k @ k)
    t = np.eye(4)
    t[:3, :3] = r
    return t


_AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}


def placement(at=(0.0, 0.0, 0.0), turns=()) -> np.ndarray:
    """Trans(at) · Rot(turn₁) · Rot(turn₂) …, turns as (``"x"|"y"|"z"``, degrees), intrinsic, in order."""
    t = trans(at)
    for name, deg in turns:
        t = t @ rot(_AXES[name], np.radians(deg))
    return t


def rotvec(r: np.ndarray) -> np.ndarray:
    """The rotation vector of a 3×3 rotation (small or not, below π)."""
    c = np.clip((np.trace(r) - 1) / 2, -1.0, 1.0)
    angle = np.arccos(c)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-6:
        return w / 2
    return w * angle / (2 * np.sin(angle))


@dataclass(frozen=True)
class Small:
    """A small displacement: translations (µm) and rotations (µrad) about x, y, z of the frame it acts in."""

    ex: float = 0.0
    ey: float = 0.0
    ez: float = 0.0
    ea: float = 0.0
    eb: float = 0.0
    ec: float = 0.0

    def __add__(self, other: Small) -> Small:
        return Small(*(a + b for a, b in zip(self.vector, other.vector)))

    @property
    def vector(self) -> np.ndarray:
        return np.array([self.ex, self.ey, self.ez, self.ea, self.eb, self.ec], dtype=float)

    def matrix(self) -> np.ndarray:
        """Exact Tr(δ)·Rot(ε) in mm and rad."""
        v = self.vector
        eps = v[3:] * URAD
        angle = np.linalg.norm(eps)
        r = rot(eps, angle) if angle > 0 else np.eye(4)
        return trans(v[:3] * UM) @ r


Motion = Callable[[float, float, float], Small]


#: a motion error that depends on every axis's position (a robot joint's deflection under the arm's weight)
Coupled = Callable[[Mapping[str, float]], Small]


@dataclass(frozen=True)
class Errors:
    """Errors by axis: constant location errors and motion errors as functions of (q, direction, t); ``coupled``:
    motion errors of an axis as functions of all axis positions (deg/mm by name), acting where its motion errors act
    (composed after them)."""

    location: Mapping[str, Small] = field(default_factory=dict)
    motion: Mapping[str, Motion] = field(default_factory=dict)
    coupled: Mapping[str, Coupled] = field(default_factory=dict)


NO_ERRORS = Errors()


@dataclass(frozen=True)
class Joint:
    """One step of a chain: a placement P, then (for an axis) the motion along/about the unit ``u``."""

    placement: np.ndarray
    axis: str | None = None  # None: a fixed placement
    kind: str = "fixed"  # "linear" (q in mm) | "rotary" (q in deg) | "fixed"
    u: tuple[float, float, float] = (0.0, 0.0, 1.0)
    name: str | None = None  # a fixed placement's body, for its location errors (Errors.location[name])


def linear(axis: str, u, at=(0, 0, 0), turns=()) -> Joint:
    return Joint(placement(at, turns), axis, "linear", tuple(u))


def rotary(axis: str, u, at=(0, 0, 0), turns=()) -> Joint:
    return Joint(placement(at, turns), axis, "rotary", tuple(u))


def fixed(at=(0, 0, 0), turns=(), name: str | None = None) -> Joint:
    """A fixed placement; with a ``name``, its location error ``Errors.location[name]`` acts right after it (P · L)."""
    return Joint(placement(at, turns), name=name)


@dataclass(frozen=True)
class Machine:
    """Two chains from the base: to the tool point, and to the workpiece frame."""

    tool: tuple[Joint, ...]
    workpiece: tuple[Joint, ...] = ()
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    @property
    def axes(self) -> list[str]:
        return [j.axis for j in self.tool + self.workpiece if j.axis is not None]


def _chain(joints, q: Mapping[str, float], errors: Errors, direction: Mapping[str, float], t: float,
           inverse: bool) -> np.ndarray:
    total = np.eye(4)
    for joint in joints:
        total = total @ joint.placement
        if joint.axis is None:
            placed = errors.location.get(joint.name) if joint.name is not None else None
            if placed is not None:
                total = total @ (np.linalg.inv(placed.matrix()) if inverse else placed.matrix())
            continue
        value = float(q[joint.axis])
        d = float(direction.get(joint.axis, 1.0))
        loc = errors.location.get(joint.axis)
        mot = errors.motion.get(joint.axis)
        lm = loc.matrix() if loc is not None else np.eye(4)
        em = mot(value, d, t).matrix() if mot is not None else np.eye(4)
        if joint.axis in errors.coupled:
            em = em @ errors.coupled[joint.axis](q).matrix()
        if inverse:
            lm, em = np.linalg.inv(lm), np.linalg.inv(em)
        u = np.asarray(joint.u, dtype=float)
        if joint.kind == "linear":
            total = total @ lm @ trans(value * u) @ em
        else:
            total = total @ lm @ em @ rot(u, np.radians(value))
    return total


def pose(machine: Machine, q: Mapping[str, float], errors: Errors = NO_ERRORS,
         direction: Mapping[str, float] | None = None, t: float = 0.0) -> np.ndarray:
    """T_wt: the tool's pose in the workpiece frame (mm), with the given errors."""
    direction = direction or {}
    bt = _chain(machine.tool, q, errors, direction, t, inverse=False)
    bw = _chain(machine.workpiece, q, errors, direction, t, inverse=True)
    return np.linalg.inv(bw) @ bt


def error(machine: Machine, q: Mapping[str, float], errors: Errors,
          direction: Mapping[str, float] | None = None, t: float = 0.0) -> np.ndarray:
    """(ex, ey, ez) µm and (ea, eb, ec) µrad: actual minus nominal, workpiece frame."""
    nominal = pose(machine, q, NO_ERRORS, direction, t)
    actual = pose(machine, q, errors, direction, t)
    position = (actual[:3, 3] - nominal[:3, 3]) / UM
    omega = rotvec(actual[:3, :3] @ nominal[:3, :3].T) / URAD
    return np.concatenate([position, omega])


def errors_at(machine: Machine, rows: list[Mapping[str, float]],
              errors: Errors | Callable[[Mapping[str, float]], Errors]) -> np.ndarray:
    """``error`` for each row of axis positions; a row may carry ``dir_<AXIS>`` and ``t``. Shape (n, 6).
    ``errors`` may be a function of the row (errors that follow its temperatures: ``row["T_spindle"]``)."""
    out = []
    for row in rows:
        direction = {k[4:]: v for k, v in row.items() if k.startswith("dir_")}
        own = errors(row) if callable(errors) else errors
        out.append(error(machine, row, own, direction, float(row.get("t", 0.0))))
    return np.array(out)


def legendre_shape(k: int, lo: float, hi: float) -> Callable[[float], float]:
    """P_k(s) − P_k(s₀) over [lo, hi] (s₀ at q = 0), written out with numpy's Legendre class."""
    p = np.polynomial.legendre.Legendre.basis(k)
    s0 = (-lo - hi) / (hi - lo)
    return lambda q: float(p((2 * q - lo - hi) / (hi - lo)) - p(s0))


# --- the shipped machines, restated by hand from machines/*.machine ----------------------------------------------

def vmc3(tool_length: float = 120.0) -> Machine:
    """machines/vmc3.machine: Y saddle on the bed carries the X table; Z head on the bed; tool L below the head."""
    return Machine(
        tool=(linear("Z", (0, 0, 1), at=(0, 0, 450)), fixed(at=(0, 0, -tool_length))),
        workpiece=(linear("Y", (0, -1, 0)), linear("X", (-1, 0, 0)), fixed(at=(0, 0, 80))),
        ranges={"X": (-400, 400), "Y": (-250, 250), "Z": (-350, 0)},
    )


def trt_gear5(tool_length: float = 150.0) -> Machine:
    """machines/trt_gear5.machine: X table carries the A cradle and the C rotary table; Y column carries Z."""
    return Machine(
        tool=(linear("Y", (0, 1, 0)), linear("Z", (0, 0, 1), at=(0, 0, 600)), fixed(at=(0, 0, -tool_length))),
        workpiece=(linear("X", (-1, 0, 0)), rotary("A", (1, 0, 0), at=(0, 0, 250)),
                   rotary("C", (0, 0, 1), at=(0, 0, 100))),
        ranges={"X": (-300, 300), "Y": (-250, 250), "Z": (-400, 0), "A": (-120, 30), "C": (-180, 180)},
    )


def ca_head5(tool_length: float = 100.0) -> Machine:
    """machines/ca_head5.machine: Y slide on the bed carries X and the part; Z on the bed carries C, then A."""
    return Machine(
        tool=(linear("Z", (0, 0, 1), at=(0, 0, 600)), rotary("C", (0, 0, 1)),
              rotary("A", (1, 0, 0), at=(0, 0, -150)), fixed(at=(0, 0, -tool_length))),
        workpiece=(linear("Y", (0, -1, 0)), linear("X", (-1, 0, 0))),
        ranges={"X": (-500, 500), "Y": (-300, 300), "Z": (-400, 0), "C": (-180, 180), "A": (-90, 90)},
    )


def kr5() -> Machine:
    """machines/kr5.machine: the KUKA KR5 of seed 001 (workpiece = the base), flange as the tool."""
    return Machine(
        tool=(
            rotary("A1", (0, 0, 1), at=(0, 0, 225), turns=[("x", 180)]),
            rotary("A2", (0, 0, 1), at=(180, 120, -175), turns=[("x", 90)]),
            rotary("A3", (0, 0, 1), at=(600, 0, -15), turns=[("z", -90)]),
            rotary("A4", (0, 0, 1), at=(120, 413.5, 135), turns=[("x", 90)]),
            rotary("A5", (0, 0, 1), at=(0, 0, -206.5), turns=[("x", -90)]),
            rotary("A6", (0, 0, 1), at=(0, 108.8, 0), turns=[("x", 90)]),
            fixed(at=(0, 0, -6.2), turns=[("y", 180)]),
        ),
        ranges={"A1": (-170, 170), "A2": (-190, 45), "A3": (-120, 156), "A4": (-185, 185), "A5": (-120, 120),
                "A6": (-350, 350)},
    )


def arm5() -> Machine:
    """A five-joint arm with a tilted wrist (written out here, no shipped file; the machine text is ``ARM5`` in
    tests/test_diagnose_robot.py): a turntable A1 about the vertical, shoulder A2 and elbow A3 about parallel
    horizontal axes, a forearm roll A4 along the forearm, and a wrist A5 tilted 60° from A4 (as on arms with
    angled wrists), the tool 150 mm out of A5."""
    return Machine(
        tool=(
            rotary("A1", (0, 0, 1), at=(0, 0, 300)),
            rotary("A2", (0, 0, 1), at=(100, 0, 150), turns=[("x", 90)]),
            rotary("A3", (0, 0, 1), at=(500, 0, 0)),
            rotary("A4", (0, 0, 1), at=(80, 0, 0), turns=[("y", 90)]),
            rotary("A5", (0, 0, 1), at=(0, 0, 400), turns=[("x", 60)]),
            fixed(at=(0, 40, 150)),
        ),
        ranges={"A1": (-170, 170), "A2": (-20, 160), "A3": (-150, 150), "A4": (-180, 180), "A5": (-120, 120)},
    )


def gravity_moments(machine: Machine, q: Mapping[str, float], masses: Mapping[int, tuple[float, float]],
                    payload: float = 0.0) -> dict[str, float]:
    """The static gravity moment about each joint's own axis (mass units × mm) of the nominal arm at ``q``: the
    body after joint k holds a point mass ``masses[k] = (m, f)`` at the fraction f of the way from joint k's axis
    origin to the next joint's (or the tool point), ``payload`` at the tool point; gravity along −z of the base.
    Written out from the frames of the chain: M_j = u_j · Σ_{k ≥ j} m_k (c_k − o_j) × g."""
    g = np.array([0.0, 0.0, -1.0])
    origins, axes, total = [], [], np.eye(4)
    for joint in machine.tool:
        total = total @ joint.placement
        if joint.axis is not None:
            origins.append(total[:3, 3].copy())
            axes.append(total[:3, :3] @ np.asarray(joint.u, dtype=float))
            total = total @ rot(joint.u, np.radians(float(q[joint.axis])))
    tip = total[:3, 3]
    ends = origins[1:] + [tip]
    points = [(m, origins[k] + f * (ends[k] - origins[k])) for k, (m, f) in masses.items()] + [(payload, tip)]
    names = [j.axis for j in machine.tool if j.axis is not None]
    out = {}
    for j, name in enumerate(names):
        beyond = [(m, c) for (k, (m, _)), (_, c) in zip(list(masses.items()) + [(len(names), (payload, 1.0))], points)
                  if k >= j]
        out[name] = float(axes[j] @ sum(m * np.cross(c - origins[j], g) for m, c in beyond))
    return out


def uniform_rods(machine: Machine) -> dict[int, tuple[float, float]]:
    """``gravity_moments``'s masses for an arm of uniform rods: the body after joint k weighs its length (mm, from
    joint k's axis origin to the next's or the tool point) at its midpoint."""
    zero = {a: 0.0 for a in machine.axes}
    origins, total = [], np.eye(4)
    for joint in machine.tool:
        total = total @ joint.placement
        if joint.axis is not None:
            origins.append(total[:3, 3].copy())
            total = total @ rot(joint.u, np.radians(zero[joint.axis]))
    ends = origins[1:] + [total[:3, 3]]
    return {k: (float(np.linalg.norm(e - o)), 0.5) for k, (o, e) in enumerate(zip(origins, ends))}


# --- measurement files -------------------------------------------------------------------------------------------

def csv_text(columns: list[str], rows: list[Mapping[str, float]], comments: list[str] = ()) -> str:
    """A measurement file's text: ``# comment`` lines, a header, one row per mapping (missing cells empty)."""
    lines = [f"# {c}" for c in comments] + [",".join(columns)]
    for row in rows:
        lines.append(",".join("" if row.get(c) is None else repr(float(row[c])) for c in columns))
    return "\n".join(lines) + "\n"


def write_csv(path, columns: list[str], rows: list[Mapping[str, float]], comments: list[str] = ()) -> None:
    """``csv_text`` written to ``path``."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(csv_text(columns, rows, comments))


# --- helpers for identification tests ----------------------------------------------------------------------------

def location_jacobian(machine: Machine, q: Mapping[str, float]) -> np.ndarray:
    """(6, 6·J): first-order tool error (µm, µrad) per unit (µm, µrad) of each location error (ex, ey, ez, ea, eb,
    ec of each axis of the tool chain, in chain order) for a machine whose workpiece frame is the base frame.

    DESIGN.md §2 written out: a location error inserted at frame J (after P, before the motion) moves the tool by
    R_J (δ + ε × r_J) and turns it by R_J ε, r_J the tool point in J.
    """
    if machine.workpiece:
        raise ValueError("location_jacobian: only for a workpiece frame equal to the base frame")
    frames, total = [], np.eye(4)
    for joint in machine.tool:
        total = total @ joint.placement
        if joint.axis is not None:
            frames.append(total.copy())
            u = np.asarray(joint.u, dtype=float)
            value = float(q[joint.axis])
            total = total @ (trans(value * u) if joint.kind == "linear" else rot(u, np.radians(value)))
    tip = total[:3, 3]
    out = np.zeros((6, 6 * len(frames)))
    for k, frame in enumerate(frames):
        r_j = frame[:3, :3].T @ (tip - frame[:3, 3]) / UM  # tool point in J, µm
        rot_j = frame[:3, :3]
        for i in range(3):
            e = np.zeros(3)
            e[i] = 1.0
            out[:3, 6 * k + i] = rot_j @ e
            out[:3, 6 * k + 3 + i] = rot_j @ np.cross(e, r_j) * URAD
            out[3:, 6 * k + 3 + i] = rot_j @ e
    return out


def gravity_sag(q: Mapping[str, float], size_um: float) -> np.ndarray:
    """A gravity-like sag of a robot's arm (µm, 6-vector with zero rotation): the tool drops in z by ``size_um``
    times the horizontal reach of the two arm links driven by A2 and A3 (cos A2 + 0.8 · sin(A2 + A3))."""
    a2, a3 = np.radians(q["A2"]), np.radians(q["A3"])
    return np.array([0.0, 0.0, -size_um * (np.cos(a2) + 0.8 * np.sin(a2 + a3)), 0.0, 0.0, 0.0])


# --- measurement plans written out (positions, directions, times) and their files ------------------------------

COMPONENTS = ("ex", "ey", "ez", "ea", "eb", "ec")


def grid_rows(ranges: Mapping[str, tuple[float, float]], points: int, line: str = "grid",
              measure: tuple[str, ...] = ("ex", "ey", "ez")) -> list[dict]:
    """Every combination of ``points`` evenly spaced positions per axis over its range (a tracker grid)."""
    names = list(ranges)
    axes = np.meshgrid(*[np.linspace(lo, hi, points) for lo, hi in ranges.values()], indexing="ij")
    return [{**{a: float(g.ravel()[i]) for a, g in zip(names, axes)}, "line": line, "measure": measure}
            for i in range(axes[0].size)]


def line_rows(ranges: Mapping[str, tuple[float, float]], axis: str, component: str, points: int, runs: int,
              rng: np.random.Generator, start_time: float = 0.0) -> list[dict]:
    """ISO 230-2 bidirectional runs along ``axis`` (the others at 0): irregular targets within 1 % of the ends,
    ``runs`` times forward then back, one component measured, 2 s per point, directions in ``dir_<AXIS>``."""
    lo, hi = ranges[axis]
    margin = 0.01 * (hi - lo)
    base = np.linspace(lo + margin, hi - margin, points)
    step = base[1] - base[0]
    targets = base + np.concatenate([[0.0], rng.uniform(-0.3, 0.3, points - 2) * step, [0.0]])
    rows, t = [], start_time
    for _ in range(runs):
        for direction, order in ((1.0, targets), (-1.0, targets[::-1])):
            for q in order:
                row = {a: 0.0 for a in ranges} | {axis: float(q), f"dir_{axis}": direction, "t": t,
                                                   "line": axis, "measure": (component,)}
                rows.append(row)
                t += 2.0
    return rows


def nominal_position(machine: Machine, q: Mapping[str, float]) -> np.ndarray:
    """The tool point in the workpiece frame (mm), without errors."""
    return pose(machine, q)[:3, 3]


def circle_rows(machine: Machine, axes: tuple[str, ...], points: int = 36) -> list[dict]:
    """Ballbar circles (ISO 230-4) in the plane of each pair of ``axes`` (Y X Z: YX, XZ, ZY; two axes: one plane),
    counter-clockwise then clockwise, ``points`` per circle at half steps from the first axis, radius 40 % of the
    shorter stroke around the strokes' middles, the other axes at 0. Each row carries the positions, the motion's
    ``dir_<AXIS>`` (+1 where it stands still), the circle as its ``line`` and ``u``, the unit vector from the
    circle's centre to the point (workpiece frame, nominal): the ballbar reads the error along it."""
    pairs = [(axes[i], axes[(i + 1) % len(axes)]) for i in range(len(axes) if len(axes) > 2 else 1)]
    theta = 2 * np.pi * (np.arange(points) + 0.5) / points
    rows = []
    for a, b in pairs:
        (la, ha), (lb, hb) = machine.ranges[a], machine.ranges[b]
        radius = 0.4 * min(ha - la, hb - lb)
        ca, cb = 0.5 * (la + ha), 0.5 * (lb + hb)
        centre = {x: 0.0 for x in machine.axes} | {a: ca, b: cb}
        middle = nominal_position(machine, centre)
        for sense in (1.0, -1.0):
            for th in theta * sense:
                q = centre | {a: ca + radius * np.cos(th), b: cb + radius * np.sin(th)}
                da, db = -np.sign(np.sin(th)) * sense, np.sign(np.cos(th)) * sense
                d = nominal_position(machine, q) - middle
                rows.append(q | {f"dir_{x}": 1.0 for x in axes} | {f"dir_{a}": da or 1.0, f"dir_{b}": db or 1.0,
                                                                   "line": f"circle {a}{b}", "u": d / np.linalg.norm(d)})
    return rows


def reading_csv(machine: Machine, rows: list[dict], errors: Errors, noise: float, seed: int, offset: float = 10.0,
                units: str = "units: length mm, angle deg, error um, tilt urad") -> str:
    """The file of readings along ``u`` (a ballbar, a laser along a diagonal) of ``rows`` on ``machine`` with
    ``errors``: e = u · (position error) (µm) plus, per line, the instrument's unknown reference position (σ =
    ``offset`` per component, read through u) and zero (σ = ``offset``), plus Gaussian noise (σ = ``noise``)."""
    rng = np.random.default_rng(seed)
    true = errors_at(machine, rows, errors)
    lines = list(dict.fromkeys(r["line"] for r in rows))
    zero = {line: (rng.normal(0.0, offset, 3), rng.normal(0.0, offset)) for line in lines}
    inputs = list(dict.fromkeys(k for r in rows for k in r if k not in ("line", "u")))
    out = []
    for r, e in zip(rows, true):
        u = np.asarray(r["u"], dtype=float)
        centre, length = zero[r["line"]]
        reading = float(u @ e[:3]) - float(u @ centre) + length + rng.normal(0.0, noise)
        out.append({k: r[k] for k in inputs} | {"ux": u[0], "uy": u[1], "uz": u[2], "e": reading})
    return _with_lines(inputs + ["ux", "uy", "uz", "e"], out, [r["line"] for r in rows], units)


def measurement_csv(machine: Machine, rows: list[dict], errors: Errors, noise: float, seed: int,
                    offset: float = 10.0, units: str = "units: length mm, angle deg, error um, tilt urad",
                    draw: Callable[[np.random.Generator, int], np.ndarray] | None = None) -> str:
    """The file a measurement of ``rows`` on ``machine`` with ``errors`` gives: the measured components (µm, µrad)
    plus Gaussian noise (σ = ``noise``) and an instrument offset per line and component (σ = ``offset``).
    ``draw(rng, 1)``: another noise per cell instead of the Gaussian (heavy tails, outliers)."""
    rng = np.random.default_rng(seed)
    true = errors_at(machine, rows, errors)
    lines = list(dict.fromkeys(r["line"] for r in rows))
    offsets = {line: rng.normal(0.0, offset, 6) for line in lines}
    measured = [c for c in COMPONENTS if any(c in r["measure"] for r in rows)]
    inputs = [k for k in rows[0] if k not in ("line", "measure")]
    inputs += [k for r in rows for k in r if k not in inputs and k not in ("line", "measure")]
    inputs = list(dict.fromkeys(inputs))
    out = []
    for r, e in zip(rows, true):
        cells = {k: r.get(k, 1.0 if k.startswith("dir_") else 0.0) for k in inputs}
        for c in measured:
            k = COMPONENTS.index(c)
            wobble = (rng.normal(0.0, noise) if draw is None else float(draw(rng, 1)[0])) if c in r["measure"] else 0.0
            cells[c] = e[k] + offsets[r["line"]][k] + wobble if c in r["measure"] else None
        out.append(cells)
    return _with_lines(inputs + measured, out, [r["line"] for r in rows], units)


def _with_lines(columns: list[str], cells: list[Mapping[str, float]], lines: list[str], units: str) -> str:
    """``csv_text`` of the numeric ``cells`` with a last, textual ``line`` column and the units comment."""
    header, *body = csv_text(columns, cells).rstrip("\n").split("\n")
    return "\n".join([f"# {units}", header + ",line", *(f"{b},{line}" for b, line in zip(body, lines))]) + "\n"
