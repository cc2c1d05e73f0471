"""Closed-form first-order volumetric error by the adjoint (differential) method, and Jacobians.

For an error term acting at frame J with small transform [δ; ε] (docs/conventions.md, functional sign
convention), the tool tip moves relative to the workpiece by R_WJ (δ + ε × r) and turns by R_WJ ε,
where R_WJ is J's orientation in the workpiece frame W and r the tool tip in J. The error is the
sum of these columns times the term values: linear in the terms, built from products of nominal
transforms and cross products — never by differentiating the multiplied error chain (§7).

Units: term values in the file's error/tilt units; position error out in µm, orientation in µrad.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import sympy as sp

from machinedsl.kinematics.chain import Chains, axis_symbol
from machinedsl.kinematics.transforms import differential_transform
from machinedsl.model import ErrorTerm, JointKind, Machine, Side
from machinedsl.terms import DIRECTION, TIME

POSITION = ("ex", "ey", "ez")
ORIENTATION = ("ea", "eb", "ec")
COMPONENT_NAMES = POSITION + ORIENTATION
TIME_SYMBOL = sp.Symbol("t", real=True)


def direction_symbol(axis: str) -> sp.Symbol:
    return sp.Symbol(f"dir_{axis}", real=True)


def term_symbol(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def parameter_symbols(machine: Machine) -> dict[str, sp.Symbol]:
    """Symbols of the error-model parameters, by qualified name (``EXX_a1``)."""
    return {p.symbol: sp.Symbol(p.symbol, real=True) for p in machine.parameters}


def param_symbols(machine: Machine) -> dict[str, sp.Symbol]:
    """Symbols of the machine's named params (``L``)."""
    return {p.name: sp.Symbol(p.name, real=True) for p in machine.params}


def known_values(machine: Machine) -> dict[sp.Symbol, sp.Expr]:
    """Known error-model parameter values (from ``[...]`` or bare numbers) as exact numbers."""
    return {sp.Symbol(p.symbol, real=True): sp.nsimplify(p.value, rational=True)
            for p in machine.parameters if p.value is not None}


def sensor_symbol(name: str) -> sp.Symbol:
    """The symbol of a sensor's value (its declared unit, degC or K): a real symbol named after the sensor."""
    return sp.Symbol(name, real=True)


def variable_value(machine: Machine, name: str) -> sp.Expr:
    """What a model's placeholder ``Q`` stands for: an axis's position symbol, or for a sensor its deviation from
    the reference temperature (``T_spindle - 20`` for a degC sensor, exact; docs/thermal.md)."""
    if name in machine.sensor_names:
        return sensor_symbol(name) - sp.Rational(repr(machine.sensor(name).reference))
    return axis_symbol(name)


def term_value(machine: Machine, term: ErrorTerm) -> sp.Expr:
    """A term's value (file's error/tilt unit) in axis positions, dir_, t, sensor values and its parameter
    symbols."""
    symbols = parameter_symbols(machine)
    params = [p for p in machine.parameters if p.term == term.name]
    total = sp.Integer(0)
    for index, use in enumerate(term.models):
        own = [symbols[p.symbol] for p in params if p.model_index == index]
        total += use.basis.value(variable_value(machine, use.variable), direction_symbol(use.variable), TIME_SYMBOL,
                                 tuple(own))
    return total


@dataclass(frozen=True)
class Derivation:
    """The first-order error of a machine, in the workpiece frame (default) or the tool frame.

    ``columns[term]`` is the 6-vector (µm, µm, µm, µrad, µrad, µrad) that one unit of the term's
    value produces; ``error`` is Σ columns · term symbols.
    """

    machine: Machine
    frame: str
    nominal: sp.ImmutableMatrix
    columns: dict[str, tuple[sp.Expr, ...]]

    @cached_property
    def error(self) -> tuple[sp.Expr, ...]:
        total = [sp.Integer(0)] * 6
        for name, column in self.columns.items():
            s = term_symbol(name)
            total = [acc + c * s for acc, c in zip(total, column)]
        return tuple(total)

    @cached_property
    def term_values(self) -> dict[str, sp.Expr]:
        return {t.name: term_value(self.machine, t) for t in self.machine.terms}

    def error_in_parameters(self, known: bool = False) -> tuple[sp.Expr, ...]:
        """The error with every term replaced by its models; ``known=True`` also puts in known values."""
        values = self.term_values
        out = [sp.Integer(0)] * 6
        for name, column in self.columns.items():
            out = [acc + c * values[name] for acc, c in zip(out, column)]
        if known:
            kv = known_values(self.machine)
            out = [e.xreplace(kv) for e in out]
        return tuple(out)

    @cached_property
    def parameter_jacobian(self) -> sp.ImmutableMatrix:
        """6 × P: ∂error/∂parameter for every error-model parameter (machine.parameters order)."""
        symbols = parameter_symbols(self.machine)
        rows = [[sp.Integer(0)] * len(self.machine.parameters) for _ in range(6)]
        for j, p in enumerate(self.machine.parameters):
            term = self.machine.term(p.term)
            d = sp.diff(self.term_values[term.name], symbols[p.symbol])
            for i, c in enumerate(self.columns[term.name]):
                rows[i][j] = c * d
        return sp.ImmutableMatrix(rows)


