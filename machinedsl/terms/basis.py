"""``basis(f1, f2, ...)``: a linear combination, with fitted coefficients, of expressions of several axes.

An error that one axis's position cannot describe — the sag of a robot's shoulder under the weight of the arm,
driven by A2 and A3 together — is a term ``EBA2 = basis(cos(A2), cos(A2 + A3))``: its value is
``c1 (cos A2 − 1) + c2 (cos(A2 + A3) − 1)``. Each argument is an expression of the machine's axis positions (in the
file's units) and params, with ``+ - * / ^``, ``sqrt``, ``abs`` and ``sin``, ``cos``, ``tan`` of angles in the file's
angle unit. Like every fitted model it vanishes at the reference: each function less its value with every axis at 0,
so constants stay in location errors.

Everything about the model is here: its parameters (one coefficient per function, in the term's unit per unit of
the function), that it is linear, which functions a code target must print (those the arguments use, read off the
bound expression), and that its arguments are axis expressions (``axis_expressions``: the language evaluates them
with the axes as symbols and hands them over as sympy expressions). It proposes nothing by itself; diagnose's robot
candidates (``machinedsl.identify.candidates_robot``) propose it with the gravity moment of an arm.
"""

from __future__ import annotations

import sympy as sp

from machinedsl.terms.base import AxisInfo, Basis, ModelArgumentError, TermModel, param_symbol
from machinedsl.terms.kinds import CandidateKind

#: the most functions one basis may combine
MAX_FUNCTIONS = 64
#: the kind of the deflection under gravity a serial arm's joint is proposed (a basis of the static gravity moment)
GRAVITY = CandidateKind("gravity", rank=2, listing=7)


class BasisModel(TermModel):
    name = "basis"
    signature = "basis(f1[, f2, ...])"
    summary = "linear combination of expressions of several axes (gravity sag, couplings), zero with every axis at 0"
    meaning = ("basis(f1, ..., fn) [c1..cn] = sum c_k (f_k - f_k(0)), f_k expressions of the axis positions "
               "(file units; sin, cos, tan of angles in the file's angle unit) and sensor values (their unit), "
               "f_k(0) its value with every axis at 0 and every sensor at 20 degC")
    axis_expressions = True
    kinds = (GRAVITY,)

    def bind(self, args: tuple[sp.Expr, ...], kwargs: dict[str, float], axis: AxisInfo) -> Basis:
        """``args``: the functions as sympy expressions in the real symbols of the axes and sensors (numbers are
        refused: a constant is a location error's business). Each is shifted to vanish at the reference: axes at 0,
        sensors at their reference temperature (``axis.references``)."""
        if not args:
            raise ModelArgumentError("basis needs at least one function of the axes", f"write {self.signature}, "
                                     "e.g. basis(cos(A2), cos(A2 + A3))")
        if len(args) > MAX_FUNCTIONS:
            raise ModelArgumentError(f"basis takes at most {MAX_FUNCTIONS} functions, got {len(args)}",
                                     "split it over several terms")
        self.expect((), kwargs, 0)
        shifted = []
        for k, f in enumerate(args, start=1):
            f = sp.sympify(f)
            if not f.free_symbols:
                raise ModelArgumentError(f"basis: function {k} depends on no axis",
                                         "each function is an expression of axis positions, e.g. cos(A2)")
            references = dict(axis.references)
            g = f - f.xreplace({s: sp.Rational(repr(references[s.name])) if s.name in references else sp.Integer(0)
                                for s in f.free_symbols})
            if g == 0:
                raise ModelArgumentError(f"basis: function {k} is a constant", "give a function that changes with "
                                         "the axes")
            shifted.append(g)
        expr = sp.Add(*[param_symbol(i) * g for i, g in enumerate(shifted)])
        names = tuple(f"c{k}" for k in range(1, len(args) + 1))
        axes = sorted({s.name for f in shifted for s in f.free_symbols})
        units = tuple(coefficient_unit(g, axis) for g in shifted)
        return Basis(self.name, names, units, expr,
                     description=f"sum_k c_k (f_k - f_k(0)) of {', '.join(axes)}")


def coefficient_unit(g: sp.Expr, axis: AxisInfo) -> str:
    """The unit of a function's coefficient: the term's unit per the function's unit (``um/mm/K`` for
    ``X * (T_bed - 20)``, a sensor counted by its deviation in K). A function's unit is read off its terms in the
    deviations of the sensors (each a product of powers of variables; a variable inside a function such as ``cos`` is
    taken as a number); where its terms' units differ, or a variable's unit is unknown, the term's unit is given, as
    for a function that is a pure number (``cos(A2) - 1``)."""
    known = dict(axis.variable_units)
    order = list(dict.fromkeys(known.values()))  # lengths and angles before K, as the machine lists them
    deviations = {s: s + sp.Rational(repr(v)) for s in g.free_symbols for n, v in axis.references if s.name == n}
    found = set()
    for term in sp.Add.make_args(sp.expand(g.xreplace(deviations))):
        powers: dict[str, sp.Expr] = {}
        for factor in sp.Mul.make_args(term):
            base, exponent = factor.as_base_exp()
            if isinstance(base, sp.Symbol) and exponent.is_number:
                if base.name not in known:
                    return axis.term_unit
                powers[known[base.name]] = powers.get(known[base.name], 0) + exponent
        if powers or not term.is_number:
            found.add(tuple(sorted(((u, p) for u, p in powers.items() if p != 0), key=lambda up: order.index(up[0]))))
    if len(found) != 1:
        return axis.term_unit
    text = axis.term_unit
    for unit, power in next(iter(found)):
        p = f"^{power}" if power not in (1, -1) else ""
        text += f"/{unit}{p}" if power > 0 else f"*{unit}{p.replace('-', '')}"
    return text
