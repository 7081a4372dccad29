"""controller_group: several drones' controllers in one process, spun by one executor (as ROS
composition hosts several nodes in one container). Each drone keeps its own node
(/<namespace>/controller_node), namespace and parameters, so `ros2 node list`, remaps and
`ros2 param` see what separate processes would show; the process holds one Python, one rclpy
and one set of compiled kernels instead of one per drone.

    controller_group --drone 1:/drone1 --drone 2:/drone2 ... --ros-args <the nodes' arguments>

The arguments after --ros-args (parameter file, -p, -r) apply to every drone's node; each
then gets its namespace and `drone_id`. The group reads each input topic once (the poses, the
importance node's message, /team_status) and hands every message to each of its nodes.
"""
from __future__ import annotations

if __name__ == "__main__":  # before the slow imports
    from angle_coverage_ros.ros import exit_cleanly_on_sigint_while_starting
    exit_cleanly_on_sigint_while_starting()

import argparse
import re
import sys

USAGE = "controller_group --drone I:NAMESPACE [--drone I:NAMESPACE ...] --ros-args ..."


def parse(argv: list[str]) -> tuple[list[tuple[int, str]], list[str]]:
    """((drone_id, namespace) per drone, the shared ROS arguments); ValueError naming a bad
    --drone."""
    at = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    ap = argparse.ArgumentParser(prog="controller_group", usage=USAGE,
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--drone", action="append", required=True, metavar="I:NAMESPACE",
                    help="a drone of the group: its drone_id (1..n) and namespace")
    opts = ap.parse_args(argv[:at])
    drones = []
    for text in opts.drone:
        m = re.fullmatch(r"([0-9]+):(/[A-Za-z][A-Za-z0-9_/]*)", text)
        if m is None:
            raise ValueError(f"--drone {text!r}: must be I:NAMESPACE, e.g. 1:/drone1")
        drones.append((int(m.group(1)), m.group(2)))
    if len({i for i, _ in drones}) != len(drones):
        raise ValueError("--drone: each drone_id once")
    return drones, argv[at:] or ["--ros-args"]


def main(args=None) -> int:
    from angle_coverage_ros.ros.controller_node import ControllerNode
    from angle_coverage_ros.ros.parameters import refuse_unknown_qos_overrides
    from angle_coverage_ros.ros.runtime import run_node
    try:
        drones, shared = parse(list(sys.argv[1:] if args is None else args))
    except ValueError as e:
        print(f"controller_group: {e}", file=sys.stderr)
        return 2

    def build():
        nodes = [ControllerNode(subscribe=False, namespace=ns, use_global_arguments=False,
                                cli_args=shared + ["-p", f"drone_id:={i}"]) for i, ns in drones]
        share_inputs(nodes)
        refuse_unknown_qos_overrides(*nodes)
        return nodes
    return run_node(build, "controller_group", [sys.argv[0]])


def share_inputs(nodes: list) -> None:
    """One subscription per input topic for the whole group, on its first node, each message
    handed to every node: n pose deliveries a round to the process instead of n per drone."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseArray, PoseStamped
    from std_msgs.msg import Float64MultiArray

    from angle_coverage_ros.ros.interface import (IMPORTANCE_QOS, OVERRIDABLE, own, STATE_QOS,
                                                  TEAM_POSES_TOPIC, TEAM_STATUS_TOPIC, pose_qos,
                                                  read_pose, read_team_poses, team_commands,
                                                  team_poses)
    host, over = nodes[0], {"qos_overriding_options": OVERRIDABLE}

    def each(method, *first):
        def deliver(msg):
            out = []
            for node in nodes:
                got = getattr(node, method)(*first, msg)
                if got is not None:
                    out.append(got)
            return out
        return deliver

    def each_pose(k):
        def deliver(msg):           # read once: n readings a round, not n per drone
            try:
                pos, stamp = read_pose(msg)
            except ValueError as e:
                for node in nodes:
                    node.warn(node.pose_topics[k], str(e))
                return []
            return [got for node in nodes
                    if (got := node.take_pose(k, pos, stamp)) is not None]
        return deliver
    host.create_subscription(DiagnosticArray, TEAM_STATUS_TOPIC, each("on_team_status"),
                             own(STATE_QOS), **over)
    host.create_subscription(Float64MultiArray, host.input_topic, each("on_importance"),
                             host.state_qos(IMPORTANCE_QOS), **over)
    def each_team_poses(msg):       # read once for the group, as each_pose
        try:
            positions, stamp = read_team_poses(msg, host.params.n)
        except ValueError as e:
            for node in nodes:
                node.warn(TEAM_POSES_TOPIC, str(e))
            return []
        return [got for node in nodes
                if (got := node.take_team_poses(positions, stamp)) is not None]

    if team_commands(host.ros):
        gather_commands(nodes)
    if team_poses(host.ros):
        host.create_subscription(PoseArray, TEAM_POSES_TOPIC, each_team_poses,
                                 host.state_qos(pose_qos(host.ros)), **over)
        return
    for k, topic in host.pose_topics.items():
        host.create_subscription(PoseStamped, topic, each_pose(k),
                                 host.state_qos(pose_qos(host.ros)), **over)


def gather_commands(nodes: list) -> None:
    """ros.command_topics team: the group's commands of a round go out as one /team_commands
    message, on its first node's publisher, once every node has answered that round. A round
    some node has not answered when a later one comes in goes out with the drones it has."""
    import numpy as np

    from angle_coverage_ros.ros.interface import team_commands_message
    pending: dict[int, dict[int, np.ndarray]] = {}
    pub = nodes[0].pub

    def send(t_ns: int):
        got = pending.pop(t_ns)
        drones = sorted(got)
        msg = team_commands_message(drones, np.array([got[i] for i in drones]), t_ns)
        pub.publish(msg)
        return msg

    def sink(i: int, u: np.ndarray, t_ns: int):
        for older in sorted(t for t in pending if t < t_ns):
            send(older)
        pending.setdefault(t_ns, {})[i] = np.asarray(u, dtype=float)
        return send(t_ns) if len(pending[t_ns]) == len(nodes) else None

    for node in nodes:
        node.command_sink = sink


if __name__ == "__main__":
    sys.exit(main())
