"""A node's parameters: the mission's (core/parameters.py) and the graph's (ros/settings.py),
declared with their descriptions, read from the parameter file and validated, plus the
nodes' own.

Once validated, each parameter's descriptor says what `ros2 param describe` should: its range
(floats), its allowed values (strings) and whether it may change in flight. Every parameter is
read-only except those a node applies live (the controllers: Spec.live), which `ros2 param set`
changes through the same validation as at start (LiveParameters)."""
from __future__ import annotations

import math
import os
import re
from fractions import Fraction
from pathlib import Path
import sys
from typing import Callable

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                 SetParametersResult)
from rclpy.node import Node

from angle_coverage_ros.core.parameters import (ROS_STANDARD_KEYS, SPEC_BY_ATTR, SPEC_BY_KEY, SPECS,
                                                MissionParameters, ParameterError, Spec,
                                                resolve_map_path)
from angle_coverage_ros.ros.interface import OVERRIDDEN_POLICIES
from angle_coverage_ros.ros.settings import NODE_PARAMETERS, ROS_SPECS, RosSettings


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


def plain(value):
    """A ROS parameter value as the mission parameters take it: arrays as lists."""
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    return list(value)


RCL_TRUE = frozenset("true True TRUE yes Yes YES on On ON y Y".split())
RCL_FALSE = frozenset("false False FALSE no No NO off Off OFF n N".split())
C_INTEGER = re.compile(r"[+-]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")   # strtol, base 0
C_NAN = re.compile(r"[+-]?nan(?:\([0-9A-Za-z_]*\))?", re.IGNORECASE)          # strtod's NAN(chars)
INT64 = range(-2**63, 2**63)
DBL_MIN = sys.float_info.min


def rcl_kind(text: str) -> str:
    """The kind rcl gives the value of `-p name:=text`: bool, int, double, string or array
    (its YAML value parser: a quoted text is a string; then its bool words, a C integer of
    any base that strtoll reads without ERANGE, a C double that strtod reads without ERANGE,
    else a string)."""
    text = text.strip()
    if text[:1] in ("'", '"'):
        return "string"
    if text.startswith("[") and text.endswith("]"):     # kind of its first element
        first = text[1:-1].split(",")[0].strip()
        return "array" if not first else rcl_kind(first) + " array"
    if text in RCL_TRUE or text in RCL_FALSE:
        return "bool"
    if C_INTEGER.fullmatch(text) and _c_integer(text) in INT64:
        return "int"
    return "double" if _strtod_reads(text) else "string"


def _c_integer(text: str) -> int:
    digits = text.lstrip("+-")
    base = 16 if digits[:2].lower() == "0x" else 8 if digits.startswith("0") and digits != "0" else 10
    value = int(digits[2:] if base == 16 else digits, base)
    return -value if text.startswith("-") else value


def _strtod_reads(text: str) -> bool:
    """Whether C's strtod reads the whole text without ERANGE: no overflow to inf, and no
    underflow (a result below the smallest normal double, or 0, that is not the text's value
    exactly)."""
    bare = text.lower().lstrip("+-")
    if bare in (".inf", ".nan") or C_NAN.fullmatch(text):    # YAML's spellings, read by rcl too
        return True
    if "_" in text:                    # Python's float() takes 1_0, C's strtod does not
        return False
    hexadecimal = bare.startswith("0x")
    try:
        value = float.fromhex(text) if hexadecimal else float(text)
    except (ValueError, OverflowError):                   # OverflowError: a hex float past range
        return False
    if math.isinf(value):
        return bare in ("inf", "infinity")
    if math.isnan(value) or abs(value) > DBL_MIN:
        return True
    exact = _exact_value(bare, hexadecimal)      # tiny before rounding and inexact: underflow
    return exact >= DBL_MIN or Fraction(abs(value)) == exact


def _exact_value(bare: str, hexadecimal: bool) -> Fraction:
    """The unsigned number a finite C floating text (sign stripped, lower case) spells."""
    if not hexadecimal:
        return Fraction(bare)
    digits, _, exponent = bare[2:].partition("p")
    whole, _, fraction = digits.partition(".")
    return Fraction(int(whole + fraction or "0", 16)) * Fraction(2) ** (int(exponent or "0")
                                                                     - 4 * len(fraction))


def held_kind(value) -> str:
    """rcl_kind's name for the kind of a value rclpy holds."""
    if isinstance(value, (str, bool, int, float)):
        return ("bool" if isinstance(value, bool) else "int" if isinstance(value, int)
                else "double" if isinstance(value, float) else "string")
    value = list(value)
    return held_kind(value[0]) + " array" if value else "array"


