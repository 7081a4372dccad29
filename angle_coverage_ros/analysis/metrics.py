"""What a flown trajectory says, computed the same way for every driver and controller."""
from __future__ import annotations

import math

import numpy as np

from angle_coverage_ros.core.parameters import MissionParameters

# J_near, the importance within this many sigma of drone 1 (Fig. 3b): inside 2 sigma a
# drone's view h is at least exp(-2) of its best, so that is what it can photograph now.
J_NEAR_SIGMAS = 2.0


def near_radius(sigma: float) -> float:
    """The radius of J_near [m]."""
    return J_NEAR_SIGMAS * sigma


def pair_distances(positions: np.ndarray) -> np.ndarray:
    """Minimum distance between any two drones at each row of (steps, n, 2); inf if n < 2."""
    n = positions.shape[1]
    if n < 2:
        return np.full(len(positions), np.inf)
    iu = np.triu_indices(n, 1)
    d = positions[:, :, None, :] - positions[:, None, :, :]
    return np.sqrt((d ** 2).sum(-1))[:, iu[0], iu[1]].min(axis=1)


def wall_distances(positions: np.ndarray, params: MissionParameters) -> np.ndarray:
    """Each drone's distance to the nearest wall of P at each row; negative outside P."""
    (x0, x1), (y0, y1) = params.field_x_range, params.field_y_range
    x, y = positions[..., 0], positions[..., 1]
    return np.minimum.reduce([x - x0, x1 - x, y - y0, y1 - y])


def distance_flown(positions: np.ndarray) -> np.ndarray:
    """Each drone's path length over the rows of (steps, n, 2) [m]."""
    return np.linalg.norm(np.diff(positions, axis=0), axis=-1).sum(0)


def speed(commands: np.ndarray) -> np.ndarray:
    """|u| of each command row (the last axis holds u_x, u_y)."""
    return np.linalg.norm(commands, axis=-1)


def first_time(t: np.ndarray, reached: np.ndarray):
    """The first t where `reached` holds, or None."""
    idx = np.flatnonzero(reached)
    return float(t[idx[0]]) if len(idx) else None


def time_to_fraction(t: np.ndarray, J: np.ndarray, J0: float, r: float):
    """t(J <= r J0), the first time the objective is down to r of its start, or None."""
    return first_time(t, np.asarray(J) <= r * J0)


def pearson(a: np.ndarray, b: np.ndarray):
    """Pearson's r, or None where it is undefined (fewer than two rows, a constant)."""
    if len(a) < 2 or np.std(a) == 0 or np.std(b) == 0:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def finite_or_none(x: float):
    return float(x) if math.isfinite(x) else None
