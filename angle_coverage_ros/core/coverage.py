"""Partition Vbar_i and the coefficients xi1, xi2 of the coverage constraint (7)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .importance import ImportanceGrid
from .kernels import partition_window_sums


@dataclass(frozen=True)
class CoverageTerms:
    xi1: np.ndarray     # gradient of I_i in p_i, shape (2,)
    xi2: float          # the rest of b_i' + a b_i
    rate: float         # I_i, drone i's contribution to -J'


def coverage_terms(importance: ImportanceGrid, positions: np.ndarray, i: int, gamma: float,
                   a: float) -> CoverageTerms:
    """xi1, xi2 of (7) for drone i (Vbar_i, zeta -> chi_k, phi -> psi):

        xi1 = sum_{k in Vbar_i} -delta (p_i - chi_k) / sigma^2 hbar psi_k A
        xi2 = -a gamma + sum_{k in Vbar_i} (-delta^2 hbar^2 + a delta hbar) psi_k A

    Vbar_i = {k : |p_i - chi_k| <= |p_j - chi_k| for all drones j}; the paper's definition
    has a typo (DESIGN.md). Ties go to the lower drone index so that it is a partition.
    Only squares with hbar >= H_CUTOFF enter; the rest change xi by less than
    H_CUTOFF * delta * (1 + a) * J. Drones farther than 2 sqrt(2) times the cutoff radius
    cannot own a square of drone i's window and are not compared. `positions` must be finite.
    """
    positions = np.ascontiguousarray(positions, dtype=float).reshape(-1, 2)
    g = importance.grid
    radius = importance.cutoff_radius
    s0, sx, sy, s2 = partition_window_sums(importance.psi, g.x0, g.y0, g.cell, positions, int(i),
                                           importance.sigma, radius,
                                           2.0 * math.sqrt(2.0) * radius)[:4]
    delta, sigma, A = importance.delta, importance.sigma, importance.cell_volume
    k1 = delta * A / (sigma * sigma)
    xi1 = np.array([k1 * sx, k1 * sy])
    xi2 = -a * gamma + A * (a * delta * s0 - delta * delta * s2)
    return CoverageTerms(xi1, xi2, delta * A * s0)