def unapplied_command_line_value(argv: list[str], overrides: dict) -> ParameterError | None:
    """A `-p name:=value` given after every --params-file that rcl did not apply. Given a
    parameter twice, rcl keeps the kind it meets first in its order (bool, int, double,
    string, arrays), whichever came last: a double over the file's integer, or a string over
    its number, is dropped without a word, and the node would fly a value its user did not
    mean. The node holds the value of its kind, so a kind other than the -p text's is the
    file's."""
    args, inside = [], False
    for a in argv:                     # every --ros-args ... [--] section, in order
        if a == "--ros-args":
            inside = True
        elif a == "--":
            inside = False
        elif inside:
            args.append(a)
    after = max((k for k, a in enumerate(args) if a == "--params-file"), default=-1) + 1
    last: dict[str, str] = {}
    for k in range(after, len(args) - 1):
        if args[k] in ("-p", "--param"):
            name, sep, text = args[k + 1].partition(":=")
            if sep and ":" not in name:        # node-prefixed rules are rcl's own business
                last[name] = text
    for name, text in last.items():
        if name not in overrides:
            continue
        have, given = overrides[name].value, rcl_kind(text)
        if held_kind(have) != given:
            return ParameterError(name, text, f"not applied: rcl keeps the parameter "
                                  f"file's {plain(have)!r} when the command line gives a "
                                  f"{given} for its {held_kind(have)}: write it as the file does")
    return None


def declare_parameters(node: Node, extra: dict[str, str] | None = None
                       ) -> tuple[MissionParameters, RosSettings]:
    """Declare every mission and ros.* parameter (with its description) and build both,
    validated; a bad, missing or unknown one raises ParameterError naming it."""
    values = {}
    for s in SPECS + ROS_SPECS:
        desc = ParameterDescriptor(name=s.key, description=s.description, dynamic_typing=True)
        v = node.declare_parameter(s.key, None, desc).value
        if v is not None:
            values[s.key] = plain(v)
    for key, text in (extra or {}).items():
        node.declare_parameter(key, None, ParameterDescriptor(name=key, description=text,
                                                              dynamic_typing=True))
    dropped = unapplied_command_line_value(sys.argv, getattr(node, "_parameter_overrides", {}))
    if dropped is not None:
        raise dropped
    known = {s.key for s in SPECS + ROS_SPECS} | set(extra or {}) | set(NODE_PARAMETERS)
    for key, param in getattr(node, "_parameter_overrides", {}).items():
        if key not in known and key not in ROS_STANDARD_KEYS and not key.startswith("qos_overrides."):
            raise ParameterError(key, param.value, "unknown parameter; known: "
                                 + ", ".join(s.key for s in SPECS + ROS_SPECS))
    folder = params_file_folder(sys.argv)
    if folder is not None:
        values.update(resolve_map_path(values, Path(folder)))
    node_keys = frozenset(NODE_PARAMETERS)
    return (MissionParameters.from_mapping(values, extra_keys=node_keys),
            RosSettings.from_mapping(values, extra_keys=node_keys))


def descriptor(spec: Spec, live: bool) -> ParameterDescriptor:
    """What `ros2 param describe` shows of a parameter once it is validated."""
    d = ParameterDescriptor(name=spec.key, description=spec.description, dynamic_typing=True,
                            read_only=not live)
    if spec.bounds is not None:
        d.floating_point_range = [FloatingPointRange(from_value=spec.bounds[0],
                                                     to_value=spec.bounds[1], step=0.0)]
    if spec.kind == "int":      # a 64-bit integer, as rcl reads one
        d.integer_range = [IntegerRange(from_value=-2 ** 63, to_value=2 ** 63 - 1, step=1)]
    said = []
    if spec.choices:
        said.append("one of: " + ", ".join(spec.choices))
    if spec.kind == "floats":
        said.append("a list of floats" + (f", {spec.length} of them" if spec.length else ""))
    said.append("changeable in flight, validated as at start" if live else
                "read-only: set at start (parameter file or -p)")
    d.additional_constraints = "; ".join(said)
    return d


