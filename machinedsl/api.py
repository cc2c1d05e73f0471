"""The public Python API: what the command line does, as functions returning frozen results.

Every command of ``machinedsl`` is a thin layer over these functions (it parses its arguments, calls one of them and
prints ``result.lines()`` or, with ``--json``, ``result.to_dict()``). A tour: ``docs/api.md``.

Inputs are taken in whatever form is at hand:

* a machine: a :class:`~machinedsl.model.Machine`, a path to a ``.machine`` file, or the text of one;
* measurements: a path (or several, one instrument each), CSV text, :class:`~machinedsl.measure.Measurements`,
  or in-memory columns — a ``{column: values}`` mapping, a numpy structured array, a 2-D array with
  ``columns=[...]``, or a pandas DataFrame (pandas is not needed otherwise) — named and meaning what a file's
  columns do (DESIGN.md §4).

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
from machinedsl.language import load_machine, parse_machine
from machinedsl.model import Machine

if TYPE_CHECKING:
    from machinedsl.measure import Measurements
    from machinedsl.results import DiagnoseReport, EvaluateReport, FitReport

__all__ = ["diagnose", "evaluate", "fit", "load", "read_measurements"]


# --- inputs -------------------------------------------------------------------------------------------------------

def _is_text(source: str) -> bool:
    """Text rather than a path: it spans lines, or its first statement is ``machine``."""
    if "\n" in source or "\r" in source:
        return True
    return source.lstrip().startswith("machine ") and "{" in source


def load(source: Machine | str | os.PathLike) -> Machine:
    """A machine from a ``Machine`` (returned as it is), a path to a ``.machine`` file, or machine text.

    >>> m = load("machine m { base b\\n linear X: s on b along +x\\n workpiece w on b\\n tool t on s }")
    >>> m.axis_names
    ('X',)
    """
    if isinstance(source, Machine):
        return source
    if isinstance(source, str) and _is_text(source):
        return parse_machine(source.replace("\r\n", "\n").replace("\r", "\n"))
    if isinstance(source, (str, os.PathLike)):
        return load_machine(source)
    raise MachineDSLError(f"a machine is a Machine, a path to a .machine file or its text, not {type(source).__name__}")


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


def _columns_of(data: Any, columns: Sequence[str] | None) -> tuple[dict, str] | None:
    """In-memory columns and a name for messages, or None when ``data`` is no table held in memory."""
    if hasattr(data, "iloc") and hasattr(data, "columns"):  # a pandas DataFrame, without importing pandas
        return {str(c): data[c].to_numpy() for c in data.columns}, "<DataFrame>"
    if isinstance(data, Mapping):
        return dict(data), "<columns>"
    if hasattr(data, "dtype") and hasattr(data, "shape"):
        import numpy as np

        array = np.asarray(data)
        if array.dtype.names:
            return {n: array[n] for n in array.dtype.names}, "<array>"
        if array.ndim != 2 or columns is None or len(columns) != array.shape[1]:
            raise MachineDSLError(f"a {array.ndim}-D array of measurements needs columns=[...] naming its "
                                  f"{array.shape[-1] if array.ndim else 0} columns (or a structured array)")
        return {str(c): array[:, k] for k, c in enumerate(columns)}, "<array>"
    return None


def read_measurements(data: Any, machine: Machine | str | os.PathLike, *, columns: Sequence[str] | None = None,
                      name: str | None = None, units: str | None = None, registered: bool = False,
                      instrument: str | None = None) -> list[Measurements]:
    """Measurements for ``machine``: one :class:`~machinedsl.measure.Measurements` per file (one instrument each).

    ``data``: a path, CSV text, bytes, ``Measurements``, in-memory columns (a mapping, a structured or 2-D numpy
    array with ``columns``, a pandas DataFrame), or a list of any of these. For in-memory columns, ``units``,
    ``registered`` and ``instrument`` say what a file's ``# units:``, ``# registered: yes`` and
    ``# instrument: on BODY`` lines would, and ``name`` names them in messages (which give the row, 1-based)."""
    from machinedsl.measure import Measurements, parse_measurements
    from machinedsl.measure import read_measurements as read_file
    from machinedsl.measure.csvfile import measurements_from_columns

    machine = load(machine)
    if isinstance(data, Measurements):
        return [data]
    if isinstance(data, (list, tuple)):
        if not data:
            raise MachineDSLError("no measurements given")
        return [m for item in data for m in read_measurements(item, machine, columns=columns, name=name, units=units,
                                                               registered=registered, instrument=instrument)]
    if isinstance(data, bytes):
        return [parse_measurements(data, machine, name or "<data>")]
    if isinstance(data, str) and ("\n" in data or "\r" in data):
        return [parse_measurements(data, machine, name or "<data>")]
    if isinstance(data, (str, os.PathLike)):
        return [read_file(data, machine)]
    table = _columns_of(data, columns)
    if table is None:
        raise MachineDSLError(f"measurements are a path, CSV text, columns or a DataFrame, not {type(data).__name__}")
    return [measurements_from_columns(table[0], machine, name or table[1], units, registered, instrument)]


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


def evaluate(machine: Machine | str | os.PathLike, data: Any) -> EvaluateReport:
    """A machine's known values against measurements, fitting only each file's instrument offsets
    (``machinedsl evaluate``); models without values count as zero. See :class:`~machinedsl.results.EvaluateReport`."""
    from machinedsl.identify.evaluate import evaluate as evaluate_files
    from machinedsl.results import EvaluateReport

    machine = load(machine)
    return EvaluateReport.of(evaluate_files(machine, read_measurements(data, machine)))


def diagnose(machine: Machine | str | os.PathLike, data: Any, progress=None) -> DiagnoseReport:
    """Fit ``machine``, then rank the candidate effects its model lacks (``machinedsl diagnose``).

    ``progress``: an optional callable ``progress(done, total)``, told how far the candidates' scoring is.
    See :class:`~machinedsl.results.DiagnoseReport`."""
    from machinedsl.identify.diagnose import diagnose as diagnose_measurements
    from machinedsl.results import DiagnoseReport

    machine = load(machine)
    meas = read_measurements(data, machine)
    return DiagnoseReport.of(diagnose_measurements(machine, meas, progress=progress), _original(machine))
