"""simulator_node: the kinematic model p' = u for every drone; publishes poses and /clock.

Lock-step: it publishes /clock and every pose at time t, waits until every controller has
answered for t, then integrates to t + dt. Each step runs as fast as the controllers answer.
A drone whose command is missing for ros.lockstep_timeout wall seconds (at least 10 s in the
first round, which also waits for discovery) is held still and no longer waited for, until
its controller answers again (a restarted controller rejoins).
Free-running: the drones are emulated (sim/emulator.py, ros.emulator.*): a wall-clock timer
every tick (at most 10 ms, dividing dt) flies the latest commands with a first-order lag and
publishes /clock, the true positions on /true_poses and the poses due, which are sampled every
ros.emulator.pose_period and arrive late, noisy, reordered or not at all, stamped by the drones'
clock; all zero: p' = u and every pose on time. A drone whose command is older than
ros.command_timeout is held still.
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
from geometry_msgs.msg import PoseArray, PoseStamped
from std_msgs.msg import Float64MultiArray
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from angle_coverage_ros.core.parameters import ParameterError
from angle_coverage_ros.ros.interface import (CLOCK_TOPIC, OVERRIDABLE, own, STATE_QOS,
                                              TEAM_COMMANDS_TOPIC, TEAM_POSES_TOPIC,
                                              TEAM_STATUS_TOPIC, TRUE_POSES_TOPIC,
                                              read_team_commands, team_commands, team_poses,
                                              VOLATILE_QOS, stream_qos,
                                              cmd_topic, command_class, drone_names, ns_to_time,
                                              pose_message, pose_topic, read_command,
                                              team_status_message, true_poses_message)
from angle_coverage_ros.ros.lockstep import LockstepRounds, Step, limit_command
from angle_coverage_ros.ros.parameters import (declare_parameters, expected_readers,
                                               finish_declaring, refuse_unknown_qos_overrides)
from angle_coverage_ros.ros.runtime import WaitingReport, missing_readers
from angle_coverage_ros.ros.warnings import RateLimitedWarnings
from angle_coverage_ros.sim.emulator import DroneEmulator
from angle_coverage_ros.sim.free_running import emulator_tick, pose_every

class SimulatorNode(Node):
    def __init__(self, **kwargs):
        super().__init__("simulator_node", **kwargs)
        self.params, self.ros = p, ros = declare_parameters(self)
        self.names = drone_names(ros, p.n)
        if self.get_parameter("use_sim_time").value:
            raise ParameterError("use_sim_time", True, "must be false for the simulator: it is "
                                 "the node that publishes /clock")
        # the importance node and every controller read each pose and /clock
        self.expected_readers = expected_readers(self, p.n + 1)
        finish_declaring(self, sim_time_refused="the simulator publishes /clock, so it runs "
                         "on wall time")
        # the drones' state; in lock-step also the rounds (ros/lockstep.py)
        self.rounds = LockstepRounds(p.initial_positions_array(), p.dt, p.duration,
                                     ros.lockstep_timeout, pace=ros.pace)
        self.box = (np.array(p.velocity_min), np.array(p.velocity_max))   # what a drone can fly
        self.command_time = np.full(p.n, -np.inf)    # free-running: wall time of each latest command
        self.published_held: np.ndarray | None = None
        self.warn = RateLimitedWarnings(self.get_logger())
        self.cmd_cls = command_class(ros)
        # /clock reliable and volatile (ros/interface.py): rclpy's time sources read it best-effort
        over = {"qos_overriding_options": OVERRIDABLE}
        self.pub_clock = self.create_publisher(Clock, CLOCK_TOPIC, own(VOLATILE_QOS), **over)
        self.pub_status = self.create_publisher(DiagnosticArray, TEAM_STATUS_TOPIC, own(STATE_QOS), **over)
        if team_poses(ros):     # one message a round for the whole team
            self.pub_team = self.create_publisher(PoseArray, TEAM_POSES_TOPIC, own(STATE_QOS), **over)
            self.pub_pose = []
        else:
            self.pub_team = None
            self.pub_pose = [self.create_publisher(PoseStamped, pose_topic(ros, i + 1),
                                                   own(stream_qos(ros)), **over) for i in range(p.n)]
        if team_commands(ros):  # lock-step: each controller process's drones in one message
            self.create_subscription(Float64MultiArray, TEAM_COMMANDS_TOPIC,
                                     self.on_team_commands, own(STATE_QOS), **over)
            self.cmd_topics = [f"{TEAM_COMMANDS_TOPIC} (drone {i + 1})" for i in range(p.n)]
        else:
            subs = [self.create_subscription(self.cmd_cls, cmd_topic(ros, i + 1),
                                             lambda msg, i=i: self.on_command(i, msg),
                                             own(stream_qos(ros)), **over)
                    for i in range(p.n)]
            self.cmd_topics = [s.topic_name for s in subs]    # after remapping: what logs name
        self.waiting = WaitingReport(self, "waiting before the start")
        if ros.timing == "lock_step":
            self.timer = self.create_timer(0.02, self.on_lockstep_timer)
        else:
            tick, self.tick_steps = emulator_tick(p.dt)
            self.tick_ns = round(tick * 1e9)
            self.pose_every = pose_every(ros.emulator_pose_period, tick)
            self.drones = DroneEmulator(p.initial_positions_array(), ros.emulator())
            self.ticks = 0
            self.command_stamp = np.full(p.n, -1, dtype=np.int64)   # of the last command flown
            self.pub_truth = self.create_publisher(PoseArray, TRUE_POSES_TOPIC, own(STATE_QOS), **over)
            self.timer = self.create_timer(tick, self.on_free_timer)
        refuse_unknown_qos_overrides(self)
        self.get_logger().info(f"{p.n} drones, dt = {p.dt:g} s, {p.duration:g} s, {ros.timing}")

    def ready(self) -> bool:
        """Every pose topic read by the expected nodes and every controller publishing; while
        not, says every WAITING_REPORT wall seconds whom it waits for."""
        state = self.pub_pose + [self.pub_team] if self.pub_team else self.pub_pose
        missing = missing_readers(state + [self.pub_clock], self.expected_readers)
        if team_commands(self.ros):
            # every controller reads the poses (expected_readers): one publisher says they
            # are up; each drone's command is then waited for round by round
            if self.count_publishers(TEAM_COMMANDS_TOPIC) < 1:
                missing.append(f"no publisher on {TEAM_COMMANDS_TOPIC} (the controllers)")
        else:
            missing += [f"no publisher on {t} (drone {i + 1}'s controller)"
                        for i, t in enumerate(self.cmd_topics) if self.count_publishers(t) < 1]
        if not missing:
            return True
        self.waiting(missing, "; nodes read /clock only with use_sim_time:=true" if any(
            m.startswith("/clock ") for m in missing) else "")
        return False

    def publish_status_and_clock(self, t_ns: int) -> list:
        """/team_status when the set of held drones changed, then /clock at t_ns."""
        out = self.publish_status(t_ns)
        out.append(Clock(clock=ns_to_time(t_ns)))
        self.pub_clock.publish(out[-1])
        return out

    def publish_status(self, t_ns: int) -> list:
        """/team_status, when the set of held drones changed."""
        r, out = self.rounds, []
        if self.published_held is None or not np.array_equal(r.held, self.published_held):
            out.append(team_status_message(self.names, r.held, r.held_steps, t_ns))
            self.pub_status.publish(out[-1])
            self.published_held = r.held.copy()
        return out

    def publish_state(self) -> list:
        """A lock-step round: the held set first (it changes the partition the poses are
        read with), the poses, then /clock, which no node of the round waits for: the poses
        leave a publish sooner."""
        r = self.rounds
        t = r.t_ns
        out = self.publish_status(t)
        if self.pub_team is not None:
            out.append(true_poses_message(r.positions, self.params.altitude, t))
            self.pub_team.publish(out[-1])
        for i, pub in enumerate(self.pub_pose):
            msg = pose_message(r.positions[i], self.params.altitude, t)
            pub.publish(msg)
            out.append(msg)
        out.append(Clock(clock=ns_to_time(t)))
        self.pub_clock.publish(out[-1])
        return out

    # -- lock-step ------------------------------------------------------------------------
    def open_round(self) -> list:
        self.rounds.open_round()
        return self.publish_state()

    def announce(self, step: Step):
        """Say what a lock-step call changed: warnings, the new round's state, the end."""
        for i in step.held:
            self.warn(self.cmd_topics[i], f"no command for t = {step.held_at * 1e-9:.3f} s "
                      f"within {self.ros.lockstep_timeout:g} s: holding the drone still "
                      "until its controller answers again", dropped=False)
        if step.rejoined is not None:
            self.get_logger().info(f"{self.cmd_topics[step.rejoined]}: commands again; the drone "
                                   "rejoins")
        if step.kind == "open":
            return self.publish_state()
        if step.kind == "finish":
            return self.finish()
        return None

    def on_lockstep_timer(self):
        if not self.rounds.started:
            if self.ready():
                self.get_logger().info("every node is up: starting")
                return self.open_round()
            return None
        return self.announce(self.rounds.tick())

    def on_team_commands(self, msg):
        """ros.command_topics team: several drones' commands of a round in one message."""
        try:
            drones, commands, stamp = read_team_commands(msg, self.params.n)
        except ValueError as e:
            self.warn(TEAM_COMMANDS_TOPIC, str(e))
            return None
        out = []
        for i, u in zip(drones, commands):
            got = self.accept_command(i, u, stamp)
            if got:
                out += got
        return out or None

    def on_command(self, i: int, msg):
        try:
            u, stamp = read_command(msg)
        except ValueError as e:
            self.warn(self.cmd_topics[i], str(e))
            return None
        return self.accept_command(i, u, stamp)

    def accept_command(self, i: int, u: np.ndarray, stamp: int | None):
        """Drone i's command: clamped to the input box, then flown (free-running) or counted
        toward its round (lock-step)."""
        p = self.params
        flown, clamped = limit_command(u, *self.box)
        if clamped:
            self.warn(self.cmd_topics[i], f"velocity ({u[0]:.6g}, {u[1]:.6g}) m/s is outside the "
                      f"input box [{p.velocity_min[0]:g}, {p.velocity_max[0]:g}] x "
                      f"[{p.velocity_min[1]:g}, {p.velocity_max[1]:g}]: flown as "
                      f"({flown[0]:.6g}, {flown[1]:.6g})", dropped=False)
            u = flown
        if self.ros.timing != "lock_step":
            why = self.command_stamp_problem(i, stamp)
            if why:
                self.warn(self.cmd_topics[i], why)
                return None
            self.rounds.commands[i] = u
            self.command_time[i] = time.monotonic()
            return None
        return self.announce(self.rounds.command(i, u, stamp))

    def command_stamp_problem(self, i: int, stamp: int | None) -> str | None:
        """Free-running, stamped commands: one older than the last flown (out of order), older
        than ros.command_timeout (late) or further ahead than that (a clock in the future) is
        not flown. Unstamped Twist carries no time to check."""
        if stamp is None:
            return None
        now = self.ticks * self.tick_ns
        limit = round(self.ros.command_timeout * 1e9)
        if stamp < self.command_stamp[i]:
            return f"stamp {stamp * 1e-9:.9f} s is older than the last command's"
        if now - stamp > limit or stamp - now > limit:
            return (f"stamp {stamp * 1e-9:.9f} s is more than ros.command_timeout = "
                    f"{self.ros.command_timeout:g} s from the clock ({now * 1e-9:.3f} s)")
        self.command_stamp[i] = stamp
        return None

    def finish(self) -> list:
        r = self.rounds
        r.finished = True
        self.get_logger().info(f"mission complete at t = {r.t_ns * 1e-9:g} s; rounds held per "
                               f"drone: {r.held_steps.tolist()}; commands flown per drone: "
                               f"{r.accepted.tolist()}")
        msg = team_status_message(self.names, r.held, r.held_steps, r.t_ns, complete=True,
                                  accepted=r.accepted, rounds=r.k + 1)
        self.pub_status.publish(msg)
        return [msg]

    # -- free-running ---------------------------------------------------------------------
    def on_free_timer(self):
        r = self.rounds
        if r.finished:
            return None
        if not r.started:        # the clock starts once every node is up, as in lock-step
            if not self.ready():
                return None
            r.started = True
            self.command_time[:] = time.monotonic()   # the timeout counts from the start
            self.get_logger().info("every node is up: starting")
        r.held = time.monotonic() - self.command_time > self.ros.command_timeout
        j = self.ticks
        if j > 0:
            self.drones.step(np.where(r.held[:, None], 0.0, r.commands), self.tick_ns * 1e-9)
            if j % self.tick_steps == 0:
                r.held_steps += r.held
                r.accepted += ~r.held
        r.k, r.positions = j // self.tick_steps, self.drones.positions
        now_ns = j * self.tick_ns
        out = self.publish_emulated(now_ns, j % self.pose_every == 0)
        if j % self.tick_steps == 0 and r.t_ns >= r.end_ns:
            out += self.finish()
        self.ticks += 1
        return out

    def publish_emulated(self, now_ns: int, sample: bool) -> list:
        """/team_status when it changed, /clock, the truth, then the poses due now."""
        r, altitude = self.rounds, self.params.altitude
        out = self.publish_status_and_clock(now_ns)
        out.append(true_poses_message(r.positions, altitude, now_ns))
        self.pub_truth.publish(out[-1])
        now = now_ns * 1e-9
        if sample:
            self.drones.sample(now)
        for report in self.drones.due(now):
            stamp_ns = max(0, round(report.stamp * 1e9))    # a clock behind starts at 0
            out.append(pose_message(report.position, altitude, stamp_ns))
            self.pub_pose[report.drone].publish(out[-1])
        return out


def main(args=None) -> int:
    from angle_coverage_ros.ros.runtime import run_node
    return run_node(lambda: SimulatorNode(), "simulator_node", args)


if __name__ == "__main__":
    import sys
    sys.exit(main())
