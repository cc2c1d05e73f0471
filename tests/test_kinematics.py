"""First-order error (adjoint method) against the exact chains, the sign convention, and the Jacobians."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from conftest import MACHINES

from machinedsl import load_machine, parse_machine
from machinedsl.kinematics.derive import derive, pose_jacobian
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.kinematics.exact import ExactModel
from machinedsl.kinematics.transforms import np_rotvec


def random_poses(machine, n, rng):
    inputs = {}
    for joint in machine.axes:
        lo, hi = joint.range or ((-180, 180) if joint.kind == "rotary" else (-200, 200))
        inputs[joint.axis] = rng.uniform(lo, hi, n)
    for axis in machine.direction_axes:
        inputs[f"dir_{axis}"] = rng.choice([-1.0, 1.0], n)
    if machine.uses_time:
        inputs["t"] = rng.uniform(0, 7200, n)
    return inputs


def unit_scaled_values(machine, inputs, size, rng):
    """Random parameter values such that every model contributes at most ``size`` µm or µrad."""
    model = FirstOrderModel(machine)
    zero = {p.symbol: 0.0 for p in machine.parameters}
    names = [t.name for t in machine.terms]
    per_um = {True: 1 / float(machine.units.error_to_um), False: 1 / float(machine.units.tilt_to_urad)}
    values = {}
    for p in machine.parameters:
        term = machine.term(p.term)
        if p.model == "sines":  # nonlinear: keep the frequency and phase, scale the amplitude only
            values[p.symbol] = rng.uniform(0.5, 2.0) if p.name[0] == "b" else rng.uniform(-1, 1)
            continue
        basis = np.abs(model.term_values(inputs, {**zero, p.symbol: 1.0})[..., names.index(p.term)]).max()
        values[p.symbol] = rng.uniform(-1, 1) * size * per_um[term.translational] / max(basis, 1e-300)
    for p in machine.parameters:
        if p.model == "sines" and p.name[0] == "a":
            values[p.symbol] *= size * per_um[machine.term(p.term).translational]
    return values


@pytest.mark.parametrize("name", ["vmc3", "ca_head5", "trt_gear5", "kr5"])
def test_first_order_equals_exact_to_second_order(name):
    machine = load_machine(MACHINES / f"{name}.machine")
    rng = np.random.default_rng(20261213)
    inputs = random_poses(machine, 200, rng)
    values = unit_scaled_values(machine, inputs, 0.25, rng)  # every model within ±0.25 µm or µrad
    first = FirstOrderModel(machine).error(inputs, values)
    exact = ExactModel(machine)
    truth = exact.error(inputs, values)
    scale = np.linalg.norm(truth, axis=-1)
    assert scale.min() > 0.05 and np.median(scale) > 0.3  # µm/µrad-sized errors, not zeros
    relative = np.linalg.norm(first - truth, axis=-1) / scale
    assert relative.max() < 1e-6, relative.max()
    # and the difference is of second order: a tenth of the errors, a hundredth of the difference
    small = {k: v / 10 for k, v in values.items() if not k.split("_")[-1].startswith(("b", "phi"))
             or machine.parameters[[p.symbol for p in machine.parameters].index(k)].model != "sines"}
    values_small = {**values, **small}
    d1 = np.abs(first - truth).max()
    d2 = np.abs(FirstOrderModel(machine).error(inputs, values_small) - exact.error(inputs, values_small)).max()
    assert d2 < d1 / 30, (d1, d2)


def test_grinder_first_order_with_the_papers_values():
    """The grinder's own (large) values: first order still agrees with the exact chain to second order."""
    machine = load_machine(MACHINES / "b2k3032_grinder.machine")
    inputs = random_poses(machine, 200, np.random.default_rng(3))
    first = FirstOrderModel(machine).error(inputs)
    truth = ExactModel(machine).error(inputs)
    worst_term = np.abs(FirstOrderModel(machine).term_values(inputs)).max()  # µm or µrad
    # second-order remainder: about (largest rotation in rad) × (largest error) — here 1e-3 × 1 mm scale
    assert np.abs(first - truth).max() < 1e-5 * worst_term * 100


