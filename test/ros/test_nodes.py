"""Node logic without spinning: real rclpy nodes, callbacks called with real messages."""
import math
import os
import time

import numpy as np
import pytest
import rclpy
from rclpy.qos import DurabilityPolicy
from geometry_msgs.msg import PoseArray, PoseStamped, Twist, TwistStamped
from std_msgs.msg import Float64, Float64MultiArray

from angle_coverage_ros.core.parameters import ParameterError
from angle_coverage_ros.ros.interface import (META, importance_message, ns_to_time, read_importance,
                                              read_team_commands,
                                              time_to_ns)
from angle_coverage_ros.ros.controller_group import gather_commands
from angle_coverage_ros.ros.controller_node import ControllerNode
from angle_coverage_ros.ros.importance_node import ImportanceNode
from angle_coverage_ros.ros.settings import RosSettings
from angle_coverage_ros.ros.simulator_node import SimulatorNode
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.sim.mission import run_mission

NAMES = ["drone1", "drone2", "drone3"]      # the paper's team in /team_status


@pytest.fixture(scope="module")
def ctx():
    # the discovery range only for this module's participants: set for the whole process it
    # would reach the later tests' probes, which must discover nodes started UDP only
    with pytest.MonkeyPatch.context() as mp:
        if "ROS_AUTOMATIC_DISCOVERY_RANGE" not in os.environ:
            mp.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=(os.getpid() % 50) + 151)
        yield context
        rclpy.shutdown(context=context)


def make(cls, ctx, *params, config=None, namespace=None):
    args = ["--ros-args", "--params-file", str(config or default_config())]
    for p in params:
        args += ["-p", p]
    return cls(context=ctx, cli_args=args, use_global_arguments=False, namespace=namespace)


def of_type(msgs, cls):
    return [m for m in msgs if isinstance(m, cls)]


@pytest.mark.parametrize("model,transport,duration,poses", [
    ("compressed", "psi", 5.0, "per_drone"), ("compressed", "sums", 5.0, "per_drone"),
    ("exact", "psi", 2.0, "per_drone"), ("compressed", "sums", 3.0, "team")])
def test_lock_step_round_trip_reproduces_the_offline_mission(ctx, paper, model, transport,
                                                             duration, poses):
    """Drive the three nodes' callbacks by hand: J(t) and every command equal the offline
    simulator's. Exact model, and compressed with ros.controller_input sums: the controllers
    get their sums (3 + 4 n values a round), never psi or phi. ros.pose_topics and
    ros.command_topics team: the simulator's one PoseArray a round replaces the n poses, and
    the controllers, gathered as a controller_group gathers them, send one /team_commands
    message a round instead of n commands."""
    # expected_readers:=0: publish without waiting for DDS matches (callbacks are called here)
    m = (f"coverage.model:={model}", f"ros.controller_input:={transport}",
         f"ros.pose_topics:={poses}", f"ros.command_topics:={poses}")
    team = poses == "team"
    sim = make(SimulatorNode, ctx, "expected_readers:=0", *m)
    imp = make(ImportanceNode, ctx, "expected_readers:=0", *m)
    ctrls = [make(ControllerNode, ctx, f"drone_id:={i + 1}", "expected_readers:=0", *m)
             for i in range(paper.n)]
    if team:
        gather_commands(ctrls)
    offline, _ = run_mission(paper.replace(model=model), duration=duration)
    try:
        J = []
        out = sim.open_round()
        for k in range(len(offline.t)):
            poses = of_type(out, PoseStamped)
            assert len(poses) == (0 if team else paper.n)
            psi_msgs = []
            if team:
                [array] = of_type(out, PoseArray)
                assert len(array.poses) == paper.n
                psi_msgs += imp.on_team_poses(array)
            for i, msg in enumerate(poses):
                psi_msgs += imp.on_pose(i, msg)
            arr = of_type(psi_msgs, Float64MultiArray)
            assert len(arr) == 1                       # one psi per complete pose set
            J.append(of_type(psi_msgs, Float64)[0].data)
            cmds = []
            for c in ctrls:
                if team:
                    assert c.on_team_poses(array) is None
                for j, msg in enumerate(poses):
                    assert c.on_pose(j, msg) is None   # psi(t) not in yet
                cmds.append(c.on_importance(arr[0]))
                assert c.on_importance(arr[0]) is None   # answered once per time
            if model == "exact" or transport == "sums":
                assert len(arr[0].data) == 3 + 4 * paper.n   # what travels instead of phi, psi
            if team:                                   # the last drone's answer sends all
                assert cmds[:-1] == [None] * (paper.n - 1)
                drones, u, stamp = read_team_commands(cmds[-1], paper.n)
                assert drones == list(range(paper.n)) and stamp == round(offline.t[k] * 1e9)
                np.testing.assert_array_equal(u, offline.commands[k])
                if k == len(offline.t) - 1:
                    break
                out = sim.on_team_commands(cmds[-1])
                np.testing.assert_array_equal(sim.rounds.positions, offline.positions[k + 1])
                continue
            np.testing.assert_array_equal([[m.twist.linear.x, m.twist.linear.y] for m in cmds],
                                          offline.commands[k])
            if k == len(offline.t) - 1:
                break
            for i, msg in enumerate(cmds[:-1]):
                assert sim.on_command(i, msg) is None  # waits for the last drone
            out = sim.on_command(paper.n - 1, cmds[-1])
            np.testing.assert_array_equal(sim.rounds.positions, offline.positions[k + 1])
        np.testing.assert_allclose(J, offline.J, rtol=1e-12)
    finally:
        for n in [sim, imp, *ctrls]:
            n.destroy_node()


def test_importance_message_round_trip(paper, paper_importance):
    msg = importance_message(paper_importance.psi, paper_importance.grid, 12_300_000_000)
    assert msg.layout.data_offset == META and [d.label for d in msg.layout.dim] == ["x", "y"]
    psi, t = read_importance(msg, paper_importance.grid)
    assert t == pytest.approx(12.3)
    np.testing.assert_array_equal(psi, paper_importance.psi)


