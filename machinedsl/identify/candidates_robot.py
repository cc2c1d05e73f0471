"""diagnose's candidates for serial arms (robots): link lengths along a joint's own axis, and gravity sag.

A machine is a serial arm here when all its axes are rotary, carry the tool, and form one chain from the base
(each axis carried by the one before), at least ``MIN_JOINTS`` of them (kr5, an imported URDF arm). On such a chain:

- **link lengths.** A translation along a joint's own axis (``EZ0A3`` for an axis about +z) is the length of the link
  before it measured along that axis. On a machine tool's rotary table it only shifts the workpiece placement, and
  the candidate library never proposes it (DESIGN.md §2); downstream of an arm's first joint it turns with the joints
  before it, so it is a physical error. The first joint's is a placement offset of the whole arm, and stays out.
- **gravity.** Each joint bends under the weight of the links beyond it: a joint deflection about its own axis
  proportional to the static gravity moment about that axis, ``E<own><axis> += basis(M)``, M from the nominal
  geometry — every link a uniform rod from its joint's axis origin to the next's (the last to the tool point), its
  mass proportional to its length, gravity along −z of the base frame — scaled so that the largest |M| over the
  axis ranges is 1 (the fitted coefficient is then the deflection at the largest moment, in the term's unit).
  Joints whose moment stays zero (an axis along gravity) get none.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import sympy as sp

from machinedsl.language import ast
from machinedsl.language.edit import number
from machinedsl.model import Machine
from machinedsl.model.kinds import Side
from machinedsl.terms.call import ModelCall, Proposal

#: the fewest rotary joints in one chain that make a machine an arm
MIN_JOINTS = 4
#: a gravity moment whose largest value over the axis ranges is below this fraction of the arm's (mass × reach)
#: is zero (an axis along gravity, as a turntable's)
NO_MOMENT = 1e-9
#: significant digits of the gravity moment's coefficients in the proposed statement
DIGITS = 6
#: poses (uniform over the axis ranges, a fixed seed) over which the gravity moment's largest value is sought
SAMPLES = 4096


def serial_axes(machine: Machine) -> tuple[str, ...]:
    """The axes of a serial arm from the base outwards, or () when ``machine`` is not one."""
    axes = machine.axes
    if len(axes) < MIN_JOINTS or not all(j.is_rotary for j in axes):
        return ()
    chain = [j for j in machine.chain_to(machine.tool) if j.is_axis]
    if len(chain) != len(axes) or any(machine.axis_side(j.axis) is not Side.TOOL for j in chain):
        return ()
    return tuple(j.axis for j in chain)


def robot_proposals(machine: Machine) -> list[Proposal]:
    """The link-length and gravity candidates of a serial arm (none for any other machine)."""
    chain = serial_axes(machine)
    if not chain:
        return []
    present = {t.name for t in machine.terms}
    out = []
    for axis in chain[1:]:
        own = _own(machine, axis)
        term = f"E{'XYZ'[own]}0{axis}"
        if term not in present:
            out.append(Proposal(term, ModelCall("const"), "location error",
                                f"the link carrying {axis} is longer or shorter along the {axis} axis than nominal "
                                "(a link-length / joint-offset error of the arm)"))
    moments = gravity_moments(machine)
    for axis in chain:
        if axis not in moments:
            continue
        term = f"E{'ABC'[_own(machine, axis)]}{axis}"
        out.append(Proposal(term, ModelCall("basis", (moments[axis],)), "gravity",
                            f"{axis} deflects under the weight of the links beyond it (joint and gear compliance): "
                            "proportional to the static gravity moment about its axis, from the nominal geometry"))
    return out


def _own(machine: Machine, axis: str) -> int:
    d = [abs(float(c)) for c in machine.axis(axis).direction]
    return d.index(max(d))


def gravity_moments(machine: Machine) -> dict[str, ast.Expr]:
    """Per joint of a serial arm, its gravity moment (see the module's docstring) as an expression of the axes,
    written as the language writes it (``0.4 * cos(A2) + ...``); joints without a moment are left out."""
    return dict(_gravity_moments(machine))


@cache
def _gravity_moments(machine: Machine) -> tuple[tuple[str, ast.Expr], ...]:
    from machinedsl.kinematics.chain import Chains, axis_symbol

    chains = Chains(machine)
    chain = serial_axes(machine)
    origins, directions = [], []
    for axis in chain:
        pose = Chains.relative((), chains.insertion(axis, location=True))
        origins.append(pose[:3, 3])
        directions.append(pose[:3, :3] * sp.Matrix(machine.axis(axis).direction))
    tip = Chains.relative((), chains.tool)[:3, 3]
    ends = origins[1:] + [tip]
    zero = {axis_symbol(a): 0 for a in chain}
    lengths = [float(sp.sqrt(sum(c**2 for c in (e - o).xreplace(zero)))) for o, e in zip(origins, ends)]
    gravity = sp.Matrix([0, 0, -1])
    f = machine.units.angle_to_rad
    half_turn = float(sp.pi / f)
    ranges = np.array([machine.axis(a).range or (-half_turn, half_turn) for a in chain], dtype=float)
    grid = np.random.default_rng(0).uniform(ranges[:, 0], ranges[:, 1], (SAMPLES, len(chain)))
    symbols = [axis_symbol(a) for a in chain]
    scale = sum(lengths) ** 2
    out = []
    for j, axis in enumerate(chain):
        moment = sp.Integer(0)
        for k in range(j, len(chain)):
            centre = (origins[k] + ends[k]) / 2 - origins[j]
            moment += lengths[k] * directions[j].dot(centre.cross(gravity))
        # sin² = 1 − cos² of every angle, expanded: the Pythagorean pairs of the joints before j cancel (a
        # moment about a horizontal axis does not depend on the turntable's angle)
        moment = sp.expand(sp.expand(moment).xreplace(
            {sp.sin(axis_symbol(a) * f) ** 2: 1 - sp.cos(axis_symbol(a) * f) ** 2 for a in chain}))
        values = sp.lambdify(symbols, moment, "numpy")(*grid.T) if moment.free_symbols else np.array([float(moment)])
        largest = float(np.max(np.abs(np.broadcast_to(values, (len(grid),)))))
        if largest <= NO_MOMENT * scale or not moment.free_symbols:
            continue
        out.append((axis, expression_node(_rounded(moment / largest), f)))
    return tuple(out)


def _rounded(expr: sp.Expr) -> sp.Expr:
    """Every number of ``expr`` to ``DIGITS`` significant digits, terms below 1e-9 of the largest dropped."""
    parts = [t.as_independent(*t.free_symbols) for t in sp.Add.make_args(sp.expand(expr))]
    coeffs = [float(c) for c, _ in parts]
    big = max(abs(c) for c in coeffs)
    kept = [sp.Float(float(f"{c:.{DIGITS}g}")) * rest for c, (_, rest) in zip(coeffs, parts) if abs(c) > 1e-9 * big]
    return sp.Add(*kept)


def expression_node(expr: sp.Expr, angle_to_rad: sp.Expr) -> ast.Expr:
    """The syntax node of an expression of axis positions (sums, products, integer powers, numbers, axis symbols
    and sin/cos of angles, here in rad, written in the file's angle unit: ``angle_to_rad`` rad per unit)."""
    if expr.is_Number:
        return number(float(expr))
    if expr.is_Symbol:
        return ast.Ref(expr.name, ast.NOWHERE)
    if isinstance(expr, (sp.sin, sp.cos)):
        return ast.Call(type(expr).__name__, expression_node(sp.expand(expr.args[0] / angle_to_rad), angle_to_rad),
                        ast.NOWHERE)
    if expr.is_Add:
        terms = list(expr.as_ordered_terms())
        node = expression_node(terms[0], angle_to_rad)
        for t in terms[1:]:
            coeff, rest = t.as_coeff_Mul()
            if coeff.is_negative:
                node = ast.BinOp("-", node, expression_node(-t, angle_to_rad), ast.NOWHERE)
            else:
                node = ast.BinOp("+", node, expression_node(t, angle_to_rad), ast.NOWHERE)
        return node
    if expr.is_Mul:
        coeff, rest = expr.as_coeff_Mul()
        if coeff.is_negative:
            return ast.Neg(expression_node(-expr, angle_to_rad), ast.NOWHERE)
        factors = ([coeff] if coeff != 1 else []) + list(sp.Mul.make_args(rest))
        node = expression_node(factors[0], angle_to_rad)
        for fct in factors[1:]:
            node = ast.BinOp("*", node, expression_node(fct, angle_to_rad), ast.NOWHERE)
        return node
    if expr.is_Pow and expr.exp.is_Integer and expr.exp > 0:
        return ast.BinOp("^", expression_node(expr.base, angle_to_rad), number(int(expr.exp)), ast.NOWHERE)
    raise ValueError(f"cannot write {expr} as an axis expression")

