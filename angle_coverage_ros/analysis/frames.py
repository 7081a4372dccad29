"""psi along a flown trajectory, for the animation of a mission (report.gif_mission).

The record keeps psi only at Fig. 2's snapshots; the animation replays the decay (2) with the
recorded positions, each held over its step as the mission did. The replay is the compressed
psi for either model (the exact model's phi, compressed by (6), is close to it: see
docs/exact_model.md), at a few milliseconds a step.
"""
from __future__ import annotations

import numpy as np

from angle_coverage_ros.analysis.record import MissionRecord
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.parameters import MissionParameters

FRAME_PERIOD = 0.5     # mission seconds between frames


def psi_frames(rec: MissionRecord, params: MissionParameters,
               period: float = FRAME_PERIOD) -> tuple[np.ndarray, list[np.ndarray]]:
    """(the step of each frame, psi at those steps): t = 0, every `period`, and the last step."""
    importance, _ = ImportanceGrid.from_parameters(params.replace(model="compressed"))
    steps = len(rec.t) - 1
    every = max(1, int(round(period / params.dt)))
    wanted = set(range(0, steps + 1, every)) | {steps}
    frames = []
    for k in range(steps + 1):
        if k in wanted:
            frames.append(importance.per_square())
        if k < steps:
            importance.decay(rec.positions[k], float(rec.t[k + 1] - rec.t[k]))
    return np.array(sorted(wanted)), frames
