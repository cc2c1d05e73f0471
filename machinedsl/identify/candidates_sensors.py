"""diagnose's candidates for a machine that declares sensors (temperatures): what each sensor may explain.

For every declared sensor S (reference T_ref, 20 °C), beside the geometric candidates and scored the same way
(docs/thermal.md, "Diagnosis with sensors"):

- **linear in S at the tool**: each translation and rotation of the tool, ``E<c><A> += poly(1) of=S`` for c in
  X, Y, Z, A, B, C on the axis A that carries the tool (the last axis of the tool's chain; without one, of the
  workpiece's): the structure the sensor sits on grows or bends with its temperature (µm or µrad per K);
- **an axis scale by S**: ``E<own><A> += basis(A * (S - T_ref))`` on each linear axis with a range: the scale or
  ball screw of A expands with S (the coefficient in µm per mm per K is the expansion in ppm/K over 1000);
- **a lag of S at the tool**: ``E<c><A> += lag(tau=τ) of=S``, the structure following S through a first-order lag
  (a housing after its spindle), τ estimated from the data (``machinedsl.identify.sensor_lags``).
"""

from __future__ import annotations

from machinedsl.language import ast
from machinedsl.language.edit import number
from machinedsl.model import Machine
from machinedsl.terms.call import ModelCall, Proposal
from machinedsl.terms.context import own_component
from machinedsl.terms.lag import SENSOR

COMPONENTS = "XYZABC"
#: the model of an error linear in a sensor, and its call
LINEAR = ModelCall("poly", (1.0,))


def tool_axis(machine: Machine) -> str | None:
    """The axis whose body carries the tool (the last axis of the tool's chain; without one, the workpiece's)."""
    for body in (machine.tool, machine.workpiece):
        axes = [j.axis for j in machine.chain_to(body) if j.is_axis]
        if axes:
            return axes[-1]
    return None


def sensor_terms(machine: Machine) -> list[str]:
    """The terms the sensor candidates use (for their first-order columns)."""
    axis = tool_axis(machine)
    if not machine.sensors or axis is None:
        return []
    scales = [f"E{own_component(j)}{j.axis}" for j in machine.axes if j.is_linear and j.range]
    return list(dict.fromkeys([f"E{c}{axis}" for c in COMPONENTS] + scales))


def what(component: str) -> str:
    return (f"moves in {component.lower()}" if component in "XYZ"
            else f"turns about {({'A': 'x', 'B': 'y', 'C': 'z'})[component]}")


def named(machine: Machine, sensor: str) -> str:
    s = machine.sensor(sensor)
    return f"{s.name} ({s.label})" if s.label else s.name


def sensor_proposals(machine: Machine) -> list[Proposal]:
    """The linear and axis-scale candidates of every declared sensor (module docstring); none without sensors."""
    axis = tool_axis(machine)
    if axis is None:
        return []
    out: list[Proposal] = []
    for sensor in machine.sensors:
        who = named(machine, sensor.name)
        for c in COMPONENTS:
            unit = "um/K" if c in "XYZ" else "urad/K"
            out.append(Proposal(f"E{c}{axis}", ModelCall(LINEAR.name, LINEAR.args, of=sensor.name), SENSOR.name,
                                f"the tool {what(c)} with {who}: the structure the sensor is on grows or bends with "
                                f"its temperature ({unit})"))
        deviation = ast.BinOp("-", ast.Ref(sensor.name, ast.NOWHERE), number(sensor.reference), ast.NOWHERE)
        for joint in machine.axes:
            if not joint.is_linear or not joint.range:
                continue
            scale = ast.BinOp("*", ast.Ref(joint.axis, ast.NOWHERE), deviation, ast.NOWHERE)
            out.append(Proposal(f"E{own_component(joint)}{joint.axis}", ModelCall("basis", (scale,)), SENSOR.name,
                                f"the scale of {joint.axis} follows {who}: the {joint.axis} scale or ball screw "
                                "expands with that temperature (um per mm per K; x 1000 = ppm/K)"))
    return out


def sensor_of(call: ModelCall, machine: Machine) -> str | None:
    """The sensor a model call is a function of (``of=S``, or a ``basis`` naming S), or None."""
    if call.of is not None:
        return call.of if call.of in machine.sensor_names else None
    names = set(machine.sensor_names)
    found = [n for a in call.args if isinstance(a, ast.BinOp | ast.Ref | ast.Neg | ast.Call)
             for n in _refs(a) if n in names]
    return found[0] if found else None


def _refs(node) -> list[str]:
    if isinstance(node, ast.Ref):
        return [node.name]
    out = []
    for name in ("left", "right", "operand", "arg"):
        child = getattr(node, name, None)
        if child is not None:
            out += _refs(child)
    return out