def test_bad_inputs_are_dropped_and_state_kept(ctx, paper, paper_importance):
    c = make(ControllerNode, ctx, "drone_id:=2", "expected_readers:=0")
    imp = make(ImportanceNode, ctx, "expected_readers:=0")
    try:
        good = importance_message(paper_importance.psi, paper_importance.grid, 0)
        c.on_importance(good)
        before = c.input.importance.psi.copy()
        wrong = importance_message(paper_importance.psi[:50], paper_importance.grid, 10**8)
        nan = importance_message(paper_importance.psi * np.nan, paper_importance.grid, 10**8)
        for bad in (wrong, nan):
            assert c.on_importance(bad) is None
        np.testing.assert_array_equal(c.input.importance.psi, before)
        assert c.warn.dropped == 2
        pose = PoseStamped()
        pose.header.stamp = ns_to_time(10**8)
        pose.pose.position.x = float("inf")
        assert imp.on_pose(0, pose) == [] and c.on_pose(0, pose) is None
        pose.pose.position.x = 0.3
        imp.on_pose(0, pose)
        pose.header.stamp = ns_to_time(0)         # backwards
        assert imp.on_pose(0, pose) == []
        assert imp.warn.dropped == 2
    finally:
        c.destroy_node()
        imp.destroy_node()


def test_bad_team_poses_are_dropped_and_state_kept(ctx, paper):
    """ros.pose_topics team: a PoseArray with a drone too few or a non-finite position
    completes no round and changes no pose."""
    from angle_coverage_ros.ros.interface import true_poses_message
    team = "ros.pose_topics:=team"
    imp = make(ImportanceNode, ctx, "expected_readers:=0", team)
    c = make(ControllerNode, ctx, "drone_id:=1", "expected_readers:=0", team)
    try:
        start = paper.initial_positions_array()
        short = true_poses_message(start[:2], paper.altitude, 0)
        nan = true_poses_message(start * np.array([1.0, np.nan]), paper.altitude, 0)
        for bad in (short, nan):
            assert imp.on_team_poses(bad) == [] and c.on_team_poses(bad) is None
        assert imp.latest == {} and c.poses == {} and c.warn.dropped == 2
        out = imp.on_team_poses(true_poses_message(start, paper.altitude, 0))
        assert len(of_type(out, Float64MultiArray)) == 1       # the round is complete
    finally:
        imp.destroy_node()
        c.destroy_node()


def test_team_commands_round_trip_and_bad_ones_are_refused(ctx, paper):
    """/team_commands: drones and velocities read back as written; a message with a drone out
    of 1..n, a drone twice, a non-finite velocity or a wrong layout is dropped by the simulator
    with a warning, and the round waits on."""
    from angle_coverage_ros.ros.interface import team_commands_message
    u = np.array([[0.1, -0.2], [0.3, 0.0]])
    good = team_commands_message([2, 0], u, 3 * 10**8)
    assert read_team_commands(good, 3) == ([2, 0], pytest.approx(u), 3 * 10**8)
    sim = make(SimulatorNode, ctx, "expected_readers:=0", "ros.command_topics:=team")
    try:
        sim.open_round()
        bad = [team_commands_message([3], u[:1], 0),            # drone 4 of 3
               team_commands_message([1, 1], u, 0),             # drone 2 twice
               team_commands_message([0], u[:1] * np.nan, 0)]
        relabelled = team_commands_message([0], u[:1], 0)
        relabelled.layout.dim[1].label = "ux_uy"
        for msg in bad + [relabelled]:
            assert sim.on_team_commands(msg) is None
        assert sim.warn.dropped == 4
        assert sim.on_team_commands(team_commands_message([0, 1], u, 0)) is None  # drone 3 due
        out = sim.on_team_commands(team_commands_message([2], np.zeros((1, 2)), 0))
        assert len(of_type(out, PoseStamped)) == paper.n          # the next round opens
        np.testing.assert_allclose(sim.rounds.positions[:2],
                                   paper.initial_positions_array()[:2] + paper.dt * u)
    finally:
        sim.destroy_node()


def test_bad_coverage_sums_are_dropped_and_state_kept(ctx, paper):
    from angle_coverage_ros.ros.interface import coverage_sums_message, read_coverage_sums
    c = make(ControllerNode, ctx, "drone_id:=2", "expected_readers:=0", "coverage.model:=exact")
    try:
        sums = np.array([[3.0, 0.1, -0.2, 1.0], [2.0, 0.3, 0.1, 0.5], [1.0, 0.0, 0.0, 0.2]])
        good = coverage_sums_message(sums, 10**8, 5.0, 0.1)
        got, t, J, near = read_coverage_sums(good, paper.n)
        np.testing.assert_array_equal(got, sums)
        assert (t, J, near) == (pytest.approx(0.1), 5.0, 0.1)
        c.on_importance(good)
        np.testing.assert_array_equal(c.input.sums, sums[1])       # drone 2's own row
        before = c.input.sums.copy()
        bad = [coverage_sums_message(sums[:2], 2 * 10**8, 5.0, 0.1),          # two drones
               coverage_sums_message(sums * np.nan, 2 * 10**8, 5.0, 0.1),
               coverage_sums_message(-sums, 2 * 10**8, 5.0, 0.1),
               coverage_sums_message(sums, 0, 5.0, 0.1)]                      # backwards
        relabelled = coverage_sums_message(sums, 2 * 10**8, 5.0, 0.1)
        relabelled.layout.dim[0].label = "x"
        for msg in bad + [relabelled]:
            assert c.on_importance(msg) is None
        np.testing.assert_array_equal(c.input.sums, before)
        assert c.warn.dropped == 5
        assert c.psi_ns == 10**8
    finally:
        c.destroy_node()


