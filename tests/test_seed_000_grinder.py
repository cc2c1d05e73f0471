"""Seed 000 (B2-K3032 grinder): TW matrices (eq. 2, 6, 7, 16–21), comprehensive error (eq. 22–23) in the tool
frame, and the compensation dosage J⁺·error (eq. 33–35).

Everything the paper prints is typed here from the text; machinedsl's results are compared with it symbolically.

Typos found and corrected (each is checked below: the corrected form equals the paper's own derivation,
eq. 22 with its eq. 18–21 and the TW of its eq. 7; the printed form does not):
  eq. 19, row 2: "0 1 0 z 0 x" repeats the z of eq. 18; the bed-to-tool transform (eq. 9) has no z: "0 1 0 0 0 x".
  eq. 23, row 1: the first "− sin(b)·δz(x)" is "− sin(b)·δz(c)" (δz(x) appears twice, δz(c) never);
                 "x·sin(b)·sin(c) − z·cos(b)·sin(c)·εx(c)" lacks its parentheses: (x sb sc − z cb sc)·εx(c);
                 "x·cos(c)·sin(b)·εy(c)" lacks "− z·cos(b)·cos(c)·εy(c)".
  eq. 23, row 2: p_cx·sin(c) is missing (row 1 has δx(c) + P_cx, row 2 only sin(c)·δx(c)).
  eq. 23, row 3: "− x·cos(b)·sin(c)·εy(c)" is "− (x·cos(b) + z·sin(b))·cos(c)·εy(c)"; p_cx·sin(b)·cos(c) is missing.
  eq. 23, row 4: "− cos(b)·sin(c)·δy(c) − sin(b)·δz(c)" are angular: "− cos(b)·sin(c)·εy(c) − sin(b)·εz(c)".
  eq. 23, row 5: "cos(c)·δy(c)" is "cos(c)·εy(c)".

Conventions (why machinedsl's terms are not the paper's symbols one to one):
  * The paper's B and C errors are differential motions of the rotating bodies (TW[M_b^t] = E6: the
    turntable frame after Rot(y, b)); ISO 230-7 and machinedsl express them in the stationary frame.
    The same physical error is the paper's vector turned by the axis angle: (EXB, EYB, EZB) = Ry(b)·(δx(b),
    δy(b), δz(b)), likewise the angular ones, and (EXC, EYC, EZC) = Rz(c)·(δx(c), δy(c), δz(c)) for the C
    spindle on the workpiece side (machinedsl's functional sign convention: C's errors are their effect on
    the tool relative to the part). The paper's position deviations p_bx, p_bz, p_cx are added to the
    rotating-frame δ's (eq. 15), so they turn with them.
  * The paper adds the squareness v_xz to ε_y(z) of the moving Z frame (eq. 15): a rotation about the
    carriage's current origin. machinedsl's EB0Z (ISO 230-1 squareness) turns the Z guideway about its
    reference (the frame before the motion). The two differ by a translation z·v_xz along x: the paper's
    v_xz is EB0Z = v_xz together with EXZ −= z·v_xz. (So the paper's "squareness" is, strictly, a constant
    pitch of the Z slide, which leaves the X–Z angle unchanged.)
"""

from __future__ import annotations

import numpy as np
import sympy as sp
from conftest import MACHINES

from machinedsl.compensate.robot import pose_difference
from machinedsl.kinematics.chain import axis_symbol
from machinedsl.kinematics.derive import derive, pose_jacobian, tw_matrices
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.kinematics.exact import ExactModel
from machinedsl.kinematics.transforms import differential_transform
from machinedsl.language import load_machine

GRINDER = MACHINES / "b2k3032_grinder.machine"
x, z, b, c = (axis_symbol(n) for n in "XZBC")
cb, sb, cc, sc = sp.cos(b), sp.sin(b), sp.cos(c), sp.sin(c)

