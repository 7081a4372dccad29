"""A ROS run back into the offline simulator's MissionRecord: every recorded message decoded,
by stamp, after the run (so that the recorder never falls behind a lock-step mission)."""
from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

from angle_coverage_ros.analysis.metrics import near_radius
from angle_coverage_ros.analysis.record import FALLBACK_EXAMPLES, MissionRecord, snapshot_steps
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.ros.settings import RosSettings


# message types whose CDR starts with std_msgs/Header: the stamp is the 8 bytes after the
# 4-byte encapsulation (int32 sec, uint32 nanosec), in the byte order it names
HEADER_FIRST = frozenset({"PoseStamped", "TwistStamped", "PoseArray", "OccupancyGrid",
                          "DiagnosticArray"})


def header_stamp_ns(data: bytes) -> int:
    """header.stamp [ns] of a serialized HEADER_FIRST message, without decoding it."""
    sec, nanosec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nanosec


@dataclass
class Collected:
    """What the recorder decoded for the summary and the time series."""

    J: list[float] = field(default_factory=list)
    poses: dict[int, dict[int, np.ndarray]] = field(default_factory=dict)      # drone -> t_ns -> p
    commands: dict[int, list[np.ndarray]] = field(default_factory=dict)        # drone -> in order
    j_near: dict[int, float] = field(default_factory=dict)                     # t_ns -> J_near
    psi_waiting: dict[int, np.ndarray] = field(default_factory=dict)
    round_wall: dict[int, float] = field(default_factory=dict)                 # t_ns -> wall time
    snapshots: dict[int, np.ndarray] = field(default_factory=dict)             # t_ns -> psi
    J_at: dict[int, float] = field(default_factory=dict)                       # t_ns -> J(psi)
    clock_ns: int = 0


class RunDecoder:
    """Decodes raw messages {topic: [(bytes, wall time)]} of one lock-step run."""

    def __init__(self, params: MissionParameters, ros: RosSettings, grid_view: ImportanceGrid,
                 say):
        self.params, self.grid_view, self.say = params, grid_view, say
        self._drone_index = {ros.namespace(i + 1): i for i in range(params.n)}
        dt_ns = round(params.dt * 1e9)
        self._snapshot_ns = {k * dt_ns for k in snapshot_steps(params.duration, params.dt)}
        self.data = Collected()
        self.rounds_without_psi = 0

    def decode(self, raw: dict, classes: dict) -> Collected:
        """Every message received, in order, into a Collected."""
        self.raw, self._classes = raw, classes
        from rclpy.serialization import deserialize_message

        from angle_coverage_ros.ros.interface import (CLOCK_TOPIC, COVERAGE_SUMS_TOPIC,
                                                      IMPORTANCE_TOPIC, OBJECTIVE_TOPIC,
                                                      TEAM_COMMANDS_TOPIC, TEAM_POSES_TOPIC,
                                                      read_command, read_team_commands,
                                                      read_true_poses,
                                                      read_coverage_sums, read_importance,
                                                      read_pose, sums_width, time_to_ns)
        d = self.data = Collected()
        for topic, cls in self._classes.items():
            for data, wall in self.raw.get(topic, []):
                msg = deserialize_message(data, cls)
                if topic == OBJECTIVE_TOPIC:
                    d.J.append(msg.data)
                elif topic == CLOCK_TOPIC:
                    d.clock_ns = time_to_ns(msg.clock)
                    d.round_wall.setdefault(d.clock_ns, wall)
                elif topic == IMPORTANCE_TOPIC:
                    psi, t = read_importance(msg, self.grid_view.grid)
                    t_ns = round(t * 1e9)
                    d.psi_waiting[t_ns] = psi.copy()
                    # by stamp: a restarted importance node publishes some times again
                    self.grid_view.psi = d.psi_waiting[t_ns]
                    d.J_at[t_ns] = self.grid_view.objective()
                    if t_ns in self._snapshot_ns:
                        d.snapshots[t_ns] = d.psi_waiting[t_ns]
                elif topic == COVERAGE_SUMS_TOPIC:     # exact model: J and J_near come along
                    _, t, J, near = read_coverage_sums(msg, self.params.n, sums_width(self.params))
                    t_ns = round(t * 1e9)
                    d.J_at[t_ns], d.j_near[t_ns] = J, near
                elif topic == TEAM_POSES_TOPIC:     # ros.pose_topics team
                    positions, t_ns = read_true_poses(msg)
                    for i, pos in enumerate(positions):
                        d.poses.setdefault(i, {})[t_ns] = pos
                elif topic.endswith("/pose"):
                    pos, t_ns = read_pose(msg)
                    d.poses.setdefault(self._drone_of(topic), {})[t_ns] = pos
                elif topic == TEAM_COMMANDS_TOPIC:  # ros.command_topics team
                    drones, commands, _ = read_team_commands(msg, self.params.n)
                    for i, u in zip(drones, commands):
                        d.commands.setdefault(i, []).append(u)
                elif topic.endswith("/cmd_vel"):
                    i = self._drone_of(topic)
                    # one command per drone and round, in order (stamped or not)
                    d.commands.setdefault(i, []).append(read_command(msg)[0])
        for t_ns in list(d.psi_waiting):
            self._near(t_ns)

        return d

    def _drone_of(self, topic: str) -> int:
        return self._drone_index[topic.rsplit("/", 1)[0]]

    def _near(self, t_ns: int) -> None:
        d = self.data
        p1 = d.poses.get(0, {}).get(t_ns)
        psi = d.psi_waiting.get(t_ns)
        if p1 is None or psi is None:
            return
        self.grid_view.psi = psi
        d.j_near[t_ns] = self.grid_view.objective_near(p1, near_radius(self.params.sigma))
        del d.psi_waiting[t_ns]

    def rounds_complete(self) -> int:
        """How many rounds from t = 0 on have every drone's pose and J (an interrupted run's)."""
        p, d = self.params, self.data
        dt_ns, k = round(p.dt * 1e9), 0
        while k * dt_ns in d.J_at and all(k * dt_ns in d.poses.get(i, {}) for i in range(p.n)):
            k += 1
        return k

    def mission_record(self, steps: int | None = None) -> MissionRecord:
        """The run as the offline simulator's MissionRecord (lock-step rows t = k dt), up to
        and including round `steps` (default: the whole mission).

        Rows are keyed by stamp. When a drone was held or a controller restarted, its
        recorded commands no longer fall one per round; the velocities actually flown,
        (p(t + dt) - p(t)) / dt, stand in for them."""
        p, d = self.params, self.data
        steps = int(round(p.duration / p.dt)) if steps is None else steps
        dt_ns = round(p.dt * 1e9)
        stamps = [k * dt_ns for k in range(steps + 1)]
        positions = np.array([[d.poses[i][s] for i in range(p.n)] for s in stamps])
        if all(len(d.commands.get(i, [])) == steps + 1 for i in range(p.n)):
            commands = np.array([[d.commands[i][k] for i in range(p.n)] for k in range(steps + 1)])
        else:
            flown = np.diff(positions, axis=0) / p.dt
            commands = np.concatenate([flown, np.zeros((1, p.n, 2))])
        walls = [d.round_wall.get(s) for s in stamps]
        step_s = np.array([(b - a) if a is not None and b is not None else np.nan
                           for a, b in zip(walls[:-1], walls[1:])] + [np.nan])
        missing = [s for s in stamps if s not in d.J_at]
        if missing:   # not received (e.g. lost while a node restarted): NaN rows, and said so
            self.say(f"[launch] psi of {len(missing)} rounds never arrived (first t = "
                     f"{missing[0] * 1e-9:.1f} s): J is NaN there", err=True)
        self.rounds_without_psi = len(missing)
        # t = k dt as the offline simulator writes it (stamp * 1e-9 would print 4.300000000000001)
        return MissionRecord(np.arange(steps + 1) * p.dt,
                             np.array([d.J_at.get(s, np.nan) for s in stamps]),
                             np.array([d.j_near.get(s, np.nan) for s in stamps]), positions,
                             commands, step_s,
                             psi_snapshots={s // dt_ns * p.dt: psi
                                            for s, psi in sorted(d.snapshots.items())})


