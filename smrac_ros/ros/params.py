"""Declare the scenario schema as ROS parameters and read a validated Scenario back."""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from smrac_ros.scenario import SCHEMA, Scenario

_TYPES = {"float": Parameter.Type.DOUBLE, "int": Parameter.Type.INTEGER, "bool": Parameter.Type.BOOL,
          "str": Parameter.Type.STRING, "floats": Parameter.Type.DOUBLE_ARRAY}


def declare_scenario(node: Node, mutable=()) -> None:
    """Declare every scenario key on ``node`` with its default, description and range.

    Every key is read-only except those in ``mutable`` (the node validates changes to them).
    """
    for f in SCHEMA:
        desc = ParameterDescriptor(description=f.description, type=_TYPES[f.kind].value,
                                   read_only=f.key not in mutable)
        if f.kind == "float" and f.low is not None:
            desc.floating_point_range = [FloatingPointRange(from_value=float(f.low), to_value=float(f.high))]
        if f.kind == "int" and f.low is not None:
            desc.integer_range = [IntegerRange(from_value=int(f.low), to_value=int(f.high), step=1)]
        if f.choices:
            desc.additional_constraints = f"one of {list(f.choices)}"
        node.declare_parameter(f.key, f.default, desc)


def scenario_from_parameters(node: Node) -> Scenario:
    """Validated Scenario from the node's parameters (raises ScenarioError naming the key)."""
    values = {}
    for f in SCHEMA:
        v = node.get_parameter(f.key).value
        values[f.key] = list(v) if f.kind == "floats" else v
    return Scenario.from_flat(values)
