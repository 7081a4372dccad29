"""controller_node: one per drone; solves the QP (8) and publishes the drone's velocity.

Runs in the drone's namespace (drone_id = i): it reads `pose` and publishes `cmd_vel`
(relative names, so a remap puts it on a real drone's topics), and reads the other drones'
poses and psi (coverage.model exact: its own sums of (5) from /coverage_sums, so phi never
travels). Lock-step: it answers each time t once, when psi(t) and every pose stamped t
have arrived. Free-running: a timer at 1 / dt on the latest inputs; if psi or the drone's own
pose is older than ros.input_timeout it commands zero velocity.
"""
from __future__ import annotations

if __name__ == "__main__":  # before the slow imports
    from angle_coverage_ros.ros import exit_cleanly_on_sigint_while_starting
    exit_cleanly_on_sigint_while_starting()

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray, PoseStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from angle_coverage_ros.control.angle_aware import DroneController
from angle_coverage_ros.core.parameters import ParameterError
from angle_coverage_ros.ros.feeds import controller_input
from angle_coverage_ros.ros.interface import (DIAGNOSTICS_TOPIC, IMPORTANCE_QOS, OVERRIDABLE,
                                              next_messages_only, own,
                                              STATE_QOS, TEAM_COMMANDS_TOPIC, TEAM_POSES_TOPIC,
                                              TEAM_STATUS_TOPIC, command_class, read_team_poses,
                                              team_commands, team_commands_message, team_poses,
                                              command_message, controller_health_message,
                                              drone_names, importance_topic, pose_qos, stream_qos,
                                              pose_topic, read_pose, read_team_status,
                                              outside_field, stamp_problem)
from angle_coverage_ros.ros.parameters import (LIVE_KEYS, LiveParameters, declare_parameters,
                                               expected_readers, finish_declaring,
                                               node_parameter, refuse_unknown_qos_overrides)
from angle_coverage_ros.ros.runtime import (STEADY_CLOCK, WaitingReport, missing_readers,
                                            readers_matched, say_if_no_clock)
from angle_coverage_ros.ros.settings import NODE_PARAMETERS
from angle_coverage_ros.ros.warnings import RateLimitedWarnings


