"""The exact model: phi_j over every cell of the 5-D virtual field, no compression.

phi is held as an (O, nx, ny) float64 array, O = nz nh nv view offsets (z, th_h, th_v) times
the target's x-y grid (120 MB for the paper's 1.5e7 cells). For one offset the monitoring
positions are the x-y grid shifted by a constant, so the cells a drone sees well are a window
of that grid found by index arithmetic (kernels.exact_pass); no per-step search.

Cells with h < H_EXACT (1e-6, beyond 5.26 sigma) are skipped, in the decay and in the sums
of (5): per step that leaves phi_j too high by at most delta dt 1e-6 relative, and the sums
lose the Gaussian's tail beyond the cutoff, about 1e-6 of what a drone sees over untouched
importance (test_exact.py measures both against brute force).
"""
from __future__ import annotations

import numpy as np

from angle_coverage_ros.core.field import SquareGrid, VirtualField, compress_importance
from angle_coverage_ros.core.blocks import Blocks, covering_mask, cutoff_radius
from angle_coverage_ros.core.kernels import (exact_block_mass, exact_cell_moments, exact_pass,
                                             exact_sum_within)
from angle_coverage_ros.core.parameters import MissionParameters, load_importance_map

H_EXACT = 1e-6


def exact_cutoff_radius(sigma: float) -> float:
    """|p - zeta| beyond which h < H_EXACT: sigma sqrt(2 ln 1e6) = 5.26 sigma."""
    return cutoff_radius(sigma, H_EXACT)


