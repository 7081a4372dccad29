"""importance_node: holds psi, integrates its decay from the drones' poses, publishes it.

Lock-step: once the poses of every drone stamped t have arrived, psi is decayed from the
previous stamp to t with the previous poses held (the core's exact step) and psi(t) and J(t)
are published. Free-running: a timer at 1 / dt decays psi with the latest fresh poses.

coverage.model exact: phi of every cell never leaves this node; each round it publishes, on
/coverage_sums, every drone's sums of (5) over its cell instead, and the partition leaves out
the drones the simulator holds (/team_status). What goes out per model: ros/feeds.py.
"""
from __future__ import annotations

if __name__ == "__main__":  # before the slow imports
    from angle_coverage_ros.ros import exit_cleanly_on_sigint_while_starting
    exit_cleanly_on_sigint_while_starting()

from pathlib import Path

import numpy as np
from geometry_msgs.msg import PoseArray, PoseStamped
from nav_msgs.msg import OccupancyGrid
from rclpy.node import Node
from std_msgs.msg import Float64, Float64MultiArray
from visualization_msgs.msg import MarkerArray

from diagnostic_msgs.msg import DiagnosticArray

from angle_coverage_ros.core.model import importance_model
from angle_coverage_ros.core.parameters import ParameterError
from angle_coverage_ros.ros.checkpoint import (BackgroundCheckpoints, CheckpointError,
                                               load_checkpoint, save_checkpoint)
from angle_coverage_ros.ros.feeds import fresh_drones, importance_feed
from angle_coverage_ros.ros.interface import (IMPORTANCE_QOS, MAP_TOPIC, MARKERS_TOPIC,
                                              OBJECTIVE_TOPIC, OVERRIDABLE, own, STATE_QOS,
                                              VOLATILE_QOS, view_due,
                                              TEAM_POSES_TOPIC, TEAM_STATUS_TOPIC, drone_names,
                                              importance_topic, read_team_poses, team_poses,
                                              pose_qos, pose_topic, read_pose,
                                              outside_field, read_team_status, stamp_problem)
from angle_coverage_ros.ros.parameters import (declare_parameters, expected_readers,
                                               finish_declaring, refuse_unknown_qos_overrides)
from angle_coverage_ros.ros.runtime import (STEADY_CLOCK, WaitingReport, missing_readers,
                                            readers_matched, say_if_no_clock)
from angle_coverage_ros.ros.views import RvizViews
from angle_coverage_ros.ros.warnings import RateLimitedWarnings


