"""Angle coverage C(t): the fraction of the m virtual-field cells photographed well enough,
phi_j(t) <= PHOTOGRAPHED, with phi from the exact decay (2) along a flown trajectory.

phi_j(t) = phi0 exp(-delta E_j(t)), E_j = sum_k dt max_i h(p_i(t_k), q_j) (the drones held at
p(t_k) over each step, as the simulators integrate). Terms with h < 1e-6 are skipped: over a
40 s mission at dt = 0.1 that changes E by less than 4e-5 s, against the ln(10) / delta = 0.46 s
that separates "photographed" from not at the paper's delta = 5.
"""
from __future__ import annotations

import math

import numpy as np

from .field import VirtualField
from .kernels import accumulate_exposure, count_at_least
from .parameters import MissionParameters

PHOTOGRAPHED = 0.1     # phi_j <= 0.1: photographed well enough from that angle
H_SKIP = 1e-6


class Exposure:
    """E_j = sum_k dt max_i h(p_i(t_k), q_j) over every cell, grown one step at a time.
    E has shape (nz nh nv, nx, ny): view offset (z, th_h, th_v) first, then x and y."""

    def __init__(self, params: MissionParameters):
        self.params = params
        self.field = field = VirtualField.from_parameters(params)
        self.offsets = np.ascontiguousarray(field.view_offsets().reshape(-1, 2))
        self.E = np.zeros((len(self.offsets), len(field.xs), len(field.ys)))
        self._origin = (float(field.xs[0]), float(field.ys[0]), params.target_cell_xy)
        self._radius = params.sigma * math.sqrt(2.0 * math.log(1.0 / H_SKIP))

    def step(self, positions: np.ndarray, dt: float) -> None:
        x0, y0, cell = self._origin
        accumulate_exposure(self.E, x0, y0, cell, self.offsets,
                            np.ascontiguousarray(positions, dtype=float).reshape(-1, 2), dt,
                            self.params.sigma, self._radius)

    def photographed(self) -> float:
        """C: the fraction of the m cells with phi <= PHOTOGRAPHED."""
        phi0 = self.params.initial_importance
        if phi0 <= PHOTOGRAPHED:
            return 1.0
        threshold = math.log(phi0 / PHOTOGRAPHED) / self.params.delta
        return count_at_least(self.E, threshold) / self.field.m


def angle_coverage(params: MissionParameters, positions: np.ndarray) -> np.ndarray:
    """C at every row of positions (steps, n, 2): C[0] at t = 0, C[k] after k steps."""
    exposure = Exposure(params)
    C = np.zeros(len(positions))
    C[0] = exposure.photographed()
    for k in range(1, len(positions)):
        exposure.step(positions[k - 1], params.dt)
        C[k] = exposure.photographed()
    return C


def coverage_summary(t: np.ndarray, C: np.ndarray) -> dict:
    """C_final and the first times C >= 0.9 and 0.95 (None when not reached)."""
    def first(level):
        idx = np.flatnonzero(C >= level)
        return float(t[idx[0]]) if len(idx) else None
    return {"C_final": float(C[-1]), "t_C_0.9": first(0.9), "t_C_0.95": first(0.95)}