def test_a_rejoining_controller_takes_the_rounds_to_come_not_the_history(ctx, paper_importance):
    """Real DDS: writers keep 30 rounds of psi and of drone 2's pose (transient local, as the
    importance node and the simulator publish them) and once said that drone 2 is held. A
    controller started with the mission is handed the latest of that history at once; one
    restarted into it (rejoin:=true, as the launcher restarts one) takes none of the 30 rounds,
    only the next one, but does learn who is held (said only when it changes)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    from angle_coverage_ros.ros.interface import (IMPORTANCE_QOS, IMPORTANCE_TOPIC, STATE_QOS,
                                                  TEAM_STATUS_TOPIC, team_status_message)
    grid = paper_importance.grid
    writer = rclpy.create_node("history_writer", context=ctx)
    psi = writer.create_publisher(Float64MultiArray, IMPORTANCE_TOPIC, IMPORTANCE_QOS)
    pose = writer.create_publisher(PoseStamped, "/drone2/pose", STATE_QOS)
    status = writer.create_publisher(DiagnosticArray, TEAM_STATUS_TOPIC, STATE_QOS)

    def publish_round(k):
        psi.publish(importance_message(paper_importance.psi, grid, k * 10**8))
        msg = PoseStamped()
        msg.header.stamp = ns_to_time(k * 10**8)
        msg.pose.position.x, msg.pose.position.y = 1.0, 0.5
        pose.publish(msg)
    for k in range(30):
        publish_round(k)
    status.publish(team_status_message(NAMES, np.array([False, True, False]),
                                       np.array([0, 5, 0]), 29 * 10**8))
    fresh = make(ControllerNode, ctx, "drone_id:=1", "expected_readers:=0", namespace="/fresh")
    late = make(ControllerNode, ctx, "drone_id:=1", "expected_readers:=0", "rejoin:=true",
                namespace="/late")
    executor = SingleThreadedExecutor(context=ctx)
    for node in (writer, fresh, late):
        executor.add_node(node)

    def spin_until(done, seconds=20.0):
        deadline = time.monotonic() + seconds
        while not done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        return done()
    try:
        assert spin_until(lambda: fresh.psi_ns == 29 * 10**8 and fresh.pose_stamps[1] == 29 * 10**8
                          and not late.covering[1])
        assert list(fresh.covering) == [True, False, True]
        spin_until(lambda: False, 1.0)          # the history has had time to come
        assert late.psi_ns is None and 1 not in late.poses
        publish_round(30)
        assert spin_until(lambda: all(c.psi_ns == 30 * 10**8 and c.pose_stamps[1] == 30 * 10**8
                                      for c in (fresh, late)))
    finally:
        executor.shutdown()
        for node in (writer, fresh, late):
            node.destroy_node()


def test_bad_parameters_stop_the_node(ctx, tmp_path):
    with pytest.raises(ParameterError, match="'rejoin'.*true or false"):
        make(ControllerNode, ctx, "drone_id:=1", "rejoin:=maybe")
    with pytest.raises(ParameterError, match="'drone_id'"):
        make(ControllerNode, ctx, "drone_id:=4")
    with pytest.raises(ParameterError, match="'drone_id'"):
        make(ControllerNode, ctx)
    bad = tmp_path / "bad.yaml"
    bad.write_text(default_config().read_text().replace("sigma: 0.1", "sigma: -0.1"))
    with pytest.raises(ParameterError, match="'coverage.sigma'.*must be > 0"):
        make(ImportanceNode, ctx, config=bad)
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text(default_config().read_text().replace("sigma: 0.1", "sigma: 0.1\n      sigmaa: 2.0"))
    with pytest.raises(ParameterError, match="'coverage.sigmaa'.*unknown"):
        make(SimulatorNode, ctx, config=unknown)


@pytest.mark.parametrize("module,override,says", [
    ("controller_node", "qos_overrides./drone1/pos.subscription.depth:=5",
     r"'qos_overrides\./drone1/pos\.subscription\.depth' = 5: no endpoint.*"
     r"/drone1/pose\.subscription.*policies: reliability, durability, history, depth"),
    ("importance_node", "qos_overrides./objective.publisher.durabilty:=volatile",
     r"'qos_overrides\./objective\.publisher\.durabilty' = 'volatile': no endpoint"),
])
def test_a_qos_override_no_endpoint_takes_stops_the_node(module, override, says):
    """A misspelt topic or policy in qos_overrides exits 2 naming it (rclpy alone would accept
    and ignore it); a real process, so that the refused node's endpoints go with it."""
    import re
    import subprocess
    import sys
    args = ["-p", "drone_id:=1", "-r", "__ns:=/drone1"] if module == "controller_node" else []
    proc = subprocess.run([sys.executable, "-m", f"angle_coverage_ros.ros.{module}", "--ros-args",
                           "--params-file", str(default_config()), *args, "-p", override],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert re.search(says, proc.stderr), proc.stderr


@pytest.mark.parametrize("edit, rule, says", [
    (None, "coverage.gamma:=abc", "parameter 'coverage.gamma' = 'abc': not applied: rcl keeps "
     "the parameter file's 0.1 when the command line gives a string for its double"),
    (("duration: 40.0 ", "duration: 40   "), "control.duration:=60.0",
     "parameter 'control.duration' = '60.0': not applied: rcl keeps the parameter file's 40 "
     "when the command line gives a double for its int"),
])
def test_a_command_line_value_rcl_would_drop_stops_the_node(tmp_path, edit, rule, says):
    """-p after the file of another kind than the file's value: rcl keeps the file's without
    a word (a string over a double, a double over an integer); the node says so and exits 2
    instead of flying the file's value."""
    import subprocess
    import sys
    config = default_config()
    if edit:
        config = tmp_path / "edited.yaml"
        config.write_text(default_config().read_text().replace(*edit))
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.ros.controller_node",
                           "--ros-args", "--params-file", str(config), "-p", "drone_id:=1",
                           "-p", rule, "-r", "__ns:=/drone1"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == f"controller_node: {says}: write it as the file does", proc.stderr


def test_the_kind_rcl_gives_a_command_line_value():
    """rcl_kind against rcl itself: each text as `-p x:=text` through a real rcl context."""
    from angle_coverage_ros.ros.parameters import held_kind, rcl_kind
    texts = ["y", "N", "off", "True", "08", "010", "0x10", "-0x1F", "+5", "60", "60.0", "-.5",
             "1e3", "inf", "nan", "0x1p3", "1_000", "0o7", "abc", "null", "~", "2026-12-17",
             "'5'", '"abc"', "[1, 2]", "[-4.0, 4.0]", "[a, b]", "[true, false]", ".inf",
             "-.inf", ".nan", "9223372036854775807", "9223372036854775808", "-9223372036854775809",
             "0x8000000000000000", "0777777777777777777777", "1" + "0" * 400, "1e308", "1.8e308",
             "1e-320", "2.2250738585072014e-308", "0.0e-400", "1e-400", "0x1p99999", "0x",
             "INF", "infinity", "nan(123)", "[9223372036854775808]", "[1e500]", "4.9e-324",
             "2.2250738585072011e-308", "0x1p-1074", "-0x1p-1074", "0x1p-1075", "0x1.8p-1074",
             "0x1.fffffffffffffp-1023"]
    for text in texts:
        context = rclpy.Context()
        rclpy.init(context=context, args=["--ros-args", "-p", f"x:={text}"])
        try:
            node = rclpy.create_node("kind_probe", context=context)
            assert held_kind(node._parameter_overrides["x"].value) == rcl_kind(text), text
            node.destroy_node()
        finally:
            rclpy.shutdown(context=context)


@pytest.mark.parametrize("content, says", [
    (None, "cannot be read: No such file or directory"),
    ("/**:\n  ros__parameters: [1,\n", "is not a YAML parameter file: while parsing a flow node"),
    # the drones file of real_drones.launch.py given as a parameter file
    ("drones:\n  - pose: /cf1/pose\n", "is not a ROS 2 parameter file: 'drones' holds a list, "
     "not node sections (each top-level key names a node or namespace, down to ros__parameters)"),
    ("/**:\n  ros__parameters: 3\n", "is not a ROS 2 parameter file: '/**: ros__parameters' "
     "holds a number, not parameters"),
])
def test_a_params_file_rcl_cannot_read_stops_the_node_with_one_line(tmp_path, content, says):
    """rcl itself would raise at init (a traceback, exit 1)."""
    import subprocess
    import sys
    path = tmp_path / "p.yaml"
    if content is not None:
        path.write_text(content)
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.ros.importance_node",
                           "--ros-args", "--params-file", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().startswith(f"importance_node: --params-file {path}: {says}")
    assert "\n" not in proc.stderr.strip(), proc.stderr


@pytest.mark.parametrize("args, says", [
    # a file rcl parses itself and refuses: rcl logs its own line first, then this one
    (["--params-file", "{dir}/mixed.yaml"], "importance_node: the ROS arguments: Couldn't parse "
     "params file: '--params-file {dir}/mixed.yaml'. Error: Sequence should be of same type"),
    (["--params-file", str(default_config()), "-p", "use_sim_time:=maybe"],
     "importance_node: parameter 'use_sim_time' = 'maybe': must be a bool, not a string"),
])
def test_ros_arguments_rclpy_refuses_stop_the_node_with_exit_2(tmp_path, args, says):
    """rcl and rclpy raise (a traceback, exit 1) on these; the node says what is wrong."""
    import subprocess
    import sys
    (tmp_path / "mixed.yaml").write_text("/**:\n  ros__parameters:\n    x: [1, a]\n")
    args = [a.format(dir=tmp_path) for a in args]
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.ros.importance_node",
                           "--ros-args", *args], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "ROS_DOMAIN_ID": "163"})
    assert proc.returncode == 2, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith(says.format(dir=tmp_path)), proc.stderr
    assert "Traceback" not in proc.stderr and "/project/src" not in proc.stderr, proc.stderr


