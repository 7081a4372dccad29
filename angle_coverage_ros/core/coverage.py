"""Partition Vbar_i and the coefficients xi1, xi2 of the coverage constraint (7)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from angle_coverage_ros.core.kernels import xi_from_sums


@dataclass(frozen=True)
class CoverageTerms:
    xi1: np.ndarray     # gradient of I_i in p_i, shape (2,)
    xi2: float          # the rest of b_i' + a b_i
    rate: float         # I_i, drone i's contribution to -J'


@dataclass(frozen=True)
class CoverageScale:
    """The constants that turn a drone's sums into xi: what a controller needs of the
    importance when the sums come from elsewhere (the exact model's importance node)."""
    delta: float
    sigma: float
    cell_volume: float

    @classmethod
    def from_parameters(cls, p) -> "CoverageScale":
        from angle_coverage_ros.core.field import VirtualField
        return cls(p.delta, p.sigma, VirtualField.from_parameters(p).cell_volume)


def coverage_terms(importance, positions: np.ndarray, i: int, gamma: float,
                   a: float) -> CoverageTerms:
    """xi1, xi2 of (7) for drone i (Vbar_i, zeta -> chi_k, phi -> psi), or of (5) when
    `importance` is the exact model:

        xi1 = sum_{k in Vbar_i} -delta (p_i - chi_k) / sigma^2 hbar psi_k A
        xi2 = -a gamma + sum_{k in Vbar_i} (-delta^2 hbar^2 + a delta hbar) psi_k A

    Vbar_i = {k : |p_i - chi_k| <= |p_j - chi_k| for all drones j}; the paper's definition
    has a typo (docs/design.md). Ties go to the lower drone index so that it is a partition.
    `positions` must be finite; `importance.partition_sums` documents what it skips.
    """
    positions = np.ascontiguousarray(positions, dtype=float).reshape(-1, 2)
    return terms_from_sums(importance.partition_sums(positions, int(i)), importance, gamma, a)


def team_xi(sums: np.ndarray, importance, gamma: float, a: float) -> tuple[np.ndarray, np.ndarray]:
    """terms_from_sums for every drone at once, sums (n, >= 4): xi1 (n, 2) and xi2 (n,), the
    same arithmetic elementwise."""
    sums = np.ascontiguousarray(sums, dtype=float)
    return xi_from_sums(sums, float(importance.delta), float(importance.sigma),
                        float(importance.cell_volume), float(gamma), float(a))


def terms_from_sums(sums, importance, gamma: float, a: float) -> CoverageTerms:
    """CoverageTerms from drone i's sums (h psi, dx h psi, dy h psi, h^2 psi) over its cell:
    team_xi of one drone."""
    row = np.asarray(sums, dtype=float).reshape(1, -1)
    xi1, xi2 = team_xi(row, importance, gamma, a)
    return CoverageTerms(xi1[0], float(xi2[0]),
                         importance.delta * importance.cell_volume * float(row[0, 0]))