def qp_fallbacks(raw: dict, examples: int = FALLBACK_EXAMPLES) -> tuple[int, list[str]]:
    """Sum over every controller of its /diagnostics count in the raw messages (topic ->
    [(bytes, wall)]), and the first `examples` fallbacks as the offline record lists them
    ("t=... drone1/controller_node: reason"); a restarted controller counts from 0 again, so
    each run of it adds its own last count."""
    from rclpy.serialization import deserialize_message
    from diagnostic_msgs.msg import DiagnosticArray

    from angle_coverage_ros.ros.interface import DIAGNOSTICS_TOPIC, status_values, time_to_ns
    done: dict[str, int] = {}
    last: dict[str, int] = {}
    said: list[tuple[int, str]] = []
    for data, _ in raw.get(DIAGNOSTICS_TOPIC, []):
        msg = deserialize_message(data, DiagnosticArray)
        for name, values in status_values(msg).items():
            if "qp_fallbacks" not in values:
                continue
            v, before = int(values["qp_fallbacks"]), last.get(name, 0)
            if v < before:            # restarted: its count began at 0 again
                done[name] = done.get(name, 0) + before
                before = 0
            if v > before:
                said.append((time_to_ns(msg.header.stamp), f"{name}: {values.get('reason', '')}"))
            last[name] = v
    said.sort(key=lambda e: e[0])
    return (sum(done.values()) + sum(last.values()),
            [f"t={t * 1e-9:.3f} {text}" for t, text in said[:examples]])


def true_positions(raw: dict, ticks: int | None, tick_ns: int | None = None) -> np.ndarray:
    """The emulated drones' true positions of a free-running run, (ticks, n, 2): every
    /true_poses message in stamp order, the first `ticks` of them (None: all). With tick_ns,
    only those of the unbroken ticks 0, tick_ns, 2 tick_ns, ... (an interrupted run's)."""
    from geometry_msgs.msg import PoseArray
    from rclpy.serialization import deserialize_message

    from angle_coverage_ros.ros.interface import TRUE_POSES_TOPIC, read_true_poses
    rows = sorted((read_true_poses(deserialize_message(data, PoseArray))
                   for data, _ in raw.get(TRUE_POSES_TOPIC, [])), key=lambda r: r[1])
    if tick_ns is not None:
        unbroken = next((k for k, (_, stamp) in enumerate(rows) if stamp != k * tick_ns),
                        len(rows))
        rows = rows[:unbroken]
    if not rows:
        return np.zeros((0, 0, 2))
    return np.array([pos for pos, _ in rows])[:ticks]


def traffic(raw: dict, rounds: int, peak_rss: int) -> dict:
    """The graph's resident memory at its peak and, per topic, the bytes of one round's
    messages (each reader gets them all) as the recorder received them."""
    return {"graph_peak_resident_bytes": peak_rss,
            "bytes_per_round": {t: sum(len(d) for d, _ in v) / rounds
                                for t, v in sorted(raw.items())}}
