"""Drones as real ones behave, for free-running runs: each tracks its commanded velocity with a
first-order lag, and the poses it reports are late, noisy, sometimes lost or reordered, and
stamped by a clock that is off. Plain numpy, seeded: the ROS simulator node publishes what it
says, and sim/free_running.py flies the same drones offline.

Dynamics, exact over a step of dt with the command u held (time constant tau > 0):

    v(t + dt) = u + (v - u) e^(-dt / tau)
    p(t + dt) = p + u dt - (u - v) tau (1 - e^(-dt / tau))

tau = 0 is the kinematic model p' = u of the lock-step simulator.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class EmulatorSettings:
    time_constant: float = 0.0   # velocity tracking lag tau [s]; 0: p' = u
    latency: float = 0.0         # a pose is delivered this long after it was true [s]
    jitter: float = 0.0          # plus a uniform delay in [0, jitter) [s]: reorders poses
    noise: float = 0.0           # standard deviation of each reported coordinate [m]
    drop: float = 0.0            # probability that a pose is never delivered
    clock_offset: float = 0.0    # the drones' clock minus the nodes' [s], in every stamp
    seed: int = 0

    def __post_init__(self):
        for name in ("time_constant", "latency", "jitter", "noise", "clock_offset"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"{name} = {v!r}: must be a finite number")
        for name in ("time_constant", "latency", "jitter", "noise"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} = {getattr(self, name)!r}: must be >= 0")
        if not 0.0 <= self.drop < 1.0:
            raise ValueError(f"drop = {self.drop!r}: must be in [0, 1)")


@dataclass(order=True)
class Report:
    due: float                               # wall time it is delivered [s]
    drone: int = field(compare=False)
    position: np.ndarray = field(compare=False)
    stamp: float = field(compare=False)      # what its header says [s]


class DroneEmulator:
    """n drones from positions (n, 2), at rest."""

    def __init__(self, positions: np.ndarray, settings: EmulatorSettings):
        self.positions = np.array(positions, dtype=float)
        self.velocities = np.zeros_like(self.positions)
        self.s = settings
        self.rng = np.random.default_rng(settings.seed)
        self._queue: list[Report] = []
        self.sent = self.dropped = 0

    def step(self, commands: np.ndarray, dt: float) -> None:
        """Fly dt with the commands (n, 2) held."""
        u = np.asarray(commands, dtype=float)
        tau = self.s.time_constant
        if tau == 0.0:
            self.positions = self.positions + dt * u
            self.velocities = u.copy()
            return
        decay = math.exp(-dt / tau)
        self.positions = self.positions + u * dt - (u - self.velocities) * tau * (1.0 - decay)
        self.velocities = u + (self.velocities - u) * decay

    def sample(self, now: float) -> None:
        """Every drone's true pose at wall time `now`, queued for delivery (or lost)."""
        for i, p in enumerate(self.positions):
            self.sent += 1
            if self.s.drop and self.rng.random() < self.s.drop:
                self.dropped += 1
                continue
            delay = self.s.latency + (self.rng.random() * self.s.jitter if self.s.jitter else 0.0)
            noisy = p + (self.rng.normal(0.0, self.s.noise, 2) if self.s.noise else 0.0)
            heapq.heappush(self._queue, Report(now + delay, i, noisy, now + self.s.clock_offset))

    def due(self, now: float) -> list[Report]:
        """The reports delivered by wall time `now`, in the order they arrive."""
        out = []
        while self._queue and self._queue[0].due <= now:
            out.append(heapq.heappop(self._queue))
        return out


def pose_age(s: EmulatorSettings, pose_period: float) -> float:
    """How old, at most, the position a controller acts on is when no pose is lost: the
    latency and jitter, up to one pose period since the last sample, and the lag (a drone
    tracking with time constant tau is where a command of about tau ago would have put it).
    Each pose lost in a row adds a pose period."""
    return s.latency + s.jitter + pose_period + s.time_constant