# ---- the paper's matrices, typed ---------------------------------------------------------------------------
EQ6 = sp.Matrix([[cb * cc, sc, cc * sb, x * cc], [-cb * sc, cc, -sb * sc, -x * sc], [-sb, 0, cb, -z], [0, 0, 0, 1]])
EQ7 = EQ6  # M_c^t = M_w^t, as M_c^w = E4
EQ18 = sp.Matrix([
    [cb, 0, -sb, 0, x * sb - z * cb, 0],
    [0, 1, 0, z, 0, x],
    [sb, 0, cb, 0, -x * cb - z * sb, 0],
    [0, 0, 0, cb, 0, -sb],
    [0, 0, 0, 0, 1, 0],
    [0, 0, 0, sb, 0, cb],
])
EQ19_PRINTED = sp.Matrix([
    [cb, 0, -sb, 0, x * sb, 0],
    [0, 1, 0, z, 0, x],  # <- the z is the typo
    [sb, 0, cb, 0, -x * cb, 0],
    [0, 0, 0, cb, 0, -sb],
    [0, 0, 0, 0, 1, 0],
    [0, 0, 0, sb, 0, cb],
])
EQ19 = EQ19_PRINTED.copy()
EQ19[1, 3] = 0  # corrected
EQ20 = sp.Matrix([
    [cb, 0, -sb, 0, 0, 0],
    [0, 1, 0, 0, 0, 0],
    [sb, 0, cb, 0, 0, 0],
    [0, 0, 0, cb, 0, -sb],
    [0, 0, 0, 0, 1, 0],
    [0, 0, 0, sb, 0, cb],
])
EQ21 = sp.eye(6)


def is_zero(m) -> bool:
    return all(sp.simplify(e) == 0 for e in sp.Matrix(m))


def test_tw_matrices_are_the_papers_eq_16_to_21():
    tw = tw_matrices(load_machine(GRINDER))
    assert is_zero(tw["zslide"] - EQ18)  # eq. 18, TW[M_z^t]
    assert is_zero(tw["bed"] - EQ19)  # eq. 19, TW[M_o^t], corrected
    assert not is_zero(tw["bed"] - EQ19_PRINTED)  # the printed one is not a differential transform of eq. 9
    assert is_zero(tw["xslide"] - EQ20)  # eq. 20, TW[M_x^t]
    assert is_zero(tw["turntable"] - EQ21) and is_zero(tw["wheel"] - EQ21)  # eq. 21, TW[M_b^t] = E6
    # eq. 16 and 17 are printed only as blocks: they are eq. 2 applied to eq. 6 and eq. 7
    assert is_zero(tw["part"] - differential_transform(EQ6))
    assert is_zero(tw["spindle"] - differential_transform(EQ7))
    # and eq. 2 itself reproduces the printed eq. 18-20 from the tool poses of eq. 8-10
    eq8 = sp.Matrix([[cb, 0, sb, x], [0, 1, 0, 0], [-sb, 0, cb, -z], [0, 0, 0, 1]])
    assert is_zero(differential_transform(eq8) - EQ18)