def finish_declaring(node: Node, live: frozenset[str] = frozenset(),
                     sim_time_refused: str | None = None, drones: int | None = None) -> None:
    """Give every mission and ros.* parameter its final descriptor (read-only unless in live),
    make the node's own parameters read-only (drone_id in 1..drones, expected_readers >= 0),
    and refuse use_sim_time changing in flight (sim_time_refused: why this node can never
    take it, said instead)."""
    start_time = node.get_parameter("use_sim_time").value

    def hold_sim_time(changes: list) -> SetParametersResult:
        for prm in changes:
            if prm.name == "use_sim_time" and prm.value != start_time:
                return SetParametersResult(successful=False, reason=(
                    f"parameter 'use_sim_time' = {prm.value}: " + (sim_time_refused or (
                        f"set at start only (this node started with {start_time}; its clock, "
                        "stamps and timeouts follow it); restart the node to change it"))))
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(hold_sim_time)
    for s in SPECS + ROS_SPECS:
        node.set_descriptor(s.key, descriptor(s, s.key in live))
    ranges = {"expected_readers": (0, 2 ** 63 - 1),
              **({"drone_id": (1, drones)} if drones else {})}
    for key, text in NODE_PARAMETERS.items():
        if node.has_parameter(key):
            d = ParameterDescriptor(name=key, description=text, dynamic_typing=True,
                                    read_only=True, additional_constraints="read-only: set at start")
            if key in ranges:
                d.integer_range = [IntegerRange(from_value=ranges[key][0],
                                                to_value=ranges[key][1], step=1)]
            node.set_descriptor(key, d)


def refuse_unknown_qos_overrides(*nodes: Node) -> None:
    """Once every endpoint exists: a qos_overrides.* parameter that no endpoint of the nodes
    (one node, or a controller group sharing its arguments) declared, a misspelt topic or
    policy or a topic they do not have, raises ParameterError naming it and what they take;
    rclpy alone would accept and ignore it."""
    given = {k: v.value for node in nodes
             for k, v in getattr(node, "_parameter_overrides", {}).items()
             if k.startswith("qos_overrides.")}
    declared = {k for node in nodes for k in node._parameters if k.startswith("qos_overrides.")}
    for key, value in given.items():
        if key not in declared:
            endpoints = sorted({k[len("qos_overrides."):k.rindex(".")] for k in declared})
            raise ParameterError(key, value, "no endpoint of this node takes it; its endpoints: "
                                 + ", ".join(endpoints) + "; policies: "
                                 + ", ".join(OVERRIDDEN_POLICIES))


LIVE_KEYS = frozenset(s.key for s in SPECS if s.live)


class LiveParameters:
    """`ros2 param set` of the live mission parameters: the changed parameters replace the
    current ones through MissionParameters' validation (a bad value is refused with the
    reason, naming the parameter), then `apply` takes the new parameters. The input box may
    narrow in flight but not grow past the one the mission started with: that is what the
    drones fly (the simulator clamps to it), and the QP must command only what is flown."""

    def __init__(self, node: Node, params: MissionParameters,
                 apply: Callable[[MissionParameters], None]):
        self.node, self.params, self.apply = node, params, apply
        self.start = params
        self.pending: tuple[MissionParameters, dict] | None = None
        node.add_on_set_parameters_callback(self.on_set)
        # applied only once every check of the batch passed (another callback, e.g. the
        # use_sim_time hold, may still refuse it after on_set accepted its part)
        node.add_post_set_parameters_callback(self.on_applied)

    def outside_start_box(self, new: MissionParameters) -> str | None:
        lo, hi = self.start.velocity_min, self.start.velocity_max
        for attr, sign in (("velocity_min", -1.0), ("velocity_max", 1.0)):
            value = getattr(new, attr)
            if any(sign * (v - s) > 0.0 for v, s in zip(value, getattr(self.start, attr))):
                key = SPEC_BY_ATTR[attr].key
                return (f"parameter {key!r} = {list(value)}: must lie within the input box the "
                        f"mission started with, {list(lo)} to {list(hi)} (what the drones fly); "
                        "a wider box needs a restart")
        return None

    def on_set(self, changes: list) -> SetParametersResult:
        self.pending = None
        attrs = {}
        for prm in changes:
            if prm.name in LIVE_KEYS:
                attrs[SPEC_BY_KEY[prm.name].attr] = plain(prm.value)
        if not attrs:
            return SetParametersResult(successful=True)
        try:
            new = self.params.replace(**attrs)
        except ParameterError as e:
            return SetParametersResult(successful=False, reason=str(e))
        wider = self.outside_start_box(new)
        if wider:
            return SetParametersResult(successful=False, reason=wider)
        self.pending = (new, attrs)
        return SetParametersResult(successful=True)

    def on_applied(self, changes: list) -> None:
        if self.pending is None or not any(prm.name in LIVE_KEYS for prm in changes):
            return
        new, attrs = self.pending
        self.pending = None
        self.params = new
        self.apply(new)
        self.node.get_logger().info("in flight: " + ", ".join(
            f"{SPEC_BY_ATTR[a].key} = {getattr(new, a)!r}" for a in attrs))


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
