"""The nodes of a mission graph, once: the package's launcher (supervisor.py) turns them into
processes, the launch files (launch/*.launch.py) into launch_ros Node actions, so both start
the same nodes with the same parameters and remaps.

A real-drone graph (simulator=False) has no simulator, runs free-running on wall time, and
remaps each drone's pose and cmd_vel onto the drone's own topics (a drones file, read by
read_drones_file).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from angle_coverage_ros.core.parameters import MissionParameters, ParameterError, read_yaml
from angle_coverage_ros.ros.settings import RosSettings

PACKAGE = "angle_coverage_ros"
QOS_POLICIES = {"reliability": ("reliable", "best_effort"),
                "durability": ("volatile", "transient_local")}


@dataclass(frozen=True)
class NodeSpec:
    """One node process: `ros2 run angle_coverage_ros <executable>` in <namespace>, with the
    parameter file, then these parameters and remaps."""
    name: str                       # the node's full name without the leading slash
    executable: str                 # importance_node, controller_node, controller_group, simulator_node
    namespace: str = ""             # "" (root) or "/droneI"
    parameters: dict[str, Any] = field(default_factory=dict)
    remappings: tuple[tuple[str, str], ...] = ()
    arguments: tuple[str, ...] = ()         # before --ros-args (controller_group's drones)
    drones: tuple[int, ...] = ()            # the drones (1..n) whose controllers it runs


@dataclass(frozen=True)
class DroneTopics:
    pose: str
    cmd_vel: str


@dataclass(frozen=True)
class DronesFile:
    """Where each real drone's pose comes from and its command goes, and the pose QoS."""
    drones: tuple[DroneTopics, ...]
    pose_qos: dict[str, Any]


