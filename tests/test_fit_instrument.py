"""Issue 13 items 1-2: measured tool points in an instrument frame placed anywhere, one placement per station.

Data from tests/reference.py: a five-axis machine (trt_gear5's geometry) with location, squareness and scale errors,
measured by a tracker whose frame is 2 m away, turned 30° about z and tilted 0.5 mrad (and two more stations).
The same readings, put into the workpiece frame with the true placements, are the registered-frame fit.
"""

from __future__ import annotations

import numpy as np

from machinedsl.identify.fit import fit, placement_report
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.language import parse_machine
from machinedsl.measure import parse_measurements
from tests import reference as ref

MODEL = """machine trt5 "trt_gear5's geometry, location, squareness and scale errors" {
    units length mm, angle deg, error um, tilt urad
    base bed
    linear X: xtable on bed     along -x  range -300 .. 300
    rotary A: cradle on xtable  about +x  at (0, 0, 250) range -120 .. 30
    rotary C: rotab  on cradle  about +z  at (0, 0, 100) range -180 .. 180
    workpiece gear on rotab
    linear Y: column on bed     along +y  range -250 .. 250
    linear Z: head   on column  along +z  at (0, 0, 600) range -400 .. 0
    tool cutter on head at (0, 0, -150)
    errors A { EY0A = const; EZ0A = const; EB0A = const; EC0A = const }
    errors C { EX0C = const; EY0C = const; EA0C = const; EB0C = const; EC0C = const }
    errors { EC0X = const; EA0Z = const; EB0Z = const; EXX = poly(1); EYY = poly(1); EZZ = poly(1) }
}
"""
TRUTH = ref.Errors(
    location={"A": ref.Small(ey=12.0, ez=-8.0, eb=25.0, ec=-15.0), "C": ref.Small(ex=6.0, ey=-9.0, ea=18.0, eb=-11.0),
              "X": ref.Small(ec=30.0), "Z": ref.Small(ea=-20.0, eb=14.0)},
    motion={"X": lambda q, d, t: ref.Small(ex=0.01 * q), "Y": lambda q, d, t: ref.Small(ey=-0.008 * q),
            "Z": lambda q, d, t: ref.Small(ez=0.006 * q)})
#: instrument placements: workpiece point = R · instrument point + t (mm)
STATIONS = {
    "s1": ref.trans((2000.0, 300.0, -100.0)) @ ref.rot((0, 0, 1), np.radians(30)) @ ref.rot((1, 0, 0), 0.5e-3),
    "s2": ref.trans((-1500.0, 1200.0, 50.0)) @ ref.rot((0, 0, 1), np.radians(-45)) @ ref.rot((0, 1, 0), 0.3e-3),
    "s3": ref.trans((300.0, -2000.0, 200.0)) @ ref.rot((0, 0, 1), np.radians(120)) @ ref.rot((1, 1, 0), 0.2e-3),
}
AXES = ("X", "Y", "Z", "A", "C")
NOISE_MM = 1e-3


def _readings(seed: int = 4):
    rng = np.random.default_rng(seed)
    machine = ref.trt_gear5()
    rows = []
    for station, placement in STATIONS.items():
        for _ in range(150):
            q = {a: float(rng.uniform(*machine.ranges[a])) for a in AXES}
            p = ref.pose(machine, q, TRUTH)[:3, 3]
            local = np.linalg.inv(placement) @ np.append(p, 1.0)
            rows.append((q, station, local[:3] + rng.normal(0.0, NOISE_MM, 3)))
    return rows


def _csv(rows, registered: bool) -> str:
    if registered:
        lines = ["# registered: yes", ",".join(AXES + ("x", "y", "z"))]
        for q, station, local in rows:
            p = (STATIONS[station] @ np.append(local, 1.0))[:3]
            lines.append(",".join(repr(float(v)) for v in [q[a] for a in AXES] + list(p)))
    else:
        lines = ["# instrument: on gear", ",".join(AXES + ("station", "x", "y", "z"))]
        for q, station, local in rows:
            lines.append(",".join([repr(float(q[a])) for a in AXES] + [station] + [repr(float(v)) for v in local]))
    return "\n".join(lines) + "\n"


def test_tracker_frame_anywhere_agrees_with_the_registered_fit():
    machine = parse_machine(MODEL, "trt5.machine")
    first_order = FirstOrderModel(machine)
    rows = _readings()
    free = fit(machine, parse_measurements(_csv(rows, False), machine, "tracker.csv"), first_order=first_order)
    registered = fit(machine, parse_measurements(_csv(rows, True), machine, "registered.csv"), first_order=first_order)

    by_name = {r.parameter.symbol: r for r in free.parameters}
    reg = {r.parameter.symbol: r for r in registered.parameters}
    # the zero offset of C turns the workpiece frame about its own z: it acts like the instrument's placement
    assert by_name["EC0C_v"].status == "aliased" and by_name["EC0C_v"].aliases == ("instrument placement",)
    compared = [s for s, r in by_name.items() if r.status == "fitted"]
    assert len(compared) >= 12
    for s in compared:
        r = by_name[s]
        assert abs(r.value - reg[s].value) <= r.std, (s, r.value, reg[s].value, r.std)
    assert free.rms_after < 1.1 * NOISE_MM / ref.UM  # µm: the noise, placements removed

    placements = placement_report(free)
    assert [p["station"] for p in placements] == list(STATIONS)
    for p in placements:
        true = STATIONS[p["station"]]
        fitted = ref.rot(np.radians(p["rotation_deg"]), np.linalg.norm(np.radians(p["rotation_deg"])))[:3, :3]
        d_rot = ref.rotvec(fitted @ true[:3, :3].T) / ref.URAD  # the relative turn, µrad
        d_t = (np.array(p["translation"]) - true[:3, 3]) * 1e3  # µm
        assert np.all(np.abs(d_t) <= 3 * np.array(p["std_translation_um"])), (p["station"], d_t, p)
        assert np.all(np.abs(d_rot) <= 3 * np.array(p["std_rotation_urad"])), (p["station"], d_rot, p)
        assert 0 < max(p["std_rotation_urad"]) < 2 and 0 < max(p["std_translation_um"]) < 5
