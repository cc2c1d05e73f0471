"""What ``machinedsl check`` says about a machine, as text: its tree (bodies, joints, the side of each axis) and error
terms (the report itself: :class:`~machinedsl.results.CheckReport`)."""

from __future__ import annotations

from machinedsl.kinematics.chain import constant_in_workpiece
from machinedsl.model import Joint, JointKind, Machine
from machinedsl.model.iso import describe, split_iso_name


def _number(expr) -> str:
    try:
        value = float(expr)
        return f"{value:g}"
    except TypeError:
        return str(expr)


def joint_summary(machine: Machine, joint: Joint) -> str:
    parts = [joint.kind]
    if joint.is_axis:
        word = "along" if joint.is_linear else "about"
        direction = ", ".join(_number(c) for c in joint.direction)
        parts = [f"{joint.kind} {joint.axis} {word} ({direction})"]
        if joint.range:
            unit = machine.units.position_unit(joint.kind)
            parts.append(f"range {joint.range[0]:g} .. {joint.range[1]:g} {unit}")
    if any(c != 0 for c in joint.at):
        parts.append("at (" + ", ".join(_number(c) for c in joint.at) + ")")
    if joint.turn:
        parts.append("turn " + ", ".join(f"{a} {_number(v)}" for a, v in joint.turn))
    return ", ".join(parts)


def tree_lines(machine: Machine) -> list[str]:
    """The body tree, one line per body: its branch, its joint and its side, in columns as wide as their longest
    cell."""
    lines: list[tuple[str, str, str]] = []

    def walk(body: str, prefix: str, last: bool, root: bool) -> None:
        joint = machine.joint(body)
        side = machine.side(body)
        branch = "" if root else ("└─ " if last else "├─ ")
        label = f"{prefix}{branch}{body}"
        note = f"[{side} side]" if joint.is_axis else ""
        lines.append((label, joint_summary(machine, joint), note))
        kids = machine.children(body)
        for i, child in enumerate(kids):
            walk(child.body, prefix + ("" if root else ("   " if last else "│  ")), i == len(kids) - 1, False)

    walk(machine.base, "", True, True)
    wide = [max([w] + [len(row[k]) for row in lines]) for k, w in enumerate((28, 58))]
    return [f"  {a:<{wide[0]}} {b:<{wide[1]}} {c}".rstrip() for a, b, c in lines]


def offset_note(machine: Machine, term) -> str:
    """What a translation of a linear axis, or along a rotary axis's own direction, is (docs/conventions.md): on a machine
    tool's table it is a constant offset of tool relative to workpiece; on a mid-chain robot joint the axes above
    turn it, so it is a physical, observable offset of the placements the joint carries."""
    if term.placement or not machine.is_placement_offset(term.name):
        return ""
    direction = tuple(1.0 if c == term.component else 0.0 for c in "XYZ")
    if constant_in_workpiece(machine, term.axis, direction):
        return ("  (a constant offset of tool relative to workpiece: seen only by a registered instrument, "
                "aliased with every other such offset)")
    return (f"  (moves what {term.axis} carries along its axis, turned by the axes above it: a physical offset, "
            "observable; aliased with the location errors of the axes and placements it carries)")


def term_lines(machine: Machine) -> list[str]:
    """One line per error term: name, reading, models, parameter count and a note, in columns as wide as their
    longest cell."""
    rows = []
    sites = machine.axis_names + machine.placement_bodies
    for term in machine.terms:
        iso = split_iso_name(term.name, sites)
        kind = JointKind.FIXED if term.placement else machine.axis(term.axis).kind
        models = " + ".join(u.text or u.model for u in term.models)
        n = sum(u.basis.n_params for u in term.models)
        known = sum(u.basis.n_params for u in term.models if u.values is not None)
        side = machine.axis_side(term.axis)
        counts = f"{n} param{'s' if n != 1 else ''}" + (f" ({known} known)" if known else "")
        where = "placement" if term.placement else "axis"
        flag = "" if side.acts else f"  (no effect: {where} on {side} chain)"
        if term.axis in machine.tools[1:]:  # a further tool point: its rows only (docs/identify.md)
            flag = f"  (acts on tool point {term.axis}'s rows)"
        flag = flag or offset_note(machine, term)
        rows.append((term.name, describe(term.name, iso, kind), models, counts + flag))
    widths = [max([w] + [len(r[k]) for r in rows]) for k, w in enumerate((7, 36, 40))]
    return [f"  {a:<{widths[0]}} {b:<{widths[1]}} {c:<{widths[2]}} {d}".rstrip() for a, b, c, d in rows]


def sensor_lines(machine: Machine) -> list[str]:
    """One line per declared sensor: name, unit, range, label and the terms that depend on it."""
    out = []
    for sensor in machine.sensors:
        users = [t.name for t in machine.terms
                 if any(u.variable == sensor.name or sensor.name in u.basis.axes for u in t.models)]
        rng = f" range {sensor.range[0]:g} .. {sensor.range[1]:g}" if sensor.range else ""
        label = f' "{sensor.label}"' if sensor.label else ""
        out.append(f"  {sensor.name}{label} ({sensor.unit}{rng}): " + (", ".join(users) if users else "no term"))
    return out


def machine_notes(machine: Machine, path: str | None = None) -> list[str]:
    """Remarks on a valid machine that are no error, each ``note: FILE:LINE:COL: what — why it matters``: a
    declared sensor no term depends on (docs/thermal.md)."""
    out = []
    for sensor in machine.sensors:
        if sensor.name in machine.used_sensors:
            continue
        where = sensor.location
        at = f"{path or where.file}:{where.line}:{where.column}: " if where is not None else ""
        out.append(f"note: {at}sensor {sensor.name} is used by no term — its column is read from measurement "
                   f"files but nothing depends on it; add a term of it (e.g. `EZZ += poly(1) of={sensor.name}`) or "
                   "let `diagnose` propose one")
    return out

