"""simulator_node: the kinematic model p' = u for every drone; publishes poses and /clock.

Lock-step: it publishes /clock and every pose at time t, waits until every controller has
answered for t, then integrates to t + dt. Each step runs as fast as the controllers answer.
A drone whose command is missing for ros.lockstep_timeout wall seconds (at least 10 s in the
first round, which also waits for discovery) is held still and no longer waited for, until
its controller answers again (a restarted controller rejoins).
Free-running: a wall-clock timer at 1 / dt integrates the latest commands; a drone whose
command is older than ros.command_timeout is held still.
Whenever the set of held drones changes, /team_status (one DiagnosticStatus per drone, STALE
while held) says so before the poses, so that the other controllers take over its squares.
"""
from __future__ import annotations

if __name__ == "__main__":  # before the slow imports
    from angle_coverage_ros.ros import exit_cleanly_on_sigint_while_starting
    exit_cleanly_on_sigint_while_starting()

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from angle_coverage_ros.core.parameters import ParameterError
from angle_coverage_ros.ros.common import (STATE_QOS, TEAM_STATUS_TOPIC, cmd_topic, command_class,
                     declare_mission_parameters, expected_readers, ns_to_time, pose_message,
                     pose_topic, read_command, readers_matched, team_status_message)
from angle_coverage_ros.ros.warnings import RateLimitedWarnings

FIRST_ROUND_TIMEOUT = 10.0   # wall seconds, at least, before the first round holds a drone