# ---- the functional sign convention -------------------------------------------------------------
TABLE_X = """machine a { base bed
    linear X: table on bed along -x range -100 .. 100
    workpiece part on table at (0, 0, 20)
    tool tip on bed at (0, 0, 120)
    errors X { EXX = const; EYX = const; EZX = const; EAX = const; EBX = const; ECX = const }
    errors X { EA0X = const; EB0X = const; EC0X = const }
}"""
HEAD_X = """machine b { base bed
    linear X: slide on bed along +x range -100 .. 100
    tool tip on slide at (0, 0, 120)
    workpiece part on bed at (0, 0, 20)
    errors X { EXX = const; EYX = const; EZX = const; EAX = const; EBX = const; ECX = const }
    errors X { EA0X = const; EB0X = const; EC0X = const }
}"""
TABLE_C = """machine c { base bed
    rotary C: rt on bed about +z range -180 .. 180
    workpiece part on rt at (0, 0, 20)
    tool tip on bed at (30, 0, 120)
    errors C { EXC = const; EYC = const; EZC = const; EAC = const; EBC = const; ECC = const }
    errors C { EX0C = const; EY0C = const; EA0C = const; EB0C = const }
}"""
HEAD_C = """machine d { base bed
    rotary C: head on bed about -z range -180 .. 180
    tool tip on head at (30, 0, 120)
    workpiece part on bed at (0, 0, 20)
    errors C { EXC = const; EYC = const; EZC = const; EAC = const; EBC = const; ECC = const }
    errors C { EX0C = const; EY0C = const; EA0C = const; EB0C = const }
}"""


@pytest.mark.parametrize("work_text,tool_text", [(TABLE_X, HEAD_X), (TABLE_C, HEAD_C)])
def test_unit_terms_act_alike_on_either_side(work_text, tool_text):
    work, tool = parse_machine(work_text), parse_machine(tool_text)
    axis = work.axis_names[0]
    assert work.axis_side(axis) == "workpiece" and tool.axis_side(axis) == "tool"
    pose = {axis: np.array([0.0])}
    # both machines put the tool at the same place relative to the part at the reference pose
    assert np.allclose(ExactModel(work).nominal_position(pose), ExactModel(tool).nominal_position(pose))
    for term in work.terms:
        unit = {f"{term.name}_v": 1.0}
        e_work = ExactModel(work).error(pose, unit)[0]
        e_tool = ExactModel(tool).error(pose, unit)[0]
        assert np.abs(e_work).max() > 0.5, term.name  # every term has an effect here
        assert np.allclose(e_work, e_tool, atol=1e-6), (term.name, e_work, e_tool)
        assert np.allclose(FirstOrderModel(work).error(pose, unit)[0], e_work, atol=1e-6)
        assert np.allclose(FirstOrderModel(tool).error(pose, unit)[0], e_tool, atol=1e-6)


def test_exx_is_the_x_positioning_deviation_on_vmc3():
    machine = load_machine(MACHINES / "vmc3.machine")
    d = derive(machine)
    assert d.columns["EXX"] == (1, 0, 0, 0, 0, 0)
    rng = np.random.default_rng(1)
    inputs = random_poses(machine, 50, rng)
    values = {"EXX_a1": 3.0, "EXX_a2": -1.5, "EXX_a3": 0.7}
    exact = ExactModel(machine)
    exx = FirstOrderModel(machine).term_values(inputs, values)[..., 0]
    e = exact.error(inputs, values)
    assert np.allclose(e[:, 0], exx, atol=1e-9) and np.abs(exx).max() > 1
    assert np.allclose(e[:, 1:], 0, atol=1e-9)
    # positive EXX: the tool is further along +x than commanded, measured minus nominal
    assert np.all(np.sign(e[:, 0]) == np.sign(exx))


def test_ec0y_on_vmc3_has_no_effect_on_the_tool_tip():
    text = (MACHINES / "vmc3.machine").read_text()
    machine = parse_machine(text[: text.rindex("}")] + "errors { EC0Y = const }\n}\n")
    column = derive(machine).columns["EC0Y"]
    assert all(sp.simplify(c) == 0 for c in column[:3])  # position: identically zero
    assert column[3:] == (0, 0, 1)  # it turns the part about z: seen only by an orientation measurement
    inputs = random_poses(machine, 100, np.random.default_rng(2))
    e = ExactModel(machine).error(inputs, {"EC0Y_v": 50.0})
    assert np.abs(e[:, :3]).max() < 1e-9 and np.allclose(e[:, 5], 50.0)


