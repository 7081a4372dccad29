"""controller_group: several drones' controllers in one process, each its own node with its
namespace and parameters, as separate processes would show them to `ros2 node list` and
`ros2 param get` (asked here of the graph through rclpy, the calls those tools make)."""
import os
import signal
import subprocess
import sys
import time

import rclpy
from rcl_interfaces.srv import GetParameters

from angle_coverage_ros.paths import default_config
from support import node_result


def test_a_group_shows_each_drone_s_node_with_its_own_parameters(monkeypatch):
    domain = 173
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.ros.controller_group",
                             "--drone", "1:/drone1", "--drone", "3:/drone3", "--ros-args",
                             "--params-file", str(default_config())],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")   # for this test only
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    probe = rclpy.create_node("probe", context=ctx)
    try:
        want = {("controller_node", "/drone1"), ("controller_node", "/drone3")}
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if want <= set(probe.get_node_names_and_namespaces()):
                break
            time.sleep(0.2)
        assert want <= set(probe.get_node_names_and_namespaces())
        from rclpy.executors import SingleThreadedExecutor
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(probe)
        for ns, drone_id in (("/drone1", 1), ("/drone3", 3)):
            client = probe.create_client(GetParameters, f"{ns}/controller_node/get_parameters")
            assert client.wait_for_service(timeout_sec=20)
            future = client.call_async(GetParameters.Request(names=["drone_id"]))
            ex.spin_until_future_complete(future, timeout_sec=20)
            assert future.result().values[0].integer_value == drone_id
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
        assert node_result(proc.returncode, out) == 0, out
    finally:
        if proc.poll() is None:
            proc.kill()
        probe.destroy_node()
        rclpy.shutdown(context=ctx)


def test_a_bad_drone_argument_exits_2_naming_it():
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.ros.controller_group",
                           "--drone", "one:/drone1", "--ros-args", "--params-file",
                           str(default_config())], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "--drone 'one:/drone1': must be I:NAMESPACE" in proc.stderr
