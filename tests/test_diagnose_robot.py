"""diagnose on serial arms: link lengths along a joint's own axis, and joint deflection under gravity.

Data from tests/reference.py (plain numpy 4×4 chains; the arms restated there, the gravity moment written out
from the chain's frames there), never from the package's simulator. Tracker-like data: the flange position
(ex, ey, ez) at random poses moving every joint, Gaussian noise, an unknown zero offset per component.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from machinedsl.identify.candidates import library
from machinedsl.identify.diagnose import diagnose
from machinedsl.identify.evaluate import evaluate
from machinedsl.identify.fit import fit
from machinedsl.language import extend, load_machine, parse_machine, with_values
from machinedsl.measure import parse_measurements
from tests import reference as ref
from tests.conftest import MACHINES

#: tests/reference.py's arm5(), as a machine file: the location errors declared are the joint zeros of A2, A3
ARM5 = """machine arm5 "five-joint arm, tilted wrist" {
    units length mm, angle deg, error um, tilt urad
    base base
    workpiece world on base
    rotary A1: link1 on base  about +z at (0, 0, 300)                  range -170 .. 170
    rotary A2: link2 on link1 about +z at (100, 0, 150) turn x 90      range -20 .. 160
    rotary A3: link3 on link2 about +z at (500, 0, 0)                  range -150 .. 150
    rotary A4: link4 on link3 about +z at (80, 0, 0)    turn y 90      range -180 .. 180
    rotary A5: link5 on link4 about +z at (0, 0, 400)   turn x 60      range -120 .. 120
    tool flange on link5 at (0, 40, 150)
    errors { EC0A2 = const; EC0A3 = const }
}
"""


def _kr5_model() -> str:
    """kr5's geometry in µm/µrad, with the joint zeros of A2..A5 to be fitted (what a robot calibration fits)."""
    text = (MACHINES / "kr5.machine").read_text()
    lines = [line for line in text.split("\n") if not line.strip().startswith(("errors", "#"))]
    body = "\n".join(lines).replace("units length mm, angle deg, error mm, tilt deg",
                                    "units length mm, angle deg, error um, tilt urad")
    return body[:body.rindex("}")] + "    errors { EC0A2 = const; EC0A3 = const; EC0A4 = const; EC0A5 = const }\n}\n"


def _poses(machine: ref.Machine, n: int, seed: int) -> list[dict[str, float]]:
    rng = np.random.default_rng(seed)
    return [{j: float(rng.uniform(*machine.ranges[j])) for j in machine.axes} for _ in range(n)]


def _csv(axes, poses, e: np.ndarray) -> str:
    lines = [",".join(list(axes) + ["ex", "ey", "ez"])]
    lines += [",".join(repr(float(v)) for v in [q[j] for j in axes] + list(row[:3])) for q, row in zip(poses, e)]
    return "\n".join(lines) + "\n"


def _measure(arm: ref.Machine, machine, poses, errors: ref.Errors, noise: float, seed: int, name: str):
    rng = np.random.default_rng(seed)
    e = ref.errors_at(arm, poses, errors) + rng.normal(0.0, noise, (len(poses), 6)) + rng.normal(0.0, 30.0, 6)
    return parse_measurements(_csv(arm.axes, poses, e), machine, name)


def test_link_length_along_a_mid_chain_joint_axis_is_named_and_fits_to_the_noise():
    # A4 rolls the forearm; its link is 150 µm long along its own axis. The wrist A5 is tilted 60° from A4, so
    # no other single term (across A5, along A5, ...) moves the tool the same way.
    noise = 5.0
    model = parse_machine(ARM5, "arm5.machine")
    arm = ref.arm5()
    truth = ref.Errors(location={"A2": ref.Small(ec=40.0), "A4": ref.Small(ez=150.0)})
    meas = _measure(arm, model, _poses(arm, 300, 1), truth, noise, 2, "arm5.csv")
    d = diagnose(model, meas)
    out = d.to_json()
    assert out["verdict"] == "missing effect"
    first = out["missing"][0]
    assert (first["term"], first["model"]) == ("EZ0A4", "const"), out["missing"][:3]
    assert "link" in first["cause"] and first["delta_bic"] < -100
    refit = fit(extend(model, [d.missing[0].candidate.statement]), meas)
    print(f"link length: rms {out['rms']:.1f} um -> refit {refit.rms_after:.2f} um (noise {noise})")
    assert refit.rms_after <= 1.25 * noise
    # the first joint's own-axis translation only lifts the whole arm: never proposed
    terms = {c["term"] for c in out["candidates"]} | {c["term"] for c in out["aliased"]}
    assert "EZ0A1" not in terms and {"EZ0A2", "EZ0A3", "EZ0A5"} <= terms