class ExactImportance:
    """phi_j of every virtual-field cell with its exact decay (2) and the sums of (5).

    Duck-types ImportanceGrid where the controller and the simulators use it: objective(),
    objective_near(), decay(), partition_sums(), copy()."""

    def __init__(self, params: MissionParameters, phi: np.ndarray | None = None):
        self.params = params
        self.field = field = VirtualField.from_parameters(params)
        self.offsets = np.ascontiguousarray(field.view_offsets().reshape(-1, 2))
        self.shape = (len(self.offsets), len(field.xs), len(field.ys))
        if phi is None:
            w = load_importance_map(params)
            if w is None:
                self.phi = np.full(self.shape, float(params.initial_importance))
            else:       # phi_j(t0) = initial_importance w(x_j, y_j) at every view offset
                self.phi = np.empty(self.shape)
                self.phi[:] = float(params.initial_importance) * w
        else:
            if phi.shape != self.shape:
                raise ValueError(f"phi has shape {phi.shape}, the exact model {self.shape}")
            self.phi = np.array(phi, dtype=float)
        self.cell_volume = field.cell_volume
        self.sigma, self.delta = params.sigma, params.delta
        self.cutoff_radius = exact_cutoff_radius(params.sigma)
        self._origin = (float(field.xs[0]), float(field.ys[0]), params.target_cell_xy)
        self._total = float(self.phi.sum())     # kept up to date by decay()
        self._blocks: tuple[SquareGrid, Blocks] | None = None   # block_mass()'s, made once

    @classmethod
    def from_parameters(cls, p: MissionParameters) -> tuple["ExactImportance", dict]:
        model = cls(p)
        f = model.field
        J0 = (f.m * p.initial_importance * f.cell_volume if not p.importance_map
              else f.cell_volume * model._total)
        info = {"m": f.m, "l": f.m, "A": f.cell_volume, "J0": J0, "cells_outside": 0}
        return model, info

    def copy(self) -> "ExactImportance":
        return ExactImportance(self.params, self.phi)

    def objective(self) -> float:
        """J = sum_j phi_j A, eq. (3)."""
        return self._total * self.cell_volume

    def recount(self) -> float:
        """J summed afresh over every cell (decay() keeps it by subtraction)."""
        self._total = float(self.phi.sum())
        return self.objective()

    def objective_near(self, p: np.ndarray, radius: float) -> float:
        """Sum of phi_j A over the cells with |p - zeta(q_j)| < radius."""
        x0, y0, cell = self._origin
        return float(exact_sum_within(self.phi, x0, y0, cell, self.offsets,
                                      np.asarray(p, dtype=float), float(radius))) * self.cell_volume

    def _pass(self, positions: np.ndarray, only: int, rate: float) -> np.ndarray:
        x0, y0, cell = self._origin
        positions = np.ascontiguousarray(positions, dtype=float).reshape(-1, 2)
        finite = np.isfinite(positions).all(axis=1)
        sums = np.zeros((self.shape[0], len(positions), 4))
        removed = np.zeros(self.shape[0])
        if not finite.all():    # drones with unknown positions take no part
            if only >= 0 and not finite[only]:
                return np.zeros((len(positions), 4))
            keep = np.flatnonzero(finite)
            only = -1 if only < 0 else int(np.searchsorted(keep, only))
            sub = self._pass(positions[keep], only, rate)
            out = np.zeros((len(positions), 4))
            out[keep] = sub
            return out
        exact_pass(self.phi, x0, y0, cell, self.offsets, positions, int(only), self.sigma,
                   self.cutoff_radius, float(rate), sums, removed)
        self._total -= float(removed.sum())
        return sums.sum(axis=0)

    def partition_sums(self, positions: np.ndarray, i: int) -> tuple[float, float, float, float]:
        """Over V_i (cells whose monitoring position is nearest drone i), the sums
        (h phi, (zeta_x - p_x) h phi, (zeta_y - p_y) h phi, h^2 phi) of (5)."""
        return tuple(float(v) for v in self._pass(positions, int(i), 0.0)[int(i)])

    def team_sums(self, positions: np.ndarray, dt: float = 0.0) -> np.ndarray:
        """partition_sums for every drone, (n, 4), in one pass; with dt > 0 the same pass
        then decays phi over dt (sums from phi before the decay)."""
        if not dt >= 0:
            raise ValueError(f"dt = {dt!r}: must be >= 0 (phi never rises)")
        return self._pass(positions, -1, self.delta * dt)

    def cell_moments(self, positions: np.ndarray, covering: np.ndarray | None = None) -> np.ndarray:
        """Per drone, over its whole cell V_i of the partition among the covering drones
        (default all): (sum phi_j, sum phi_j zeta_x, sum phi_j zeta_y), shape (n, 3)."""
        positions = np.ascontiguousarray(positions, dtype=float).reshape(-1, 2)
        x0, y0, cell = self._origin
        return exact_cell_moments(self.phi, x0, y0, cell, self.offsets, positions,
                                  covering_mask(covering, len(positions)))

    def block_mass(self) -> tuple[Blocks, np.ndarray]:
        """phi compressed onto the squares of P (6) and summed over Blocks.of(P, sigma)."""
        if self._blocks is None:
            grid = SquareGrid.from_parameters(self.params)
            self._blocks = (grid, Blocks.of(grid, self.sigma))
        grid, blocks = self._blocks
        x0, y0, cell = self._origin
        return blocks, exact_block_mass(self.phi, x0, y0, cell, self.offsets, grid.x0, grid.y0,
                                        grid.cell, grid.nx, grid.ny, blocks.size)

    def covering_sums(self, positions: np.ndarray, covering: np.ndarray | None, dt: float) -> np.ndarray:
        """What each drone's controller needs, (n, 4): drone i's sums over its cell of the
        partition among the covering drones and i itself (DroneController.command's
        partition); then phi decays over dt with every drone, held ones included. One pass
        when every drone covers."""
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        n = len(positions)
        covering = np.ones(n, dtype=bool) if covering is None else np.asarray(covering, dtype=bool)
        if covering.all():
            return self.team_sums(positions, dt)
        sums = np.zeros((n, 4))
        team = np.flatnonzero(covering)
        if len(team):
            sums[team] = self._pass(positions[team], -1, 0.0)
        for i in np.flatnonzero(~covering):
            keep = np.flatnonzero(covering | (np.arange(n) == i))
            own = int(np.searchsorted(keep, i))
            sums[i] = self._pass(positions[keep], own, 0.0)[own]
        if dt > 0:
            self.decay(positions, dt)
        return sums

    def target_map(self) -> np.ndarray:
        """phi summed over every viewing offset at each target point, (nx, ny): what is
        left to photograph there."""
        return self.phi.sum(axis=0)

    def decay(self, positions: np.ndarray, dt: float) -> None:
        """phi_j <- phi_j exp(-delta dt max_i h(p_i, q_j)), (2) with the drones held over dt."""
        self.team_sums(positions, dt)

    def per_square(self, grid: SquareGrid | None = None) -> np.ndarray:
        """phi summed per square of the drone field (default: the parameters' P), (6)
        applied to the current phi."""
        f = self.field
        grid = grid or SquareGrid.from_parameters(self.params)
        nz, nh, nv = len(f.zs), len(f.ths_h), len(f.ths_v)
        five_d = self.phi.reshape(nz, nh, nv, len(f.xs), len(f.ys)).transpose(3, 4, 0, 1, 2)
        return compress_importance(f, grid, five_d).psi
