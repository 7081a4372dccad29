"""When a lock-step mission's record is complete: a plain class over what the recorder has
heard (the stamps of each topic, each drone's commands, the simulator's final status), so it
is tested without rclpy (test/launcher/test_completion.py)."""
from __future__ import annotations

from typing import Callable

from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.ros.interface import (MAP_TOPIC, MARKERS_TOPIC, TEAM_POSES_TOPIC,
                                              drone_names, importance_topic, pose_topic,
                                              team_poses)
from angle_coverage_ros.ros.settings import RosSettings

FINAL_DRAIN = 0.5   # wall seconds of listening once the record is complete
LOST_GRACE = 10.0   # wall seconds to wait, after the end, for what a killed or hung node may
                    # have lost


class LockstepCompletion:
    """The simulator's final status is in, and with it all the record needs: every pose of
    every round and every round's psi, each drone's commands as many as the simulator flew,
    and the importance node's view of the last round (the last message it publishes).

    A node that was killed can take to its grave what it had sent but not yet delivered to the
    recorder (the simulator may have flown a command the recorder never gets; a psi the killed
    importance node published may be neither delivered nor, restored from a checkpoint of
    that very round, published again): what only such a node could have sent is not waited
    for, or (psi) only LOST_GRACE seconds after the final status. The record then uses the
    flown velocities and says which rounds have no psi."""

    def __init__(self, params: MissionParameters, ros: RosSettings):
        self.params, self.ros = params, ros
        steps = int(round(params.duration / params.dt))
        dt_ns = round(params.dt * 1e9)
        self.rounds = {k * dt_ns for k in range(steps + 1)}
        self.pose_topics = ([TEAM_POSES_TOPIC] if team_poses(ros) else
                            [pose_topic(ros, i + 1) for i in range(params.n)])
        self.names = drone_names(ros, params.n)
        self.final_at: float | None = None
        self.complete_at: float | None = None

    def done(self, status: dict | None, stamps: Callable[[str], set[int]],
             commands_received: Callable[[int], int], died_drones: set[int],
             importance_died: bool, now: float, held_at_end: frozenset[int] = frozenset()) -> bool:
        """status: the simulator's final /team_status by drone name (None before it); stamps:
        the round stamps heard on a topic; commands_received(i): drone i's commands heard;
        died_drones: drones (1..n) whose controller died; held_at_end: drones (1..n) the
        final status holds still, whose controller has gone silent (hung, not dead: a stopped
        process delivers a command to the simulator and never the recorder's copy); now: a
        monotonic wall time [s]."""
        if status is None:
            return False
        if self.final_at is None:
            self.final_at = now
        # the simulator never restarts: every pose it published arrives
        if not all(self.rounds <= stamps(t) for t in self.pose_topics):
            return False
        for i, name in enumerate(self.names):
            if i + 1 in died_drones:
                continue
            if commands_received(i) < int(status.get(name, {}).get("commands_accepted", 0)):
                if i + 1 not in held_at_end or now - self.final_at < LOST_GRACE:
                    return False
        last = {max(self.rounds)}
        if not (self.rounds <= stamps(importance_topic(self.params, self.ros))
                and last <= stamps(MAP_TOPIC) and last <= stamps(MARKERS_TOPIC)):
            # a restarted importance node publishes the last round too, but a round the killed
            # one had sent may be lost
            if not importance_died or now - self.final_at < LOST_GRACE:
                return False
        # a moment for what was sent before the last message of each node (J among them)
        if self.complete_at is None:
            self.complete_at = now
        return now - self.complete_at >= FINAL_DRAIN
