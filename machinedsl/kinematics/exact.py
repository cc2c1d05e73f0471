"""The exact (not linearised) numeric forward model with errors, batched with numpy.

Every error insertion is the full small transform Tr(δ)·Rot(ε) (rotation vector by default, or
Rx·Ry·Rz with ``rotation="xyz"``, as seed 001's E_i); workpiece-side insertions are inverted, as
the functional sign convention says. It is slower than the closed form and used to check it.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cached_property

import numpy as np
import sympy as sp

from machinedsl.kinematics.chain import placement_matrix
from machinedsl.kinematics.context import Context, context_of
from machinedsl.kinematics.inputs import normalize_inputs
from machinedsl.kinematics.transforms import (
    np_inverse,
    np_rotation,
    np_rotvec,
    np_rotvec_matrix,
    np_translation,
    np_xyz_matrix,
)
from machinedsl.model import JointKind, Machine, Side


def _lambdify(expr: sp.Expr, symbols: list[sp.Symbol]):
    return sp.lambdify(symbols, expr, modules="numpy")


def _times(a: np.ndarray | None, b: np.ndarray) -> np.ndarray:
    """a @ b, with None for the identity."""
    return b if a is None else a @ b


class ExactModel:
    """Numeric poses of tool relative to workpiece, nominal and with errors, for arrays of inputs.

    Inputs are given by name (``machine.inputs``): axis positions in the file's units, ``dir_<AXIS>``
    (+1/-1, default +1), ``t`` (s, default 0) and params (default: the file's values). Error
    parameter values are taken from the file where known; ``values`` (by qualified symbol name,
    e.g. ``EXX_a1``) supplies or overrides them; missing ones are zero.

    ``source``: the machine's evaluation context (or the machine, for a context of its own); ``Context.exact``
    gives the shared one.
    """

    def __init__(self, source: Machine | Context):
        self.context = context_of(source)
        self.machine = machine = self.context.machine
        params = list(self.context.param_symbols)
        self._param_names = [p.name for p in machine.params]
        # the constant placement of each joint, as functions of the params; its turns exactly as written (the
        # symbolic derivation takes near-round angles as round ones, ``chain.turn_angle``: 1e-9 rad at most)
        self._placement = {}
        f = machine.units.angle_to_rad
        for joint in machine.joints:
            place = placement_matrix(joint, f, as_written=True) if joint.kind is not JointKind.BASE else None
            if place is not None and place != sp.eye(4):
                self._placement[joint.body] = [[_lambdify(e, params) for e in row] for row in place.tolist()]

    @cached_property
    def _length_per_um(self) -> float:
        return 1.0 / float(self.machine.units.length_to_um)

    @cached_property
    def _scales(self) -> tuple[float, float, float]:
        """Radians per file angle unit; file length units per term error unit; radians per term tilt unit (the
        units' sympy factors as floats, once)."""
        units = self.machine.units
        return (float(units.angle_to_rad), float(units.error_to_um) * self._length_per_um,
                float(units.tilt_to_urad) * 1e-6)

    @cached_property
    def _directions(self) -> dict[str, np.ndarray]:
        """Each axis's direction of motion as floats."""
        return {j.axis: np.array([float(c) for c in j.direction]) for j in self.machine.joints if j.is_axis}

    def _inputs(self, inputs: Mapping[str, np.ndarray]) -> tuple[dict[str, np.ndarray], tuple[int, ...]]:
        return normalize_inputs(self.machine, inputs)

    def term_values(self, inputs: Mapping[str, np.ndarray], values: Mapping[str, float] | None = None) -> dict:
        """Each term's value at the inputs (file's error/tilt units), arrays of the inputs' shape (compiled once per
        machine, ``Context.term_values_at``: the first-order model's own)."""
        values_now = self.context.term_values_at(inputs, values)
        return {t.name: values_now[..., k] for k, t in enumerate(self.machine.terms)}

    def _chain_pose(self, body: str, full, shape, insertions) -> np.ndarray:
        t = None  # the identity, until the first factor (taken as it is, not multiplied by I)
        f = self._scales[0]
        for joint in self.machine.chain_to(body):
            if joint.body in self._placement:
                args = [full[p] for p in self._param_names]
                place = np.empty(shape + (4, 4))
                for i, row in enumerate(self._placement[joint.body]):
                    for k, fn in enumerate(row):
                        place[..., i, k] = fn(*args)
                t = _times(t, place)
            if not joint.is_axis:
                placed = insertions.get((joint.body, True)) if joint.body not in self.machine.axis_names else None
                if placed is not None:
                    t = _times(t, placed)
                continue
            q = full[joint.axis]
            direction = self._directions[joint.axis]
            location = insertions.get((joint.axis, True))
            motion = insertions.get((joint.axis, False))
            if location is not None:
                t = _times(t, location)
            if joint.is_linear:
                t = _times(t, np_translation(direction * q[..., None]))
                if motion is not None:
                    t = _times(t, motion)
            else:
                if motion is not None:
                    t = _times(t, motion)
                t = _times(t, np_rotation(direction, q * f))
        if t is None or t.shape != shape + (4, 4):
            return np.broadcast_to(np.eye(4) if t is None else t, shape + (4, 4)).copy()
        return t

    def poses(self, inputs: Mapping[str, np.ndarray], values: Mapping[str, float] | None = None,
              errors: bool = True, rotation: str = "rotvec", invert_errors: bool = False,
              term_values: np.ndarray | None = None) -> np.ndarray:
        """T_wt (..., 4, 4): the tool's pose in the workpiece frame, with the errors or nominal.

        ``invert_errors`` puts every error transform in as its inverse (seed 001 eq. 11's T_modified).
        ``term_values``: (..., K) each term's value at ``inputs`` (``term_values``' numbers, ``machine.terms``
        order), if the caller has them; else they are evaluated from ``values``."""
        full, shape = self._inputs(inputs)
        insertions = self._insertions(inputs, values, shape, rotation, term_values) if errors else {}
        if invert_errors:
            insertions = {key: np_inverse(s) for key, s in insertions.items()}
        tool = self._chain_pose(self.machine.tool, full, shape, insertions)
        work = self._chain_pose(self.machine.workpiece, full, shape, insertions)
        return np_inverse(work) @ tool

    def _insertions(self, inputs, values, shape, rotation: str, term_values: np.ndarray | None = None) -> dict:
        _, to_length, to_rad = self._scales  # term error unit -> file length unit; tilt unit -> rad
        small: dict[tuple[str, bool], np.ndarray] = {}
        for term in self.machine.terms:
            key = (term.axis, term.is_location)
            small.setdefault(key, np.zeros(shape + (6,)))
        values_now = (self.term_values(inputs, values) if term_values is None else
                      {t.name: term_values[..., k] for k, t in enumerate(self.machine.terms)})
        for term in self.machine.terms:
            scale = to_length if term.translational else to_rad
            small[(term.axis, term.is_location)][..., term.index] += values_now[term.name] * scale
        out = {}
        for key, v in small.items():
            s = np_rotvec_matrix(v[..., 3:]) if rotation == "rotvec" else np_xyz_matrix(v[..., 3:])
            s[..., :3, 3] = v[..., :3]  # Tr(δ)·Rot(ε): the rotation with δ as its translation
            if self.machine.axis_side(key[0]) is Side.WORKPIECE:
                s = np_inverse(s)
            out[key] = s
        return out

    def error(self, inputs: Mapping[str, np.ndarray], values: Mapping[str, float] | None = None,
              rotation: str = "rotvec", nominal: np.ndarray | None = None,
              term_values: np.ndarray | None = None) -> np.ndarray:
        """Exact volumetric error (..., 6): position µm and orientation µrad, workpiece frame (docs/conventions.md).

        ``nominal``: the nominal poses at ``inputs`` (``poses(inputs, errors=False)``), if the caller keeps them;
        ``term_values``: (..., K) the terms' values there (``poses``), if the caller has them."""
        nominal = self.poses(inputs, values, errors=False) if nominal is None else nominal
        actual = self.poses(inputs, values, errors=True, rotation=rotation, term_values=term_values)
        to_um = float(self.machine.units.length_to_um)
        position = (actual[..., :3, 3] - nominal[..., :3, 3]) * to_um
        relative = actual[..., :3, :3] @ np.swapaxes(nominal[..., :3, :3], -1, -2)
        orientation = np_rotvec(relative) * 1e6
        return np.concatenate([position, orientation], axis=-1)

    def nominal_position(self, inputs: Mapping[str, np.ndarray]) -> np.ndarray:
        """Nominal tool position in the workpiece frame (..., 3), file length unit."""
        return self.poses(inputs, errors=False)[..., :3, 3]