def test_a_qos_override_sets_a_subscriptions_durability(ctx):
    """Lock-step reads poses transient-local; the override makes this reader volatile."""
    node = make(ControllerNode, ctx, "drone_id:=1",
                "qos_overrides./drone9/pose.subscription.durability:=volatile",
                namespace="/drone9")
    try:
        reader = node.get_subscriptions_info_by_topic("/drone9/pose")
        assert [r.qos_profile.durability for r in reader] == [DurabilityPolicy.VOLATILE]
    finally:
        node.destroy_node()


def test_a_qos_override_stays_with_its_own_node(ctx):
    """rclpy writes an endpoint's overrides into the profile it is handed: one node's override
    must not reach the next node of the same process (a controller group's drones)."""
    first = make(ControllerNode, ctx, "drone_id:=1",
                 "qos_overrides./drone8/pose.subscription.durability:=volatile",
                 namespace="/drone8")
    second = make(ControllerNode, ctx, "drone_id:=1", namespace="/drone7")
    try:
        reader = second.get_subscriptions_info_by_topic("/drone7/pose")
        assert [r.qos_profile.durability for r in reader] == [DurabilityPolicy.TRANSIENT_LOCAL]
    finally:
        first.destroy_node()
        second.destroy_node()


def test_first_publication_waits_for_every_reader(ctx, paper):
    """Lock-step: with readers expected but not matched, a complete pose set is deferred."""
    imp = make(ImportanceNode, ctx, "expected_readers:=5")
    try:
        sent = []
        for i, p in enumerate(paper.initial_positions_array()):
            msg = PoseStamped()
            msg.pose.position.x, msg.pose.position.y = float(p[0]), float(p[1])
            sent += imp.on_pose(i, msg)
        assert sent == [] and len(imp.deferred) == 1 and imp.feed.t_ns is None
        assert imp.on_gate_timer() == []           # still nobody listening
        imp.expected_readers = 0
        out = imp.on_gate_timer()
        assert isinstance(out[0], Float64MultiArray) and imp.feed.t_ns == 0
    finally:
        imp.destroy_node()


def test_free_running_controller_brakes_on_stale_inputs(ctx, paper, paper_importance):
    """Zero before anything is heard, when psi and the poses arrive stamped older than
    ros.input_timeout (0.5 s: clocks out of sync), and when a neighbour's pose stops (where
    it is is unknown, so the collision row cannot hold; it used to keep its last position
    without a word); the QP's command once they are fresh. Each zero says why."""
    import time

    from rclpy.time import Time
    c = make(ControllerNode, ctx, "drone_id:=1", "ros.timing:=free_running")
    said = []
    c.warn = lambda topic, reason, dropped=True: said.append(reason)

    def hear(t_ns, drones=range(paper.n)):
        c.on_importance(importance_message(paper_importance.psi, paper_importance.grid, t_ns))
        for k in drones:
            p = paper.initial_positions_array()[k]
            msg = PoseStamped()
            msg.header.stamp = Time(nanoseconds=t_ns).to_msg()
            msg.pose.position.x, msg.pose.position.y = float(p[0]), float(p[1])
            c.on_pose(k, msg)
        return c.on_timer()

    def still(msg):
        return isinstance(msg, Twist) and (msg.linear.x, msg.linear.y) == (0.0, 0.0)

    try:
        assert still(c.on_timer())                     # nothing received yet
        assert said[-1] == ("zero velocity: no message yet on /importance, /pose, /drone2/pose, "
                            "/drone3/pose; a neighbour's position is unknown, so the collision "
                            "rows cannot hold")
        now = c.get_clock().now().nanoseconds
        assert still(hear(now - 550_000_000))          # 50 ms past the timeout when heard
        assert said[-1].startswith("zero velocity: /importance arrives stamped 0.55 s behind "
                                   "this node's clock (more than ros.input_timeout = 0.5 s): "
                                   "are the clocks in sync?; /pose arrives stamped 0.55 s"), said[-1]
        msg = hear(c.get_clock().now().nanoseconds)
        assert math.hypot(msg.linear.x, msg.linear.y) > 0.01
        time.sleep(0.6)                               # drones 2 and 3 fall silent
        assert still(hear(c.get_clock().now().nanoseconds, drones=[0]))
        assert said[-1] == ("zero velocity: no message within ros.input_timeout = 0.5 s on "
                            "/drone2/pose, /drone3/pose; a neighbour's position is unknown, so "
                            "the collision rows cannot hold")
    finally:
        c.destroy_node()


