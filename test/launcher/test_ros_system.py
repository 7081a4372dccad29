"""The real ROS 2 graph: separate processes, real topics, Fast DDS on loopback."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from angle_coverage_ros.ros.interface import view_count
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.sim.mission import run_mission
from support import assert_report, node_result, until_mission_time

DURATION = 10.0


def launch(out: Path, *args, timeout=2 * 120 + 300):
    """The launcher, its waits bounded by --timeout 120 each; `timeout` adds the record's time
    (the exact pass along the trajectory takes minutes on a busy machine)."""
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
    assert "  C = " in proc.stdout                  # the exact pass after it says how far it is
    logs = sorted(p.name for p in (out / "logs").iterdir())
    assert logs == ["drone1_controller_node.log", "drone2_controller_node.log",
                    "drone3_controller_node.log", "importance_node.log", "simulator_node.log"]


def test_ros_J_equals_the_offline_simulator(ros_run, paper):
    out, proc = ros_run
    assert proc.returncode == 0, proc.stderr
    ros = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    offline, _ = run_mission(paper, duration=DURATION)
    assert len(ros) == len(offline.t) == int(DURATION / paper.dt) + 1
    np.testing.assert_array_equal(ros["t"], offline.t)     # the same times, to the last digit
    np.testing.assert_allclose(ros["J"], offline.J, rtol=1e-9, atol=0)
    np.testing.assert_allclose(ros["J_near"], offline.J_near, rtol=1e-9, atol=1e-15)
    for i in range(paper.n):
        np.testing.assert_allclose(ros[f"x{i + 1}"], offline.positions[:, i, 0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(ros[f"ux{i + 1}"], offline.commands[:, i, 0], rtol=0, atol=1e-12)
    s = json.loads((out / "summary.json").read_text())
    assert s["driver"] == "ros2" and s["J_final"] == pytest.approx(offline.J[-1], rel=1e-9)
    assert s["realtime_factor"] > 1.0
    assert_report(out, s)


def test_exact_model_through_the_launcher_equals_the_offline_exact_model(tmp_path, paper):
    """--model exact: phi stays in the importance node, the controllers get their sums on
    /coverage_sums (a few hundred bytes a round); J(t), J_near and every position equal the
    offline exact model's, bit for bit."""
    from mcap.reader import make_reader
    out = tmp_path / "exact"
    proc = launch(out, "--duration", "2", "--model", "exact", "--no-report")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    ros = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    offline, _ = run_mission(paper.replace(model="exact"), duration=2.0)
    np.testing.assert_array_equal(ros["J"], offline.J)
    np.testing.assert_array_equal(ros["J_near"], offline.J_near)
    for i in range(paper.n):
        np.testing.assert_array_equal(ros[f"x{i + 1}"], offline.positions[:, i, 0])
    s = json.loads((out / "summary.json").read_text())
    assert s["model"] == "exact" and s["rounds_without_psi"] == 0
    with open(out / "mission.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.id: c.topic for c in summary.channels.values()}
    counts = {topics[k]: v for k, v in summary.statistics.channel_message_counts.items()}
    assert counts["/coverage_sums"] == 21 and "/importance" not in counts
    assert "exact phi over all m = 15000000 cells" in (out / "logs" / "importance_node.log").read_text()


@pytest.mark.parametrize("model,duration", [("compressed", 6.0), ("exact", 2.0)])
def test_fast_controller_through_the_launcher_equals_offline(tmp_path, model, duration):
    """config/fast.yaml (the nominal input) in lock-step: the controllers compute their
    nominal targets from psi (compressed) or get them with their sums from the importance
    node (exact), and J, every position and every command equal the offline run bit for bit."""
    from angle_coverage_ros.core.parameters import load_parameters
    fast = default_config().parent / "fast.yaml"
    out = tmp_path / model
    proc = launch(out, "--config", str(fast), "--duration", str(duration), "--model", model,
                  "--no-record", "--no-report")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    ros = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    params = load_parameters(fast).replace(model=model)
    offline, _ = run_mission(params, duration=duration)
    assert params.nominal == "ahead" and len(ros) == len(offline.t)
    np.testing.assert_array_equal(ros["J"], offline.J)
    for i in range(params.n):
        for axis, c in enumerate("xy"):
            np.testing.assert_array_equal(ros[f"{c}{i + 1}"], offline.positions[:, i, axis])
            np.testing.assert_array_equal(ros[f"u{c}{i + 1}"], offline.commands[:, i, axis])
    assert np.abs(offline.commands).max() > 0.4          # the nominal input moves them fast
    assert json.loads((out / "summary.json").read_text())["qp_fallbacks"] == 0


def test_recording_holds_every_topic_with_the_expected_counts(ros_run, paper, paper_ros):
    from mcap.reader import make_reader
    from mcap_ros2.reader import read_ros2_messages
    out, proc = ros_run
    assert proc.returncode == 0, proc.stderr
    steps = int(DURATION / paper.dt) + 1
    views = int(DURATION / paper_ros.visualization_period) + 1
    assert views == view_count(paper.replace(duration=DURATION), paper_ros)
    with open(out / "mission.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.id: c.topic for c in summary.channels.values()}
    counts = {topics[k]: v for k, v in summary.statistics.channel_message_counts.items()}
    expected = {"/clock": steps, "/importance": steps, "/objective": steps,
                "/importance_map": views, "/drone_markers": views,
                "/team_status": 2,             # all flying at the start, complete at the end
                "/diagnostics": paper.n}       # each controller's QP health at its start
    for i in range(1, paper.n + 1):
        expected[f"/drone{i}/pose"] = expected[f"/drone{i}/cmd_vel"] = steps
    assert counts == expected
    # rosbag2's channel metadata: what each topic's publisher offered
    import yaml
    offered = {c.topic: yaml.safe_load(c.metadata["offered_qos_profiles"])
               for c in summary.channels.values()}
    for topic in expected:   # one publisher each; /diagnostics: the controllers known at its
        many = paper.n if topic == "/diagnostics" else 1          # first message
        assert 1 <= len(offered[topic]) <= many, topic
        # J and /clock are volatile (`ros2 topic echo --once` shows the current value)
        durability = "volatile" if topic in ("/clock", "/objective") else "transient_local"
        for profile in offered[topic]:
            assert (profile["reliability"], profile["durability"]) == ("reliable", durability)
            assert set(profile) >= {"history", "depth", "deadline", "lifespan", "liveliness",
                                    "liveliness_lease_duration",
                                    "avoid_ros_namespace_conventions"}
    schemas = {s.name for s in summary.schemas.values()}
    assert {"geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TwistStamped",
            "rosgraph_msgs/msg/Clock",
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
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.ros.importance_node",
                           "--ros-args", "--params-file", str(bad)], capture_output=True, text=True,
                          timeout=60, env={**os.environ, "ROS_DOMAIN_ID": "199"})
    assert proc.returncode == 2
    assert "'coverage.sigma'" in proc.stderr and "must be > 0" in proc.stderr


def test_launcher_names_a_node_that_dies(tmp_path):
    """A QoS override for a topic the controllers do not have: only the node knows its
    endpoints, so it starts and exits 2; the launcher names it and its reason. A bad mission
    value in a node's own section is refused before any node starts."""
    cfg = tmp_path / "dies.yaml"
    cfg.write_text(default_config().read_text() + "/**/controller_node:\n  ros__parameters:\n"
                   "    qos_overrides:\n      /no_such_topic:\n        subscription:\n"
                   "          depth: 5\n")
    proc = launch(tmp_path / "out", "--config", str(cfg), "--duration", "1")
    assert proc.returncode == 1
    assert "controller_node exited with code 2" in proc.stderr
    assert "'qos_overrides./no_such_topic.subscription.depth' = 5: no endpoint" in proc.stderr
    cfg.write_text(default_config().read_text() + "/**/controller_node:\n  ros__parameters:\n"
                   "    control:\n      solver: simplex\n")
    proc = launch(tmp_path / "refused", "--config", str(cfg), "--duration", "1")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "parameter 'control.solver' = 'simplex'" in proc.stderr
    assert "(in section /**/controller_node)" in proc.stderr
    assert not (tmp_path / "refused" / "logs").exists()          # no node was started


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
        if b"angle_coverage_ros.ros." in cmd and f"ROS_DOMAIN_ID={domain}".encode() in env:
            pids.append(int(proc.name))
    return pids


@pytest.mark.parametrize("how,code", [("SIGINT", 130), ("SIGTERM", 143), ("SIGKILL", -9)])
def test_ctrl_c_stops_every_node(tmp_path, how, code):
    """Ctrl-C or SIGTERM: the launcher stops every node and exits with the shell's code for
    death by that signal, and repeating it (every 0.2 s to the exit) loses nothing of what was
    flown (a second one while it was written gave a traceback and no summary); SIGKILL of the
    launcher itself: its nodes notice and exit too."""
    import signal
    import time
    domain = {"SIGINT": 188, "SIGTERM": 189, "SIGKILL": 185}[how]
    proc = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.launcher", "--out",
                             str(tmp_path / "out"), "--duration", "1000", "--domain-id",
                             str(domain), "--no-record"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        # a few rounds flown, not only t = 0: a stop before round 1 has nothing to keep
        until_mission_time(proc, 0.5, with_j=True)
        assert len(node_processes(domain)) == 5
        proc.send_signal(getattr(signal, how))
        if how != "SIGKILL":      # and again every 0.2 s, over the write of what was flown too
            deadline = time.monotonic() + 30
            while proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.2)
                proc.send_signal(getattr(signal, how))
        assert proc.wait(60) == code
        if how != "SIGKILL":
            assert f"{how}: stopping every node" in proc.stderr.read()
            # what was flown is kept: the rounds up to the stop, marked interrupted
            s = json.loads((tmp_path / "out" / "summary.json").read_text())
            assert s["interrupted"] == "while flying" and s["rounds_flown"] >= 2
            ts = np.genfromtxt(tmp_path / "out" / "timeseries.csv", delimiter=",", names=True)
            assert len(ts) == s["rounds_flown"] and np.isfinite(ts["J"]).all()
            assert np.all(np.diff(ts["J"]) <= 0) and s["duration"] < 1000
        deadline = time.monotonic() + 30
        while node_processes(domain) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert node_processes(domain) == []          # no orphans
    finally:
        if proc.poll() is None:
            proc.kill()


