"""What the launcher reads from the messages it heard, on real serialized messages."""
from rclpy.serialization import serialize_message

from angle_coverage_ros.launcher.decode import qp_fallbacks
from angle_coverage_ros.ros.interface import DIAGNOSTICS_TOPIC, controller_health_message


def health(name: str, count: int, reason: str, t: float) -> tuple[bytes, float]:
    return serialize_message(controller_health_message(name, count, reason, round(t * 1e9))), 0.0


def test_fallbacks_are_counted_across_a_restart_and_listed_in_time_order():
    # drone 1's controller falls back at 0.3 s and 0.5 s, restarts (0 again) and falls back
    # once more at 2.0 s; drone 2's falls back at 0.4 s; drone 2's message arrives after drone 1's later one
    raw = {DIAGNOSTICS_TOPIC: [
        health("drone1/controller_node", 0, "", 0.0),
        health("drone1/controller_node", 1, "infeasible rows", 0.3),
        health("drone1/controller_node", 2, "infeasible rows", 0.5),
        health("drone2/controller_node", 1, "box and barrier", 0.4),
        health("drone1/controller_node", 0, "", 0.0),
        health("drone1/controller_node", 1, "solver failed", 2.0)]}
    count, examples = qp_fallbacks(raw)
    assert count == 4
    assert examples == ["t=0.300 drone1/controller_node: infeasible rows",
                        "t=0.400 drone2/controller_node: box and barrier",
                        "t=0.500 drone1/controller_node: infeasible rows",
                        "t=2.000 drone1/controller_node: solver failed"]
    assert qp_fallbacks(raw, examples=2)[1] == examples[:2]
    # a restart whose start-up 0 was not heard: 1, 2, then 1 again are three fallbacks
    raw = {DIAGNOSTICS_TOPIC: [health("drone3/controller_node", 1, "a", 1.0),
                               health("drone3/controller_node", 2, "b", 1.5),
                               health("drone3/controller_node", 1, "c", 3.0)]}
    assert qp_fallbacks(raw) == (3, ["t=1.000 drone3/controller_node: a",
                                     "t=1.500 drone3/controller_node: b",
                                     "t=3.000 drone3/controller_node: c"])
    assert qp_fallbacks({}) == (0, [])