def test_free_running_simulator_holds_a_drone_whose_commands_stop(ctx, paper):
    import time
    sim = make(SimulatorNode, ctx, "ros.timing:=free_running", "expected_readers:=0")
    ctrls = []
    try:
        start = paper.initial_positions_array()
        assert sim.on_free_timer() is None                    # no controller is up yet
        ctrls = [make(ControllerNode, ctx, f"drone_id:={i + 1}", "ros.timing:=free_running",
                      namespace=f"/drone{i + 1}")
                 for i in range(paper.n)]
        deadline = time.monotonic() + 20
        while not sim.ready() and time.monotonic() < deadline:   # discovery of their cmd_vel
            time.sleep(0.05)
        out = sim.on_free_timer()                             # publishes t = 0, nothing moves
        assert len(of_type(out, PoseStamped)) == paper.n
        cmd = Twist()
        cmd.linear.x = 0.5
        sim.on_command(0, cmd)                                # drone 1 flies, 2 and 3 never do
        for _ in range(sim.tick_steps):                       # one dt, in ticks of the emulator
            sim.on_free_timer()
        np.testing.assert_allclose(sim.rounds.positions[0], start[0] + [0.05, 0.0])
        np.testing.assert_array_equal(sim.rounds.positions[1:], start[1:])
        sim.command_time[0] -= RosSettings().command_timeout + 0.01   # drone 1's command goes stale
        for _ in range(sim.tick_steps):
            sim.on_free_timer()
        np.testing.assert_allclose(sim.rounds.positions[0], start[0] + [0.05, 0.0])
    finally:
        for n in [sim, *ctrls]:
            n.destroy_node()


def test_free_running_simulator_publishes_late_poses_and_the_truth(ctx, paper):
    """ros.emulator.latency 50 ms, a pose every 0.1 s: the truth and /clock every 10 ms tick,
    each pose 5 ticks after it was taken, stamped when it was taken (plus the clock offset)."""
    from geometry_msgs.msg import PoseArray
    from rosgraph_msgs.msg import Clock
    sim = make(SimulatorNode, ctx, "ros.timing:=free_running", "expected_readers:=0",
               "ros.emulator.latency:=0.05", "ros.emulator.clock_offset:=0.25")
    try:
        sim.rounds.started = True          # no controllers here: every drone is held still
        got = {}
        for j in range(30):
            out = sim.on_free_timer()
            assert len(of_type(out, Clock)) == 1 and len(of_type(out, PoseArray)) == 1
            poses = of_type(out, PoseStamped)
            if poses:
                got[j] = {time_to_ns(m.header.stamp) for m in poses}
                assert len(poses) == paper.n
        assert got == {5: {250_000_000}, 15: {350_000_000}, 25: {450_000_000}}
        truth = of_type(out, PoseArray)[0]
        np.testing.assert_array_equal([[q.position.x, q.position.y] for q in truth.poses],
                                      paper.initial_positions_array())
    finally:
        sim.destroy_node()


def test_free_running_simulator_flies_no_late_out_of_order_or_future_command(ctx, paper):
    """twist_stamped, free-running: at t = 1 s a command stamped 0.95 s flies; then one stamped
    0.9 s (out of order), one stamped 0.4 s (late) and one stamped 1.6 s (ahead of the clock)
    are dropped: drone 1 keeps flying the first."""
    from geometry_msgs.msg import TwistStamped
    sim = make(SimulatorNode, ctx, "ros.timing:=free_running", "expected_readers:=0",
               "ros.command_type:=twist_stamped")
    try:
        sim.rounds.started = True
        sim.ticks = 100                       # t = 1 s
        for stamp, vx in ((0.95, 0.3), (0.9, -0.5), (0.4, -0.5), (1.6, -0.5)):
            cmd = TwistStamped()
            cmd.header.stamp = ns_to_time(round(stamp * 1e9))
            cmd.twist.linear.x = vx
            sim.on_command(0, cmd)
        np.testing.assert_array_equal(sim.rounds.commands[0], [0.3, 0.0])
    finally:
        sim.destroy_node()


def test_twist_stamped_commands_carry_and_are_checked_by_time(ctx, paper, paper_importance):
    from geometry_msgs.msg import TwistStamped
    stamped = "ros.command_type:=twist_stamped"
    sim = make(SimulatorNode, ctx, stamped, "expected_readers:=0")
    c = make(ControllerNode, ctx, "drone_id:=1", stamped, "expected_readers:=0")
    try:
        poses = of_type(sim.open_round(), PoseStamped)
        for k, msg in enumerate(poses):
            c.on_pose(k, msg)
        cmd = c.on_importance(importance_message(paper_importance.psi, paper_importance.grid, 0))
        assert isinstance(cmd, TwistStamped) and (cmd.header.stamp.sec, cmd.header.stamp.nanosec) == (0, 0)
        late = TwistStamped()
        late.header.stamp = ns_to_time(10**8)           # answers a round that is not open
        sim.on_command(0, late)
        assert 0 in sim.rounds.awaiting
        sim.on_command(0, cmd)
        assert 0 not in sim.rounds.awaiting
    finally:
        sim.destroy_node()
        c.destroy_node()