def test_ctrl_c_of_a_free_running_run_keeps_the_true_poses_flown(tmp_path):
    """config/realistic.yaml (free-running, wall clock), SIGINT once a second has flown: exit
    130, and summary.json and timeseries.csv hold the control steps the true poses cover,
    from the configured start on, marked interrupted (before, nothing was written)."""
    import signal

    from angle_coverage_ros.core.parameters import MissionParameters
    cfg = default_config().parent / "realistic.yaml"
    proc = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.launcher", "--out",
                             str(tmp_path / "out"), "--config", str(cfg), "--duration", "1000",
                             "--domain-id", "175", "--no-record"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        until_mission_time(proc, 1.0)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(60) == 130
        err = proc.stderr.read()
        s = json.loads((tmp_path / "out" / "summary.json").read_text())
        # the clock said 1 s; the true poses heard by then may end a tick or a step sooner
        assert s["interrupted"] == "while flying" and s["rounds_flown"] >= 2, err
        assert f"interrupted at t = {s['duration']:g} s: wrote summary.json" in err
        ts = np.genfromtxt(tmp_path / "out" / "timeseries.csv", delimiter=",", names=True)
        assert len(ts) == s["rounds_flown"] and ts["t"][-1] == pytest.approx(s["duration"])
        start = MissionParameters.load(cfg).initial_positions_array()
        assert [ts["x1"][0], ts["y1"][0]] == pytest.approx(start[0], abs=1e-12)
        assert np.all(np.diff(ts["J"]) <= 0) and ts["J"][-1] < ts["J"][0]
    finally:
        if proc.poll() is None:
            proc.kill()


def test_ctrl_c_while_the_model_is_set_up_is_one_line(tmp_path):
    """Squares of 0.3 mm (l = 1e8): the launcher says it sets the model up, and a SIGINT then,
    before any node started, ends it with 130 and one line (it was a KeyboardInterrupt
    traceback)."""
    import signal
    cfg = tmp_path / "big.yaml"
    cfg.write_text(re.sub(r"(\n      cell: )0.03 ", r"\g<1>0.0003", default_config().read_text()))
    proc = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.launcher", "--out",
                             str(tmp_path / "out"), "--config", str(cfg), "--domain-id", "172",
                             "--no-record", "--duration", "0.1"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)   # psi of 1e8 squares a round
    try:
        line = proc.stdout.readline()
        assert "setting up the compressed model: m = 1.5e+07 cells, l = 1e+08 squares" in line
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 130, out + err
        assert err.strip() == ("angle-coverage-launch: interrupted before any node started: "
                               "nothing written"), err
        assert node_processes(172) == []
    finally:
        if proc.poll() is None:
            proc.kill()