def mission_graph(params: MissionParameters, ros: RosSettings, *, recorders: int = 0,
                  simulator: bool = True, drones: DronesFile | None = None,
                  per_process: int = 1) -> list[NodeSpec]:
    """The importance node, a controller per drone and (simulated) the simulator.

    recorders: readers besides the graph's own that a lock-step node waits for before its
    first message (the launcher's recorder). drones: a real-drone graph's remaps and pose QoS
    (simulator=False); then every node is on wall time. per_process > 1: the controllers of
    that many drones share a process (controller_group), each still its own node."""
    n = params.n
    if isinstance(per_process, bool) or not isinstance(per_process, int) or per_process < 1:
        raise ParameterError("drones_per_process", per_process, "must be an integer >= 1")
    if per_process > 1 and drones is not None:
        raise ParameterError("drones_per_process", per_process, "must be 1 with a drones file "
                             "(each real drone's controller has its own remaps)")
    if drones is not None and len(drones.drones) != n:
        raise ParameterError("drones", len(drones.drones), f"must list one entry per drone: "
                             f"team.initial_positions holds {n}")
    sim_time = simulator
    # who reads each pose and the importance node's message: every controller, or each
    # group once (controller_group shares its subscriptions)
    readers = n if per_process == 1 else -(-n // per_process)
    remaps: tuple[tuple[str, str], ...] = ()
    qos: dict[str, Any] = {}
    if drones is not None:
        for i, d in enumerate(drones.drones):
            remaps += ((ros.namespace(i + 1) + "/pose", d.pose),)
            for policy, value in drones.pose_qos.items():
                qos[f"qos_overrides.{d.pose}.subscription.{policy}"] = value
    out = [NodeSpec("importance_node", "importance_node",
                    parameters={"use_sim_time": sim_time, "expected_readers": readers + recorders,
                                **qos},
                    remappings=remaps)]
    if per_process > 1:
        for first in range(1, n + 1, per_process):
            group = tuple(range(first, min(n, first + per_process - 1) + 1))
            name = "controllers_" + "-".join(str(i) for i in sorted({group[0], group[-1]}))
            out.append(NodeSpec(name, "controller_group",
                                parameters={"use_sim_time": sim_time,
                                            "expected_readers": 1 + recorders},
                                arguments=tuple(a for i in group
                                                for a in ("--drone", f"{i}:{ros.namespace(i)}")),
                                drones=group))
    for i in range(1, n + 1) if per_process == 1 else ():
        ns = ros.namespace(i)
        own = remaps
        if drones is not None:
            own = remaps + ((ns + "/cmd_vel", drones.drones[i - 1].cmd_vel),)
        out.append(NodeSpec(f"{ns.strip('/')}/controller_node", "controller_node", ns,
                            {"drone_id": i, "use_sim_time": sim_time,
                             "expected_readers": 1 + recorders, **qos}, own, drones=(i,)))
    if simulator:
        out.append(NodeSpec("simulator_node", "simulator_node",
                            parameters={"expected_readers": readers + 1 + recorders}))
    return out


def ros_arguments(spec: NodeSpec, config: Path, overrides: list[str]) -> list[str]:
    """The node's --ros-args as `ros2 run` takes them: the parameter file, the run's
    overrides (key:=value), the node's namespace, remaps and parameters."""
    args = [*spec.arguments, "--ros-args", "--params-file", str(config)]
    for o in overrides:
        args += ["-p", o]
    if spec.namespace:
        args += ["-r", f"__ns:={spec.namespace}"]
    for a, b in spec.remappings:
        args += ["-r", f"{a}:={b}"]
    for key, value in spec.parameters.items():
        args += ["-p", f"{key}:={_yaml_value(value)}"]
    return args


def _yaml_value(v) -> str:
    return "true" if v is True else "false" if v is False else str(v)


def read_drones_file(path: str | Path) -> DronesFile:
    """A real-drone graph's drones file (config/real_drones.yaml shows the format); a bad one
    is a ParameterError naming the key."""
    path = Path(path)
    doc = read_yaml(path, "drones")
    if not isinstance(doc, dict) or not isinstance(doc.get("drones"), list) or not doc["drones"]:
        raise ParameterError("drones", str(path), "must hold a non-empty list 'drones' of "
                             "{pose: <topic>, cmd_vel: <topic>}")
    drones = []
    for k, d in enumerate(doc["drones"]):
        if not isinstance(d, dict) or set(d) != {"pose", "cmd_vel"} or not all(
                isinstance(v, str) and v.startswith("/") for v in d.values()):
            raise ParameterError(f"drones[{k}]", d, "must be {pose: /topic, cmd_vel: /topic} "
                                 "(absolute topic names)")
        drones.append(DroneTopics(d["pose"], d["cmd_vel"]))
    qos = doc.get("pose_qos", {}) or {}
    if not isinstance(qos, dict):
        raise ParameterError("pose_qos", qos, "must map QoS policies to values")
    for policy, value in qos.items():
        if policy == "depth":
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ParameterError("pose_qos.depth", value, "must be an integer >= 1")
        elif policy in QOS_POLICIES:
            if value not in QOS_POLICIES[policy]:
                raise ParameterError(f"pose_qos.{policy}", value,
                                     "must be one of " + ", ".join(QOS_POLICIES[policy]))
        else:
            raise ParameterError(f"pose_qos.{policy}", value, "unknown policy; known: "
                                 + ", ".join([*QOS_POLICIES, "depth"]))
    return DronesFile(tuple(drones), dict(qos))


# -- the launch files' side ----------------------------------------------------------------

def launch_arguments(share: Path, real: bool = False) -> list[tuple[str, str, str]]:
    """(name, default, description) of every launch argument of mission.launch.py (real:
    real_drones.launch.py); an empty default means the parameter file's value."""
    args = [("config", str(share / "config" / "paper.yaml"),
             "the ROS 2 parameter file of the mission")]
    if real:
        args.append(("drones", str(share / "config" / "real_drones.yaml"),
                     "each drone's pose and cmd_vel topics and the pose QoS"))
    else:
        args.append(("timing", "", "lock_step or free_running (default: the file's ros.timing)"))
    args += [("model", "", "compressed or exact (default: the file's coverage.model)"),
             ("drone_namespace", "", "namespace of drone i with {id} (default: the file's "
                                     "ros.drone_namespace)"),
             ("rviz", "false", "also start RViz2 with rviz/mission.rviz"),
             ("nodes", "all", "the parts of the graph started here: all, or a comma-separated "
                              "list of importance, controllers" + ("" if real else ", simulator")
              + " (the others on other hosts, found through ROS_DISCOVERY_SERVER)")]
    if not real:
        args.append(("drones_per_process", "1", "controllers of this many drones share a "
                                                "process (controller_group); 1: one each"))
    return args


def launch_graph(values: dict[str, str], simulated: bool = True
                 ) -> tuple[Path, list[NodeSpec], dict[str, Any]]:
    """(parameter file, nodes, the parameters every node gets on top of the file) for the
    launch arguments' values; a bad argument or file is a ParameterError naming it, before
    any node starts."""
    from angle_coverage_ros.core.parameters import load_parameters
    from angle_coverage_ros.ros.settings import load_settings

    config = Path(values["config"])
    overrides: dict[str, Any] = {}
    if values.get("model"):
        overrides["coverage.model"] = values["model"]
    if values.get("drone_namespace"):
        overrides["ros.drone_namespace"] = values["drone_namespace"]
    if simulated and values.get("timing"):
        overrides["ros.timing"] = values["timing"]
    if not simulated:
        overrides["ros.timing"] = "free_running"     # real drones: no lock-step without a simulator
    params = load_parameters(config, overrides=overrides)
    ros = load_settings(config, overrides=overrides)
    if params.importance_map:       # absolute: a node cannot tell which file it came from
        overrides["target.importance_map"] = params.importance_map
    drones = None if simulated else read_drones_file(values["drones"])
    per_process = values.get("drones_per_process") or "1"
    if not per_process.isdigit():
        raise ParameterError("drones_per_process", per_process, "must be an integer >= 1")
    from angle_coverage_ros.launcher.hosts import (EXECUTABLE_PART, NODE_PARTS, HostsError,
                                                   parse_node_parts)
    try:
        parts = parse_node_parts(values.get("nodes") or "all")
    except HostsError as e:
        raise ParameterError("nodes", values["nodes"], str(e).split(": ", 1)[1]) from None
    if not simulated and "simulator" in parts and parts != frozenset(NODE_PARTS):
        # real drones have no simulator: that alone would start nothing
        raise ParameterError("nodes", values["nodes"], "real drones have no simulator: 'all' "
                             "or a comma-separated list of importance, controllers")
    specs = mission_graph(params, ros, simulator=simulated, drones=drones,
                          per_process=int(per_process))
    return config, [s for s in specs if EXECUTABLE_PART[s.executable] in parts], overrides