def test_lock_step_holds_a_silent_drone_then_lets_it_rejoin(ctx, paper):
    """Drone 3's controller stops answering after round 0: after ros.lockstep_timeout it is
    held still, no longer waited for, and /team_status reports it STALE; its next command
    brings it back, and a late command is not flown."""
    import time

    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from angle_coverage_ros.ros.interface import command_class, command_message, read_team_status

    def go(k):                                            # a command answering round k
        return command_message(np.array([0.5, 0.0]), command_class(RosSettings()), k * 100_000_000)

    sim = make(SimulatorNode, ctx, "expected_readers:=0", "ros.lockstep_timeout:=0.05")
    try:
        out = sim.open_round()
        sim.rounds.started = True                                # as on_lockstep_timer does
        status = of_type(out, DiagnosticArray)
        assert len(status) == 1 and read_team_status(status[0], NAMES).all()
        for i in range(3):
            sim.on_command(i, go(0))
        start = sim.rounds.positions.copy()                      # at t = 0.1
        sim.on_command(0, go(1))
        sim.on_command(1, go(1))
        assert sim.rounds.awaiting == {2}
        time.sleep(0.06)
        assert sim.on_lockstep_timer() is None            # queued commands are let in first
        out = sim.on_lockstep_timer()                     # drone 3 is given up for this round
        status = of_type(out, DiagnosticArray)
        assert [s.level for s in status[0].status] == [DiagnosticStatus.OK] * 2 + [DiagnosticStatus.STALE]
        assert sim.rounds.awaiting == {0, 1} and sim.rounds.t_ns == 200_000_000
        np.testing.assert_allclose(sim.rounds.positions[:2], start[:2] + [0.05, 0.0])
        np.testing.assert_array_equal(sim.rounds.positions[2], start[2])
        sim.on_command(0, go(2))
        out = sim.on_command(1, go(2))                    # the round closes without drone 3
        assert sim.rounds.t_ns == 300_000_000 and of_type(out, DiagnosticArray) == []
        np.testing.assert_array_equal(sim.rounds.positions[2], start[2])
        assert sim.rounds.held_steps.tolist() == [0, 0, 2] and sim.rounds.accepted.tolist() == [3, 3, 1]
        sim.on_command(2, go(2))                          # its controller is back, a round late
        assert not sim.rounds.held[2]
        sim.on_command(2, go(4))                          # early: not for the open round
        sim.on_command(0, go(3))
        out = sim.on_command(1, go(3))
        assert read_team_status(of_type(out, DiagnosticArray)[0], NAMES).all()
        assert sim.rounds.awaiting == {0, 1, 2}                  # waited for again
        np.testing.assert_array_equal(sim.rounds.positions[2], start[2])   # its late command was not flown
        for i in range(3):
            sim.on_command(i, go(4))
        np.testing.assert_allclose(sim.rounds.positions[2], start[2] + [0.05, 0.0])
    finally:
        sim.destroy_node()


def test_commands_queued_when_the_deadline_passes_are_taken_before_anyone_is_held(ctx, paper):
    """The simulator stalled past a round's deadline with every command already queued:
    rclpy runs the lock-step timer before those subscriptions, and that tick must not hold
    the drones whose commands are waiting; only one still missing at the next tick is."""
    import time

    from angle_coverage_ros.ros.interface import command_class, command_message
    sim = make(SimulatorNode, ctx, "expected_readers:=0", "ros.lockstep_timeout:=0.05")
    try:
        sim.open_round()
        sim.rounds.started = True
        for i in range(3):
            sim.on_command(i, command_message(np.zeros(2), command_class(RosSettings()), 0))
        time.sleep(0.06)                                  # round 1 overdue, drones 1 and 2
        assert sim.on_lockstep_timer() is None            # have answered but wait in the queue
        for i in range(2):
            sim.on_command(i, command_message(np.zeros(2), command_class(RosSettings()), 100_000_000))
        sim.on_lockstep_timer()
        assert sim.rounds.held.tolist() == [False, False, True] and sim.rounds.held_steps.tolist() == [0, 0, 1]
    finally:
        sim.destroy_node()


def test_the_first_round_waits_for_discovery_even_with_a_short_timeout(ctx, paper):
    import time
    sim = make(SimulatorNode, ctx, "expected_readers:=0", "ros.lockstep_timeout:=0.05")
    try:
        sim.open_round()
        sim.rounds.started = True
        time.sleep(0.06)
        assert sim.on_lockstep_timer() is None and not sim.rounds.held.any()
        sim.rounds.round_started -= 10.0                          # 10 s later: held
        sim.on_lockstep_timer()
        sim.on_lockstep_timer()
        assert sim.rounds.held.all() and sim.rounds.t_ns == 100_000_000
    finally:
        sim.destroy_node()


def test_controller_takes_over_the_squares_of_a_held_drone(ctx, paper, paper_importance):
    from angle_coverage_ros.control.angle_aware import DroneController
    from angle_coverage_ros.ros.interface import pose_message, team_status_message
    c = make(ControllerNode, ctx, "drone_id:=1", "expected_readers:=0")
    try:
        held = np.array([False, True, False])
        c.on_team_status(team_status_message(NAMES, held, np.array([0, 3, 0]), 0))
        np.testing.assert_array_equal(c.covering, ~held)
        stranger = team_status_message(NAMES + ["drone4"], np.ones(4, bool), np.zeros(4), 0)
        c.on_team_status(stranger)                        # names a drone4 this team lacks
        np.testing.assert_array_equal(c.covering, ~held)  # dropped, state kept
        assert c.warn.dropped == 1
        from angle_coverage_ros.core.importance import ImportanceGrid
        pos = np.array([[0.0, 0.0], [0.55, 0.0], [-0.6, 0.5]])
        imp, _ = ImportanceGrid.from_parameters(paper)
        for _ in range(30):                  # drone 1 has photographed its own spot for 3 s
            imp.decay(pos[:1], paper.dt)
        for k in range(paper.n):
            c.on_pose(k, pose_message(pos[k], paper.altitude, 0))
        cmd = c.on_importance(importance_message(imp.psi, imp.grid, 0))
        ctl = DroneController.from_parameters(paper)
        expected, _ = ctl.command(imp, pos, 0, ~held)
        everyone, _ = ctl.command(imp, pos, 0)
        np.testing.assert_array_equal([cmd.twist.linear.x, cmd.twist.linear.y], expected.u)
        assert not np.allclose(expected.u, everyone.u)   # the held drone's squares changed it
    finally:
        c.destroy_node()


def test_exact_importance_node_leaves_a_held_drone_out_of_the_partition(ctx, paper):
    """coverage.model exact: after /team_status marks drone 2 held, the sums sent for drones
    1 and 3 are over the partition between them; drone 2 still gets its own row."""
    from angle_coverage_ros.core.exact import ExactImportance
    from angle_coverage_ros.ros.interface import (pose_message, read_coverage_sums,
                                                  team_status_message)
    imp = make(ImportanceNode, ctx, "expected_readers:=0", "coverage.model:=exact")
    try:
        pos = np.array([[0.0, 0.0], [0.45, 0.1], [-0.5, 0.4]])
        held = np.array([False, True, False])
        imp.on_team_status(team_status_message(NAMES, held, np.array([0, 1, 0]), 0))
        out = []
        for k in range(paper.n):
            out += imp.on_pose(k, pose_message(pos[k], paper.altitude, 0))
        sums, t, J, _ = read_coverage_sums(of_type(out, Float64MultiArray)[0], paper.n)
        ref = ExactImportance(paper.replace(model="exact"))
        assert t == 0.0 and J == pytest.approx(ref.objective(), rel=1e-15)
        expected = ref.covering_sums(pos, ~held, paper.dt)
        np.testing.assert_array_equal(sums, expected)
        np.testing.assert_array_equal(imp.importance.phi, ref.phi)       # decayed with all three
        assert not np.allclose(sums[0], ExactImportance(ref.params).team_sums(pos)[0])
    finally:
        imp.destroy_node()