def test_a_controller_dead_before_the_start_under_continue_ends_the_run_at_once(tmp_path):
    """--on-node-death continue, drone 2's controller SIGKILLed as soon as the nodes are
    spawned: the simulator starts the mission only once every controller is up, so the run
    ends at once with 1, saying why (before, it said "going on without it" and waited for
    --timeout)."""
    import signal
    import time
    proc = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.launcher", "--out",
                             str(tmp_path / "out"), "--duration", "10", "--domain-id", "170",
                             "--no-record", "--on-node-death", "continue", "--timeout", "120"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        victims = []
        while not victims and time.monotonic() < deadline:
            victims = [pid for pid in node_processes(170)
                       if b"drone_id:=2" in Path(f"/proc/{pid}/cmdline").read_bytes()]
            time.sleep(0.02)
        os.kill(victims[0], signal.SIGKILL)
        started = time.monotonic()
        out, err = proc.communicate(timeout=90)
        assert proc.returncode == 1, out + err
        assert time.monotonic() - started < 30, err
        assert "drone2/controller_node exited with code -9 (SIGKILL) at t = 0.0 s" in err
        assert ("(the mission has not started: the simulator starts it only once every "
                "controller is up)") in err and "going on without it" not in err, err
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in node_processes(170):
            os.kill(pid, signal.SIGKILL)


def test_the_discovery_server_dead_under_continue_ends_the_run(tmp_path):
    """--serve-discovery with --on-node-death continue: the discovery server is SIGKILLed
    while the mission flies; every node finds the others through it, so the run stops with
    1, naming it, and keeps the rounds flown (before, it went on "without it (drone  held
    still)" and listed the server among the lost controllers)."""
    import signal
    proc = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.launcher", "--out",
                             str(tmp_path / "out"), "--duration", "40", "--domain-id", "171",
                             "--no-record", "--on-node-death", "continue", "--pace", "2",
                             "--discovery-server", "127.0.0.1:11897", "--serve-discovery",
                             "--evaluation", "sampled", "--no-report", "--timeout", "120"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        until_mission_time(proc, 1.0)
        servers = [int(p.name) for p in Path("/proc").iterdir() if p.name.isdigit()
                   and b"11897" in (p / "cmdline").read_bytes()
                   and b"angle_coverage_ros" not in (p / "cmdline").read_bytes()]
        assert len(servers) == 1, servers
        os.kill(servers[0], signal.SIGKILL)
        out, err = proc.communicate(timeout=90)
        assert proc.returncode == 1, out + err
        assert "discovery_server exited with code -9 (SIGKILL)" in err
        assert "(every node finds the others through it)" in err and "going on" not in err, err
        summary = json.loads((tmp_path / "out" / "summary.json").read_text())
        assert summary["stopped"] == "while flying" and summary["rounds_flown"] >= 11
    finally:
        if proc.poll() is None:
            proc.kill()


def test_a_signal_while_evaluating_keeps_the_whole_flight(tmp_path):
    """SIGTERM during the exact pass after the mission: exit 143, summary.json and
    timeseries.csv of every round flown, without C, and no traceback."""
    import signal
    proc = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.launcher", "--out",
                             str(tmp_path / "out"), "--duration", "3", "--no-report",
                             "--domain-id", "181"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        said = []
        for line in proc.stdout:
            said.append(line)
            if "C = " in line:
                proc.send_signal(signal.SIGTERM)
                break
        said.append(proc.communicate(timeout=120)[0])
        text = "".join(said)
        assert proc.returncode == 143, text
        assert "Traceback" not in text and "interrupted while evaluating C" in text, text
        s = json.loads((tmp_path / "out" / "summary.json").read_text())
        assert s["interrupted"] == "while evaluating C" and s["steps"] == 30
        assert "C_final" not in s and s["restarts"] == 0
        assert len(np.genfromtxt(tmp_path / "out" / "timeseries.csv", delimiter=",",
                                 names=True)) == 31
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.parametrize("edit,key,says", [
    (lambda t: re.sub(r"\n\s*sigma: 0\.1[^\n]*", "", t), "coverage.sigma", "missing"),
    (lambda t: t.replace("sigma: 0.1", "sigma: wide"), "coverage.sigma", "must be a number"),
    (lambda t: t.replace("sigma: 0.1", "sigma: 0.1\n      sigmaa: 0.2"), "coverage.sigmaa", "unknown"),
    (lambda t: t.replace("dt: 0.1 ", "dt: 0.5 "), "safety.barrier_gain", "1 / dt"),
], ids=["missing", "wrong type", "unknown", "out of range"])
def test_each_class_of_bad_parameter_file_stops_a_real_node(tmp_path, edit, key, says):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(edit(default_config().read_text()))
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.ros.controller_node",
                           "--ros-args", "--params-file", str(cfg), "-p", "drone_id:=1"],
                          capture_output=True, text=True, timeout=60,
                          env={**os.environ, "ROS_DOMAIN_ID": "198"})
    assert proc.returncode == 2, proc.stderr
    lines = [l for l in proc.stderr.splitlines() if l.startswith("controller_node:")]
    assert len(lines) == 1 and f"'{key}'" in lines[0] and says in lines[0]


class PoseProbe:
    """A test-side node on `domain`: publishes every drone's pose and collects J of every
    round the importance node serves, from what it sends the controllers (psi, whose sum times
    the cell volume is J, or the exact model's sums, which carry J): transient-local topics, so
    a restarted importance node's first round is heard however late the probe matches it."""

    def __init__(self, domain: int, n: int, name: str, model: str = "compressed"):
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Float64MultiArray

        from angle_coverage_ros.core.importance import ImportanceGrid
        from angle_coverage_ros.core.parameters import load_parameters
        from angle_coverage_ros.ros.interface import (COVERAGE_SUMS_TOPIC, IMPORTANCE_QOS,
                                                      IMPORTANCE_TOPIC, STATE_QOS,
                                                      read_coverage_sums, read_importance)
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.J = []
        if model == "exact":
            def on_round(msg):
                self.J.append(read_coverage_sums(msg, n)[2])
            topic = COVERAGE_SUMS_TOPIC
        else:
            grid, _ = ImportanceGrid.from_parameters(load_parameters(default_config()))

            def on_round(msg):
                try:
                    psi, _ = read_importance(msg, grid.grid)
                except ValueError:
                    return          # not a round's psi (a test's own bad message)
                self.J.append(float(psi.sum()) * grid.cell_volume)
            topic = IMPORTANCE_TOPIC
        self.node.create_subscription(Float64MultiArray, topic, on_round, IMPORTANCE_QOS)
        self.pubs = [self.node.create_publisher(PoseStamped, f"/drone{i + 1}/pose", STATE_QOS)
                     for i in range(n)]
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)

    def spin_until(self, cond, proc, limit=60.0) -> bool:
        import time
        deadline = time.monotonic() + limit
        while not cond() and time.monotonic() < deadline and proc.poll() is None:
            self.ex.spin_once(timeout_sec=0.02)
        return cond()

    def heard_by(self, proc) -> bool:
        return self.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in self.pubs), proc)

    def send(self, i, xy, t_ns) -> None:
        from geometry_msgs.msg import PoseStamped

        from angle_coverage_ros.ros.interface import ns_to_time
        msg = PoseStamped()
        msg.header.stamp = ns_to_time(t_ns)
        msg.pose.position.x, msg.pose.position.y = float(xy[0]), float(xy[1])
        self.pubs[i].publish(msg)

    def close(self) -> None:
        import rclpy
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def importance_node_argv(*params):
    argv = [sys.executable, "-m", "angle_coverage_ros.ros.importance_node", "--ros-args",
            "--params-file", str(default_config()), "-p", "expected_readers:=0"]
    for p in params:
        argv += ["-p", p]
    return argv


