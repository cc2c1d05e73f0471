"""The independent reference (tests/reference.py) against the package: nominal poses and single error terms.

If these disagree, either the package or the reference misreads DESIGN.md §2; both are checked here once so that
every physics test built on the reference's data stands on a known base.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import reference as ref
from identify_helpers import reference_errors
from test_gen_common import scaled_values

from machinedsl.kinematics.exact import ExactModel
from machinedsl.language import extend, load_machine, parse_machine
from machinedsl.language.edit import errors_block, term_statement
from machinedsl.resources import machine_path

CASES = {"vmc3": ref.vmc3, "trt_gear5": ref.trt_gear5, "ca_head5": ref.ca_head5, "kr5": ref.kr5}


def _random_rows(machine: ref.Machine, n: int, seed: int) -> list[dict[str, float]]:
    rng = np.random.default_rng(seed)
    return [{a: float(rng.uniform(*machine.ranges[a])) for a in machine.axes} for _ in range(n)]


@pytest.mark.parametrize("name", sorted(CASES))
def test_nominal_pose_matches_the_package(name):
    machine = load_machine(machine_path(name))
    reference = CASES[name]()
    rows = _random_rows(reference, 20, 1)
    inputs = {a: np.array([r[a] for r in rows]) for a in reference.axes}
    package = ExactModel(machine).poses(inputs, errors=False)
    for k, row in enumerate(rows):
        np.testing.assert_allclose(ref.pose(reference, row), package[k], atol=1e-9)


def _geometry_only(name: str) -> str:
    """The shipped file without its error blocks (their unknown values would be zero anyway)."""
    text = machine_path(name).read_text()
    text = re.sub(r"\n\s*errors[^{]*\{[^}]*\}", "", text)
    return text


@pytest.mark.parametrize("name, term, small, axis", [
    ("vmc3", "EC0X", ref.Small(ec=35.0), "X"),        # location error of a workpiece-side linear axis
    ("vmc3", "EB0Z", ref.Small(eb=-20.0), "Z"),       # location error of a tool-side linear axis
    ("vmc3", "EXY", ref.Small(ex=7.0), "Y"),          # motion error (constant part) of a workpiece-side axis
    ("trt_gear5", "EY0C", ref.Small(ey=12.0), "C"),   # rotary offset on the workpiece side
    ("trt_gear5", "EB0A", ref.Small(eb=40.0), "A"),
    ("trt_gear5", "ECC", ref.Small(ec=25.0), "C"),    # rotary motion error
    ("ca_head5", "EA0A", ref.Small(ea=30.0), "A"),    # the swivel's zero, on the tool side
    ("ca_head5", "EB0C", ref.Small(eb=-25.0), "C"),   # tool-side rotary axis tilted
    ("ca_head5", "EYC", ref.Small(ey=9.0), "C"),      # tool-side rotary motion error
    ("kr5", "EA0A3", ref.Small(ea=300.0), "A3"),      # mid-chain robot joint (file units mm/deg)
    ("kr5", "EZ0A4", ref.Small(ez=150.0), "A4"),
])
def test_single_errors_follow_the_functional_convention(name, term, small, axis):
    text = _geometry_only(name)
    value = small.vector[np.flatnonzero(small.vector)[0]]
    if name == "kr5":  # kr5 states errors in mm and deg
        value = value * 1e-3 if term[1] in "XYZ" else np.degrees(value * 1e-6)
    machine = extend(parse_machine(text, f"{name}.machine"), [errors_block([term_statement(term, "=", float(value))])])
    reference = CASES[name]()
    rows = _random_rows(reference, 10, 2)
    inputs = {a: np.array([r[a] for r in rows]) for a in reference.axes}
    package = ExactModel(machine).error(inputs)
    is_motion = term[2] != "0"
    errors = (ref.Errors(motion={axis: lambda q, d, t: small}) if is_motion
              else ref.Errors(location={axis: small}))
    expected = ref.errors_at(reference, rows, errors)
    np.testing.assert_allclose(package, expected, atol=1e-6)


@pytest.mark.parametrize("name", ["ca_head5", "kr5", "vmc3"])  # trt_gear5's splines are not written out
def test_every_term_of_the_shipped_file_agrees_with_the_package(name):
    """All terms of the shipped file at once, turned into plain functions by ``reference_errors`` (what the
    hidden-effect and LinuxCNC tests measure with): random values within 50 µm / µrad per term, kr5 its own."""
    m = load_machine(machine_path(name))
    reference = CASES[name]()
    values = {} if name == "kr5" else scaled_values(m, np.random.default_rng(15))
    units = {"length_um": 1000.0, "tilt_urad": np.pi / 180 * 1e6} if name == "kr5" else {}  # kr5: mm and deg
    rows = _random_rows(reference, 10, 4)
    inputs = {a: np.array([r[a] for r in rows]) for a in reference.axes}
    expected = ref.errors_at(reference, rows, reference_errors(m, reference, values, **units))
    assert np.abs(expected).max() > 10  # the terms act
    np.testing.assert_allclose(ExactModel(m).error(inputs, values or None), expected, rtol=1e-9, atol=1e-6)