def test_exact_free_running_importance_node_gives_a_stale_drone_no_part(ctx, paper, tmp_path):
    from angle_coverage_ros.core.exact import ExactImportance
    from angle_coverage_ros.ros.interface import pose_message, read_coverage_sums
    imp = make(ImportanceNode, ctx, "coverage.model:=exact", "ros.timing:=free_running")
    said = []
    imp.warn = lambda topic, reason, dropped=True: said.append(f"{topic}: {reason}")
    try:
        now = imp.get_clock().now().nanoseconds
        pos = np.array([[0.0, 0.0], [0.6, 0.1], [-0.5, 0.4]])
        for k in (0, 2):                      # drone 2 never reports
            imp.on_pose(k, pose_message(pos[k], paper.altitude, now))
        sums, *_ = read_coverage_sums(of_type(imp.on_timer(), Float64MultiArray)[0], paper.n)
        assert said == ["/drone2/pose: leaving drone 2 out of the decay and the partition: no "
                        "pose stamped within ros.input_timeout = 0.5 s of this node's clock"]
        ref = ExactImportance(paper.replace(model="exact")).team_sums(pos[[0, 2]])
        assert np.all(sums[1] == 0)
        np.testing.assert_allclose(sums[[0, 2]], ref, rtol=1e-12)
    finally:
        imp.destroy_node()


def test_the_launcher_ends_on_the_simulators_final_status_without_a_dead_controllers_last_command(
        tmp_path, paper, paper_importance, monkeypatch):
    """The launcher's end of a lock-step run: the simulator's final status, every pose and
    psi stamp, the live controllers' commands as many as the simulator flew and the last
    round's view. Drone 3's controller was SIGKILLed right after its round-2 command reached
    the simulator but not the recorder: that command is never waited for."""
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import OccupancyGrid
    from rclpy.serialization import serialize_message
    from visualization_msgs.msg import Marker, MarkerArray

    from angle_coverage_ros.launcher import completion
    from angle_coverage_ros.launcher import mission as L
    from angle_coverage_ros.launcher.graph import mission_graph
    from angle_coverage_ros.launcher.supervisor import Child, node_commands
    from angle_coverage_ros.ros.interface import (MAP_TOPIC, MARKERS_TOPIC, TEAM_STATUS_TOPIC,
                                                  cmd_topic, command_class, command_message,
                                                  importance_topic, pose_message, pose_topic,
                                                  team_status_message)
    monkeypatch.setattr(completion, "FINAL_DRAIN", 0.0)
    p = paper.replace(duration=0.3)
    r = RosSettings()
    la = L.MissionLauncher(p, r, default_config(), tmp_path, [], 150, record=False)
    first, poses = la.topics()
    la.heard.classes = dict(first + poses)
    la.children = [Child(name, argv, tmp_path / "x.log", drones=spec.drones)
                   for (name, argv), spec in zip(node_commands(p, r, default_config(), []),
                                                 mission_graph(p, r, recorders=1))]
    assert la.children[3].name == "drone3/controller_node"
    la.children[3].abandoned = True                     # --on-node-death continue

    def put(topic, msg):
        la.heard.add(topic, serialize_message(msg))

    pos, grid = p.initial_positions_array(), paper_importance.grid
    for k in range(4):
        t = k * 100_000_000
        for i in range(3):
            put(pose_topic(r, i + 1), pose_message(pos[i], p.altitude, t))
        put(importance_topic(p, r), importance_message(paper_importance.psi, grid, t))
        for i in range(3):
            if (i == 2 and k >= 2) or (i == 0 and k == 3):
                continue                 # drone 3: lost and then held; drone 1's: on its way
            put(cmd_topic(r, i + 1), command_message(np.zeros(2), command_class(r), t))
    assert not la.finished()                            # no final status yet
    put(TEAM_STATUS_TOPIC, team_status_message(NAMES, np.array([False, False, True]),
                                               np.array([0, 0, 1]), 300_000_000, complete=True,
                                               accepted=np.array([4, 4, 3]), rounds=4))
    view_map, view_markers = OccupancyGrid(), MarkerArray(markers=[Marker()])
    view_map.header.stamp = view_markers.markers[0].header.stamp = ns_to_time(300_000_000)
    assert not la.finished()                            # drone 1's last command, the last view
    put(cmd_topic(r, 1), command_message(np.zeros(2), command_class(r), 300_000_000))
    assert not la.finished()                            # the last view
    put(MAP_TOPIC, view_map)
    put(MARKERS_TOPIC, view_markers)
    assert la.finished()
    assert la.heard.held_steps() == [0, 0, 1] and la.heard.count(cmd_topic(r, 3)) == 2
    assert isinstance(la.heard.latest(TEAM_STATUS_TOPIC), DiagnosticArray)


def test_a_live_input_box_bounds_the_next_command(ctx, paper, paper_importance):
    """team.velocity_min/max set in flight (the SetParameters path): the same state that was
    commanded at more than 0.05 m/s is commanded within +-0.05 m/s from then on, and J's
    target gamma set in flight changes the QP as DroneController with those values does."""
    from rclpy.parameter import Parameter

    from angle_coverage_ros.control.angle_aware import DroneController
    from angle_coverage_ros.ros.interface import pose_message
    c = make(ControllerNode, ctx, "drone_id:=1", "expected_readers:=0")
    try:
        pos = paper.initial_positions_array()

        def command(t_ns):
            for k in range(paper.n):
                c.on_pose(k, pose_message(pos[k], paper.altitude, t_ns))
            msg = c.on_importance(importance_message(paper_importance.psi, paper_importance.grid,
                                                     t_ns))
            return np.array([msg.twist.linear.x, msg.twist.linear.y])

        before = command(0)
        assert np.abs(before).max() > 0.05
        box = [Parameter("team.velocity_min", Parameter.Type.DOUBLE_ARRAY, [-0.05, -0.05]),
               Parameter("team.velocity_max", Parameter.Type.DOUBLE_ARRAY, [0.05, 0.05]),
               Parameter("coverage.gamma", Parameter.Type.DOUBLE, 0.3)]
        assert all(r.successful for r in c.set_parameters(box))
        after = command(100_000_000)
        assert np.abs(after).max() <= 0.05 + 1e-9
        ref = DroneController.from_parameters(paper.replace(
            velocity_min=(-0.05, -0.05), velocity_max=(0.05, 0.05), gamma=0.3))
        expected, _ = ref.command(paper_importance, pos, 0)
        np.testing.assert_allclose(after, expected.u, rtol=0, atol=1e-12)
        # a batch refused as a whole (use_sim_time may not change in flight) changes nothing
        narrower = Parameter("team.velocity_max", Parameter.Type.DOUBLE_ARRAY, [0.02, 0.02])
        sim_time = Parameter("use_sim_time", Parameter.Type.BOOL, True)
        assert not c.set_parameters_atomically([narrower, sim_time]).successful
        assert list(c.get_parameter("team.velocity_max").value) == [0.05, 0.05]
        np.testing.assert_allclose(command(200_000_000), expected.u, rtol=0, atol=1e-12)
    finally:
        c.destroy_node()


