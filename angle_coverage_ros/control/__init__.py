"""Everything that turns a state into commands, behind one protocol, TeamController:

- angle_aware.DroneController: the paper's QP (7)/(8), with coverage.nominal its nominal input
  (the fast controller);
- angle_unaware.AngleUnawareController: the same QP on ground-plane importance (the paper's [16]);
- scripted.LawnmowerController, scripted.RandomWalkController: rules that ignore importance.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np


class TeamController(Protocol):
    def step(self, importance, positions: np.ndarray, dt: float,
             covering: np.ndarray | None = None) -> list:
        """Every drone's command (a QPResult each: u, w, fallback, reason) for one round at
        `positions`, and the mission's importance advanced over dt with the drones held there
        (dt = 0: the last round, nothing to advance). covering: which drones take part in the
        partition (None: all); the others are lost and are flown by nobody."""
        ...