def domain_env(domain: int) -> dict:
    """The launcher's isolation for nodes a test starts itself (UDP only: nodes are killed)."""
    from angle_coverage_ros.launcher.supervisor import discovery_environment
    from angle_coverage_ros.paths import udp_only_profile
    profile = str(udp_only_profile())
    return {**os.environ, "ROS_DOMAIN_ID": str(domain), "FASTRTPS_DEFAULT_PROFILES_FILE": profile,
            **discovery_environment(profile)}


def test_the_launchers_environment_keeps_fast_dds_off_shared_memory(tmp_path):
    """With the launcher's environment a node talks UDP on loopback only: no Fast DDS
    shared-memory port is mapped (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST would add one to the
    profile's transports, and a SIGKILLed node's port can stall the others' readers)."""
    import signal
    import time
    proc = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.ros.simulator_node",
                             "--ros-args", "--params-file", str(default_config()),
                             "-p", "expected_readers:=0"], env=domain_env(182),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert "drones, dt =" in proc.stdout.readline()     # the node is up
        time.sleep(1.0)
        maps = Path(f"/proc/{proc.pid}/maps").read_text()
        assert "libfastrtps" in maps and "/dev/shm/fastrtps" not in maps
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)


def test_a_running_node_drops_bad_messages_and_keeps_its_state(tmp_path, paper):
    """Publish bad poses to a running importance node: each is dropped with a warning naming
    the topic and the reason, and the next good round gives exactly the offline psi."""
    import signal

    from angle_coverage_ros.core.importance import ImportanceGrid

    domain = 197
    proc = subprocess.Popen(importance_node_argv(), env=domain_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    probe = PoseProbe(domain, paper.n, "bad_input_probe")
    try:
        J = probe.J
        assert probe.heard_by(proc)
        pos = paper.initial_positions_array()
        for i in range(paper.n):
            probe.send(i, pos[i], 0)
        assert probe.spin_until(lambda: len(J) == 1, proc)
        probe.send(0, (float("nan"), 0.0), 100_000_000)    # NaN coordinate
        probe.send(1, pos[1], 100_000_000)
        probe.send(1, pos[1], 50_000_000)                  # stamp going backwards
        for i in (0, 2):
            probe.send(i, pos[i], 100_000_000)
        assert probe.spin_until(lambda: len(J) == 2, proc)
        imp, _ = ImportanceGrid.from_parameters(paper)
        imp.decay(pos, paper.dt)
        assert J[1] == pytest.approx(imp.objective(), rel=1e-12)  # as if the bad ones never came
        assert proc.poll() is None                        # still running
    finally:
        probe.close()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=30)[0]
    assert node_result(proc.returncode, out) == 0, out   # the launcher's rule
    assert "dropped a message on /drone1/pose: position is not finite" in out
    assert "dropped a message on /drone2/pose: stamp 0.050000000 s is older than the last one" in out


