"""What the launcher's recorder node has heard: every message's bytes as received, decoded
only when asked and then once (a lock-step mission must never wait for its recorder)."""
from __future__ import annotations

import time

from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.launcher.decode import HEADER_FIRST, header_stamp_ns
from angle_coverage_ros.ros.settings import RosSettings


def recorded_bytes_per_step(p: MissionParameters, ros: RosSettings) -> int:
    """About how many bytes the recorder keeps a control step: psi (or every drone's sums),
    each drone's pose, command and health (about 600 bytes a drone), and free-running the
    true poses of every emulator tick and the emulated poses (a PoseArray: 56 bytes a pose)."""
    from angle_coverage_ros.core.parameters import cells
    from angle_coverage_ros.sim.free_running import emulator_tick, pose_every
    # psi twice: the raw message, and its decoded copy until the record is built
    inputs = 16 * cells(p)[1] if ros.controller_input == "psi" else 8 * (3 + 4 * p.n) * p.n
    extra = 0
    if ros.timing == "free_running":
        tick, ticks = emulator_tick(p.dt)
        samples = -(-ticks // pose_every(ros.emulator_pose_period, tick))
        extra = ticks * (120 + 56 * p.n) + samples * 200 * p.n
    return inputs + 600 * p.n + extra


class Heard:
    """raw: topic -> [(bytes, perf_counter at arrival)]; classes: topic -> message class."""

    def __init__(self, params: MissionParameters, ros: RosSettings):
        self.params, self.ros = params, ros
        self.raw: dict[str, list[tuple[bytes, float]]] = {}
        self.classes: dict[str, type] = {}
        self._team_commands_read, self._team_command_counts = 0, {}   # commands_received
        self._latest: dict[str, tuple[int, object]] = {}     # topic -> (count, its last message)
        self._status = None             # (the latest /team_status, its values)
        self._stamps: dict[str, list] = {}

    def add(self, topic: str, data: bytes) -> None:
        self.raw.setdefault(topic, []).append((bytes(data), time.perf_counter()))

    def count(self, topic: str) -> int:
        return len(self.raw.get(topic, []))

    def latest(self, topic: str):
        """The last message received on topic, decoded once (completion asks after every
        message the executor hands over)."""
        from rclpy.serialization import deserialize_message
        received = self.raw.get(topic)
        if not received:
            return None
        cached = self._latest.get(topic)
        if cached is None or cached[0] != len(received):
            cached = self._latest[topic] = (len(received), deserialize_message(
                received[-1][0], self.classes[topic]))
        return cached[1]

    def commands_received(self, i: int) -> int:
        """How many commands of drone i (0-based) have been heard."""
        from angle_coverage_ros.ros.interface import (TEAM_COMMANDS_TOPIC, cmd_topic,
                                                      read_team_commands, team_commands)
        if not team_commands(self.ros):
            return self.count(cmd_topic(self.ros, i + 1))
        from rclpy.serialization import deserialize_message
        from std_msgs.msg import Float64MultiArray
        counts = self._team_command_counts
        raw = self.raw.get(TEAM_COMMANDS_TOPIC, [])
        while self._team_commands_read < len(raw):    # each message decoded once
            msg = deserialize_message(raw[self._team_commands_read][0], Float64MultiArray)
            self._team_commands_read += 1
            try:
                drones, _, _ = read_team_commands(msg, self.params.n)
            except ValueError:
                continue
            for k in drones:
                counts[k] = counts.get(k, 0) + 1
        return counts.get(i, 0)

    def clock_ns(self) -> int:
        from angle_coverage_ros.ros.interface import CLOCK_TOPIC, time_to_ns
        msg = self.latest(CLOCK_TOPIC)
        return 0 if msg is None else time_to_ns(msg.clock)

    def team_status(self) -> dict[str, dict[str, str]]:
        """The simulator's latest /team_status: drone -> {held_steps, mission_complete}."""
        from angle_coverage_ros.ros.interface import TEAM_STATUS_TOPIC, status_values
        msg = self.latest(TEAM_STATUS_TOPIC)
        if msg is None:
            return {}
        if self._status is None or self._status[0] is not msg:
            self._status = (msg, status_values(msg))
        return self._status[1]

    def held_steps(self) -> list[int]:
        from angle_coverage_ros.ros.interface import drone_names
        status = self.team_status()
        return [int(status.get(name, {}).get("held_steps", 0))
                for name in drone_names(self.ros, self.params.n)]

    def held_since(self) -> list[int | None]:
        """Per drone, the stamp [ns] of the /team_status from which it stayed held to the
        last one heard (None: not held at the end). The simulator says so when the set of
        held drones changes, so each change is one message."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from rclpy.serialization import deserialize_message

        from angle_coverage_ros.ros.interface import TEAM_STATUS_TOPIC, drone_names, time_to_ns
        index = {name: i for i, name in enumerate(drone_names(self.ros, self.params.n))}
        since: list[int | None] = [None] * self.params.n
        messages = [deserialize_message(data, DiagnosticArray)
                    for data, _ in self.raw.get(TEAM_STATUS_TOPIC, [])]
        for msg in sorted(messages, key=lambda m: time_to_ns(m.header.stamp)):
            for st in msg.status:
                i = index.get(st.name)
                if i is None:
                    continue
                if st.level != DiagnosticStatus.STALE:
                    since[i] = None
                elif since[i] is None:
                    since[i] = time_to_ns(msg.header.stamp)
        return since

    def held_now(self) -> frozenset[int]:
        """The drones (1..n) the latest /team_status holds still."""
        from diagnostic_msgs.msg import DiagnosticStatus

        from angle_coverage_ros.ros.interface import TEAM_STATUS_TOPIC, drone_names
        msg = self.latest(TEAM_STATUS_TOPIC)
        if msg is None:
            return frozenset()
        index = {name: i + 1 for i, name in enumerate(drone_names(self.ros, self.params.n))}
        return frozenset(index[st.name] for st in msg.status
                         if st.name in index and st.level == DiagnosticStatus.STALE)

    def final_status(self) -> dict[str, dict[str, str]] | None:
        """The simulator's last /team_status once it says the mission is complete, else None."""
        status = self.team_status()
        if not status or next(iter(status.values())).get("mission_complete") != "true":
            return None
        return status

    def stamps(self, topic: str) -> set[int]:
        """The stamps [ns] of every message received on topic (decoded once each)."""
        from rclpy.serialization import deserialize_message

        from angle_coverage_ros.ros.interface import time_to_ns
        seen = self._stamps.setdefault(topic, [0, set()])
        raw = self.raw.get(topic, [])
        stamped = self.classes[topic].__name__ in HEADER_FIRST
        for data, _ in raw[seen[0]:]:
            if stamped:         # read in place: thousands of poses a run at n = 50
                seen[1].add(header_stamp_ns(data))
                continue
            msg = deserialize_message(data, self.classes[topic])
            if hasattr(msg, "header"):
                seen[1].add(time_to_ns(msg.header.stamp))
            elif hasattr(msg, "markers"):
                seen[1].update(time_to_ns(m.header.stamp) for m in msg.markers[:1])
            else:            # psi or the coverage sums: the stamp [s] comes first
                seen[1].add(round(msg.data[0] * 1e9))
        seen[0] = len(raw)
        return seen[1]
