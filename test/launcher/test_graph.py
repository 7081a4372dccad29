"""The mission graph (launcher/graph.py) that the launcher and the launch files both start.

`launch` and `launch_ros` are not on PyPI, so the launch files cannot run here. What is tested
instead: the launcher's processes, written out; that each launch file builds one launch_ros
Node per node of launch_graph() from exactly its executable, namespace, parameters and remaps
(read from the file's syntax tree), and declares every launch argument; that launch_graph()
gives the launcher's graph; the real-drone graph's remaps and QoS; and, with real processes,
that a best-effort pose publisher (as mocap, PX4 and Crazyswarm2 drivers publish) drives a
controller of the real-drone graph.
"""
import ast
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from angle_coverage_ros.core.parameters import ParameterError
from angle_coverage_ros.launcher.graph import launch_arguments, launch_graph, ros_arguments
from angle_coverage_ros.launcher.supervisor import NODE_MODULES, node_commands
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.ros.settings import RosSettings
from support import REPO, node_result

SHARE = REPO            # the source tree is laid out like share/angle_coverage_ros
REAL = REPO / "config" / "real_drones.yaml"


def parse(argv: list[str]) -> tuple[str, dict[str, str], list[str]]:
    """(module, -p name:=value, -r from:=to) of a node's command line."""
    assert argv[1] == "-m" and argv[3:6] == ["--ros-args", "--params-file", str(default_config())]
    params, remaps, k = {}, [], 6
    while k < len(argv):
        flag, value = argv[k], argv[k + 1]
        if flag == "-p":
            key, _, v = value.partition(":=")
            params[key] = v
        else:
            assert flag == "-r"
            remaps.append(value)
        k += 2
    return argv[2], params, remaps


def test_the_launcher_starts_the_paper_graph(paper):
    """Written out: what a ROS user would type into five terminals for the paper's case."""
    got = {name: parse(argv) for name, argv in node_commands(paper, RosSettings(),
                                                             default_config(), [], recorders=1)}
    mod = NODE_MODULES
    expected = {"importance_node": (mod["importance_node"],
                                    {"use_sim_time": "true", "expected_readers": "4"}, []),
                "simulator_node": (mod["simulator_node"], {"expected_readers": "5"}, [])}
    for i in (1, 2, 3):
        expected[f"drone{i}/controller_node"] = (
            mod["controller_node"], {"drone_id": str(i), "use_sim_time": "true",
                                     "expected_readers": "2"}, [f"__ns:=/drone{i}"])
    assert got == expected


def launch_file_nodes(path: Path) -> tuple[ast.Call, ast.FunctionDef]:
    """The launch_ros Node(...) built per spec, and the function that builds them."""
    tree = ast.parse(path.read_text())
    fn = next(f for f in tree.body if isinstance(f, ast.FunctionDef) and f.name == "nodes")
    calls = [c for c in ast.walk(fn) if isinstance(c, ast.Call)
             and getattr(c.func, "id", None) == "Node"]
    assert len(calls) == 1, ast.dump(fn)
    return calls[0], fn


@pytest.mark.parametrize("name,real", [("mission.launch.py", False),
                                       ("real_drones.launch.py", True)])
def test_each_launch_file_builds_its_nodes_from_the_graph(name, real):
    path = REPO / "launch" / name
    node, fn = launch_file_nodes(path)
    kw = {k.arg: ast.unparse(k.value) for k in node.keywords}
    assert kw["package"] == "PACKAGE" and kw["executable"] == "spec.executable"
    assert kw["namespace"] == "spec.namespace or None"
    # launch_ros passes a file as --params-file and a dict as parameters after it, in order:
    # the launcher's --params-file, then the run's overrides, then the node's own -p
    assert kw["parameters"] == "[str(config), overrides, spec.parameters]"
    assert kw["remappings"] == "list(spec.remappings)"
    source = ast.unparse(fn)
    assert f"launch_graph(values, simulated={not real})" in source
    assert "for spec in specs" in source
    args = "launch_arguments(SHARE, real=True)" if real else "launch_arguments(SHARE)"
    assert ast.unparse(ast.parse(path.read_text())).count(args) == 2   # declared and read


def defaults(real: bool = False) -> dict[str, str]:
    return {name: default for name, default, _ in launch_arguments(SHARE, real)}