@pytest.mark.parametrize("model,domain", [("compressed", 196), ("exact", 195)])
def test_importance_node_killed_restarts_from_its_checkpoint(tmp_path, paper, model, domain):
    """SIGKILL the importance node mid-mission, restart it: J resumes from the last checkpoint
    (never higher than one checkpoint period back), and a corrupted checkpoint is refused.
    Exact model: phi (120 MB) is written in the background (a round that finds the writer
    busy tries again the next round) and belongs to the round's t + dt; the rounds come at
    real time, a period of 1 s leaves the writer time to finish, and the kill waits until the
    last write is on disk."""
    import signal
    import time

    ckpt = tmp_path / "psi.npz"
    env = domain_env(domain)
    period, pace = (0.5, 0.0) if model == "compressed" else (1.0, 0.1)
    argv = importance_node_argv(f"ros.checkpoint_path:={ckpt}", f"ros.checkpoint_period:={period}",
                                f"coverage.model:={model}")
    probe = PoseProbe(domain, paper.n, "checkpoint_probe", model)
    J = probe.J
    rec, _ = run_mission(paper.replace(model=model), duration=3.0)
    procs = []

    def fly(proc, ks):
        for k in ks:
            time.sleep(pace)
            for i in range(paper.n):
                probe.send(i, rec.positions[k, i], round(rec.t[k] * 1e9))
            assert probe.spin_until(lambda: len(J) >= count[0] + 1, proc)
            count[0] += 1

    try:
        count = [0]
        first = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        procs.append(first)
        assert probe.heard_by(first)
        fly(first, range(0, 18))                       # t = 0 .. 1.7 s
        if model == "exact":
            time.sleep(3.0)                            # the last background write finishes
        first.kill()                                   # SIGKILL: no shutdown checkpoint
        first.wait(10)
        before = list(J)
        np.testing.assert_allclose(before, rec.J[:18], rtol=1e-12)
        second = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  text=True)
        procs.append(second)
        assert probe.heard_by(second)
        fly(second, range(18, 25))
        resumed = J[len(before)]
        # the last checkpoint is at most one period old at the kill: J may rise back to
        # J(1.7 s - period), no more
        assert rec.J[17] <= resumed <= rec.J[17 - round(period / paper.dt)] + 1e-12
        assert np.all(np.diff(J[len(before):]) <= 0)   # and never rises again
        second.send_signal(signal.SIGINT)
        out = second.communicate(timeout=20)[0]
        assert second.returncode == 0, out
        t_restored = float(re.search(r"restored psi of t = ([0-9.]+) s", out).group(1))
        if model == "compressed":
            assert t_restored == 1.5          # written in the round, every 0.5 s
        assert resumed == pytest.approx(rec.J[round(t_restored / paper.dt)], rel=1e-12)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
        probe.close()
    raw = bytearray(ckpt.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    ckpt.write_bytes(bytes(raw))
    bad = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    assert "'ros.checkpoint_path'" in bad.stderr and ("corrupted" in bad.stderr or "cannot be read" in bad.stderr)


def launch_and_kill(out: Path, domain: int, config: Path, duration: float, policy: str,
                    plan: list[tuple[str, float]], sig=None, pace: float = 0.0,
                    timeout: float = 180.0, extra: tuple[str, ...] = ()):
    """Run the launcher and SIGKILL (or send `sig`) the node whose command line holds `needle` once the
    simulator's /clock reads t >= t_kill, for each (needle, t_kill) in turn; returns (code,
    output). The clock is read on the graph itself (a probe node on the domain): the
    launcher's progress line, printed once a wall second, can be several mission seconds old
    at ten times real time, so a kill planned by it could land far later than planned."""
    import signal
    import threading
    import time

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    probe = rclpy.create_node("kill_clock_probe", context=ctx)
    clock_ns = [0]

    def on_clock(msg):
        clock_ns[0] = max(clock_ns[0], msg.clock.sec * 10**9 + msg.clock.nanosec)
    probe.create_subscription(Clock, "/clock", on_clock,
                              QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(probe)
    proc = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.launcher", "--out", str(out),
                             "--duration", str(duration), "--domain-id", str(domain), "--config",
                             str(config), "--on-node-death", policy, "--no-record", "--timeout", str(timeout),
                             "--evaluation", "sampled", "--no-report", "--pace", str(pace), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    plan, lines, killed_at = list(plan), [], []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    # after the launcher's own timeouts, which say why: 180 s for the nodes to come up, 180 s
    # for the mission, then the record (the exact pass along the trajectory: minutes on a busy
    # machine, where 240 s in all ended runs whose mission had passed every check)
    deadline = time.monotonic() + 2 * 180 + 300
    try:
        while proc.poll() is None:
            executor.spin_once(timeout_sec=0.005)
            if plan and clock_ns[0] >= plan[0][1] * 1e9:
                needle = plan.pop(0)[0]
                victims = [pid for pid in node_processes(domain)
                           if needle.encode() in Path(f"/proc/{pid}/cmdline").read_bytes()]
                assert len(victims) == 1, (needle, victims)
                os.kill(victims[0], signal.SIGKILL if sig is None else sig)
                killed_at.append(clock_ns[0] * 1e-9)
            assert time.monotonic() < deadline, "".join(lines)
        code = proc.wait(60)
        reader.join(30)
    finally:
        if proc.poll() is None:
            proc.kill()
            for pid in node_processes(domain):       # the nodes live in their own sessions
                os.kill(pid, signal.SIGKILL)
        probe.destroy_node()
        rclpy.shutdown(context=ctx)
    assert not plan, "".join(lines)                  # every kill happened
    return code, "".join(lines) + f"[test] killed at t = {killed_at} s\n"


def longest_still_stretch(ts, drone: int) -> tuple[int, int]:
    """(first step, length) of the longest run of steps in which the drone did not move."""
    still = (np.diff(ts[f"x{drone}"]) == 0) & (np.diff(ts[f"y{drone}"]) == 0)
    best, run = (0, 0), 0
    for k, s in enumerate(still):
        run = run + 1 if s else 0
        if run > best[1]:
            best = (k - run + 1, run)
    return best


@pytest.fixture
def fast_timeout(tmp_path):
    """The paper's file with a lock-step timeout of 1 s: a silent drone is held soon, and a
    live one is not (right after a SIGKILL, DDS can take half a second to deliver a round)."""
    cfg = tmp_path / "fast.yaml"
    cfg.write_text(re.sub(r"lockstep_timeout: [0-9.]+", "lockstep_timeout: 1.0",
                          default_config().read_text()))
    return cfg


def test_killed_controller_and_importance_node_are_restarted_and_rejoin(tmp_path, fast_timeout, paper,
                                                                         paper_ros):
    """--on-node-death restart: drone 2's controller is SIGKILLed early, the importance node
    later. Drone 2 is held while its controller is down, the others fly on and J keeps
    falling; the restarted controller rejoins; the importance node resumes from its checkpoint,
    so J never rises above its value one checkpoint period earlier. Nothing collides."""
    out = tmp_path / "out"
    code, log = launch_and_kill(out, 187, fast_timeout, 80.0, "restart",
                                [("drone_id:=2", 3.0), ("importance_node", 30.0)])
    assert code == 0, log
    assert "drone2/controller_node exited with code -9" in log and "importance_node exited with code -9" in log
    assert log.count("restarting it (1 of at most 3)") == 2, log
    s = json.loads((out / "summary.json").read_text())
    assert s["restarts"] == 2, log
    assert s["restarts_by_node"] == {"importance_node": 1, "drone2/controller_node": 1}, log
    assert s["nodes_lost"] == [] and s["qp_fallbacks"] == 0
    assert s["min_pair_distance"] >= paper.collision_distance - 1e-3
    steps = int(80.0 / paper.dt)
    held = s["held_steps"]
    assert 5 <= held[1] < steps                      # held for a while, then back
    ts = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    start, length = longest_still_stretch(ts, 2)
    # held while its controller was down (and, like the others, while the importance node was);
    # each time the drone rejoins (after its controller's restart, and after the round every
    # drone waited out when the importance node died) its first command is late for its round,
    # so it is not flown and that still step is not counted as held
    assert start > 0 and 5 <= length <= held[1] + 3 and held[1] > max(held[0], held[2])
    assert np.any(np.diff(ts["x2"])[start + length:] != 0)   # it flies again: rejoined
    J = ts["J"]
    # the rounds whose psi the SIGKILLed importance node sent but never delivered have no J
    # (on a busy machine, the last 2 s before the kill)
    known = np.isfinite(J)
    assert np.count_nonzero(~known) == s["rounds_without_psi"] <= 30, log
    # the others keep working (J stands still only in the importance node's first round
    # after its restart, which may fall into this stretch)
    falling = np.diff(J[start:start + length])
    falling = falling[np.isfinite(falling)]
    assert np.all(falling <= 0) and np.count_nonzero(falling == 0) <= 1
    lag = int(round(paper_ros.checkpoint_period / paper.dt)) + 1
    both = known[lag:] & known[:-lag]
    assert np.all((J[lag:] <= J[:-lag])[both])       # no rise beyond one checkpoint period
    assert J[-1] < 0.01 * J[0]
    assert "restored psi of t =" in (out / "logs" / "importance_node.log").read_text()


def test_a_node_that_hangs_fails_the_run_but_its_results_are_written(tmp_path, fast_timeout):
    """Drone 3's controller stopped (SIGSTOP) at 1 s: the lock-step holds its drone, the mission
    flies to its end, the hung node is killed at the teardown; the run exits 1 and keeps its
    summary and time series, naming the node. The stopped node may have delivered commands to
    the simulator and not yet to the recorder (that held the record open until --timeout on a
    loaded machine): they are waited for a grace period only. Paced at twice real time: the
    unpaced mission ran 8 s past the planned stop within a wall second on a loaded machine,
    before the probe had heard the clock."""
    import signal
    out = tmp_path / "out"
    code, log = launch_and_kill(out, 187, fast_timeout, 10.0, "continue", [("drone_id:=3", 1.0)],
                                sig=signal.SIGSTOP, pace=2.0)
    assert code == 1, log
    assert "drone3/controller_node did not exit cleanly (exit code -9); the mission's results are written" in log, log
    assert "drone3/controller_node was stopped (SIGSTOP, state T) and could not act on SIGINT: killed" in log
    s = json.loads((out / "summary.json").read_text())
    assert s["unclean_exits"] == [{"node": "drone3/controller_node", "exit_code": -9}]
    assert s["held_steps"][2] > 20
    ts = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    assert ts["t"][-1] == pytest.approx(10.0)


def test_a_hung_importance_node_is_killed_and_the_rounds_flown_are_written(tmp_path,
                                                                          fast_timeout):
    """The importance node stopped (SIGSTOP) at 1 s: no psi, so no controller commands and the
    simulator holds every drone, a round per lock-step timeout (1 s). After --hang-timeout 3 s
    beyond that round's wait the launcher names it hung and kills it; under continue the
    mission cannot go on without psi, so the run ends with 1 and keeps the rounds flown up to
    the hang (before, it crawled to --timeout)."""
    import signal
    out = tmp_path / "out"
    code, log = launch_and_kill(out, 174, fast_timeout, 10.0, "continue",
                                [("ros.importance_node", 1.0)], sig=signal.SIGSTOP, pace=2.0,
                                extra=("--hang-timeout", "3"))
    assert code == 1, log
    assert "held still: drones 1, 2, 3" in log, log
    hung = re.search(r"importance_node has sent no /importance for ([0-9.]+) s at t = [0-9.]+ s "
                     r"\(--hang-timeout 3 s beyond the 1.05 s a lock-step round may take\) and "
                     r"its process is alive but stopped \(SIGSTOP, state T\): hung; killing it",
                     log)
    assert hung and 3 + 1.05 < float(hung[1]) < 10, log
    assert "importance_node exited with code -9 (SIGKILL)" in log, log
    assert "(the mission cannot go on without psi)" in log, log
    # the end of its log shown is what it said, not the stacks written into it at the kill
    assert "Inferior" not in log and "Current thread" not in log, log
    s = json.loads((out / "summary.json").read_text())
    assert s["stopped"] == "while flying" and s["planned_duration"] == 10.0, log
    # the clock read 1.0 s: rounds 0 to 0.9 s were flown (psi(1.0) may not have gone out), far
    # from the 10 s planned
    assert 10 <= s["rounds_flown"] <= 30, log
    ts = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    assert len(ts) == s["rounds_flown"] and ts["t"][-1] == pytest.approx((len(ts) - 1) * 0.1), log


def test_a_hung_controller_is_killed_and_restarted_and_the_mission_finishes(tmp_path,
                                                                            fast_timeout):
    """--on-node-death restart: drone 2's controller stopped (SIGSTOP) at 1 s is found hung
    after --hang-timeout, killed (its stacks into its log) and restarted; it rejoins and the
    mission flies to its end with 0. Only drone 2 was held, and only for a while."""
    import signal
    out = tmp_path / "out"
    # a held drone is no longer waited for: the rounds go on at the pace, 20 s of wall, of
    # which the restart takes 3-8 s (Python, the kernels, discovery)
    code, log = launch_and_kill(out, 176, fast_timeout, 40.0, "restart",
                                [("drone_id:=2", 1.0)], sig=signal.SIGSTOP, pace=2.0,
                                extra=("--hang-timeout", "2"))
    assert code == 0, log
    hung = re.search(r"drone2/controller_node has sent no command for ([0-9.]+) s at t = "
                     r"[0-9.]+ s .* hung; killing it", log)
    assert hung and 2 + 1.05 < float(hung[1]) < 10, log
    assert "drone2/controller_node exited with code -9 (SIGKILL)" in log, log
    assert "restarting it (1 of at most 3)" in log, log
    s = json.loads((out / "summary.json").read_text())
    assert s["restarts_by_node"] == {"drone2/controller_node": 1}, log
    held = s["held_steps"]
    assert held[1] >= 3 and held[0] <= 3 and held[2] <= 3, log
    ts = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    assert ts["t"][-1] == pytest.approx(40.0)
    start, length = longest_still_stretch(ts, 2)
    assert start + length < len(ts) - 5, log        # drone 2 moved again after its restart


def test_a_controller_lost_for_good_leaves_its_drone_held_and_the_mission_finishes(tmp_path, fast_timeout, paper):
    """--on-node-death continue: drone 3's controller dies and stays dead; its drone is held
    still to the end, J keeps falling, and the run ends with 0, naming the lost node."""
    out = tmp_path / "out"
    code, log = launch_and_kill(out, 186, fast_timeout, 40.0, "continue", [("drone_id:=3", 3.0)])
    assert code == 0, log
    assert "drone3/controller_node exited with code -9" in log and "going on without it" in log
    s = json.loads((out / "summary.json").read_text())
    assert s["nodes_lost"] == ["drone3/controller_node"] and s["restarts"] == 0
    held = s["held_steps"][2]
    # the live drones fly on; in some whole-suite runs in a fresh clone one of them missed a
    # round or two right after the kill (with a 1 s and with a 3 s timeout alike), so this
    # allows that transient, not a live drone held for long
    assert held > 50 and max(s["held_steps"][:2]) <= 3
    ts = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    start, length = longest_still_stretch(ts, 3)
    assert start + length == len(ts) - 1 and length >= held - 1   # still from the kill to the end
    # recorded as the offline --lose-drone records a loss: from the first step it stood still
    assert s["losses"] == [{"drone": 3, "t": pytest.approx(ts["t"][start], abs=1e-9)}]
    assert np.all(np.diff(ts["J"][start:]) < 0)
    assert s["min_pair_distance"] >= paper.collision_distance - 1e-3


def test_the_stop_policy_ends_the_run_when_a_controller_is_killed(tmp_path, paper):
    code, log = launch_and_kill(tmp_path / "out", 185, default_config(), 1000.0, "stop",
                                [("drone_id:=1", 2.0)])
    assert code == 1
    assert "drone1/controller_node exited with code -9" in log
    assert node_processes(185) == []
    # the rounds flown before the death are kept
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["stopped"] == "while flying" and s["rounds_flown"] >= 21, log
    assert "stopped at t = " in log and "rounds flown to" in log


def test_a_running_controller_drops_bad_messages_and_keeps_its_state(paper, paper_importance):
    """Publish bad psi (wrong size, wrong layout, NaN, stamp going backwards), an infinite
    pose and a team status naming an unknown drone to a running controller: each is dropped
    with a warning naming the topic and the reason, and its next command is exactly the one
    computed offline from the good messages alone."""
    import signal

    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped
    from std_msgs.msg import Float64MultiArray

    from angle_coverage_ros.control.angle_aware import DroneController
    from angle_coverage_ros.ros.interface import (IMPORTANCE_QOS, STATE_QOS, importance_message,
                                                  team_status_message)

    domain = 184
    argv = [sys.executable, "-m", "angle_coverage_ros.ros.controller_node", "--ros-args",
            "--params-file", str(default_config()), "-p", "drone_id:=1", "-p", "expected_readers:=0",
            "-r", "__ns:=/drone1"]
    proc = subprocess.Popen(argv, env=domain_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    probe = PoseProbe(domain, paper.n, "controller_probe")
    try:
        cmds = []
        probe.node.create_subscription(TwistStamped, "/drone1/cmd_vel",   # lock-step: stamped
                                       lambda m: cmds.append((m.twist.linear.x, m.twist.linear.y)),
                                       STATE_QOS)
        psi_pub = probe.node.create_publisher(Float64MultiArray, "/importance", IMPORTANCE_QOS)
        status_pub = probe.node.create_publisher(DiagnosticArray, "/team_status", STATE_QOS)
        assert probe.heard_by(proc)
        assert probe.spin_until(lambda: psi_pub.get_subscription_count() >= 1
                                and status_pub.get_subscription_count() >= 1, proc)
        imp, grid = paper_importance, paper_importance.grid
        pos = paper.initial_positions_array()
        for i in range(paper.n):
            probe.send(i, pos[i], 0)
        psi_pub.publish(importance_message(imp.psi, grid, 0))
        assert probe.spin_until(lambda: len(cmds) == 1, proc)
        ctl = DroneController.from_parameters(paper)
        np.testing.assert_array_equal(cmds[0], ctl.command(imp, pos, 0)[0].u)

        t1 = 100_000_000
        later = imp.psi * 0.5
        wrong_size = importance_message(later[:50], grid, t1)
        wrong_layout = importance_message(later, grid, t1)
        wrong_layout.layout.dim[0].label = "rows"
        not_finite = importance_message(later * np.nan, grid, t1)
        for bad in (wrong_size, wrong_layout, not_finite):
            psi_pub.publish(bad)
        stranger = ["drone1", "drone2", "drone3", "drone4"]     # a drone this team lacks
        status_pub.publish(team_status_message(stranger, np.array([False, True, True, True]),
                                               np.zeros(4), t1))
        moved = pos + [[0.05, 0.0], [0.0, 0.05], [-0.05, 0.0]]
        probe.send(1, (float("inf"), 0.0), t1)
        for i in range(paper.n):
            probe.send(i, moved[i], t1)
        psi_pub.publish(importance_message(later, grid, t1))
        assert probe.spin_until(lambda: len(cmds) == 2, proc)
        psi_pub.publish(importance_message(imp.psi, grid, 0))     # backwards
        probe.spin_until(lambda: False, proc, limit=1.0)
        imp2, _ = type(imp).from_parameters(paper)
        imp2.psi = later
        np.testing.assert_array_equal(cmds[1], ctl.command(imp2, moved, 0)[0].u)
        assert len(cmds) == 2 and proc.poll() is None
    finally:
        probe.close()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=30)[0]
    # counted as the launcher counts it: the middleware's teardown after the node's result line
    # can fail on its own (a SIGSEGV in Fast DDS's shutdown was seen once)
    assert node_result(proc.returncode, out) == 0, out
    for says in ("dropped a message on /importance: grid is 50 x 100, expected 100 x 100",
                 "dropped a message on /importance: layout must have two dims labelled x and y",
                 "dropped a message on /importance: psi must be finite and >= 0",
                 "dropped a message on /importance: stamp 0.000000000 s is older than the last one",
                 "dropped a message on /team_status: unknown drone 'drone4'",
                 "dropped a message on /drone2/pose: position is not finite"):
        assert says in out, out


def test_a_running_simulator_drops_non_finite_commands(paper):
    """A NaN command to a running simulator is dropped with a warning; the round closes on the
    good commands and the drones move by exactly dt u."""
    import signal

    import rclpy
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rclpy.executors import SingleThreadedExecutor

    from angle_coverage_ros.ros.interface import STATE_QOS, read_pose

    domain = 183
    proc = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.ros.simulator_node",
                             "--ros-args", "--params-file", str(default_config()),
                             "-p", "expected_readers:=0"], env=domain_env(domain),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("command_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    poses = {}
    try:
        cmd_pubs = [node.create_publisher(TwistStamped, f"/drone{i + 1}/cmd_vel", STATE_QOS)
                    for i in range(paper.n)]
        for i in range(paper.n):
            node.create_subscription(PoseStamped, f"/drone{i + 1}/pose",
                                     lambda m, i=i: poses.setdefault(read_pose(m)[1], {}).update(
                                         {i: read_pose(m)[0]}), STATE_QOS)

        def spin_until(cond, limit=60.0):
            import time
            deadline = time.monotonic() + limit
            while not cond() and time.monotonic() < deadline and proc.poll() is None:
                ex.spin_once(timeout_sec=0.02)
            return cond()

        assert spin_until(lambda: len(poses.get(0, {})) == paper.n)
        assert spin_until(lambda: all(p.get_subscription_count() >= 1 for p in cmd_pubs))
        nan = TwistStamped()                 # stamped 0: for the open round
        nan.twist.linear.x = float("nan")
        cmd_pubs[0].publish(nan)
        u = np.array([[0.1, 0.0], [0.0, -0.2], [0.3, 0.1]])
        for i, pub in enumerate(cmd_pubs):
            good = TwistStamped()
            good.twist.linear.x, good.twist.linear.y = u[i]
            pub.publish(good)
        assert spin_until(lambda: len(poses.get(100_000_000, {})) == paper.n)
        start = paper.initial_positions_array()
        for i in range(paper.n):
            np.testing.assert_allclose(poses[100_000_000][i], start[i] + paper.dt * u[i], atol=1e-15)
        assert proc.poll() is None
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=30)[0]
    assert node_result(proc.returncode, out) == 0, out   # the launcher's rule
    assert "dropped a message on /drone1/cmd_vel: velocity is not finite" in out


def test_a_one_drone_mission_on_the_exported_domain(tmp_path, monkeypatch):
    """One drone: no pair distance, said so, and exit 0 (it used to end in a TypeError). The
    run is on the exported ROS_DOMAIN_ID, as a ROS user's own tools are, and says how to look
    in; an exported ROS_DOMAIN_ID that is not a number is refused before anything starts."""
    cfg = tmp_path / "one.yaml"
    cfg.write_text(re.sub(r"initial_positions: \[[^\]]*\]", "initial_positions: [0.0, 0.0]",
                          default_config().read_text()))
    out = tmp_path / "out"
    monkeypatch.setenv("ROS_DOMAIN_ID", "abc")
    proc = launch(out, "--config", str(cfg), "--duration", "1", "--no-record", "--no-report")
    assert proc.returncode == 2 and not out.exists()
    assert proc.stderr.strip() == ("angle-coverage-launch: ROS_DOMAIN_ID='abc': must be an "
                                   "integer in 0..232")
    monkeypatch.setenv("ROS_DOMAIN_ID", "177")
    proc = launch(out, "--config", str(cfg), "--duration", "1", "--no-record", "--no-report")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and "min pair distance n/a (one drone)" in proc.stdout
    assert "to look in: ROS_DOMAIN_ID=177 ros2 topic list" in proc.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["n"] == 1 and s["min_pair_distance"] is None and s["domain_id"] == 177


def test_a_domain_that_already_has_a_mission_graph_is_refused(tmp_path):
    """Two missions on one domain would corrupt each other silently: a simulator already on
    the domain makes the launcher refuse it at start, naming what it found (exit 2), or, if
    its 2 s of listening missed it on a busy machine, stop the run as soon as that simulator
    mixes in (two /clock publishers, exit 1); never a silent success."""
    import signal
    import time
    domain = 179
    other = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.ros.simulator_node",
                              "--ros-args", "--params-file", str(default_config())],
                             env=domain_env(domain), stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
    try:
        assert "drones, dt =" in other.stdout.readline()          # it is up
        time.sleep(0.5)
        proc = launch(tmp_path / "out", "--domain-id", str(domain), "--duration", "1",
                      "--no-record", "--no-report", timeout=120)
        if proc.returncode == 2:
            assert (f"--domain-id {domain}: the domain already has a mission graph "
                    "(/simulator_node)") in proc.stderr
            assert "[launch] domain" not in proc.stdout            # no node was started
        else:
            assert proc.returncode == 1, proc.stdout + proc.stderr
            assert "2 nodes publish /clock" in proc.stderr and "another mission" in proc.stderr
    finally:
        other.send_signal(signal.SIGINT)
        other.communicate(timeout=30)


