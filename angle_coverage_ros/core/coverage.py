"""Partition Vbar_i and the coefficients xi1, xi2 of the coverage constraint (7)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .importance import GaussianWindow, ImportanceGrid


@dataclass(frozen=True)
class CoverageTerms:
    xi1: np.ndarray     # gradient of I_i in p_i, shape (2,)
    xi2: float          # the rest of b_i' + a b_i
    rate: float         # I_i, drone i's contribution to -J'


def partition_mask(window: GaussianWindow, positions: np.ndarray, i: int,
                   skip_beyond: float = math.inf) -> np.ndarray | None:
    """Vbar_i within drone i's window: squares nearer to p_i than to any other drone.

    Vbar_i = {k : |p_i - chi_k| <= |p_j - chi_k| for all drones j} (the paper's definition
    has a typo, see DESIGN.md). Ties go to the lower drone index so that the partition is a
    partition. Against one drone k the set is a half-plane: with d = chi - p_i and
    e = p_i - p_k, |d|^2 <= |d + e|^2  <=>  2 e_x d_x + |e|^2 >= -2 e_y d_y, one outer
    comparison of two 1-D arrays. Drones farther than `skip_beyond` cannot own a square of
    the window and are skipped. Returns None when every square of the window is drone i's.
    """
    pts = positions.tolist()
    pix, piy = pts[i]
    mask = None
    for k, (pkx, pky) in enumerate(pts):
        if k == i:
            continue
        ex, ey = pix - pkx, piy - pky
        e2 = ex * ex + ey * ey
        if e2 > skip_beyond * skip_beyond:
            continue
        lhs = (2.0 * ex) * window.dx + e2
        rhs = (-2.0 * ey) * window.dy
        mine = np.greater.outer(lhs, rhs) if k < i else np.greater_equal.outer(lhs, rhs)
        if mask is None:
            mask = mine
        else:
            mask &= mine
    return mask


def coverage_terms(importance: ImportanceGrid, positions: np.ndarray, i: int, gamma: float,
                   a: float, window: GaussianWindow | None = None) -> CoverageTerms:
    """xi1, xi2 of (7) for drone i (Vbar_i, zeta -> chi_k, phi -> psi):

        xi1 = sum_{k in Vbar_i} -delta (p_i - chi_k) / sigma^2 hbar psi_k A
        xi2 = -a gamma + sum_{k in Vbar_i} (-delta^2 hbar^2 + a delta hbar) psi_k A

    Only squares with hbar >= H_CUTOFF enter (the window); the rest change xi by less than
    H_CUTOFF * delta * (1 + a) * J. hbar = gx gy is separable, so with M = psi masked by
    Vbar_i every sum is a bilinear form gx' M gy: one pass over the window.
    """
    positions = np.asarray(positions, dtype=float)
    if window is None:
        window = importance.window(positions[i])
    if window is None:
        return CoverageTerms(np.zeros(2), -a * gamma, 0.0)
    delta, sigma, A = importance.delta, importance.sigma, importance.cell_volume
    M = importance.psi[window.sx, window.sy]
    mask = partition_mask(window, positions, i, 2.0 * math.sqrt(2.0) * importance.cutoff_radius)
    if mask is not None:
        M = M * mask
    gx, gy = window.gx, window.gy
    T = M @ np.stack((gy, gy * window.dy, gy * gy), axis=1)      # (na, 3)
    s0 = float(gx @ T[:, 0])                   # sum hbar psi
    sx = float((gx * window.dx) @ T[:, 0])     # sum (chi_x - p_x) hbar psi
    sy = float(gx @ T[:, 1])
    s2 = float((gx * gx) @ T[:, 2])            # sum hbar^2 psi
    k1 = delta * A / (sigma * sigma)
    xi1 = np.array([k1 * sx, k1 * sy])
    xi2 = -a * gamma + A * (a * delta * s0 - delta * delta * s2)
    return CoverageTerms(xi1, xi2, delta * A * s0)
