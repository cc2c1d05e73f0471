"""Speed of fit on measured points in an instrument frame: 10⁵ values, four stations, 200 parameters (issue 13).

The machine is the one of ``fit_speed.py`` (three linear axes, 200 free parameters). Its tool points (errors
from the package's exact model, a few µm) are written in four instrument frames (a tracker placed four times:
metres away, turned about z, tilted by a fraction of a milliradian), 1 µm noise per coordinate, with a
``station`` column and ``# instrument: on part``; 8334 poses per station, 3 values each: 100 008 values.
``fit`` fits the machine and one placement per station (the placements moved and refitted until they settle).
Goal (issue 13): ≤ 3 s. Prints the fit's seconds, wall and CPU (reading the CSV apart), the load average beside it.

Run: OPENBLAS_NUM_THREADS=1 python benchmarks/fit_stations.py   (PROFILE=1 for a profile)
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cProfile  # noqa: E402
import pstats  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fit_speed import MODEL, _power  # noqa: E402

from machinedsl.identify.fit import fit  # noqa: E402
from machinedsl.kinematics.evaluate import FirstOrderModel  # noqa: E402
from machinedsl.kinematics.exact import ExactModel  # noqa: E402
from machinedsl.language import parse_machine, with_values  # noqa: E402
from machinedsl.measure import parse_measurements  # noqa: E402

POSES_PER_STATION = 8334
NOISE_MM = 1e-3


def _rotation(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


#: workpiece point = R · instrument point + t (mm)
STATIONS = {
    "s1": (_rotation((0, 0, 1), np.radians(30)) @ _rotation((1, 0, 0), 0.5e-3), np.array([2000.0, 300.0, -100.0])),
    "s2": (_rotation((0, 0, 1), np.radians(-45)) @ _rotation((0, 1, 0), 0.3e-3), np.array([-1500.0, 1200.0, 50.0])),
    "s3": (_rotation((0, 0, 1), np.radians(120)) @ _rotation((1, 1, 0), 0.2e-3), np.array([300.0, -2000.0, 200.0])),
    "s4": (_rotation((0, 0, 1), np.radians(200)) @ _rotation((0, 1, 1), 0.4e-3), np.array([-800.0, -900.0, 0.0])),
}


def points_csv(model, values: dict) -> str:
    """The tool points of ``model`` with ``values`` in the four stations' frames, as a points file."""
    rng = np.random.default_rng(1)
    truth = ExactModel(with_values(model, values))
    lines = ["# instrument: on part", "X,Y,Z,station,x,y,z"]
    for station, (rot, shift) in STATIONS.items():
        q = {j.axis: rng.uniform(*j.range, POSES_PER_STATION) for j in model.axes}
        p = truth.poses(q)[:, :3, 3]
        local = (p - shift) @ rot + rng.normal(0.0, NOISE_MM, p.shape)  # Rᵀ (p − t), row-wise
        for k in range(POSES_PER_STATION):
            cells = [repr(float(v)) for v in (q["X"][k], q["Y"][k], q["Z"][k])] + [station]
            lines.append(",".join(cells + [repr(float(v)) for v in local[k]]))
    return "\n".join(lines) + "\n"


def main() -> None:
    t0 = time.perf_counter()
    model = parse_machine(MODEL, "bench.machine")
    n_free = sum(p.value is None for p in model.parameters)
    rng = np.random.default_rng(0)
    values = {p.symbol: float(rng.normal(0, 0.5)) / 400.0 ** _power(p.unit) for p in model.parameters}
    meas = parse_measurements(points_csv(model, values), model, "stations.csv")
    first_order = FirstOrderModel(model)
    first_order.design_matrix({a: np.zeros(2) for a in model.axis_names})  # compile
    first_order.error({a: np.zeros(2) for a in model.axis_names})
    print(f"setup (parse, derive, compile, simulate and write {4 * POSES_PER_STATION} points, read CSV): "
          f"{time.perf_counter() - t0:.2f} s")
    prof = cProfile.Profile()
    if os.environ.get("PROFILE"):
        prof.enable()
    load = os.getloadavg()[0]
    t, cpu = time.perf_counter(), time.process_time()
    result = fit(model, meas, exact=False, first_order=first_order)
    t_fit, cpu_fit = time.perf_counter() - t, time.process_time() - cpu
    prof.disable()
    print(f"fit, {meas.n_values} values, {len(STATIONS)} stations, {n_free} parameters (linear, first order): "
          f"{t_fit:.2f} s ({cpu_fit:.2f} s CPU; goal <= 3 s; load average {load:.2f}) rms {result.rms_after:.3f} um, "
          f"rank {result.identifiability['rank']}/{n_free}")
    if os.environ.get("PROFILE"):
        pstats.Stats(prof).sort_stats(os.environ.get("SORT", "cumtime")).print_stats(25)


if __name__ == "__main__":
    main()