def test_realistic_drones_free_running_keep_the_true_distance(tmp_path):
    """config/realistic.yaml through the launcher (free-running, wall clock): the simulator
    emulates late, noisy, lost poses; the results are measured on /true_poses: the closest
    true pair stays at or above d_ca, no drone leaves P, the poses lost are the binomial 5 %
    (each sampled every 20 ms for 5 s), and J of the true positions falls."""
    out = tmp_path / "out"
    proc = launch(out, "--config", str(default_config().parent / "realistic.yaml"),
                  "--duration", "5", "--no-record", "--domain-id", "167", "--evaluation", "sampled",
                  "--no-report")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "free-running, true positions" in proc.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["positions"] == "true (/true_poses)" and s["timing"] == "free_running"
    assert not s["closer_than_collision_distance"] and s["min_pair_distance"] >= 0.5 - 1e-9
    assert s["max_outside_drone_field"] == 0.0
    sampled = 251
    sd = (sampled * 0.05 * 0.95) ** 0.5
    for published in s["poses_published"]:     # the last few may still be on their way
        assert sampled * 0.95 - 5 * sd - 3 <= published <= sampled * 0.95 + 5 * sd
    ts = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    assert len(ts) == 51 and np.all(np.diff(ts["J"]) <= 0) and ts["J"][-1] < ts["J"][0]