def test_the_mission_launch_file_starts_what_the_launcher_starts(paper):
    """With its default arguments the launch file's nodes are the launcher's, without the
    recorder the launcher adds (one reader less to wait for)."""
    config, specs, overrides = launch_graph(defaults())
    assert config == default_config() and overrides == {}
    launcher = dict(node_commands(paper, RosSettings(), config, [], recorders=0))
    assert [s.name for s in specs] == list(launcher)
    for spec in specs:
        argv = [sys.executable, "-m", NODE_MODULES[spec.executable],
                *ros_arguments(spec, config, [])]
        assert argv == launcher[spec.name]


def test_launch_arguments_reach_every_node():
    values = defaults() | {"timing": "free_running", "model": "exact",
                           "drone_namespace": "cf{id}"}
    _, specs, overrides = launch_graph(values)
    assert overrides == {"coverage.model": "exact", "ros.drone_namespace": "cf{id}",
                         "ros.timing": "free_running"}
    assert [s.namespace for s in specs] == ["", "/cf1", "/cf2", "/cf3", ""]
    with pytest.raises(ParameterError, match="'ros.timing'"):
        launch_graph(defaults() | {"timing": "sometimes"})
    with pytest.raises(ParameterError, match="'coverage.model'"):
        launch_graph(defaults() | {"model": "5d"})


def test_the_nodes_argument_starts_a_part_of_the_graph():
    """nodes:= as angle-coverage-launch --nodes: the other parts run on other hosts."""
    _, specs, _ = launch_graph(defaults() | {"nodes": "controllers"})
    assert [s.name for s in specs] == [f"drone{i}/controller_node" for i in (1, 2, 3)]
    _, specs, _ = launch_graph(defaults() | {"nodes": "simulator,importance"})
    assert [s.name for s in specs] == ["importance_node", "simulator_node"]
    _, specs, _ = launch_graph(defaults(real=True) | {"nodes": "importance"}, simulated=False)
    assert [s.name for s in specs] == ["importance_node"]
    with pytest.raises(ParameterError, match="'nodes'.*comma-separated list"):
        launch_graph(defaults() | {"nodes": "drones"})
    # real drones have no simulator: nodes:=simulator would start nothing without a word
    for nodes in ("simulator", "simulator,importance"):
        with pytest.raises(ParameterError, match="'nodes'.*real drones have no simulator"):
            launch_graph(defaults(real=True) | {"nodes": nodes}, simulated=False)


def test_the_real_drone_graph():
    _, specs, overrides = launch_graph(defaults(real=True), simulated=False)
    assert overrides == {"ros.timing": "free_running"}
    assert [s.name for s in specs] == ["importance_node", "drone1/controller_node",
                                       "drone2/controller_node", "drone3/controller_node"]
    poses = [(f"/drone{i}/pose", f"/cf{i}/pose") for i in (1, 2, 3)]
    qos = {f"qos_overrides./cf{i}/pose.subscription.{k}": v for i in (1, 2, 3)
           for k, v in (("reliability", "best_effort"), ("durability", "volatile"), ("depth", 1))}
    for k, s in enumerate(specs):
        assert s.parameters["use_sim_time"] is False
        assert {key: s.parameters[key] for key in qos} == qos
        own = [] if k == 0 else [(f"/drone{k}/cmd_vel", f"/cf{k}/cmd_vel")]
        assert list(s.remappings) == poses + own


@pytest.mark.parametrize("doc,key", [
    ({"drones": [{"pose": "/a/pose", "cmd_vel": "/a/cmd_vel"}]}, "drones"),      # 1 of 3
    ({"drones": [{"pose": "a/pose", "cmd_vel": "/a/cmd_vel"}] * 3}, "drones[0]"),
    ({"drones": [{"pose": "/a/pose"}] * 3}, "drones[0]"),
    ({"drones": [], "pose_qos": {}}, "drones"),
    ({"drones": [{"pose": "/a", "cmd_vel": "/b"}] * 3, "pose_qos": {"reliability": "sure"}},
     "pose_qos.reliability"),
    ({"drones": [{"pose": "/a", "cmd_vel": "/b"}] * 3, "pose_qos": {"depth": 0}},
     "pose_qos.depth"),
    ({"drones": [{"pose": "/a", "cmd_vel": "/b"}] * 3, "pose_qos": {"lifespan": 1}},
     "pose_qos.lifespan"),
])
def test_a_bad_drones_file_is_refused_with_the_key(tmp_path, doc, key):
    path = tmp_path / "drones.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ParameterError) as err:
        launch_graph(defaults(real=True) | {"drones": str(path)}, simulated=False)
    assert err.value.name == key