class ControllerNode(Node):
    def __init__(self, subscribe: bool = True, **kwargs):
        """subscribe=False: the node reads no topic itself; a controller_group hands it the
        messages its one set of subscriptions takes (on_pose, on_importance, on_team_status)."""
        super().__init__("controller_node", **kwargs)
        self.params, self.ros = p, ros = declare_parameters(
            self, {key: NODE_PARAMETERS[key] for key in ("drone_id", "rejoin")})
        self.names = drone_names(ros, p.n)
        self.expected_readers = expected_readers(self, 1)     # the simulator
        drone_id = node_parameter(self, "drone_id", None)
        if not isinstance(drone_id, int) or isinstance(drone_id, bool) or not 1 <= drone_id <= p.n:
            raise ParameterError("drone_id", drone_id, f"must be an integer in 1..{p.n} "
                                 "(team.initial_positions holds n drones)")
        self.i = drone_id - 1
        rejoin = node_parameter(self, "rejoin", False)
        if not isinstance(rejoin, bool):
            raise ParameterError("rejoin", rejoin, "must be true or false")
        # psi and poses: a restarted controller needs only the rounds to come, and the
        # writers' history (up to 1000 rounds, 80 MB of psi in the paper's case) would hold
        # the other drones' rounds while it arrives; /team_status keeps its history (who is
        # held is said only when it changes)
        self.state_qos = next_messages_only if rejoin else own
        self.controller = DroneController.from_parameters(p)
        self.input = controller_input(p, ros, self.i)    # psi, or this drone's sums
        finish_declaring(self, live=LIVE_KEYS, drones=p.n)
        self.live = LiveParameters(self, p, self.fly_with)
        self.input_timeout_ns = round(ros.input_timeout * 1e9)
        # free-running: how far ahead of this node's clock a pose stamp may be (lock-step
        # stamps are rounds, not clocks)
        self.ahead_ns = None if ros.timing == "lock_step" else self.input_timeout_ns
        self.psi_ns: int | None = None
        self.taken_ns: dict[str, int] = {}      # free-running: topic -> this clock when taken
        self.poses: dict[int, tuple[np.ndarray, int]] = {}
        self.pose_stamps = np.full(p.n, -1, dtype=np.int64)      # of self.poses, for try_answer
        self.answered_ns = -1
        self.fallbacks = 0
        self.covering = np.ones(p.n, dtype=bool)
        self.health_name = self.names[self.i] + "/controller_node"
        self.warn = RateLimitedWarnings(self.get_logger())
        self.waiting = WaitingReport(self, "waiting before the first command")
        self.cmd_cls = command_class(ros)
        over = {"qos_overriding_options": OVERRIDABLE}
        # ros.command_topics team: commands go to one /team_commands message (a group's
        # command_sink gathers its drones'; alone, a message of this drone only)
        self.command_sink = None
        if team_commands(ros):
            self.pub = self.create_publisher(Float64MultiArray, TEAM_COMMANDS_TOPIC, own(STATE_QOS),
                                             **over)
        else:
            self.pub = self.create_publisher(self.cmd_cls, "cmd_vel", own(stream_qos(ros)), **over)
        self.pub_health = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, own(stream_qos(ros)),
                                                **over)
        self.pub_health.publish(controller_health_message(self.health_name, 0, "", 0))
        # what warnings name: the topics after remapping once this node subscribes
        self.input_topic, self.status_topic = importance_topic(p, ros), TEAM_STATUS_TOPIC
        if subscribe:
            self.status_topic = self.create_subscription(
                DiagnosticArray, TEAM_STATUS_TOPIC, self.on_team_status, own(STATE_QOS),
                **over).topic_name
            self.input_topic = self.create_subscription(
                Float64MultiArray, self.input_topic, self.on_importance,
                self.state_qos(IMPORTANCE_QOS),
                **over).topic_name
        if team_poses(ros):
            self.pose_topics = {k: TEAM_POSES_TOPIC for k in range(p.n)}
            if subscribe:
                team = self.create_subscription(PoseArray, TEAM_POSES_TOPIC, self.on_team_poses,
                                                self.state_qos(pose_qos(ros)), **over)
                self.pose_topics = {k: team.topic_name for k in range(p.n)}
        elif subscribe:
            names = {k: ("pose" if k == self.i else pose_topic(ros, k + 1)) for k in range(p.n)}
            subs = {k: self.create_subscription(PoseStamped, topic,
                                                lambda msg, k=k: self.on_pose(k, msg),
                                                self.state_qos(pose_qos(ros)), **over)
                    for k, topic in names.items()}
            self.pose_topics = {k: s.topic_name for k, s in subs.items()}   # after remapping
        else:
            self.pose_topics = {k: pose_topic(ros, k + 1) for k in range(p.n)}
        self.no_clock_timer = say_if_no_clock(self)
        if ros.timing == "free_running":
            self.timer = self.create_timer(p.dt, self.on_timer)
        else:
            # steady clock: sim time stands still until the first round completes
            self.gate_timer = self.create_timer(0.005, self.on_gate_timer, clock=STEADY_CLOCK)
        if subscribe:       # a group's nodes are checked once the group subscribes
            refuse_unknown_qos_overrides(self)
        self.get_logger().info(f"drone {drone_id} of {p.n}, {ros.timing}, solver {p.solver}, "
                               f"{p.model} model")

    def fly_with(self, params) -> None:
        """Parameters changed in flight (gamma, the input box): the next command uses them."""
        self.params = params
        self.controller = DroneController.from_parameters(params)

    def on_importance(self, msg: Float64MultiArray):
        """psi (compressed model) or the sums of every drone (exact) of one round."""
        try:
            t, value = self.input.read(msg)
        except ValueError as e:
            self.warn(self.input_topic, str(e))
            return None
        if not self.newer(self.input_topic, t):
            return None
        self.input.take(value)
        if self.ahead_ns is not None:
            self.taken_ns[self.input_topic] = self.get_clock().now().nanoseconds
        return self.try_answer()

    def newer(self, topic: str, t: float) -> bool:
        """Take stamp t [s] as the latest round's, unless it goes backwards (dropped)."""
        t_ns = round(t * 1e9)
        if self.psi_ns is not None and t_ns < self.psi_ns:
            self.warn(topic, f"stamp {t:.9f} s is older than the last one")
            return False
        self.psi_ns = t_ns
        return True

    def on_team_status(self, msg: DiagnosticArray):
        try:
            self.covering = read_team_status(msg, self.names)
        except ValueError as e:
            self.warn(self.status_topic, str(e))

    def on_pose(self, k: int, msg: PoseStamped):
        try:
            pos, stamp = read_pose(msg)
        except ValueError as e:
            self.warn(self.pose_topics[k], str(e))
            return None
        return self.take_pose(k, pos, stamp)

    def on_team_poses(self, msg: PoseArray):
        try:
            positions, stamp = read_team_poses(msg, self.params.n)
        except ValueError as e:
            self.warn(self.pose_topics[0], str(e))
            return None
        return self.take_team_poses(positions, stamp)

    def take_team_poses(self, positions: np.ndarray, stamp: int):
        """ros.pose_topics team (lock-step): a round's poses at once, answered once."""
        if self.poses:
            why = stamp_problem(stamp, int(self.pose_stamps.max()), 0)
            if why:
                self.warn(self.pose_topics[0], why)
                return None
        for k in range(self.params.n):
            far = outside_field(positions[k], self.params)
            if far:
                self.warn(self.pose_topics[0], f"drone {k + 1}: {far}", dropped=False)
            self.poses[k] = (positions[k], stamp)
        self.pose_stamps[:] = stamp
        return self.try_answer()

    def take_pose(self, k: int, pos: np.ndarray, stamp: int):
        """A pose read from its message (a controller_group reads each message once for all
        its nodes)."""
        last = self.poses.get(k)
        now = self.get_clock().now().nanoseconds if self.ahead_ns is not None else 0
        why = stamp_problem(stamp, last and last[1], now, self.ahead_ns)
        if why:
            self.warn(self.pose_topics[k], why)
            return None
        far = outside_field(pos, self.params)
        if far:
            self.warn(self.pose_topics[k], far, dropped=False)
        self.poses[k] = (pos, stamp)
        self.pose_stamps[k] = stamp
        if self.ahead_ns is not None:
            self.taken_ns[self.pose_topics[k]] = now
        return self.try_answer()

    def try_answer(self):
        """Lock-step: the command for time t once psi(t) and all poses(t) are in; else None."""
        if self.ros.timing != "lock_step" or self.psi_ns is None:
            return None
        t = self.psi_ns
        if t <= self.answered_ns or len(self.poses) < self.params.n:
            return None
        if not (self.pose_stamps == t).all():
            return None
        if self.answered_ns < 0 and not readers_matched([self.pub], self.expected_readers):
            return None             # first command waits for every reader; the timer retries
        self.answered_ns = t
        return self.publish_command(np.array([self.poses[k][0] for k in range(self.params.n)]), t)

    def on_gate_timer(self):
        if self.answered_ns >= 0:
            self.gate_timer.cancel()
            return None
        out = self.try_answer()
        if out is None and self.answered_ns < 0:
            self.waiting(self.first_command_waits_for)
        return out

    def first_command_waits_for(self) -> list[str]:
        """What the first lock-step command still waits for (topics after remapping)."""
        if self.psi_ns is None:
            return [f"no message yet on {self.input_topic}"]
        missing = [self.pose_topics[k] for k in range(self.params.n)
                   if self.pose_stamps[k] != self.psi_ns]
        if missing:
            return [f"no pose of round t = {self.psi_ns * 1e-9:g} s yet on "
                    + ", ".join(dict.fromkeys(missing))]
        return missing_readers([self.pub], self.expected_readers)

    def on_timer(self):
        """Free-running: a command from the latest inputs, or zero velocity while psi or any
        drone's pose (its own, or a neighbour's: the collision rows need where each one is)
        is older than ros.input_timeout."""
        now = self.get_clock().now().nanoseconds
        limit = self.input_timeout_ns
        order = [self.i] + [k for k in range(self.params.n) if k != self.i]
        inputs = [(self.input_topic, self.psi_ns)] + [
            (self.pose_topics[k], self.poses[k][1] if k in self.poses else None) for k in order]
        stale = [(topic, t) for topic, t in inputs if t is None or now - t > limit]
        if stale:
            return self.publish_zero(now, self.stale_text(stale, now))
        return self.publish_command(np.array([self.poses[k][0] for k in range(self.params.n)]),
                                    now)

    def stale_text(self, stale: list[tuple[str, int | None]], now: int) -> str:
        """Why inputs are stale, topic by topic: never heard, heard but stamped too far behind
        this node's clock (unsynchronised clocks), or silent for ros.input_timeout."""
        limit = self.ros.input_timeout
        never = [topic for topic, t in stale if t is None]
        behind = [(topic, (now - t) * 1e-9) for topic, t in stale if t is not None
                  and now - self.taken_ns.get(topic, -10 ** 18) <= self.input_timeout_ns]
        silent = [topic for topic, t in stale if t is not None and topic not in dict(behind)]
        parts = ([f"no message yet on {', '.join(never)}"] if never else []) + [
            f"{topic} arrives stamped {age:.2f} s behind this node's clock (more than "
            f"ros.input_timeout = {limit:g} s): are the clocks in sync?" for topic, age in behind
        ] + ([f"no message within ros.input_timeout = {limit:g} s on {', '.join(silent)}"]
             if silent else [])
        neighbours = {self.pose_topics[k] for k in range(self.params.n) if k != self.i}
        if neighbours & {topic for topic, _ in stale}:
            parts.append("a neighbour's position is unknown, so the collision rows cannot hold")
        return "; ".join(parts)

    def publish_command(self, positions: np.ndarray, t_ns: int):
        result, _ = self.input.command(self.controller, positions, self.covering)
        if result.fallback:
            self.fallbacks += 1
            self.warn(self.pub.topic_name, f"QP fallback (braking): {result.reason}",
                      dropped=False)
            self.pub_health.publish(controller_health_message(self.health_name, self.fallbacks,
                                                              result.reason, t_ns))
        if team_commands(self.ros):
            if self.command_sink is not None:
                return self.command_sink(self.i, result.u, t_ns)
            msg = team_commands_message([self.i], result.u.reshape(1, 2), t_ns)
        else:
            msg = command_message(result.u, self.cmd_cls, t_ns)
        self.pub.publish(msg)
        return msg

    def publish_zero(self, t_ns: int, why: str):
        self.warn(self.pub.topic_name, f"zero velocity: {why}", dropped=False)
        msg = command_message(np.zeros(2), self.cmd_cls, t_ns)
        self.pub.publish(msg)
        return msg


def main(args=None) -> int:
    from angle_coverage_ros.ros.runtime import run_node
    return run_node(lambda: ControllerNode(), "controller_node", args)


if __name__ == "__main__":
    import sys
    sys.exit(main())