def test_sums_and_grouped_controllers_through_the_launcher_equal_offline(tmp_path, paper):
    """ros.controller_input sums: the importance node sends each drone its sums (3 + 4 n values
    a round) and psi never travels; with --drones-per-process 2 drones 1 and 2 share one
    controller process; every node spins rclpy's EventsExecutor; ros.pose_topics team: the
    simulator publishes the team's poses as one PoseArray a round; ros.command_topics team:
    each controller process sends its drones' commands as one message a round. J, J_near and
    every position still equal the offline mission's bit for bit, and the figures still show
    psi (decayed along the flown positions)."""
    from mcap.reader import make_reader
    cfg = tmp_path / "sums.yaml"
    cfg.write_text(default_config().read_text().replace(
        "controller_input: psi ", "controller_input: sums").replace(
        "pose_topics: per_drone", "pose_topics: team     ").replace(
        "command_topics: per_drone", "command_topics: team     "))
    out = tmp_path / "out"
    proc = launch(out, "--config", str(cfg), "--duration", "3", "--evaluation", "sampled",
                  "--drones-per-process", "2", "--executor", "events")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert sorted(p.name for p in (out / "logs").iterdir()) == [
        "controllers_1-2.log", "controllers_3.log", "importance_node.log", "simulator_node.log"]
    assert "[drone2.controller_node]: drone 2 of 3" in (out / "logs" / "controllers_1-2.log").read_text()
    ros = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    offline, _ = run_mission(paper, duration=3.0)
    np.testing.assert_array_equal(ros["J"], offline.J)
    np.testing.assert_array_equal(ros["J_near"], offline.J_near)
    for i in range(paper.n):
        np.testing.assert_array_equal(ros[f"x{i + 1}"], offline.positions[:, i, 0])
        np.testing.assert_array_equal(ros[f"y{i + 1}"], offline.positions[:, i, 1])
    with open(out / "mission.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.id: c.topic for c in summary.channels.values()}
    counts = {topics[k]: v for k, v in summary.statistics.channel_message_counts.items()}
    assert counts["/coverage_sums"] == 31 and "/importance" not in counts
    assert counts["/team_poses"] == 31 and "/drone1/pose" not in counts
    # a message a round from each of the two controller processes, none on a drone's cmd_vel
    assert counts["/team_commands"] == 2 * 31 and "/drone1/cmd_vel" not in counts
    assert (out / "fig2_psi.png").exists()


def test_options_override_a_file_that_writes_its_numbers_as_integers(tmp_path):
    """`duration: 40` and `pace: 0` (integers) with --duration 2 --pace 2: the nodes fly 2 s,
    paced (never faster than twice real time), because they read one file with the run's
    values in it (rcl, given an integer and then -p of a double, keeps the integer)."""
    cfg = tmp_path / "integers.yaml"
    text = default_config().read_text()
    cfg.write_text(text.replace("duration: 40.0 ", "duration: 40   ").replace("pace: 0.0 ",
                                                                          "pace: 0   "))
    assert cfg.read_text() != text
    out = tmp_path / "out"
    proc = launch(out, "--config", str(cfg), "--duration", "2", "--pace", "2", "--no-record",
                  "--no-report", "--evaluation", "sampled", "--domain-id", "178")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["steps"] == 20 and s["realtime_factor"] <= 2.2
    from angle_coverage_ros.core.parameters import read_parameter_file
    used = read_parameter_file(out / "parameters.yaml")
    assert used["control.duration"] == 2.0 and used["ros.pace"] == 2.0
    assert used["ros.checkpoint_path"] == str((out / "importance_checkpoint.npz").resolve())