def insertion_order(machine: Machine) -> list[tuple[str, bool]]:
    """Error insertions (axis or placed body, is_location) in the order of the serial chain from the workpiece to the
    tool.

    T_wt = T_bw⁻¹·T_bt: up the workpiece chain (deepest joint first; on each, the motion errors lie
    nearer the workpiece than the location errors), then down the tool chain (location, then motion).
    """
    placed = {t.axis for t in machine.terms if t.placement}  # only those with errors: the stage numbers stay

    def sites(chain, side: Side, axis_order: tuple[bool, ...]) -> list[tuple[str, bool]]:
        out = []
        for j in chain:
            if machine.side(j.body) is not side:
                continue
            if j.is_axis:
                out += [(j.axis, loc) for loc in axis_order]
            elif j.body in placed:
                out.append((j.body, True))  # a fixed placement's errors (EX0tip): location only
        return out

    order = sites(reversed(machine.chain_to(machine.workpiece)), Side.WORKPIECE, (False, True))
    return order + sites(machine.chain_to(machine.tool), Side.TOOL, (True, False))


def second_order_stages(derivation: Derivation, prefix: str = "_g") -> tuple[dict[str, sp.Expr], tuple[sp.Expr, ...]]:
    """The second-order part of the error, staged: per insertion g, named values of its first-order effect
    (``{prefix}{g}_dp{i}``, ``_w{i}`` in rad, ``_r{i}`` = Δp − d, in the term symbols), and the six
    second-order components written in those names. Workpiece frame only.

    Each insertion g acts on a point x of W as x -> x + d_g + ω_g × (x − p_g) + ½ ω_g × (ω_g × (x − p_g)), and
    they compose along the serial chain W -> T (g before h: g nearer the workpiece). With Δp_g and ω_g the
    first-order effect of g and d_g its translational part, the remainder is
        position:    Σ_{g<h} ω_g × Δp_h + ½ Σ_g ω_g × (Δp_g − d_g)
        orientation: ½ Σ_{g<h} ω_g × ω_h                     (Baker–Campbell–Hausdorff)
    with ω in rad. This is what the exact chain adds at second order; the third order remains.
    """
    if derivation.frame != "workpiece":
        raise ValueError("the second-order terms are derived in the workpiece frame")
    machine = derivation.machine
    stages: dict[str, sp.Expr] = {}

    def staged(name: str, expr: sp.Expr) -> sp.Expr:
        if expr == 0:
            return sp.Integer(0)
        stages[name] = expr
        return sp.Symbol(name, real=True)

    position, orientation = sp.zeros(3, 1), sp.zeros(3, 1)
    first = sp.zeros(3, 1)  # Σ Δp_g: the first-order position error, in the staged names
    outer = sp.zeros(3, 1)  # Σ ω_g over the groups before h
    for g, key in enumerate(insertion_order(machine)):
        terms = [t for t in machine.terms if (t.axis, t.is_location) == key]
        if not terms:
            continue
        dp, d, w = sp.zeros(3, 1), sp.zeros(3, 1), sp.zeros(3, 1)
        for t in terms:
            col = derivation.columns[t.name]
            value = term_symbol(t.name)
            dp += sp.Matrix(col[:3]) * value
            w += sp.Matrix(col[3:]) * value / 10**6  # µrad -> rad
            if t.translational:
                d += sp.Matrix(col[:3]) * value
        r_s = sp.Matrix([staged(f"{prefix}{g}_r{i}", (dp - d)[i]) for i in range(3)])
        dp_s = sp.Matrix([staged(f"{prefix}{g}_dp{i}", d[i] + r_s[i]) for i in range(3)])
        w_s = sp.Matrix([staged(f"{prefix}{g}_w{i}", w[i]) for i in range(3)])
        first += dp_s
        position += outer.cross(dp_s) + w_s.cross(r_s) / 2
        orientation += outer.cross(w_s) * 10**6 / 2
        # the running sum is staged too, so each group adds a fixed number of operations
        outer = sp.Matrix([staged(f"{prefix}{g}_o{i}", outer[i] + w_s[i]) for i in range(3)])
    stages["__first_order__"] = tuple(first) + tuple(outer * 10**6)  # popped by the callers below
    return stages, tuple(position) + tuple(orientation)


