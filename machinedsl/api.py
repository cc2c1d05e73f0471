"""The public Python API: what the command line does, as functions returning frozen results.

Every command of ``machinedsl`` is a thin layer over these functions (it parses its arguments, calls one of them and
prints ``result.lines()`` or, with ``--json``, ``result.to_dict()``). A tour: ``docs/api.md``.

Inputs are taken in whatever form is at hand:

* a machine: a :class:`~machinedsl.model.Machine`, a path to a ``.machine`` file, or the text of one;
* measurements: a path (or several, one instrument each), CSV text, :class:`~machinedsl.measure.Measurements`,
  or in-memory columns — a ``{column: values}`` mapping, a numpy structured array, a 2-D array with
  ``columns=[...]``, or a pandas DataFrame (pandas is not needed otherwise) — named and meaning what a file's
  columns do (docs/identify.md).

Errors are :class:`~machinedsl.errors.MachineDSLError` (bad machine files: its subclass
:class:`~machinedsl.errors.MachineFileError`) with the same located one-line messages the commands print.
Units: positions and deviations µm, angles µrad, axis positions in the machine's units, parameter values in
their own units (each result's field docs say which).

Heavy machinery (scipy, matplotlib, the fit) is imported when a function is called, not when this module is.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from machinedsl.errors import MachineDSLError
from machinedsl.inputs import columns_of, is_text, load, read_measurements
from machinedsl.language import parse_machine
from machinedsl.model import Machine

if TYPE_CHECKING:
    from machinedsl.results import (
        CheckReport,
        DeriveReport,
        DiagnoseReport,
        EvaluateReport,
        FitReport,
        GcodeReport,
        GenReport,
        IdentifyAxisReport,
        Iso2302Report,
        Iso2303Report,
        ModelsReport,
        PlanResult,
        PointsReport,
        ReportPage,
        SensitivityReport,
        SimulateReport,
        ThermalPlanReport,
        UrdfExport,
        UrdfImport,
    )

__all__ = ["check", "compensate_gcode", "compensate_points", "demo", "derive", "diagnose", "evaluate", "export_urdf",
           "extend", "fit", "fmt", "gen", "identify_axis", "import_urdf", "iso230_2", "iso230_3", "load", "models", "plan",
           "plans", "plan_iso230_3", "poses_gcode", "read_measurements", "report", "sensitivity", "simulate", "targets"]


# --- inputs -------------------------------------------------------------------------------------------------------

def _original(machine: Machine) -> str | None:
    """The machine file exactly as stored (line endings, BOM) when ``machine`` is that file unchanged, else None."""
    from machinedsl.identify.fitted_file import read_original
    from machinedsl.language import read_source

    path = Path(machine.path) if machine.path and not machine.path.startswith("<") else None
    try:
        if path is not None and path.is_file() and read_source(path) == machine.source:
            return read_original(path)
    except (OSError, UnicodeDecodeError, MachineDSLError):
        return None
    return None


# --- identification -----------------------------------------------------------------------------------------------

def fit(machine: Machine | str | os.PathLike, data: Any, test: Any = None) -> FitReport:
    """Fit ``machine``'s free error parameters to ``data`` (``machinedsl fit``).

    ``test``: held-out measurements; the fitted machine is evaluated on them (only their instrument offsets
    fitted) beside the training data (``FitReport.held_out``). See :class:`~machinedsl.results.FitReport`."""
    from machinedsl.identify.evaluate import evaluate as evaluate_files
    from machinedsl.identify.fit import fit as fit_measurements
    from machinedsl.results import FitReport

    machine = load(machine)
    meas = read_measurements(data, machine)
    result = fit_measurements(machine, meas)
    report = FitReport.of(result, original=_original(machine))
    if test is None or (isinstance(test, (list, tuple)) and not test):
        return report
    tests = read_measurements(test, report.machine)
    return FitReport.of(result, evaluate_files(report.machine, list(meas) + tests), report.original)


def uncertainty(fitted: Any, data: Any = None, *, draws: int = 0, method: str = "refit", seed: int = 0):
    """The uncertainty budget of a calibration (``machinedsl fit --uncertainty``): each fitted parameter's and the
    compensated machine's standard uncertainty per contribution (the fit's residual — repeatability and what the
    model leaves —, each file's instrument scale, machine temperature, expansion coefficient, misalignment), the
    combined and expanded (k = 2) ones and the dominant contribution (docs/uncertainty.md).

    ``fitted``: a :func:`fit` result, or a machine with ``data`` to fit first. ``draws`` > 0 adds the Monte Carlo
    check with that many draws: ``method`` "refit" refits each draw through the exact model, "linear" propagates
    each through the factorised design of a linear model (fast)."""
    from machinedsl.identify.budget import fit_budget, linear_monte_carlo

    if data is not None:
        fitted = fit(fitted, data)
    result = getattr(fitted, "detail", fitted)
    if not hasattr(result, "problem") or result.covariance is None:
        raise MachineDSLError("uncertainty: give the result of fit (or a machine and its data)")
    if not 0 <= int(draws) <= 10**6:
        raise MachineDSLError(f"--draws {draws}: give a number of draws from 0 to 1000000")
    if method not in ("refit", "linear"):
        raise MachineDSLError(f"--monte-carlo {method!r}: give refit or linear")
    if method == "linear" and draws:
        if result.problem.nonlinear.any():
            raise MachineDSLError("--monte-carlo linear needs a model linear in its parameters: use refit")
        budget = fit_budget(result)
        from dataclasses import replace

        return replace(budget, monte_carlo=linear_monte_carlo(result, budget, int(draws), seed))
    return fit_budget(result, draws=int(draws), seed=seed)


def evaluate(machine: Machine | str | os.PathLike, data: Any, same_placement: str | os.PathLike | bool | None = None,
             fitted_path: str | os.PathLike | None = None) -> EvaluateReport:
    """A machine's known values against measurements, fitting only each file's instrument offsets
    (``machinedsl evaluate``); models without values count as zero. ``same_placement``: the ``.placements.json``
    that ``fit -o`` wrote (True: the one beside the fitted file, ``fitted_path`` or ``machine`` given as a path):
    the instruments' placements are taken from it, not fitted (held-out data of the same set-up,
    docs/identify.md). See :class:`~machinedsl.results.EvaluateReport`."""
    from machinedsl.identify.evaluate import evaluate as evaluate_files
    from machinedsl.identify.placements_file import placements_path, read_placements
    from machinedsl.results import EvaluateReport

    if same_placement is True:
        beside = fitted_path if fitted_path is not None else machine
        if not isinstance(beside, (str, os.PathLike)) or is_text(str(beside)):
            raise MachineDSLError("same_placement=True needs the fitted machine's path (fitted_path) — or give the "
                                  "placements file")
        same_placement = placements_path(beside)
    machine = load(machine)
    saved = read_placements(same_placement) if same_placement is not None else None
    return EvaluateReport.of(evaluate_files(machine, read_measurements(data, machine), saved,
                                            str(same_placement or "")))


def diagnose(machine: Machine | str | os.PathLike, data: Any, progress=None) -> DiagnoseReport:
    """Fit ``machine``, then rank the candidate effects its model lacks (``machinedsl diagnose``).

    ``progress``: an optional callable ``progress(done, total)``, told how far the candidates' scoring is.
    See :class:`~machinedsl.results.DiagnoseReport`."""
    from machinedsl.identify.diagnose import diagnose as diagnose_measurements
    from machinedsl.results import DiagnoseReport

    machine = load(machine)
    meas = read_measurements(data, machine)
    return DiagnoseReport.of(diagnose_measurements(machine, meas, progress=progress), _original(machine))


# --- the language and the derivation ------------------------------------------------------------------------------

def check(machine: Machine | str | os.PathLike) -> CheckReport:
    """Validate a machine (``machinedsl check``): its tree and error terms, as the command prints them."""
    from machinedsl.results import CheckReport

    return CheckReport(load(machine))


def extend(machine: Machine | str | os.PathLike, *statements: Any) -> Machine:
    """``machine`` with ``statements`` added after its last statement, validated again — what pasting them before
    the closing ``}`` gives, without text being parsed again. A statement is text (``"errors { EXX += backlash
    }"``), a candidate effect of :func:`diagnose` (``report.missing[0]``), or a syntax node
    (``machinedsl.language.edit``). Errors are MachineFileError / MachineDSLError, as for a file. The result is an
    edited machine: code generated from it names the file it was derived from and the edit (docs/language.md)."""
    from machinedsl.language.edit import extend_located

    return extend_located(load(machine), statements)


def fmt(source: str | os.PathLike) -> str:
    """A machine file's text in canonical layout, every comment kept (``machinedsl fmt``); ``source`` is a path or
    machine text."""
    from machinedsl.language import read_source
    from machinedsl.language.format import format_machine

    if isinstance(source, str) and is_text(source):
        return format_machine(source)
    return format_machine(read_source(source), str(source))


def derive(machine: Machine | str | os.PathLike, frame: str = "workpiece", expand: bool = False) -> DeriveReport:
    """The closed-form first-order error of the tool relative to the workpiece (``machinedsl derive``), in the
    ``frame`` "workpiece" or "tool"; ``expand``: each term replaced by its models (in the model parameters)."""
    from machinedsl.kinematics.derive import derive as derive_machine
    from machinedsl.kinematics.derive import pose_jacobian, tw_matrices
    from machinedsl.results import DeriveReport

    if frame not in ("workpiece", "tool"):
        raise MachineDSLError(f"frame {frame!r}: the error is expressed in the workpiece or the tool frame")
    machine = load(machine)
    derivation = derive_machine(machine, frame)
    error = derivation.error_in_parameters() if expand else derivation.error
    return DeriveReport(machine, frame, tuple(error), derivation, pose_jacobian(machine),
                        tw_matrices(machine) if frame == "tool" else None, expand)


def models() -> ModelsReport:
    """The installed error-term models and what their values mean (``machinedsl models``)."""
    from importlib.metadata import entry_points

    from machinedsl.results import ModelsReport
    from machinedsl.terms import GROUP, available_models

    origin = {ep.name: ep.value for ep in entry_points(group=GROUP)}
    return ModelsReport(tuple({"name": name, "signature": m.signature, "summary": m.summary, "values": m.meaning,
                               "keywords": list(m.keywords) + ["of"], "plugin": origin.get(name, "built-in")}
                              for name, m in sorted(available_models().items())))


# --- measurements made up -----------------------------------------------------------------------------------------

def plans() -> dict:
    """The measurement plans ``simulate`` knows, by name (objects with ``name`` and ``help``)."""
    from machinedsl.measure.simulate import PLAN_REGISTRY

    return dict(PLAN_REGISTRY)


def simulate(machine: Machine | str | os.PathLike, plan: str = "grid", noise: float = 1.0, seed: int = 0, *,
             points: int | None = None, runs: int = 5, duration: float = 3600.0, axis: str | None = None,
             radius: float | None = None, registered: bool = False, poses: str | os.PathLike | None = None,
             reading: str | None = None, temperatures: str | os.PathLike | None = None) -> SimulateReport:
    """Virtual measurements of a machine whose values are known (``machinedsl simulate``): the exact error chain,
    an unknown instrument offset per line and component (none if ``registered``), Gaussian noise of ``noise`` µm
    (µrad for angles). ``plan``: grid, random, iso230-2, diagonals, circles, runs (``machinedsl simulate --help``);
    ``poses``: instead, the path of a planned measurement file (``machinedsl plan``) whose value cells to fill (each
    row's ``sigma`` its noise, ``noise`` where a row has none). ``reading``: an installed reading kind
    (``machinedsl.readings``) to simulate at the plan's poses instead of the plan's own readings. ``temperatures``: a
    profile file (``t`` s and one column per sensor; docs/thermal.md) interpolated onto the readings' times, for a
    truth whose terms use sensors; the data get one column per sensor."""
    from machinedsl.measure.simulate import PLAN_REGISTRY, PlanOptions, simulate_csv
    from machinedsl.results import SimulateReport

    machine = load(machine)
    profile = None
    if temperatures is not None:
        from machinedsl.measure.temperatures import read_profile

        profile = read_profile(temperatures, machine)
    elif machine.used_sensors and poses is None:  # a planned file may give them in its sensor columns
        raise MachineDSLError(f"{machine.name}'s terms depend on the sensors {', '.join(machine.used_sensors)}: give "
                              "their values over time with --temperatures PROFILE.csv (t and one column per sensor; "
                              "docs/thermal.md)")
    if poses is not None:  # a planned file (machinedsl plan -o NEXT.csv): its rows, value cells filled
        from machinedsl.measure.poses import read_poses
        from machinedsl.measure.simulate import fill_poses_csv

        text = fill_poses_csv(machine, read_poses(poses, machine, sensors=profile is None), noise, seed, machine.path,
                              profile)
        n = text.count("\n") - sum(1 for line in text.splitlines() if line.startswith("#")) - 1
        return SimulateReport(text, n, f"poses of {poses}", noise, seed, noise_per_row=True)
    if plan not in PLAN_REGISTRY:
        raise MachineDSLError(f"unknown plan {plan!r} — one of {', '.join(PLAN_REGISTRY)}")
    options = PlanOptions(points=points, runs=runs, duration=duration, axis=axis, radius=radius, registered=registered,
                          reading=reading)
    text = simulate_csv(machine, plan, noise, seed, options, truth_name=machine.path, temperatures=profile)
    n = text.count("\n") - sum(1 for line in text.splitlines() if line.startswith("#")) - 1
    return SimulateReport(text, n, plan, noise, seed)


def plan(machine: Machine | str | os.PathLike, data: Any = None, max_tests: int = 8,
         noise: Mapping[str, float] | None = None, target: float = 1.0, seed: int = 0,
         only: tuple[str, ...] | None = None) -> PlanResult:
    """Which standard tests to measure next (``machinedsl plan``): without ``data``, the fewest that identify every
    parameter with its effect's standard error within ``target`` µm; with data, those that tell apart the groups
    diagnose finds and identify what the data leave aliased. ``noise``: σ (µm) by kind of test or test name;
    ``only``: the kinds of test to choose from (the instruments at hand; default every kind).
    See :class:`~machinedsl.results.PlanResult` (``to_dict()`` is ``--json``, ``chosen`` the tests)."""
    from machinedsl.identify.plan import plan as plan_tests
    from machinedsl.results import PlanResult

    machine = load(machine)
    meas = read_measurements(data, machine) if data is not None else []
    return PlanResult(plan_tests(machine, meas if isinstance(meas, list) else [meas], max_tests,
                                 dict(noise or {}), target, seed, kinds=tuple(only) if only else None))


def plan_iso230_3(machine: Machine | str | os.PathLike, test: str, *, duration: float | None = None,
                  interval: float = 300.0, at: Sequence[Mapping[str, float] | str] = (), tracker: bool = False,
                  axis: str | None = None, noise: Mapping[str, float] | None = None) -> ThermalPlanReport:
    """An ISO 230-3 thermal test as a planned file (``machinedsl plan --iso230-3 TEST``; docs/thermal.md): ``test``
    etve, spindle or linear-axes; the fixed poses read every ``interval`` s over ``duration`` s (default 12, 8, 4 h),
    each row with its time ``t``, value cells and one column per sensor empty. ``at``: the fixed poses (``{"X": 0}``
    or ``"X=0,Y=0"``; default the middle of the travel, the tracker's box corners, the axis's targets); ``tracker``:
    a tracker reading ex ey ez instead of the five-point test (a laser along the axis for linear-axes); ``axis``: the
    moving axis of linear-axes; ``noise``: σ by instrument (five-point, tracker, laser)."""
    from machinedsl.measure.thermal_plan import TESTS, parse_pose, planned_csv, thermal_plan
    from machinedsl.results import ThermalPlanReport

    machine = load(machine)
    poses = tuple(parse_pose(p, machine) if isinstance(p, str) else dict(p) for p in at)
    found = thermal_plan(machine, test, duration, interval, poses, tracker, axis, noise)
    n_poses = len(dict.fromkeys(found.line))
    return ThermalPlanReport(planned_csv(machine, found), test, found.n_rows, n_poses,
                             float(TESTS[test].duration if duration is None else duration), float(interval),
                             found.components, found.sigma, machine.sensor_names, found.notes)


def poses_gcode(machine: Machine | str | os.PathLike, poses: str | os.PathLike, feed: float = 500.0,
                dwell: float = 2.0) -> str:
    """The G-code program through the poses of a planned file (``machinedsl plan --poses NEXT.csv --gcode``), as
    ``PlanResult.gcode_text`` writes it for a fresh plan: ``feed`` length units/min, ``dwell`` s. A pose whose
    approach would start outside its axis range is refused with its ``FILE:LINE`` (never clamped)."""
    from machinedsl.measure.poses import read_poses
    from machinedsl.measure.program import gcode_program

    machine = load(machine)
    planned = read_poses(poses, machine)
    return gcode_program(machine, planned.inputs, feed, dwell, f"the poses of {poses}", planned.where)


# --- code and compensation ----------------------------------------------------------------------------------------

def targets() -> dict:
    """The installed code targets by name (objects with ``name``, ``summary``, ``files``, ``Options``)."""
    from machinedsl.targets import available_targets

    return available_targets()


def gen(machine: Machine | str | os.PathLike, target: str, options: Any = None, **settings: Any) -> GenReport:
    """Compensation code for ``target`` (``machinedsl gen``): the target's options as an ``Options`` object or as
    keywords (the fields of ``machinedsl.targets()[target].Options``: ``runtime_params=True``, ``float32=True``,
    ``values={...}``, ...). Returns the files as text; ``GenReport.write(folder)`` writes them."""
    from machinedsl.results import GenReport
    from machinedsl.targets.history import refuse_history

    found = targets()
    if target not in found:
        raise MachineDSLError(f"unknown target {target!r} — installed: {', '.join(found)}")
    chosen = found[target]
    if options is None:
        try:
            options = chosen.Options(**settings)
        except TypeError:
            import dataclasses

            names = ", ".join(f.name for f in dataclasses.fields(chosen.Options))
            raise MachineDSLError(f"target {target} takes the options {names}, not "
                                  f"{', '.join(sorted(settings))}") from None
    machine = load(machine)
    if not getattr(chosen, "keeps_state", False):  # a lag's state: only a target called every period keeps one
        refuse_history(machine, target)  # (docs/codegen.md, "Compensation from sensors")
    return GenReport(machine, target, dict(chosen.render(machine, options)))


def _values(machine: Machine, values: Mapping[str, float] | str | os.PathLike | None, need_all: bool) -> dict:
    """Error-parameter values by symbol: a mapping, or a JSON file of one; with ``need_all`` every free parameter
    must have one (here or in the file)."""
    from machinedsl.compensate.values import load_values, missing_parameters

    given = dict(values) if isinstance(values, Mapping) else load_values(machine, values)
    if need_all:
        missing = missing_parameters(machine, given)
        if missing:
            raise MachineDSLError(f"{len(missing)} error parameters of {machine.name} have no value (e.g. {missing[0]}): "
                                  "fit the machine first (machinedsl fit FILE DATA -o FITTED.machine) or give --values")
    return given


def _table(data: Any, columns: Sequence[str] | None = None, label_columns: tuple[str, ...] = (), empty: bool = False):
    """A numeric table (``measure.table.Table``) and its name, from a path, CSV text or in-memory columns."""
    from machinedsl.measure.table import parse_table, read_table, table_from_columns

    if isinstance(data, str) and ("\n" in data or "\r" in data):
        return parse_table(data, "<text>", label_columns, empty), "<text>"
    if isinstance(data, (str, os.PathLike)):
        return read_table(data, label_columns, empty), str(data)
    found = columns_of(data, columns)
    if found is None:
        raise MachineDSLError(f"a table is a path, CSV text, columns or a DataFrame, not {type(data).__name__}")
    return table_from_columns(found[0], found[1], label_columns, empty), found[1]


def compensate_points(machine: Machine | str | os.PathLike, points: Any, values: Any = None, *,
                      orientation: bool = False, model: str = "exact", single_step: bool = False,
                      inverse_errors: bool = False, columns: Sequence[str] | None = None) -> PointsReport:
    """Corrected axis commands for intended positions (``machinedsl compensate --points``): ``points`` a path, CSV
    text or columns (axis columns, optional ``dir_<AXIS>``, ``t``, params; a column per sensor the machine's terms use,
    its reading at each point: docs/thermal.md). By default the position through the
    linear axes; ``orientation``: position and orientation over all axes; ``inverse_errors``: seed 001's inverse
    error matrices (eq. 11). ``values``: error-parameter values (a mapping or a JSON file) over the file's."""
    from machinedsl.results import PointsReport

    machine = load(machine)
    given = _values(machine, values, need_all=True)
    table, name = _table(points, columns)
    if inverse_errors:
        from machinedsl.compensate.robot import inverse_error_points_table

        done = inverse_error_points_table(machine, table, name, given)
        r = done.correction
        import numpy as np

        before, after = (np.linalg.norm(e[:, :3], axis=-1) for e in (r.error_before, r.error_after))
        return PointsReport(dict(r.commanded), before, after, done.text, done.summary, r)
    from machinedsl.compensate.points import compensate_points_table

    done = compensate_points_table(machine, table, name, given, "orientation" if orientation else "position", model,
                                   single_step)
    r = done.correction
    return PointsReport(dict(r.commands), r.before_um, r.after_um, done.text, done.summary, r)


def compensate_gcode(machine: Machine | str | os.PathLike, program: str | os.PathLike, values: Any = None, *,
                     tol: float = 0.5, model: str = "exact", orientation: bool = False,
                     start: Mapping[str, float] | None = None, g28: Mapping[str, float] | None = None,
                     output: str | os.PathLike | None = None, force: bool = False, interpreter: str = "auto",
                     tool_table: str | os.PathLike | None = None,
                     parameters: str | os.PathLike | None = None, dialect: str = "auto",
                     sensors: Mapping[str, float] | None = None) -> GcodeReport:
    """A G-code program with every move replaced by straight moves to corrected targets, within ``tol`` µm
    (``machinedsl compensate --gcode``). ``program``: a path or the program's text; ``start``, ``g28``: axis
    positions (mm, degrees) at the start and of G28. With ``output`` the program is streamed into that file
    (memory does not grow with it) and ``GcodeReport.text`` is None. ``interpreter``: ``auto`` (LinuxCNC's where it
    is installed, reading a program file with ``tool_table`` and ``parameters``), ``linuxcnc`` or ``own`` (the plain
    subset; program text is always read by it). ``dialect``: ``auto`` (Fanuc/Haas when the program has an O number
    or M98/M99, else LinuxCNC), ``fanuc``, ``haas`` (read by the own Fanuc/Haas reader, ``tool_table`` and
    ``parameters`` its CSV files) or ``linuxcnc``: see docs/compensation.md, "Fanuc and Haas programs".
    ``sensors``: the temperatures the program runs at (by sensor name, its unit) for a machine whose terms depend on
    sensors, held for the whole program and said before its first move (docs/thermal.md)."""
    from machinedsl.compensate.gcode import compensate_gcode_file, compensate_program
    from machinedsl.results import GcodeReport

    if not tol > 0:
        raise MachineDSLError("--tol must be positive (um)")
    machine = load(machine)
    given = _values(machine, values, need_all=True)
    mode = "orientation" if orientation else "position"
    if output is not None:
        summary: dict = {}
        compensate_gcode_file(machine, program, output, given, tol_um=tol, model=model, force=force, mode=mode,
                              start=start, g28=g28, summary=summary, interpreter=interpreter,
                              tool_table=_path_or_none(tool_table), parameters=_path_or_none(parameters),
                              dialect=dialect, sensors=sensors)
        return GcodeReport(None, summary["moves"], summary["segments"], summary["largest_correction_um"], tol,
                           str(output), summary["beyond_range"], summary["beyond_range_count"])
    if isinstance(program, str) and ("\n" in program or "\r" in program):
        text, path, interpreter = program, "<program>", "own" if interpreter == "auto" else interpreter
    else:
        from machinedsl.io import read_text

        text, path = read_text(program, "G-code program"), str(program)
    out, summary = compensate_program(machine, text, given, tol, model, path, mode, start, g28, interpreter,
                                      _path_or_none(tool_table), _path_or_none(parameters), dialect=dialect,
                                      sensors=sensors)
    return GcodeReport(out, summary["moves"], summary["segments"], summary["largest_correction_um"], tol, None,
                       summary["beyond_range"], summary["beyond_range_count"])


def _path_or_none(path) -> str | None:
    return None if path is None else str(path)


def iso230_2(data: Any, axis: str, component: str | None = None, run_column: str = "run", *,
             columns: Sequence[str] | None = None, tolerance: Mapping[str, float] | str | None = None,
             spec: str | None = None) -> Iso2302Report:
    """ISO 230-2:2014 positioning statistics of one axis from bidirectional runs (``machinedsl iso230-2``):
    ``data`` a path, CSV text or columns with the axis column (targets), the deviation ``component`` (default
    ex/ey/ez/ea/eb/ec after the axis letter), optionally ``dir_<AXIS>`` and a run column.

    Each of A, E, M, B comes with its uncertainty budget (docs/uncertainty.md) from the instrument and temperature
    lines of the file (``# instrument: laser, uncertainty 0.5 um + 0.7 ppm, k=2``, ``# temperature: …``;
    ``spec``: such lines as text, over the file's). ``tolerance`` (``{"E": 10}`` or ``"E=10,B=3"``, the
    deviation's unit) adds the ISO 14253-1 decision for each result named."""
    from machinedsl.compensate.iso230_2 import COMPONENT_OF_AXIS, from_table
    from machinedsl.compensate.iso230_2_budget import budgets, decide, parse_tolerances
    from machinedsl.measure.spec import read_spec
    from machinedsl.model.columns import LABELS
    from machinedsl.results import Iso2302Report

    table, name = _table(data, columns, tuple(dict.fromkeys((*LABELS, run_column))), empty=True)
    component = component or COMPONENT_OF_AXIS.get(axis.upper(), "ex")
    result = from_table(table, name, axis, component, run_column)
    comments = table.numbered_comments()
    if spec is not None:
        comments += tuple((0, f"# {line.strip().lstrip('#').strip()}") for line in spec.splitlines() if line.strip())
    instrument = read_spec(comments, name if spec is None else f"{name} (with the given specification)")
    found = budgets(result, instrument)
    limits = parse_tolerances(tolerance) if isinstance(tolerance, str) else dict(tolerance or {})
    by_name = {b.result: b for b in found}
    for key in limits:
        if key not in by_name:
            raise MachineDSLError(f"tolerance {key!r}: give one of {', '.join(by_name)}")
    decisions = tuple(decide(by_name[k], float(v)) for k, v in limits.items())
    return Iso2302Report.of(result, axis, component, instrument, found, decisions)


def iso230_3(data: Any, machine: Machine | str | os.PathLike | None = None, *,
             columns: Sequence[str] | None = None) -> Iso2303Report:
    """ISO 230-3:2020 figures of a thermal test file (``machinedsl iso230-3``; docs/thermal.md): ``data`` a path, CSV
    text or columns with the time ``t`` (s), the measured directions (ex ey ez µm, ea eb ec µrad, converted from the
    file's ``# units:`` line), the pose columns and the temperature columns. Per pose and direction the drift over the
    test (range, largest drift, drift at the end), the ETVE (largest range of each direction) and the least-squares
    slope (per K) and correlation against each temperature.

    Which columns are temperatures: ``machine``'s sensors when given; else the file's ``# sensor: NAME ["label"]
    [unit degC|K]`` lines; else the columns named ``T_*``. A disagreement is refused at its line."""
    from machinedsl.compensate.iso230_3 import from_table, units_of
    from machinedsl.model.columns import LABELS
    from machinedsl.results import Iso2303Report

    model = load(machine) if machine is not None else None
    table, name = _table(data, columns, LABELS, empty=True)
    units = units_of(table.numbered_comments(), name)
    return Iso2303Report(name, from_table(table, name, model, units))


def sensitivity(machine: Machine | str | os.PathLike, values: Any = None, over: Any = None,
                grid: int | None = None) -> SensitivityReport:
    """The influence Δ = ∂E/∂u · u of every error parameter over the workspace (``machinedsl sensitivity``), ranked:
    over a grid of ``grid`` points per axis (default: about 20 000 points) or the points ``over`` (a path, CSV text
    or columns). ``values``: a mapping or JSON file; a parameter without a value gets a typical magnitude."""
    from machinedsl.compensate.sensitivity import default_grid_size, influences
    from machinedsl.results import SensitivityReport

    machine = load(machine)
    given = _values(machine, values, need_all=False)
    if grid is not None and not 2 <= grid <= 50:
        raise MachineDSLError("--grid must be between 2 and 50")
    inputs = None
    if over is not None:
        table, name = _table(over)
        allowed = set(machine.axis_names) | {f"dir_{a}" for a in machine.axis_names} | {"t"} | {p.name for p in machine.params}
        missing = [a for a in machine.axis_names if a not in table.columns]
        if missing or table.n_rows == 0:
            raise MachineDSLError(f"{name}: needs rows and a column for every axis (missing: {', '.join(missing)})")
        inputs = {k: v for k, v in table.columns.items() if k in allowed}
    grid = grid or default_grid_size(machine)
    rows = influences(machine, given, inputs, grid)
    n_points = len(next(iter(inputs.values()))) if inputs else grid ** len(machine.axis_names)
    return SensitivityReport.of(machine, rows, n_points)


def identify_axis(points: str | os.PathLike, joint: str, machine: Machine | str | os.PathLike,
                  reflector: Sequence[float] = (0.0, 0.0, 0.0), bootstrap: int = 200, seed: int = 0,
                  tolerance_depth: float | None = None) -> IdentifyAxisReport:
    """A rotary joint's location errors from the points of a reflector measured while it turns (``machinedsl
    identify-axis``, seed 001): circle fit, errors with bootstrap 1σ; ``tolerance_depth`` (length unit) adds the
    bore's perpendicularity/parallelism tolerance."""
    from machinedsl.identify.circle import as_json, format_statements, read_axis_points
    from machinedsl.identify.circle import identify_axis as identify
    from machinedsl.identify.tolerancing import identified_tolerance
    from machinedsl.results import IdentifyAxisReport

    if bootstrap < 2:
        raise MachineDSLError("--bootstrap needs at least 2 samples")
    machine = load(machine)
    if joint not in machine.axis_names:
        raise MachineDSLError(f"--joint {joint}: not an axis of {machine.name} (axes: {', '.join(machine.axis_names)})")
    inputs, measured = read_axis_points(points, machine)
    if tolerance_depth is not None and not tolerance_depth > 0:
        raise MachineDSLError("--tolerance-depth must be a positive length")
    result = identify(machine, joint, inputs, measured, tuple(reflector), n_boot=bootstrap, seed=seed)
    data = as_json(result)
    extra: tuple[str, ...] = ()
    if tolerance_depth is not None:
        u = machine.units
        tol = identified_tolerance(result, machine, tolerance_depth)
        data["tolerance"] = {"depth": tol.depth, "theta_rad": tol.theta, "delta": tol.delta, "mu_rad": tol.mu,
                             "position": list(tol.position), "unit": u.length}
        extra = (f"tolerance (seed 001 eq. 8, 20) over depth l = {tol.depth:g} {u.length}: perpendicularity/parallelism "
                 f"delta = {tol.delta:.4f} {u.length}; position x, y, z = "
                 + ", ".join(f"{v:.4f}" for v in tol.position) + f" {u.length}",)
    return IdentifyAxisReport(joint, format_statements(result, str(points), extra), data, tuple(result.warnings), result)


def report(machine: Machine | str | os.PathLike, data: Any, history: Sequence[Any] = (), title: str = "",
           progress=None, draws: int = 0) -> ReportPage:
    """One self-contained HTML page of the fit and diagnosis (``machinedsl report``); ``history``: the loop's
    earlier models, oldest first, each fitted to the same data; ``draws`` > 0: the uncertainty budget's Monte Carlo
    check with that many refits (docs/uncertainty.md)."""
    from machinedsl.identify.diagnose import diagnose as diagnose_measurements
    from machinedsl.present.report import history_steps, render_report
    from machinedsl.results import DiagnoseReport, ReportPage

    machine = load(machine)
    meas = read_measurements(data, machine)
    d = diagnose_measurements(machine, meas, progress=progress)
    earlier = [load(m) for m in history]
    steps = history_steps(earlier, lambda m: read_measurements(data, m), d.fit) if earlier else []
    budget = _budget_of(d.fit, draws)
    return ReportPage(render_report(d, title, history=steps, budget=budget), DiagnoseReport.of(d, _original(machine)))


def _budget_of(result, draws: int = 0):
    """The uncertainty budget of a fit that has something to state (free values with a covariance), else None."""
    from machinedsl.identify.budget import fit_budget

    if result.covariance is None or not len(result.x) or not result.enough_data:
        return None
    if not 0 <= int(draws) <= 10**6:
        raise MachineDSLError(f"--draws {draws}: give a number of draws from 0 to 1000000")
    return fit_budget(result, draws=int(draws))


def demo(out: str | os.PathLike = "demo", force: bool = False, say=print) -> dict:
    """The whole loop on the bundled example into folder ``out`` (``machinedsl demo``); ``say`` gets the narration
    line by line. Returns the steps' results."""
    from machinedsl.apps.demo import run_demo

    return run_demo(Path(out), force, say=say)


# --- robots -------------------------------------------------------------------------------------------------------

def import_urdf(urdf: str | os.PathLike, tool: str, base: str | None = None,
                tool_point: Sequence[float] = (0.0, 0.0, 0.0), errors: str = "none", name: str = "<urdf>") -> UrdfImport:
    """The serial chain of a URDF from ``base`` (default: its root link) to ``tool`` as a machine (``machinedsl
    import-urdf``): ``tool_point`` in the tool link's frame (mm); ``errors`` "none" or "location" (every joint's
    meaningful location errors). ``name`` names the machine text in messages (the file it will be written to)."""
    from machinedsl.results import UrdfImport
    from machinedsl.robots.to_machine import urdf_machine
    from machinedsl.robots.urdf import read_chain

    chain = read_chain(str(urdf), tool, base)
    text, names = urdf_machine(chain, tuple(tool_point), errors, str(urdf))
    machine = parse_machine(text, str(name))  # what is written must be a valid machine
    return UrdfImport(text, machine, chain.base, chain.tool, tuple(names.mangled()))


def export_urdf(fitted: Machine | str | os.PathLike, urdf: str | os.PathLike) -> UrdfExport:
    """A fitted machine made by ``import_urdf`` folded back into its URDF (``machinedsl export-urdf``)."""
    from machinedsl.results import UrdfExport
    from machinedsl.robots.export import export_urdf as export

    result = export(load(fitted), str(urdf))
    return UrdfExport(result.text, tuple(result.changed), result.registration, result.tool_point,
                      tuple(result.not_exported))


def examples() -> dict[str, str]:
    """The machines shipped with the package (``machinedsl examples``): name (file stem) → title, by name."""
    from machinedsl.resources import resource_dir

    return {p.stem: load(p).title for p in sorted(resource_dir("machines").glob("*.machine"))}


def example_text(name: str) -> str:
    """The text of the shipped machine ``name`` (a name :func:`examples` lists)."""
    from machinedsl.resources import machine_path

    if name not in examples():
        raise MachineDSLError(f"no shipped machine {name!r} — one of {', '.join(examples())}")
    return machine_path(name).read_text(encoding="utf-8")