class SimulatorNode(Node):
    def __init__(self, **kwargs):
        super().__init__("simulator_node", **kwargs)
        self.params = p = declare_mission_parameters(self)
        if self.get_parameter("use_sim_time").value:
            raise ParameterError("use_sim_time", True, "must be false for the simulator: it is "
                                 "the node that publishes /clock")
        # the importance node and every controller read each pose and /clock
        self.expected_readers = expected_readers(self, p.n + 1)
        self.positions = p.initial_positions_array()
        self.commands = np.zeros((p.n, 2))
        self.command_time = np.full(p.n, -np.inf)    # wall time of each drone's latest command
        self.dt_ns = round(p.dt * 1e9)
        self.end_ns = round(p.duration * 1e9)
        self.k = 0
        self.awaiting: set[int] = set()
        self.overdue = False        # the open round's deadline passed at the last timer tick
        self.round_started = 0.0
        self.started = False
        self.finished = False
        self.held = np.zeros(p.n, dtype=bool)          # held still, not waited for
        self.held_steps = np.zeros(p.n, dtype=int)
        self.answered = np.zeros(p.n, dtype=bool)      # its command flown in the open round
        self.accepted = np.zeros(p.n, dtype=int)       # rounds flown on its controller's command
        self.published_held: np.ndarray | None = None
        self.warn = RateLimitedWarnings(self.get_logger())
        self.cmd_cls = command_class(p)
        # reliable and transient local: matches rclpy's time sources and a late recorder alike
        self.pub_clock = self.create_publisher(Clock, "/clock", STATE_QOS)
        self.pub_status = self.create_publisher(DiagnosticArray, TEAM_STATUS_TOPIC, STATE_QOS)
        self.pub_pose = [self.create_publisher(PoseStamped, pose_topic(p, i + 1), STATE_QOS)
                         for i in range(p.n)]
        self.cmd_topics = [cmd_topic(p, i + 1) for i in range(p.n)]
        for i, topic in enumerate(self.cmd_topics):
            self.create_subscription(self.cmd_cls, topic, lambda msg, i=i: self.on_command(i, msg),
                                     STATE_QOS)
        if p.timing == "lock_step":
            self.timer = self.create_timer(0.02, self.on_lockstep_timer)
        else:
            self.timer = self.create_timer(p.dt, self.on_free_timer)
        self.get_logger().info(f"{p.n} drones, dt = {p.dt:g} s, {p.duration:g} s, {p.timing}")

    @property
    def t_ns(self) -> int:
        return self.k * self.dt_ns

    def ready(self) -> bool:
        """Every pose topic read by the expected nodes and every controller publishing."""
        return (readers_matched(self.pub_pose + [self.pub_clock], self.expected_readers)
                and all(self.count_publishers(t) >= 1 for t in self.cmd_topics))

    def publish_state(self) -> list:
        t = self.t_ns
        out = []
        if self.published_held is None or not np.array_equal(self.held, self.published_held):
            out.append(team_status_message(self.params, self.held, self.held_steps, t))
            self.pub_status.publish(out[0])
            self.published_held = self.held.copy()
        out.append(Clock(clock=ns_to_time(t)))
        self.pub_clock.publish(out[-1])
        for i, pub in enumerate(self.pub_pose):
            msg = pose_message(self.positions[i], self.params.altitude, t)
            pub.publish(msg)
            out.append(msg)
        return out

    # -- lock-step ------------------------------------------------------------------------
    def open_round(self) -> list:
        self.awaiting = {i for i in range(self.params.n) if not self.held[i]}
        self.commands[self.held] = 0.0
        self.answered[:] = False
        self.overdue = False
        self.round_started = time.monotonic()
        return self.publish_state()

    def on_lockstep_timer(self):
        if not self.started:
            if self.ready():
                self.started = True
                self.get_logger().info("every node is up: starting")
                return self.open_round()
            return None
        # the first round also waits for discovery (each controller's first command waits
        # until its readers are matched), which can take longer than a short timeout
        limit = self.params.lockstep_timeout if self.k else max(self.params.lockstep_timeout,
                                                                FIRST_ROUND_TIMEOUT)
        if self.finished or time.monotonic() - self.round_started <= limit:
            return None
        if not self.awaiting and not self.held.all():
            return None
        if not self.overdue:
            # rclpy runs a ready timer before the ready subscriptions of the same wait: after
            # a stall (a busy machine) commands that arrived in time may still be queued.
            # Let them in first; the next tick holds whoever is still missing.
            self.overdue = True
            return None
        # the open round has waited long enough: hold whoever did not answer, and go on
        for i in sorted(self.awaiting):
            self.warn(self.cmd_topics[i], f"no command for t = {self.t_ns * 1e-9:.3f} s "
                      f"within {self.params.lockstep_timeout:g} s: holding the drone still "
                      "until its controller answers again", dropped=False)
            self.held[i] = True
            self.commands[i] = 0.0
        self.awaiting.clear()
        return self.close_round()

    def on_command(self, i: int, msg):
        try:
            u, stamp = read_command(msg)
        except ValueError as e:
            self.warn(self.cmd_topics[i], str(e))
            return None
        if self.params.timing != "lock_step":
            self.commands[i] = u
            self.command_time[i] = time.monotonic()
            return None
        current = stamp is None or stamp == self.t_ns
        if self.held[i]:
            # its controller is back: waited for again from the next round on
            self.held[i] = False
            self.get_logger().info(f"{self.cmd_topics[i]}: commands again; the drone rejoins")
            if current and self.started and not self.finished:
                self.commands[i] = u
                self.answered[i] = True
            if self.held.sum() == self.params.n - 1 and not self.awaiting and self.started:
                return self.close_round()   # it was the only one left: no need to wait
            return None
        if i not in self.awaiting or not current:
            return None     # not for the open round (late, early or duplicate)
        self.commands[i] = u
        self.answered[i] = True
        self.awaiting.discard(i)
        return self.close_round() if not self.awaiting else None

    def close_round(self):
        if self.finished:
            return None
        self.held_steps += self.held
        self.accepted += self.answered
        if self.t_ns >= self.end_ns:
            return self.finish()
        self.positions = self.positions + self.params.dt * np.where(self.held[:, None], 0.0,
                                                                    self.commands)
        self.k += 1
        return self.open_round()

    def finish(self) -> list:
        self.finished = True
        self.get_logger().info(f"mission complete at t = {self.t_ns * 1e-9:g} s; rounds held per "
                               f"drone: {self.held_steps.tolist()}; commands flown per drone: "
                               f"{self.accepted.tolist()}")
        msg = team_status_message(self.params, self.held, self.held_steps, self.t_ns, complete=True,
                                  accepted=self.accepted, rounds=self.k + 1)
        self.pub_status.publish(msg)
        return [msg]

    # -- free-running ---------------------------------------------------------------------
    def on_free_timer(self):
        if self.finished:
            return None
        if not self.started:        # the clock starts once every node is up, as in lock-step
            if not self.ready():
                return None
            self.started = True
            self.command_time[:] = time.monotonic()   # the timeout counts from the start
            self.get_logger().info("every node is up: starting")
        self.held = time.monotonic() - self.command_time > self.params.command_timeout
        u = np.where(self.held[:, None], 0.0, self.commands)
        if self.k > 0:
            self.held_steps += self.held
            self.accepted += ~self.held
            self.positions = self.positions + self.params.dt * u
        out = self.publish_state()
        if self.t_ns >= self.end_ns:
            out += self.finish()
        self.k += 1
        return out


def main(args=None) -> int:
    from angle_coverage_ros.ros.common import run_node
    return run_node(lambda: SimulatorNode(), "simulator_node", args)


if __name__ == "__main__":
    import sys
    sys.exit(main())