def test_gravity_sag_of_a2_and_a3_is_named_first_and_the_held_out_error_falls():
    # the true sag: each of A2 and A3 deflects by 300 µrad at A2's largest moment, the moment from masses that are
    # not the candidate's (a heavy upper arm, a 3 kg payload at the flange)
    model_text = _kr5_model()
    model = parse_machine(model_text, "kr5.machine")
    arm = ref.kr5()
    masses = {1: (12.0, 0.45), 2: (6.0, 0.4), 3: (2.0, 0.5), 4: (1.0, 0.5), 5: (0.3, 0.5)}
    largest = max(abs(ref.gravity_moments(arm, q, masses, 3.0)["A2"]) for q in _poses(arm, 500, 9))

    def sag(joint):
        return lambda q: ref.Small(ec=300.0 / largest * ref.gravity_moments(arm, q, masses, payload=3.0)[joint])

    truth = ref.Errors(location={"A2": ref.Small(ec=40.0)}, coupled={"A2": sag("A2"), "A3": sag("A3")})
    noise = 20.0
    meas = _measure(arm, model, _poses(arm, 400, 1), truth, noise, 2, "train.csv")
    held = _measure(arm, model, _poses(arm, 200, 3), truth, noise, 4, "held_out.csv")
    d = diagnose(model, meas)
    out = d.to_json()
    first = out["missing"][0]
    assert first["term"] in ("ECA2", "ECA3") and first["model"].startswith("basis("), out["missing"][:3]
    assert d.missing[0].candidate.kind == "gravity"
    assert {m["term"] for m in out["missing"][:2]} == {"ECA2", "ECA3"}, out["missing"][:3]
    # a once-per-turn wobble of the same joints is not what the data point to
    assert not any(m["model"].startswith("fourier") for m in out["missing"][:2])

    # the snippet, pasted before the closing brace, is the same machine as the structural edit
    added = extend(model, [d.missing[0].candidate.statement])
    pasted = model_text[:model_text.rindex("}")] + f"    {first['snippet']}\n}}\n"
    assert parse_machine(pasted, "kr5.machine").term(first["term"]) == added.term(first["term"])

    before, after = fit(model, meas), fit(added, meas)
    rms_before = evaluate(with_values(model, before.values()), [held]).files[0].rms
    rms_after = evaluate(with_values(added, after.values()), [held]).files[0].rms
    print(f"gravity: training rms {before.rms_after:.1f} -> {after.rms_after:.1f} um, held-out {rms_before:.1f} -> "
          f"{rms_after:.1f} um (noise {noise})")
    assert rms_after < 0.5 * rms_before


def test_machine_tools_get_no_robot_candidates():
    for name in ("vmc3", "trt_gear5", "ca_head5"):
        cands = library(load_machine(MACHINES / f"{name}.machine"))
        assert not any(c.kind == "gravity" or c.call.name == "basis" for c in cands), name
    kr5 = library(load_machine(MACHINES / "kr5.machine"))
    assert {c.term for c in kr5 if c.kind == "gravity"} == {"ECA2", "ECA3", "ECA4", "ECA5"}


def test_gravity_candidate_is_the_moment_of_uniform_rods_of_the_nominal_arm():
    """The candidate's function against the reference's moment of the same arm (every link a uniform rod, its mass
    its length): proportional at every pose, scaled so that its largest value over the ranges is about 1."""
    from machinedsl.identify.candidates_robot import gravity_moments
    from machinedsl.language.expressions import axis_expression

    for arm, machine in ((ref.kr5(), load_machine(MACHINES / "kr5.machine")), (ref.arm5(), parse_machine(ARM5))):
        moments = gravity_moments(machine)
        poses = _poses(arm, 300, 5)
        for joint, node in moments.items():
            f = axis_expression(node, {}, machine.axis_names, machine.units.angle_to_rad)
            symbols = sorted(f.free_symbols, key=lambda s: s.name)
            ours = sp.lambdify(symbols, f, "numpy")(*[np.array([q[s.name] for q in poses]) for s in symbols])
            theirs = np.array([ref.gravity_moments(arm, q, ref.uniform_rods(arm))[joint] for q in poses])
            ratio = np.dot(ours, theirs) / np.dot(theirs, theirs)
            assert np.abs(ours - ratio * theirs).max() < 2e-5 * np.abs(ours).max(), joint
            assert 0.8 < np.abs(ours).max() <= 1.0 + 1e-5, joint
        # no moment about a vertical turntable's axis, nor about the flange's own axis
        assert "A1" not in moments and ("A6" not in moments if "A6" in machine.axis_names else True)


def test_control_arm_without_hidden_effect_is_consistent_with_noise():
    noise = 5.0
    model = parse_machine(ARM5, "arm5.machine")
    arm = ref.arm5()
    meas = _measure(arm, model, _poses(arm, 300, 1), ref.Errors(location={"A2": ref.Small(ec=40.0)}), noise, 2,
                    "arm5.csv")
    out = diagnose(model, meas).to_json()
    assert out["verdict"] == "consistent with noise" and out["missing"] == [], out["missing"][:2]
    robot = [c for c in out["candidates"] if c["kind"] == "gravity" or c["term"] in ("EZ0A2", "EZ0A3", "EZ0A4")]
    assert len(robot) >= 4 and not any(c["significant"] for c in robot)