# ---- Jacobians -------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["ca_head5", "trt_gear5", "kr5", "b2k3032_grinder"])
def test_pose_jacobian_matches_finite_differences(name):
    machine = load_machine(MACHINES / f"{name}.machine")
    inputs = random_poses(machine, 5, np.random.default_rng(4))
    args = [sp.Symbol(a, real=True) for a in machine.axis_names] + [sp.Symbol(p.name, real=True) for p in machine.params]
    jac = sp.lambdify(args, pose_jacobian(machine), "numpy")
    exact = ExactModel(machine)
    for k in range(5):
        pose = {a: inputs[a][k] for a in machine.axis_names}
        numeric = np.array(jac(*pose.values(), *(p.value for p in machine.params)), dtype=float)
        base = exact.poses(pose, errors=False)
        for j, axis in enumerate(machine.axis_names):
            h = 1e-6
            moved = exact.poses({**pose, axis: pose[axis] + h}, errors=False)
            dp = (moved[:3, 3] - base[:3, 3]) / h
            dw = np_rotvec(moved[:3, :3] @ base[:3, :3].T) / h
            assert np.allclose(numeric[:3, j], dp, atol=1e-4 * max(1, np.abs(dp).max())), (axis, numeric[:3, j], dp)
            assert np.allclose(numeric[3:, j], dw, atol=1e-6), (axis, numeric[3:, j], dw)


@pytest.mark.parametrize("name", ["trt_gear5", "b2k3032_grinder"])
def test_parameter_jacobian_matches_finite_differences(name):
    machine = load_machine(MACHINES / f"{name}.machine")
    rng = np.random.default_rng(5)
    inputs = random_poses(machine, 20, rng)
    values = {p.symbol: (p.value if p.value is not None else rng.normal()) for p in machine.parameters}
    model = FirstOrderModel(machine)
    design = model.design_matrix(inputs, values)
    base = model.error(inputs, values)
    for p in machine.parameters[:: max(1, len(machine.parameters) // 25)]:
        index = machine.parameters.index(p)
        h = 1e-6 * max(1.0, abs(values[p.symbol]))
        moved = model.error(inputs, {**values, p.symbol: values[p.symbol] + h})
        numeric = (moved - base) / h
        scale = max(1.0, np.abs(numeric).max())
        assert np.allclose(design[..., index], numeric, atol=1e-4 * scale), p.symbol


def test_symbolic_parameter_jacobian_agrees_with_the_numeric_one():
    machine = load_machine(MACHINES / "vmc3.machine")
    d = derive(machine)
    inputs = random_poses(machine, 3, np.random.default_rng(6))
    args = [sp.Symbol(a, real=True) for a in machine.axis_names] + [sp.Symbol("L", real=True)]
    fn = sp.lambdify(args, d.parameter_jacobian, "numpy")
    numeric = FirstOrderModel(machine).design_matrix(inputs)
    for k in range(3):
        symbolic = np.array(fn(*(inputs[a][k] for a in machine.axis_names), 120.0), dtype=float)
        assert np.allclose(symbolic, numeric[k])


def test_tool_frame_is_the_workpiece_frame_error_rotated():
    machine = load_machine(MACHINES / "ca_head5.machine")
    inputs = random_poses(machine, 20, np.random.default_rng(7))
    values = unit_scaled_values(machine, inputs, 5.0, np.random.default_rng(8))
    in_work = FirstOrderModel(machine, "workpiece").error(inputs, values)
    in_tool = FirstOrderModel(machine, "tool").error(inputs, values)
    rot = ExactModel(machine).poses(inputs, errors=False)[:, :3, :3]
    rt = np.swapaxes(rot, -1, -2)
    assert np.allclose(np.einsum("nij,nj->ni", rt, in_work[:, :3]), in_tool[:, :3], atol=1e-9)
    assert np.allclose(np.einsum("nij,nj->ni", rt, in_work[:, 3:]), in_tool[:, 3:], atol=1e-9)


def test_units_other_than_mm_deg_give_the_same_physics():
    mm = parse_machine("""machine a { base bed
        rotary C: rt on bed about +z range -180 .. 180
        workpiece p on rt
        linear X: s on bed along +x range 0 .. 500
        tool t on s at (0, 0, 100)
        errors { EA0C = 10; EXX = poly(1) [0.002] }
    }""")
    m_rad = parse_machine("""machine b { units length m, angle rad, error mm, tilt mrad
        base bed
        rotary C: rt on bed about +z range -pi .. pi
        workpiece p on rt
        linear X: s on bed along +x range 0 .. 0.5
        tool t on s at (0, 0, 0.1)
        errors { EA0C = 0.01; EXX = poly(1) [0.002] }
    }""")
    e1 = ExactModel(mm).error({"C": np.array([30.0]), "X": np.array([250.0])})
    e2 = ExactModel(m_rad).error({"C": np.array([np.pi / 6]), "X": np.array([0.25])})
    assert np.allclose(e1, e2, atol=1e-9)
    assert np.allclose(FirstOrderModel(mm).error({"C": 30.0, "X": 250.0}),
                       FirstOrderModel(m_rad).error({"C": np.pi / 6, "X": 0.25}), atol=1e-6)