def second_order_error(derivation: Derivation, prefix: str = "_g") -> tuple[dict[str, sp.Expr], tuple[sp.Expr, ...]]:
    """The error to second order, staged per insertion: (stages, six components in the staged names).

    The first-order part is Σ_g Δp_g and Σ_g ω_g of the same stages, so nothing is computed twice.
    """
    stages, correction = second_order_stages(derivation, prefix)
    first = stages.pop("__first_order__")
    return stages, tuple(f + c for f, c in zip(first, correction))


def derive(machine: Machine, frame: str = "workpiece", chains: Chains | None = None) -> Derivation:
    """The first-order error columns of every term of ``machine`` (frame: ``workpiece`` or ``tool``);
    ``chains``: the machine's symbolic frames, if already built."""
    if frame not in ("workpiece", "tool"):
        raise ValueError(f"frame must be 'workpiece' or 'tool', not {frame!r}")
    chains = chains or Chains(machine)
    units = machine.units
    f_err = units.error_to_um
    f_tilt = units.tilt_to_urad
    f_lever = units.tilt_to_urad * units.length_to_um / 10**6  # ε (tilt unit) × r (length unit) -> µm
    cache: dict[tuple[str, bool], tuple] = {}
    columns: dict[str, tuple[sp.Expr, ...]] = {}
    for term in machine.terms:
        if not machine.axis_side(term.axis).acts:
            columns[term.name] = (sp.Integer(0),) * 6  # carried by both chains (or neither): no effect
            continue
        key = (term.axis, term.is_location)
        if key not in cache:
            j = chains.insertion(term.axis, term.is_location)
            to_tool = chains.relative(j, chains.tool)
            r = to_tool[:3, 3]
            rot = to_tool[:3, :3].T if frame == "tool" else chains.relative(chains.workpiece, j)[:3, :3]
            cache[key] = (rot, r)
        rot, r = cache[key]
        i = term.index
        if term.translational:
            position = rot[:, i] * f_err
            orientation = sp.zeros(3, 1)
        else:
            unit = sp.zeros(3, 1)
            unit[i - 3] = 1
            position = rot * unit.cross(r) * f_lever
            orientation = rot[:, i - 3] * f_tilt
        columns[term.name] = tuple(position) + tuple(orientation)
    return Derivation(machine, frame, chains.nominal, columns)


def tw_matrices(machine: Machine) -> dict[str, sp.ImmutableMatrix]:
    """Per body, seed 000's TW[M_body^t]: maps a differential motion [d; δ] of the body's frame to the tool frame."""
    chains = Chains(machine)
    out = {}
    for joint in machine.joints:
        if machine.side(joint.body).acts or joint.kind is JointKind.BASE:
            tw = differential_transform(chains.relative(chains.body(joint.body), chains.tool))
            out[joint.body] = tw.applyfunc(tidy)
    return out


def tidy(expr: sp.Expr) -> sp.Expr:
    """Cancel sin² + cos² left by products of rotations (cheap: expand, sin² -> 1 - cos²); keep it if shorter."""
    if not expr.has(sp.sin):
        return expr
    expanded = sp.expand(expr)
    reduced = sp.expand(expanded.replace(
        lambda e: e.is_Pow and isinstance(e.base, sp.sin) and e.exp.is_Integer and e.exp >= 2,
        lambda e: (1 - sp.cos(e.base.args[0]) ** 2) ** (e.exp // 2) * e.base ** (e.exp % 2)))
    best = min((expr, sp.factor_terms(reduced)), key=sp.count_ops)
    return best


def pose_jacobian(machine: Machine, chains: Chains | None = None) -> sp.ImmutableMatrix:
    """6 × n_axes: ∂(tool position [file length unit], orientation [rad]) / ∂(axis position), workpiece frame.

    Position rows by differentiating the (small) nominal position; orientation rows from each rotary
    axis's direction in the workpiece frame (negative on the workpiece side, where the part turns).
    ``chains``: the machine's symbolic frames, if already built.
    """
    chains = chains or Chains(machine)
    position = chains.nominal[:3, 3]
    f = machine.units.angle_to_rad
    cols = []
    for joint in machine.axes:
        q = axis_symbol(joint.axis)
        dp = [sp.diff(c, q) for c in position]
        side = machine.side(joint.body)
        if joint.is_rotary and side.acts:
            j = chains.insertion(joint.axis, True)
            rot = chains.relative(chains.workpiece, j)[:3, :3]
            dw = list(rot * sp.Matrix(joint.direction) * f * (1 if side is Side.TOOL else -1))
        else:
            dw = [sp.Integer(0)] * 3
        cols.append(dp + dw)
    return sp.ImmutableMatrix(cols).T


__all__ = ["COMPONENT_NAMES", "DIRECTION", "Derivation", "ORIENTATION", "POSITION", "TIME", "TIME_SYMBOL", "derive",
           "direction_symbol", "insertion_order", "known_values", "param_symbols", "parameter_symbols", "pose_jacobian",
           "second_order_error", "second_order_stages", "term_symbol", "term_value", "tidy", "tw_matrices"]
