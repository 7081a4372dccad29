"""The exact importance phi of chosen 5-D cells along a recorded trajectory (Fig. 4)."""
from __future__ import annotations

import numpy as np

from .field import monitoring_position


def phi_along_trajectory(q: np.ndarray, positions: np.ndarray, dt: float, sigma: float,
                         delta: float, altitude: float, phi0: float = 1.0) -> np.ndarray:
    """phi_j at the last row of `positions` (steps, n, 2) for cells q (N, 5):
    phi_j = phi0 exp(-delta sum_k dt max_i h(p_i(t_k), q_j)), (2) integrated exactly with the
    drones held at p(t_k) over [t_k, t_k + dt) as the simulators do."""
    zeta = monitoring_position(q, altitude)                         # (N, 2)
    exponent = np.zeros(len(zeta))
    inv = 1.0 / (2.0 * sigma * sigma)
    for p in positions[:-1]:                                        # (n, 2) per step
        d2 = ((zeta[None, :, :] - p[:, None, :]) ** 2).sum(-1)      # (n, N)
        exponent += dt * np.exp(-inv * d2.min(axis=0))
    return phi0 * np.exp(-delta * exponent)


def angle_cells(point, ths_h: np.ndarray, ths_v: np.ndarray) -> np.ndarray:
    """Cells at a target point for every (th_h, th_v) centre: shape (nh, nv, 5)."""
    h, v = np.meshgrid(ths_h, ths_v, indexing="ij")
    x, y, z = (np.full(h.shape, c, dtype=float) for c in point)
    return np.stack((x, y, z, h, v), axis=-1)
