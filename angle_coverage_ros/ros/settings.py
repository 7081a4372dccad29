"""The ROS graph's own parameters (the ros.* keys of the parameter file): timing, message
types, namespaces, timeouts, the RViz view and checkpoints. Read with the same machinery as
the mission's (core/parameters.py), so one file and one kind of error serve both; no rclpy
here, so the offline simulator checks these keys of a file too."""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Mapping

from angle_coverage_ros.core.parameters import (POSITIVE, MissionParameters, ParameterError, Spec,
                                                SpecParameters, coerce, node_sections,
                                                read_parameter_file)
from angle_coverage_ros.ros.checkpoint import checkpoint_path_problem

# what a node declares beside the mission's and the ros.* parameters
NODE_PARAMETERS = {
    "drone_id": "controller_node: which drone this controller flies, 1..n",
    "expected_readers": "lock_step: a node publishes its first message only once each of its "
                        "topics has this many matched readers (default: the nodes of the "
                        "graph itself; a recorder adds one; 0: do not wait)",
    "rejoin": "controller_node: true when it starts into a mission already flying (the "
              "launcher restarting it): it reads psi and the poses from the next round on, "
              "not the writers' history of up to 1000 rounds, whose burst delays the other "
              "drones' rounds",
}
# the names this package's nodes run under (a parameter file may hold other nodes' sections)
PACKAGE_NODES = ("simulator_node", "importance_node", "controller_node", "controller_group")
TIMING_MODES = ("lock_step", "free_running")
COMMAND_TYPES = ("twist", "twist_stamped")
CONTROLLER_INPUTS = ("psi", "sums")
POSE_TOPICS = ("per_drone", "team")
COMMAND_TOPICS = ("per_drone", "team")

ROS_SPECS: tuple[Spec, ...] = (
    Spec("ros.timing", "timing", "str",
         "lock_step (simulation: every step waits for every controller) or free_running",
         choices=TIMING_MODES),
    Spec("ros.command_type", "command_type", "str",
         "free_running cmd_vel message: twist (geometry_msgs/Twist) or twist_stamped "
         "(lock_step commands are always stamped)",
         choices=COMMAND_TYPES),
    Spec("ros.controller_input", "controller_input", "str",
         "what the importance node sends the controllers each round, compressed model: psi "
         "(whole, to every controller; each sums its own cell) or sums (each drone's sums over "
         "its cell, seven values a drone, as the exact model always does: traffic that grows "
         "with the drones, not the field)", choices=CONTROLLER_INPUTS),
    Spec("ros.pose_topics", "pose_topics", "str",
         "how the lock-step simulator publishes the drones' poses: per_drone (a PoseStamped on "
         "each drone's pose topic, as real drones do) or team (all of them in one PoseArray on "
         "/team_poses a round: n times fewer messages, for large teams)", choices=POSE_TOPICS),
    Spec("ros.command_topics", "command_topics", "str",
         "how lock-step controllers send their commands: per_drone (a TwistStamped on each "
         "drone's cmd_vel, as real drones read them) or team (one message a round per "
         "controller process on /team_commands, every drone of the process in it: fewer "
         "messages for grouped controllers)", choices=COMMAND_TOPICS),
    Spec("ros.drone_namespace", "drone_namespace", "str",
         "namespace of drone i, with {id} for i = 1..n, e.g. drone{id}"),
    Spec("ros.input_timeout", "input_timeout", "float",
         "free_running: a controller whose inputs are older than this commands zero [s]",
         bounds=POSITIVE),
    Spec("ros.command_timeout", "command_timeout", "float",
         "free_running: the simulator holds a drone whose commands are older than this [s]",
         bounds=POSITIVE),
    Spec("ros.lockstep_timeout", "lockstep_timeout", "float",
         "lock_step: wall time the simulator waits for a missing command before holding "
         "that drone still for the step [s]",
         bounds=POSITIVE),
    Spec("ros.pace", "pace", "float",
         "lock_step: the simulator's real-time factor (round k opens no sooner than k dt / pace "
         "wall seconds after the first, to watch a run live); 0: as fast as the nodes answer",
         bounds=POSITIVE),
    Spec("ros.emulator.time_constant", "emulator_time_constant", "float",
         "free_running simulator: each drone tracks its command with this first-order lag "
         "(0: p' = u) [s]", bounds=POSITIVE),
    Spec("ros.emulator.latency", "emulator_latency", "float",
         "free_running simulator: a pose is published this long after it was true [s]",
         bounds=POSITIVE),
    Spec("ros.emulator.jitter", "emulator_jitter", "float",
         "free_running simulator: plus a uniform extra delay in [0, jitter), which reorders "
         "poses [s]", bounds=POSITIVE),
    Spec("ros.emulator.noise", "emulator_noise", "float",
         "free_running simulator: standard deviation of each published pose coordinate [m]",
         bounds=POSITIVE),
    Spec("ros.emulator.drop", "emulator_drop", "float",
         "free_running simulator: probability that a pose is never published",
         bounds=(0.0, 1.0)),
    Spec("ros.emulator.clock_offset", "emulator_clock_offset", "float",
         "free_running simulator: the drones' clock minus the graph's, in every pose stamp [s]"),
    Spec("ros.emulator.pose_period", "emulator_pose_period", "float",
         "free_running simulator: a pose of every drone this often (a motion-capture rate) "
         "[s]", bounds=POSITIVE),
    Spec("ros.emulator.seed", "emulator_seed", "int",
         "free_running simulator: seed of the noise, drops and jitter"),
    Spec("ros.visualization_period", "visualization_period", "float",
         "period of the RViz map and markers [s of mission time]",
         bounds=POSITIVE),
    Spec("ros.checkpoint_path", "checkpoint_path", "str",
         "importance_node: file psi is checkpointed to and restored from ('' for none)"),
    Spec("ros.checkpoint_period", "checkpoint_period", "float",
         "importance_node: checkpoint every this many seconds of mission time, and on shutdown",
         bounds=POSITIVE),
)
_KEY = {s.attr: s.key for s in ROS_SPECS}
_NAMESPACE = re.compile(r"/?[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*")