def test_markers_show_each_drone_its_view_circle_and_its_trail(ctx, paper):
    from visualization_msgs.msg import Marker
    imp = make(ImportanceNode, ctx, "expected_readers:=0")
    try:
        first = np.array([[0.0, 0.0], [0.6, 0.0], [np.nan, np.nan]])     # drone 3 unknown
        a = imp.views.markers_message(0, first)
        assert sorted((m.ns, m.id) for m in a.markers) == [("drones", 0), ("drones", 1),
                                                          ("view", 0), ("view", 1)]
        second = np.array([[0.1, 0.0], [0.6, 0.2], [0.0, 0.7]])
        b = {(m.ns, m.id): m for m in imp.views.markers_message(500_000_000, second).markers}
        trail = b[("trails", 0)]
        assert trail.type == Marker.LINE_STRIP and trail.header.frame_id == "world"
        assert [(q.x, q.y, q.z) for q in trail.points] == [(0.0, 0.0, 1.0), (0.1, 0.0, 1.0)]
        assert ("trails", 2) not in b and (b[("drones", 2)].pose.position.x,
                                           b[("drones", 2)].pose.position.y) == (0.0, 0.7)
        view = b[("view", 1)]             # radius 2 sigma around (0.6, 0.2), on the drone plane
        o = view.pose.position            # the strip's points are offsets from its pose
        assert np.allclose([np.hypot(o.x + q.x - 0.6, o.y + q.y - 0.2) for q in view.points],
                           2 * paper.sigma)
        assert {o.z + q.z for q in view.points} == {paper.altitude}
    finally:
        imp.destroy_node()


def test_the_simulator_flies_no_command_faster_than_the_input_box(ctx, paper):
    """A hostile (1e6, -1e6) m/s command: flown as the box's corner (0.5, -0.5), with a
    warning naming the topic; the drone moves dt * 0.5 per axis, not 1e5 m."""
    sim = make(SimulatorNode, ctx, "expected_readers:=0")
    try:
        sim.open_round()
        sim.rounds.started = True
        start = sim.rounds.positions.copy()
        cmd = TwistStamped()
        cmd.twist.linear.x, cmd.twist.linear.y = 1e6, -1e6
        sim.on_command(0, cmd)
        for i in (1, 2):
            sim.on_command(i, TwistStamped())
        np.testing.assert_allclose(sim.rounds.positions[0] - start[0], [0.05, -0.05],
                                   rtol=0, atol=1e-15)
        assert (sim.cmd_topics[0], "velocity") in sim.warn._last     # said so, not dropped
        assert sim.warn.dropped == 0
    finally:
        sim.destroy_node()


def test_a_pose_from_the_future_is_dropped_and_never_freezes_a_drone(ctx, paper):
    """Free-running: a pose stamped 1000 s ahead of the node's clock is dropped (it would make
    every true pose after it look older, and never go stale), the true poses after it are
    taken, and a controller with no true pose of its drone commands zero."""
    from angle_coverage_ros.ros.interface import pose_message
    c = make(ControllerNode, ctx, "drone_id:=1", "ros.timing:=free_running",
             "expected_readers:=0")
    imp = make(ImportanceNode, ctx, "ros.timing:=free_running", "expected_readers:=0")
    try:
        now = c.get_clock().now().nanoseconds
        future = pose_message(np.array([1.4, -1.4]), paper.altitude, now + 1000 * 10**9)
        assert c.on_pose(0, future) is None and 0 not in c.poses
        assert imp.on_pose(0, future) == [] and 0 not in imp.latest
        assert c.warn.dropped == 1 and imp.warn.dropped == 1
        cmd = c.on_timer()                                    # no true pose of drone 1 yet
        assert (cmd.linear.x, cmd.linear.y) == (0.0, 0.0)
        true = pose_message(np.array([1.0, 0.2]), paper.altitude, now)
        c.on_pose(0, true)
        imp.on_pose(0, true)
        np.testing.assert_array_equal(c.poses[0][0], [1.0, 0.2])
        np.testing.assert_array_equal(imp.latest[0][0], [1.0, 0.2])
        far = pose_message(np.array([40.0, 0.2]), paper.altitude, now + 1)   # outside P
        c.on_pose(0, far)
        np.testing.assert_array_equal(c.poses[0][0], [40.0, 0.2])     # kept, but said so
        assert (c.pose_topics[0], "position") in c.warn._last and c.warn.dropped == 1
    finally:
        c.destroy_node()
        imp.destroy_node()


def test_repeated_and_reordered_poses_change_no_command(ctx, paper, paper_importance):
    """Free-running: every pose delivered twice, then an older pose of drone 2 that puts it
    next to drone 1 (arriving late, out of order): the command is the one the poses gave
    once; the late pose is dropped, naming the topic."""
    from angle_coverage_ros.ros.interface import pose_message
    c = make(ControllerNode, ctx, "drone_id:=1", "ros.timing:=free_running",
             "expected_readers:=0")
    try:
        now = c.get_clock().now().nanoseconds
        c.on_importance(importance_message(paper_importance.psi, paper_importance.grid, now))
        start = paper.initial_positions_array()
        for k in range(paper.n):
            c.on_pose(k, pose_message(start[k], paper.altitude, now))
        once = c.on_timer()
        for k in range(paper.n):
            c.on_pose(k, pose_message(start[k], paper.altitude, now))
        late = pose_message(start[0] + [0.0, 0.45], paper.altitude, now - 10**6)
        c.on_pose(1, late)
        np.testing.assert_array_equal(c.poses[1][0], start[1])
        assert c.warn.dropped == 1 and (c.pose_topics[1], "stamp") in c.warn._last
        again = c.on_timer()
        assert (again.linear.x, again.linear.y) == (once.linear.x, once.linear.y)
        assert (once.linear.x, once.linear.y) != (0.0, 0.0)
    finally:
        c.destroy_node()