DRIVERS = {
    # a mocap / PX4 / Crazyswarm2 driver: best-effort, volatile; the drones file's default
    "sensor": ({}, dict(depth=1, reliability="BEST_EFFORT", durability="VOLATILE")),
    # a driver publishing reliable and latched, read so by a drones file that says so
    "reliable_latched": ({"reliability": "reliable", "durability": "transient_local", "depth": 5},
                         dict(depth=5, reliability="RELIABLE", durability="TRANSIENT_LOCAL")),
}


@pytest.mark.parametrize("driver", list(DRIVERS))
def test_a_drivers_pose_publisher_drives_a_real_drone_controller(tmp_path, paper, driver):
    """The real-drone graph's importance node and drone 1's controller, started as ros2 run
    would; the three drones' poses come from publishers on /cfI/pose with a driver's QoS,
    and the drones file's pose_qos is what the readers get (the graph introspection shows it).
    Drone 1 then flies: non-zero commands on /cf1/cmd_vel, from a volatile writer (no old
    command reaches a driver that joins late). qos_overrides parameters change a
    publisher's reliability and durability (the /objective writer becomes best-effort and
    transient-local)."""
    import rclpy
    from geometry_msgs.msg import PoseStamped, Twist
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from angle_coverage_ros.launcher.supervisor import run_environment

    pose_qos, publisher = DRIVERS[driver]
    args = defaults(real=True)
    if pose_qos:
        drones = yaml.safe_load(REAL.read_text())
        drones["pose_qos"] = pose_qos
        args["drones"] = str(tmp_path / "drones.yaml")
        Path(args["drones"]).write_text(yaml.safe_dump(drones))
    config, specs, overrides = launch_graph(args, simulated=False)
    domain = 121
    env = run_environment(domain)
    extra = {"importance_node": ["qos_overrides./objective.publisher.reliability:=best_effort",
                                 "qos_overrides./objective.publisher.durability:=transient_local"]}
    procs, logs_of = [], []
    for spec in specs[:2]:
        o = [f"{k}:={v}" for k, v in overrides.items()] + extra.get(spec.name, [])
        argv = [sys.executable, "-m", NODE_MODULES[spec.executable],
                *ros_arguments(spec, config, o)]
        logs_of.append(tmp_path / (spec.name.replace("/", "_") + ".log"))
        log = open(logs_of[-1], "wb")
        procs.append(subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("driver_probe", context=ctx)
        qos = QoSProfile(depth=publisher["depth"],
                         reliability=ReliabilityPolicy[publisher["reliability"]],
                         durability=DurabilityPolicy[publisher["durability"]])
        pubs = [node.create_publisher(PoseStamped, f"/cf{i}/pose", qos) for i in (1, 2, 3)]
        got = []
        node.create_subscription(Twist, "/cf1/cmd_vel", got.append,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        start = paper.initial_positions_array()
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and all(p.poll() is None for p in procs):
            for pub, p in zip(pubs, start):
                msg = PoseStamped()
                msg.header.stamp = node.get_clock().now().to_msg()
                msg.header.frame_id = "world"
                msg.pose.position.x, msg.pose.position.y = float(p[0]), float(p[1])
                msg.pose.position.z = paper.altitude
                msg.pose.orientation.w = 1.0
                pub.publish(msg)
            ex.spin_once(timeout_sec=0.05)
            if any(np.hypot(c.linear.x, c.linear.y) > 0.05 for c in got):
                break
        logs = "\n".join((tmp_path / f).read_text(errors="replace")
                         for f in sorted(os.listdir(tmp_path)) if f.endswith(".log"))
        assert any(np.hypot(c.linear.x, c.linear.y) > 0.05 for c in got), logs
        writers = node.get_publishers_info_by_topic("/objective")
        assert [(w.qos_profile.reliability, w.qos_profile.durability) for w in writers] == [
            (ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.TRANSIENT_LOCAL)]
        readers = node.get_subscriptions_info_by_topic("/cf1/pose")
        assert len(readers) == 2
        for r in readers:
            assert r.qos_profile.reliability == ReliabilityPolicy[publisher["reliability"]]
            assert r.qos_profile.durability == DurabilityPolicy[publisher["durability"]]
        # free-running commands are a stream: a driver joining late gets no old velocity
        commands = node.get_publishers_info_by_topic("/cf1/cmd_vel")
        assert [w.qos_profile.durability for w in commands] == [DurabilityPolicy.VOLATILE]
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p, log_path in zip(procs, logs_of):
            code = p.wait(30)
            assert node_result(code, log_path.read_text(errors="replace")) == 0, log_path