@dataclass(frozen=True)
class RosSettings(SpecParameters):
    """How the graph runs a mission; the defaults are those of config/paper.yaml."""

    SPECS: ClassVar[tuple[Spec, ...]] = ROS_SPECS

    timing: str = "lock_step"
    command_type: str = "twist"
    controller_input: str = "psi"
    pose_topics: str = "per_drone"
    command_topics: str = "per_drone"
    drone_namespace: str = "drone{id}"
    input_timeout: float = 0.5
    command_timeout: float = 0.5
    lockstep_timeout: float = 10.0
    pace: float = 0.0
    emulator_time_constant: float = 0.0
    emulator_latency: float = 0.0
    emulator_jitter: float = 0.0
    emulator_noise: float = 0.0
    emulator_drop: float = 0.0
    emulator_clock_offset: float = 0.0
    emulator_pose_period: float = 0.1
    emulator_seed: int = 0
    visualization_period: float = 0.5
    checkpoint_path: str = ""
    checkpoint_period: float = 1.0

    @classmethod
    def owns(cls, key: str) -> bool:
        return key.startswith("ros.")

    def __post_init__(self):
        for s in ROS_SPECS:
            coerce(s, getattr(self, s.attr))
        for attr in ("input_timeout", "command_timeout", "lockstep_timeout",
                     "visualization_period", "checkpoint_period"):
            if not getattr(self, attr) > 0:
                raise ParameterError(_KEY[attr], getattr(self, attr), "must be > 0")
        if not self.pace >= 0:
            raise ParameterError(_KEY["pace"], self.pace, "must be >= 0 (0: unpaced)")
        if self.timing not in TIMING_MODES:
            raise ParameterError(_KEY["timing"], self.timing,
                                 "must be one of " + ", ".join(TIMING_MODES))
        if self.command_type not in COMMAND_TYPES:
            raise ParameterError(_KEY["command_type"], self.command_type,
                                 "must be one of " + ", ".join(COMMAND_TYPES))
        for attr in ("emulator_time_constant", "emulator_latency", "emulator_jitter",
                     "emulator_noise"):
            if not getattr(self, attr) >= 0:
                raise ParameterError(_KEY[attr], getattr(self, attr), "must be >= 0")
        if not self.emulator_pose_period > 0:
            raise ParameterError(_KEY["emulator_pose_period"], self.emulator_pose_period,
                                 "must be > 0")
        if not 0 <= self.emulator_drop < 1:
            raise ParameterError(_KEY["emulator_drop"], self.emulator_drop,
                                 "must be in [0, 1)")
        if self.controller_input not in CONTROLLER_INPUTS:
            raise ParameterError(_KEY["controller_input"], self.controller_input,
                                 "must be one of " + ", ".join(CONTROLLER_INPUTS))
        for attr, choices, free_running in (
                ("pose_topics", POSE_TOPICS, "free-running, each drone's poses come on its own "
                 "topic, late and at their own times"),
                ("command_topics", COMMAND_TOPICS, "real drones and the free-running simulator "
                 "read each drone's cmd_vel")):
            value = getattr(self, attr)
            if value not in choices:
                raise ParameterError(_KEY[attr], value, "must be one of " + ", ".join(choices))
            if value == "team" and self.timing != "lock_step":
                raise ParameterError(_KEY[attr], value,
                                     f"team needs ros.timing lock_step ({free_running})")
        ns = self.drone_namespace
        if "{id}" not in ns or not _NAMESPACE.fullmatch(ns.replace("{id}", "1")):
            raise ParameterError(_KEY["drone_namespace"], ns,
                                 "must be a ROS namespace containing {id}, each name starting "
                                 "with a letter once {id} is a number, e.g. drone{id}")

    def check_checkpoint_path(self) -> None:
        """ParameterError when ros.checkpoint_path cannot name this mission's checkpoint (a
        folder, a missing or unwritable folder, another file there): judged only where the
        importance node runs, the one process that writes it (another host may lack the
        folder)."""
        why = checkpoint_path_problem(self.checkpoint_path)
        if why:
            raise ParameterError(_KEY["checkpoint_path"], self.checkpoint_path, why)

    def emulator(self):
        """The free-running simulator's drones (sim/emulator.py)."""
        from angle_coverage_ros.sim.emulator import EmulatorSettings
        return EmulatorSettings(self.emulator_time_constant, self.emulator_latency,
                                self.emulator_jitter, self.emulator_noise, self.emulator_drop,
                                self.emulator_clock_offset, self.emulator_seed)

    def namespace(self, drone: int) -> str:
        """The absolute namespace of drone 1..n."""
        return "/" + self.drone_namespace.format(id=drone).strip("/")


def load_settings(path: str | Path, node_name: str | None = None,
                  overrides: Mapping[str, Any] | None = None) -> RosSettings:
    """The ros.* parameters of a ROS 2 parameter file, validated."""
    return RosSettings.load(path, node_name, overrides)


def check_node_sections(path: str | Path) -> None:
    """Each node's own section of the file read as that node reads it ('/**', then the
    section), so that a command refuses before any node starts what a node would: a
    ParameterError naming the key and the section."""
    for name in node_sections(path):
        if name.rstrip("/").rsplit("/", 1)[-1] not in PACKAGE_NODES:
            continue                    # another package's node: not ours to judge
        try:
            values = read_parameter_file(path, name)
            node_keys = frozenset(NODE_PARAMETERS) | {k for k in values
                                                      if k.startswith("qos_overrides.")}
            MissionParameters.from_mapping(values, extra_keys=node_keys)
            RosSettings.from_mapping(values, extra_keys=node_keys)
        except ParameterError as e:
            raise ParameterError(e.name, e.value, f"{e.allowed} (in section {name})") from None
