"""The project's own install brings a working ROS 2 Jazzy: rclpy with Fast DDS on loopback."""
import os
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64


def test_rclpy_talks_over_a_real_topic(monkeypatch):
    if "ROS_AUTOMATIC_DISCOVERY_RANGE" not in os.environ:    # for this test only
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=(os.getpid() % 100) + 101)
    try:
        node = rclpy.create_node("env_probe", context=ctx)
        got = []
        node.create_subscription(Float64, "probe", lambda m: got.append(m.data), 10)
        pub = node.create_publisher(Float64, "probe", 10)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:
            pub.publish(Float64(data=6.57974))
            ex.spin_once(timeout_sec=0.05)
        assert got and got[0] == 6.57974
        assert "rmw_fastrtps" in rclpy.get_rmw_implementation_identifier()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