# ---- eq. 22–23 ---------------------------------------------------------------------------------------------
def _s(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


KINDS = ("dx", "dy", "dz", "ex", "ey", "ez")  # δx, δy, δz, εx, εy, εz
P = {f"{k}{a}": _s(f"{k}{a}") for a in "xzbc" for k in KINDS}
v, pcx, pbx, pbz = _s("v"), _s("pcx"), _s("pbx"), _s("pbz")


def paper_derivation() -> sp.Matrix:
    """Eq. 22 summed: Σ TW[M_i^t] · error_i with eq. 15's error vectors, eq. 18–21 and eq. 2 of eq. 7."""
    err_x = sp.Matrix([P[k + "x"] for k in KINDS])
    err_z = sp.Matrix([P["dxz"], P["dyz"], P["dzz"], P["exz"], P["eyz"] + v, P["ezz"]])
    err_b = sp.Matrix([P["dxb"] + pbx, P["dyb"], P["dzb"] + pbz, P["exb"], P["eyb"], P["ezb"]])
    err_c = sp.Matrix([P["dxc"] + pcx, P["dyc"], P["dzc"], P["exc"], P["eyc"], P["ezc"]])
    return EQ20 * err_x + EQ18 * err_z + EQ21 * err_b + differential_transform(EQ7) * err_c


def eq23(corrected: bool) -> sp.Matrix:
    """Eq. 23 as printed, or with the slips listed in the module docstring corrected."""
    d = P
    fix = 1 if corrected else 0
    row1 = (cb * cc * (d["dxc"] + pcx) - cb * sc * d["dyc"] + d["dxb"]
            - sb * (d["dzc"] if corrected else d["dzx"])
            + ((x * sb * sc - z * cb * sc) * d["exc"] if corrected else x * sb * sc - z * cb * sc * d["exc"])
            - sb * d["dzz"] + (x * cc * sb - fix * z * cb * cc) * d["eyc"] + cb * d["dxz"] + pbx
            + (x * sb - z * cb) * (d["eyz"] + v) + cb * d["dxx"] - sb * d["dzx"])
    row2 = (sc * d["dxc"] + fix * sc * pcx + cc * d["dyc"] + z * cc * d["exc"] - z * sc * d["eyc"] + x * d["ezc"]
            + d["dyz"] + z * d["exz"] + x * d["ezz"] + d["dyx"] + d["dyb"])
    row3 = (cc * sb * d["dxc"] + fix * cc * sb * pcx + cb * d["dzc"] - (x * cb * sc + z * sb * sc) * d["exc"]
            - ((x * cb + z * sb) * cc if corrected else x * cb * sc) * d["eyc"] + sb * d["dxx"] + sb * d["dxz"]
            + cb * d["dzz"] - (x * cb + z * sb) * (d["eyz"] + v) + cb * d["dzx"] + d["dzb"] + pbz - sb * sc * d["dyc"])
    row4 = (cb * cc * d["exc"] - cb * sc * (d["eyc"] if corrected else d["dyc"])
            - sb * (d["ezc"] if corrected else d["dzc"]) + cb * d["exz"] - sb * d["ezz"] + cb * d["exx"]
            - sb * d["ezx"] + d["exb"])
    row5 = sc * d["exc"] + cc * (d["eyc"] if corrected else d["dyc"]) + d["eyz"] + v + d["eyx"] + d["eyb"]
    row6 = (cc * sb * d["exc"] - sb * sc * d["eyc"] + cb * d["ezc"] + sb * d["exz"] + cb * d["ezz"] + sb * d["exx"]
            + cb * d["ezx"] + d["ezb"])
    return sp.Matrix([row1, row2, row3, row4, row5, row6])


def test_corrected_eq_23_is_the_papers_own_derivation_and_the_printed_one_is_not():
    truth = paper_derivation()
    assert is_zero(eq23(corrected=True) - truth)
    printed = eq23(corrected=False) - truth
    wrong_rows = [i + 1 for i in range(6) if sp.simplify(printed[i]) != 0]
    assert wrong_rows == [1, 2, 3, 4, 5]  # row 6 is printed right


def machinedsl_values() -> dict[str, sp.Expr]:
    """The paper's symbols as machinedsl term values (see the conventions in the module docstring)."""
    ry = sp.Matrix([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = sp.Matrix([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    tb = ry * sp.Matrix([P["dxb"] + pbx, P["dyb"], P["dzb"] + pbz])
    rb = ry * sp.Matrix([P["exb"], P["eyb"], P["ezb"]])
    tc = rz * sp.Matrix([P["dxc"] + pcx, P["dyc"], P["dzc"]])
    rc = rz * sp.Matrix([P["exc"], P["eyc"], P["ezc"]])
    values: dict[str, sp.Expr] = {}
    for comp, kind in zip("XYZABC", KINDS):
        values[f"E{comp}X"] = P[kind + "x"]
        values[f"E{comp}Z"] = P[kind + "z"]
    for i, comp in enumerate("XYZ"):
        values[f"E{comp}B"], values[f"E{comp}C"] = tb[i], tc[i]
    for i, comp in enumerate("ABC"):
        values[f"E{comp}B"], values[f"E{comp}C"] = rb[i], rc[i]
    values["EB0Z"] = v
    values["EXZ"] = P["dxz"] - z * v  # the paper's v_xz sits at the moving Z frame
    values["EX0B"] = values["EZ0B"] = values["EX0C"] = sp.Integer(0)  # p's carried in the rotating δ's above
    return values


def test_derive_in_the_tool_frame_equals_eq_23_term_by_term():
    machine = load_machine(GRINDER)
    derivation = derive(machine, "tool")
    # a location error of a rotary axis acts where its motion errors do (the stationary frame)
    for loc, mot in (("EX0B", "EXB"), ("EZ0B", "EZB"), ("EX0C", "EXC")):
        assert all(sp.simplify(p - q) == 0 for p, q in zip(derivation.columns[loc], derivation.columns[mot]))
    values = machinedsl_values()
    assert set(values) == {t.name for t in machine.terms}
    ours = sp.Matrix([sum(derivation.columns[t][i] * values[t] for t in values) for i in range(6)])
    assert is_zero(ours - eq23(corrected=True))
    # term by term: each paper symbol's coefficient agrees
    for symbol in [*P.values(), v, pcx, pbx, pbz]:
        assert is_zero((ours - eq23(corrected=True)).diff(symbol)), symbol
    # and without the squareness re-mapping, EB0Z alone misses exactly the z·v_xz translation along x
    values["EXZ"] = P["dxz"]
    miss = sp.Matrix([sum(derivation.columns[t][i] * values[t] for t in values) for i in range(6)]) - eq23(True)
    assert is_zero(miss - EQ18[:, 0] * (z * v))


# ---- eq. 33–35: the compensation dosage --------------------------------------------------------------------
def test_compensation_dosage_removes_everything_the_axes_can_reach():
    """(dx, dz, db, dc) = J⁺ · error (eq. 35) with J = pose_jacobian (∂ pose / ∂ X, Z, B, C: eq. 34);
    commanding q − J⁺e leaves, to second order, only the part of e no axis can produce, (I − J J⁺) e."""
    machine = load_machine(GRINDER)
    order = list(machine.axis_names)  # pose_jacobian's columns: the machine's axis order (Z, C, X, B here)
    jac = sp.lambdify([axis_symbol(a) for a in order], pose_jacobian(machine), "numpy")
    first, exact = FirstOrderModel(machine), ExactModel(machine)
    rng = np.random.default_rng(4)
    for _ in range(12):
        inputs = {"X": rng.uniform(0.02, 0.35), "Z": rng.uniform(0.1, 1.4), "B": rng.uniform(-1, 1), "C": rng.uniform(0, 6.2)}
        e = first.error(inputs) * 1e-6  # m and rad, workpiece frame: the units of pose_jacobian's rows
        j = np.asarray(jac(*(inputs[a] for a in order)), dtype=float)
        assert j.shape == (6, 4)
        dosage = dict(zip(order, np.linalg.pinv(j) @ e))  # eq. 35: (dx, dz, db, dc)
        moved = {a: inputs[a] - dosage[a] for a in order}
        residual = pose_difference(exact.poses(moved), exact.poses(inputs, errors=False), 1e6) * 1e-6  # m, rad
        unreachable = e - j @ np.linalg.pinv(j) @ e  # (I − J J⁺) e
        # actual(q − d) − nominal(q) = nominal(q − d) − nominal(q) + e(q − d) ≈ −J d + e(q − d): the error is
        # met where the axes end up (EZZ reaches 0.7 mm with a slope of ~1e4 µm/m, so e(q − d) ≠ e(q) by ~1 %)
        predicted = unreachable + (first.error(moved) * 1e-6 - e)
        assert np.abs(residual - predicted).max() < 1e-4 * np.abs(e).max()
        assert np.linalg.norm(residual) < np.linalg.norm(unreachable) + 0.03 * np.linalg.norm(e)
        assert np.linalg.norm(residual) < 0.5 * np.linalg.norm(e)
        assert abs(dosage["X"] * 1e6) > 0.1  # a real correction, µm scale (not a vacuous test)