class ImportanceNode(Node):
    def __init__(self, **kwargs):
        super().__init__("importance_node", **kwargs)
        self.params, self.ros = p, ros = declare_parameters(self)
        self.names = drone_names(ros, p.n)
        self.expected_readers = expected_readers(self, p.n)   # of psi: the controllers
        finish_declaring(self)
        # complete pose sets held back until every reader of psi is matched (lock-step)
        self.deferred: list[tuple[int, np.ndarray]] = []
        self.gate_passed = ros.timing != "lock_step"
        self.importance, self.info = importance_model(p)
        # what the controllers read each round, and the time the importance belongs to
        self.feed = importance_feed(p, ros, self.importance, lock_step=ros.timing == "lock_step")
        self.covering = np.ones(p.n, dtype=bool)
        self.input_timeout_ns = round(ros.input_timeout * 1e9)
        # free-running: how far ahead of this node's clock a pose stamp may be (lock-step
        # stamps are rounds, not clocks)
        self.ahead_ns = None if ros.timing == "lock_step" else self.input_timeout_ns
        self.last_work_done = False
        self.writer = (BackgroundCheckpoints(ros.checkpoint_path, p)
                       if self.feed.background_checkpoints and ros.checkpoint_path else None)
        self.pending: dict[int, dict[int, np.ndarray]] = {}
        self.latest: dict[int, tuple[np.ndarray, int]] = {}
        self.next_view_ns = 0
        self.views = RvizViews(p.sigma, p.altitude)
        # lock-step: the last round always has its view, which tells a recorder that this
        # node has published everything of the mission
        self.last_round_ns = round(p.duration * 1e9) if ros.timing == "lock_step" else None
        self.last_checkpoint_ns: int | None = None
        ros.check_checkpoint_path()     # before it is read or written
        if ros.checkpoint_path and Path(ros.checkpoint_path).exists():
            self.restore(ros.checkpoint_path)
        self.warn = RateLimitedWarnings(self.get_logger())
        over = {"qos_overriding_options": OVERRIDABLE}
        self.pub_psi = self.create_publisher(Float64MultiArray, importance_topic(p, ros), own(IMPORTANCE_QOS),
                                             **over)
        self.pub_j = self.create_publisher(Float64, OBJECTIVE_TOPIC, own(VOLATILE_QOS), **over)
        self.pub_map = self.create_publisher(OccupancyGrid, MAP_TOPIC, own(IMPORTANCE_QOS), **over)
        self.pub_markers = self.create_publisher(MarkerArray, MARKERS_TOPIC, own(IMPORTANCE_QOS), **over)
        if team_poses(ros):
            self.subs = []
            team = self.create_subscription(PoseArray, TEAM_POSES_TOPIC, self.on_team_poses,
                                            own(pose_qos(ros)), **over)
            self.pose_topic_names = [team.topic_name]
        else:
            self.subs = [self.create_subscription(PoseStamped, pose_topic(ros, i + 1),
                                                  lambda msg, i=i: self.on_pose(i, msg),
                                                  own(pose_qos(ros)), **over)
                         for i in range(p.n)]
            self.pose_topic_names = [s.topic_name for s in self.subs]   # after remapping
        self.waiting = WaitingReport(self, "waiting before the first psi")
        if self.feed.takes_team_status:
            self.create_subscription(DiagnosticArray, TEAM_STATUS_TOPIC, self.on_team_status,
                                     own(STATE_QOS), **over)
        self.no_clock_timer = say_if_no_clock(self)
        if ros.timing == "free_running":
            self.timer = self.create_timer(p.dt, self.on_timer)
        else:
            # steady clock: sim time stands still until the first round completes
            self.gate_timer = self.create_timer(0.005, self.on_gate_timer, clock=STEADY_CLOCK)
        refuse_unknown_qos_overrides(self)
        self.get_logger().info(f"{self.feed.describe(self.info)}, J0 = {self.info['J0']:.6g}; {ros.timing}, {p.n} drones")

    # -- checkpoints ----------------------------------------------------------------------
    def restore(self, path: str) -> None:
        """psi and its time from the checkpoint; poses of rounds up to that time are then
        ignored, and the first round after it is published without decay for the gap (the
        drones' poses in between are unknown, so psi is never made lower than it was)."""
        try:
            state, t_ns = load_checkpoint(path, self.params, self.feed.state_shape)
        except CheckpointError as e:
            raise ParameterError("ros.checkpoint_path", path, str(e)) from None
        self.feed.restore(state, t_ns)
        self.last_checkpoint_ns = t_ns
        self.get_logger().info(f"restored psi of t = {t_ns * 1e-9:.3f} s from {path} "
                               f"(J = {self.importance.objective():.6g})")

    def checkpoint(self, final: bool = False) -> None:
        t_ns = self.feed.t_ns
        if not self.ros.checkpoint_path or t_ns is None:
            return
        if self.writer is None or final:
            if self.writer is not None:
                self.writer.wait()
            save_checkpoint(self.ros.checkpoint_path, self.feed.state(), t_ns, self.params)
        elif not self.writer.submit(self.feed.state(), t_ns):
            return                     # the last write is still running: next round
        self.last_checkpoint_ns = t_ns

    def last_work(self) -> None:
        """The node's last work, before the middleware goes (ros/runtime.stop_nodes): the
        shutdown checkpoint, so that a clean restart loses nothing. Once."""
        if not self.last_work_done:
            self.last_work_done = True
            self.checkpoint(final=True)

    def destroy_node(self):
        try:
            self.last_work()
        finally:
            super().destroy_node()

    # -- inputs -------------------------------------------------------------------------
    def on_pose(self, i: int, msg: PoseStamped) -> list:
        """Returns the messages this pose caused to be published."""
        topic = self.subs[i].topic_name     # after remapping
        try:
            pos, stamp = read_pose(msg)
        except ValueError as e:
            self.warn(topic, str(e))
            return []
        return self.take_pose(i, pos, stamp, topic)

    def on_team_poses(self, msg: PoseArray) -> list:
        """ros.pose_topics team: every drone's pose of a round in one message."""
        try:
            positions, stamp = read_team_poses(msg, self.params.n)
        except ValueError as e:
            self.warn(TEAM_POSES_TOPIC, str(e))
            return []
        return [m for i in range(self.params.n)
                for m in self.take_pose(i, positions[i], stamp, TEAM_POSES_TOPIC)]

    def take_pose(self, i: int, pos: np.ndarray, stamp: int, topic: str) -> list:
        last = self.latest.get(i)
        now = self.get_clock().now().nanoseconds if self.ahead_ns is not None else 0
        why = stamp_problem(stamp, last and last[1], now, self.ahead_ns)
        if why:
            self.warn(topic, why)
            return []
        far = outside_field(pos, self.params)
        if far:
            self.warn(topic, far, dropped=False)
        self.latest[i] = (pos, stamp)
        if self.ros.timing != "lock_step":
            return []
        if stamp <= self.feed.served_ns:
            return []       # a set for this time was already complete
        self.pending.setdefault(stamp, {})[i] = pos
        if len(self.pending[stamp]) < self.params.n:
            return []
        positions = np.array([self.pending[stamp][k] for k in range(self.params.n)])
        for s in [s for s in self.pending if s <= stamp]:
            del self.pending[s]
        if not self.gate_passed:
            # this process's first publication waits for every reader, also after a restart
            # (a reader that matched before the writer matched it would miss what comes first)
            self.deferred.append((stamp, positions))
            return self.on_gate_timer()
        return self.advance(stamp, positions)

    def on_team_status(self, msg: DiagnosticArray) -> None:
        try:
            self.covering = read_team_status(msg, self.names)
        except ValueError as e:
            self.warn(TEAM_STATUS_TOPIC, str(e))

    def gate_open(self) -> bool:
        """psi is read by the controllers and any recorder; J and the RViz view by recorders."""
        recorders = max(0, self.expected_readers - self.params.n)
        if (readers_matched([self.pub_psi], self.expected_readers)
                and readers_matched([self.pub_j, self.pub_map, self.pub_markers], recorders)):
            return True
        self.waiting(lambda: missing_readers([self.pub_psi], self.expected_readers)
                     + missing_readers([self.pub_j, self.pub_map, self.pub_markers], recorders),
                     " (expected_readers sets how many)")
        return False

    def on_gate_timer(self) -> list:
        if self.gate_passed:
            return []
        if not self.deferred:
            self.waiting([f"no complete set of poses yet on {', '.join(self.pose_topic_names)}"])
            return []
        if not self.gate_open():
            return []
        self.gate_passed = True
        self.gate_timer.cancel()
        out = []
        for stamp, positions in self.deferred:   # in order: every round gets its psi
            out += self.advance(stamp, positions)
        self.deferred = []
        return out

    def on_timer(self) -> list:
        now = self.get_clock().now().nanoseconds
        positions = self.feed.fresh_positions(self.latest, now, self.input_timeout_ns)
        fresh = set(fresh_drones(self.latest, now, self.input_timeout_ns))
        stale = [i for i in range(self.params.n) if i not in fresh]
        if stale:           # said, at most every 2 s: they neither photograph nor share
            topics = self.pose_topic_names if team_poses(self.ros) else [
                self.pose_topic_names[i] for i in stale]
            self.warn(", ".join(topics), f"leaving drone{'s' if len(stale) > 1 else ''} "
                      f"{', '.join(str(i + 1) for i in stale)} out of the decay and the "
                      f"partition: no pose stamped within ros.input_timeout = "
                      f"{self.ros.input_timeout:g} s of this node's clock", dropped=False)
        return self.advance(now, positions, hold=False)

    # -- the step -----------------------------------------------------------------------
    def advance(self, t_ns: int, positions: np.ndarray, hold: bool = True) -> list:
        """Round t_ns: the feed's messages (ros/feeds.py), then checkpoint and view.

        hold: decay with the poses of the previous set (lock-step, the offline simulator's
        order); otherwise with these poses (free-running, latest inputs)."""
        out = self.feed.advance(t_ns, positions, hold, self.covering)
        return [] if out is None else self.publish_round(t_ns, positions, out)

    def publish_round(self, t_ns: int, positions: np.ndarray, out: list) -> list:
        self.pub_psi.publish(out[0])
        self.pub_j.publish(out[1])
        if self.ros.checkpoint_path and (self.last_checkpoint_ns is None or t_ns
                                            - self.last_checkpoint_ns >= round(self.ros.checkpoint_period * 1e9)):
            self.checkpoint()
        if view_due(t_ns, self.next_view_ns, self.last_round_ns):
            self.next_view_ns = t_ns + round(self.ros.visualization_period * 1e9)
            # psi on the squares (exact model: phi summed over each point's viewing angles)
            view = [self.views.map_message(t_ns, *self.feed.view()),
                    self.views.markers_message(t_ns, positions)]
            self.pub_map.publish(view[0])
            self.pub_markers.publish(view[1])
            out += view
        return out


def main(args=None) -> int:
    from angle_coverage_ros.ros.runtime import run_node
    return run_node(lambda: ImportanceNode(), "importance_node", args)


if __name__ == "__main__":
    import sys
    sys.exit(main())
