"""Declare the scenario schema as ROS parameters and read a validated Scenario back."""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from smrac_ros.scenario import SCHEMA, Scenario, ScenarioError, another_systems_default, own_fields, refusal


def _naming(node: Node) -> dict:
    """The node's ``system.name`` and ``system.module``: the system whose own keys it declares."""
    return {key: node.get_parameter(key).value for key in ("system.name", "system.module")}


def plain(value):
    """A parameter's value as the scenario takes it: a list for an array (rclpy gives arrays as array.array or
    numpy arrays)."""
    return list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value


_TYPES = {"float": Parameter.Type.DOUBLE, "int": Parameter.Type.INTEGER, "bool": Parameter.Type.BOOL,
          "str": Parameter.Type.STRING, "floats": Parameter.Type.DOUBLE_ARRAY}


def declare_scenario(node: Node, mutable=()) -> None:
    """Declare every key of the class on ``node`` with its default, description and range, and then the
    own keys of the system its ``system.name`` / ``system.module`` name (``smrac_ros.systems``).

    Every key is read-only except those in ``mutable`` (the node validates changes to them).
    """
    _declare(node, SCHEMA, mutable)
    _declare(node, own_fields(_naming(node)), mutable)
    _refuse_undeclared(node)


# rclpy's own parameters, which a parameters file or the command line may set on any node
ROS_OWN = ("use_sim_time", "start_type_description_service")


def _refuse_undeclared(node: Node) -> None:
    """A value given for a key the node did not declare (another system's, or no system's) would be dropped
    by rclpy without a word: it is refused by name (``ScenarioError``), as the scenario check refuses it.

    rclpy keeps the command line's and the parameters files' values in ``Node._parameter_overrides``
    (no public accessor in Jazzy's rclpy); without it nothing is checked here.
    """
    given = getattr(node, "_parameter_overrides", {}) or {}
    for key, param in given.items():
        if node.has_parameter(key) or key in ROS_OWN or key.startswith("qos_overrides."):
            continue
        value = plain(param.value)
        if another_systems_default(key, value):        # written back at its default (an older file): no choice
            continue
        raise ScenarioError(refusal(key, _naming(node), value))


def _declare(node: Node, fields, mutable) -> None:
    for f in fields:
        desc = ParameterDescriptor(description=f.description, type=_TYPES[f.kind].value,
                                   read_only=f.key not in mutable)
        if f.kind == "float" and f.low is not None:
            desc.floating_point_range = [FloatingPointRange(from_value=float(f.low), to_value=float(f.high))]
        if f.kind == "int" and f.low is not None:
            desc.integer_range = [IntegerRange(from_value=int(f.low), to_value=int(f.high), step=1)]
        if f.choices:
            desc.additional_constraints = f"one of {list(f.choices)}"
        # an empty list has no type of its own (rclpy would take it for bytes), and a params file's
        # ``[]`` sets nothing: such a key is declared by its type, and unset reads as its default
        node.declare_parameter(f.key, _TYPES[f.kind] if f.default == [] else f.default, desc)


def scenario_from_parameters(node: Node) -> Scenario:
    """Validated Scenario from the node's parameters (raises ScenarioError naming the key)."""
    values = {}
    for f in SCHEMA + own_fields(_naming(node)):
        try:
            v = node.get_parameter(f.key).value
        except ParameterUninitializedException:          # declared by its type (an empty list), never set
            v = f.default
        values[f.key] = list(v) if f.kind == "floats" else v
    return Scenario.from_flat(values)
