"""The simulator's state and its lock-step rounds, without ROS: the drones' positions and
commands, which drones the open round waits for, who is held still, and when a round closes.
simulator_node.py publishes and logs what these say; test/ros/test_lockstep.py drives them by
hand with a clock of its own."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

FIRST_ROUND_TIMEOUT = 10.0   # wall seconds, at least, before the first round holds a drone
BOX_TOLERANCE = 1e-9         # m/s a command may stand outside the input box (QP rounding)


def limit_command(u: np.ndarray, lo, hi) -> tuple[np.ndarray, bool]:
    """u clamped to the input box [lo, hi] (a drone flies no faster than it can), and whether
    it stood outside by more than BOX_TOLERANCE; within it, u is returned as it came, so that
    a QP's answer on the box's edge is flown bit for bit."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)    # no copy for arrays
    if np.all(u >= lo - BOX_TOLERANCE) and np.all(u <= hi + BOX_TOLERANCE):
        return u, False
    return np.clip(u, lo, hi), True


@dataclass
class Step:
    """What a call changed: "open" (a new round: publish the state), "finish" (the last
    round closed) or None; the drones it held still, and the one that rejoined (or None)."""

    kind: str | None = None
    held: list[int] = field(default_factory=list)
    held_at: int = 0            # the round [ns] those drones did not answer
    rejoined: int | None = None


class LockstepRounds:
    """n drones at positions (n, 2), p' = u over each round of dt; rounds at t = k dt up to
    and including the duration. A round waits for a command stamped t from every drone not
    held; a drone whose command is missing `timeout` wall seconds after the round opened (at
    least FIRST_ROUND_TIMEOUT in the first round, which also waits for discovery) is held still
    and no longer waited for, until its controller answers again.

    pace > 0: round k opens no sooner than k dt / pace wall seconds after round 0 did (a
    real-time factor of `pace`, to watch a run live); 0: as soon as the last one closed."""

    def __init__(self, positions: np.ndarray, dt: float, duration: float, timeout: float,
                 clock: Callable[[], float] = time.monotonic, pace: float = 0.0):
        self.positions = np.array(positions, dtype=float)
        self.n = len(self.positions)
        self.commands = np.zeros((self.n, 2))
        self.dt, self.timeout, self.clock, self.pace = dt, timeout, clock, pace
        self.first_opened: float | None = None
        self.paced = False          # the next round is closed and waits for its wall time
        self.dt_ns = round(dt * 1e9)
        self.end_ns = round(duration * 1e9)
        self.k = 0
        self.awaiting: set[int] = set()
        self.overdue = False        # the open round's deadline passed at the last tick
        self.round_started = 0.0
        self.started = False
        self.finished = False
        self.held = np.zeros(self.n, dtype=bool)          # held still, not waited for
        self.held_steps = np.zeros(self.n, dtype=int)
        self.answered = np.zeros(self.n, dtype=bool)      # its command flown in the open round
        self.accepted = np.zeros(self.n, dtype=int)       # rounds flown on its controller's command

    @property
    def t_ns(self) -> int:
        return self.k * self.dt_ns

    def open_round(self) -> Step:
        self.started = True
        self.paced = False
        if self.first_opened is None:
            self.first_opened = self.clock()
        self.awaiting = {i for i in range(self.n) if not self.held[i]}
        self.commands[self.held] = 0.0
        self.answered[:] = False
        self.overdue = False
        self.round_started = self.clock()
        return Step("open")

    def tick(self) -> Step:
        """The periodic check of the open round: hold whoever is overdue, and go on."""
        if not self.started or self.finished:
            return Step()
        if self.paced:
            return self.open_round() if self.clock() >= self.opens_at() else Step()
        limit = self.timeout if self.k else max(self.timeout, FIRST_ROUND_TIMEOUT)
        if self.clock() - self.round_started <= limit:
            return Step()
        if not self.awaiting and not self.held.all():
            return Step()
        if not self.overdue:
            # rclpy runs a ready timer before the ready subscriptions of the same wait: after
            # a stall (a busy machine) commands that arrived in time may still be queued.
            # Let them in first; the next tick holds whoever is still missing.
            self.overdue = True
            return Step()
        held, at = sorted(self.awaiting), self.t_ns
        for i in held:
            self.held[i] = True
            self.commands[i] = 0.0
        self.awaiting.clear()
        step = self.close_round()
        step.held, step.held_at = held, at
        return step

    def command(self, i: int, u: np.ndarray, stamp: int | None) -> Step:
        """Drone i's command u, stamped (ns) with the round it answers (None: unstamped)."""
        current = stamp is None or stamp == self.t_ns
        if self.held[i]:
            # its controller is back: waited for again from the next round on
            self.held[i] = False
            if current and self.started and not self.finished:
                self.commands[i] = u
                self.answered[i] = True
            if self.held.sum() == self.n - 1 and not self.awaiting and self.started \
                    and not self.paced:
                step = self.close_round()   # it was the only one left: no need to wait
            else:
                step = Step()
            step.rejoined = i
            return step
        if i not in self.awaiting or not current:
            return Step()     # not for the open round (late, early or duplicate)
        self.commands[i] = u
        self.answered[i] = True
        self.awaiting.discard(i)
        return self.close_round() if not self.awaiting else Step()

    def close_round(self) -> Step:
        if self.finished:
            return Step()
        self.held_steps += self.held
        self.accepted += self.answered
        if self.t_ns >= self.end_ns:
            self.finished = True
            return Step("finish")
        self.positions = self.positions + self.dt * np.where(self.held[:, None], 0.0,
                                                             self.commands)
        self.k += 1
        if self.pace > 0 and self.clock() < self.opens_at():
            self.paced = True          # tick() opens it
            return Step()
        return self.open_round()

    def opens_at(self) -> float:
        """The wall time round k may open at under pace."""
        return self.first_opened + self.k * self.dt / self.pace
