"""The real ROS 2 graph: separate processes, real topics, Fast DDS on loopback."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from angle_coverage_ros.nodes.common import view_count
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.sim.mission import run_mission
from test_mission import assert_report

DURATION = 10.0


def launch(out: Path, *args, timeout=240):
    return subprocess.run([sys.executable, "-m", "angle_coverage_ros.launcher", "--out", str(out),
                           "--timeout", "120", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def ros_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ros_run")
    proc = launch(out, "--duration", str(DURATION))
    return out, proc


def test_launcher_runs_the_mission_and_every_node_exits_cleanly(ros_run):
    out, proc = ros_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "[launch] t =" in proc.stdout and "did not exit cleanly" not in proc.stderr
    logs = sorted(p.name for p in (out / "logs").iterdir())
    assert logs == ["drone1_controller_node.log", "drone2_controller_node.log",
                    "drone3_controller_node.log", "importance_node.log", "simulator_node.log"]


def test_ros_J_equals_the_offline_simulator(ros_run, paper):
    out, proc = ros_run
    assert proc.returncode == 0, proc.stderr
    ros = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    offline, _ = run_mission(paper, duration=DURATION)
    assert len(ros) == len(offline.t) == int(DURATION / paper.dt) + 1
    np.testing.assert_allclose(ros["J"], offline.J, rtol=1e-9, atol=0)
    np.testing.assert_allclose(ros["J_near"], offline.J_near, rtol=1e-9, atol=1e-15)
    for i in range(paper.n):
        np.testing.assert_allclose(ros[f"x{i + 1}"], offline.positions[:, i, 0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(ros[f"ux{i + 1}"], offline.commands[:, i, 0], rtol=0, atol=1e-12)
    s = json.loads((out / "summary.json").read_text())
    assert s["driver"] == "ros2" and s["J_final"] == pytest.approx(offline.J[-1], rel=1e-9)
    assert s["realtime_factor"] > 1.0
    assert_report(out, s)


def test_recording_holds_every_topic_with_the_expected_counts(ros_run, paper):
    from mcap.reader import make_reader
    from mcap_ros2.reader import read_ros2_messages
    out, proc = ros_run
    assert proc.returncode == 0, proc.stderr
    steps = int(DURATION / paper.dt) + 1
    views = int(DURATION / paper.visualization_period) + 1
    assert views == view_count(paper.replace(duration=DURATION))
    with open(out / "mission.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.id: c.topic for c in summary.channels.values()}
    counts = {topics[k]: v for k, v in summary.statistics.channel_message_counts.items()}
    expected = {"/clock": steps, "/importance": steps, "/objective": steps,
                "/importance_map": views, "/drone_markers": views}
    for i in range(1, paper.n + 1):
        expected[f"/drone{i}/pose"] = expected[f"/drone{i}/cmd_vel"] = steps
    assert counts == expected
    schemas = {s.name for s in summary.schemas.values()}
    assert {"geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/Twist", "rosgraph_msgs/msg/Clock",
            "std_msgs/msg/Float64MultiArray", "std_msgs/msg/Float64", "nav_msgs/msg/OccupancyGrid",
            "visualization_msgs/msg/MarkerArray"} <= schemas
    first = {}
    for m in read_ros2_messages(str(out / "mission.mcap")):   # every message decodes
        first.setdefault(m.channel.topic, m.ros_msg)
    assert first["/drone1/pose"].pose.position.x == pytest.approx(paper.initial_positions[0])
    assert first["/objective"].data == pytest.approx(6.57974, rel=1e-5)
    assert len(first["/importance"].data) == 4 + 10_000


def test_a_node_with_a_bad_parameter_exits_nonzero_naming_it(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(default_config().read_text().replace("sigma: 0.1", "sigma: -0.1"))
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.nodes.importance_node",
                           "--ros-args", "--params-file", str(bad)], capture_output=True, text=True,
                          timeout=60, env={**os.environ, "ROS_DOMAIN_ID": "199"})
    assert proc.returncode == 2
    assert "'coverage.sigma'" in proc.stderr and "must be > 0" in proc.stderr


def test_launcher_names_a_node_that_dies(tmp_path):
    cfg = tmp_path / "dies.yaml"
    cfg.write_text(default_config().read_text() + "/**/controller_node:\n  ros__parameters:\n"
                   "    control:\n      solver: simplex\n")
    proc = launch(tmp_path / "out", "--config", str(cfg), "--duration", "1")
    assert proc.returncode == 1
    assert "controller_node exited with code 2" in proc.stderr
    assert "'control.solver'" in proc.stderr


def node_processes(domain: int) -> list[int]:
    """Pids of this package's node processes running on ROS_DOMAIN_ID = domain."""
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes()
            env = (proc / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"angle_coverage_ros.nodes." in cmd and f"ROS_DOMAIN_ID={domain}".encode() in env:
            pids.append(int(proc.name))
    return pids


def test_ctrl_c_stops_every_node(tmp_path):
    import signal
    import time
    domain = 188
    proc = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.launcher", "--out",
                             str(tmp_path / "out"), "--duration", "100000", "--domain-id",
                             str(domain), "--no-record"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:   # until the mission is under way
            line = proc.stdout.readline()
            if line.startswith("[launch] t =") and "J/J0" in line:
                break
        assert len(node_processes(domain)) == 5
        proc.send_signal(signal.SIGINT)
        assert proc.wait(60) == 130
        assert "interrupted" in proc.stderr.read()
        assert node_processes(domain) == []          # no orphans
    finally:
        if proc.poll() is None:
            proc.kill()
