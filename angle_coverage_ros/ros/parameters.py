"""A node's parameters: the mission's (core/parameters.py) and the graph's (ros/settings.py),
declared with their descriptions, read from the parameter file and validated, plus the
nodes' own."""
from __future__ import annotations

import os
import sys

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from angle_coverage_ros.core.parameters import (ROS_STANDARD_KEYS, SPECS, MissionParameters,
                                                ParameterError)
from angle_coverage_ros.ros.settings import ROS_SPECS, RosSettings


NODE_PARAMETERS = {
    "drone_id": "controller_node: which drone this controller flies, 1..n",
    "expected_readers": "lock_step: a node publishes its first message only once each of its "
                        "topics has this many matched readers (default: the nodes of the "
                        "graph itself; a recorder adds one; 0: do not wait)",
}


def expected_readers(node: Node, default: int) -> int:
    """The expected_readers parameter (declared here), refusing anything but an int >= 0."""
    node.declare_parameter("expected_readers", None, ParameterDescriptor(
        name="expected_readers", description=NODE_PARAMETERS["expected_readers"],
        dynamic_typing=True))
    v = node.get_parameter("expected_readers").value
    if v is None:
        return default
    if not isinstance(v, int) or isinstance(v, bool) or v < 0:
        raise ParameterError("expected_readers", v, "must be an integer >= 0")
    return v


def declare_parameters(node: Node, extra: dict[str, str] | None = None
                       ) -> tuple[MissionParameters, RosSettings]:
    """Declare every mission and ros.* parameter (with its description) and build both,
    validated; a bad, missing or unknown one raises ParameterError naming it."""
    values = {}
    for s in SPECS + ROS_SPECS:
        desc = ParameterDescriptor(name=s.key, description=s.description, dynamic_typing=True)
        v = node.declare_parameter(s.key, None, desc).value
        if v is not None:
            values[s.key] = list(v) if not isinstance(v, (str, int, float, bool)) else v
    for key, text in (extra or {}).items():
        node.declare_parameter(key, None, ParameterDescriptor(name=key, description=text,
                                                              dynamic_typing=True))
    known = {s.key for s in SPECS + ROS_SPECS} | set(extra or {}) | set(NODE_PARAMETERS)
    for key, param in getattr(node, "_parameter_overrides", {}).items():
        if key not in known and key not in ROS_STANDARD_KEYS and not key.startswith("qos_overrides."):
            raise ParameterError(key, param.value, "unknown parameter; known: "
                                 + ", ".join(s.key for s in SPECS + ROS_SPECS))
    v = values.get("target.importance_map")
    if isinstance(v, str) and v and not os.path.isabs(v):
        folder = params_file_folder(sys.argv)
        if folder is not None:
            values["target.importance_map"] = os.path.normpath(os.path.join(folder, v))
    node_keys = frozenset(NODE_PARAMETERS)
    return (MissionParameters.from_mapping(values, extra_keys=node_keys),
            RosSettings.from_mapping(values, extra_keys=node_keys))


def params_file_folder(argv: list[str]) -> str | None:
    """The folder of the last --params-file of argv's ROS arguments (None if none): a
    relative target.importance_map means that file's folder, as for the offline simulator."""
    folder = None
    for k, a in enumerate(argv[:-1]):
        if a == "--params-file":
            folder = os.path.dirname(os.path.abspath(argv[k + 1]))
    return folder


def node_parameter(node: Node, key: str, default):
    v = node.get_parameter(key).value
    return default if v is None else v
