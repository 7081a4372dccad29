"""The compressed importance index psi on the drone-field grid and its exact decay."""
from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from angle_coverage_ros.core.field import (SquareGrid, VirtualField, compress_importance,
                                           compress_target_map)
from angle_coverage_ros.core.kernels import (accumulate_hmax, block_sums, cell_moments,
                                             partition_window_sums, scale_at, spend_touched,
                                             team_window_sums)
from angle_coverage_ros.core.blocks import Blocks, covering_mask, cutoff_radius
from angle_coverage_ros.core.parameters import MissionParameters, load_importance_map


# exp(-x) rounds to 1.0 for 0 <= x <= 2^-54 (half an ulp below 1.0); half of that leaves
# room for the rounding of the threshold h <= UNIT_ROUNDING / (delta dt) itself
UNIT_ROUNDING = 2.0 ** -55
CONCURRENT_TEAM = 8      # from this many drones, team_sums finds sums and decay concurrently
_WORKER: ThreadPoolExecutor | None = None


def _worker() -> ThreadPoolExecutor:
    global _WORKER
    if _WORKER is None:
        _WORKER = ThreadPoolExecutor(max_workers=1, thread_name_prefix="team-sums")
    return _WORKER


class ImportanceGrid:
    """psi_k over the squares of P with J = A sum psi_k (Section V-A)."""

    def __init__(self, grid: SquareGrid, psi: np.ndarray, cell_volume: float, sigma: float,
                 delta: float):
        psi = np.array(psi, dtype=float)
        if psi.shape != grid.shape:
            raise ValueError(f"psi has shape {psi.shape}, the grid {grid.shape}")
        if not np.all(np.isfinite(psi)) or np.any(psi < 0):
            raise ValueError("psi must be finite and >= 0")
        self.grid, self.psi = grid, psi
        self.cell_volume, self.sigma, self.delta = cell_volume, sigma, delta
        self._radius = cutoff_radius(sigma)
        self._hmax = np.zeros(grid.shape)   # scratch for decay(), zero between calls
        self._touched = np.empty(0, dtype=np.int64)   # scratch for decay(): lifted squares
        self._blocks: Blocks | None = None

    @classmethod
    def from_parameters(cls, p: MissionParameters) -> tuple["ImportanceGrid", dict]:
        """Compress phi(t0) onto the grid; also return facts about the compression.
        With target.importance_map, phi_j(t0) = initial_importance w(x_j, y_j) and
        cells_outside counts the cells of positive weight seen only from outside P."""
        field, grid = VirtualField.from_parameters(p), SquareGrid.from_parameters(p)
        w = load_importance_map(p)
        if w is None:
            comp = compress_importance(field, grid, p.initial_importance)
            J0 = field.m * p.initial_importance * field.cell_volume
        else:
            phi0 = p.initial_importance * w
            comp = compress_target_map(field, grid, phi0)
            J0 = field.cell_volume * (field.m // phi0.size) * float(phi0.sum())
        info = {"m": field.m, "l": grid.l, "A": field.cell_volume, "J0": J0,
                "cells_outside": comp.cells_outside}
        return cls(grid, comp.psi, field.cell_volume, p.sigma, p.delta), info

    @property
    def cutoff_radius(self) -> float:
        return self._radius

    def copy(self) -> "ImportanceGrid":
        return ImportanceGrid(self.grid, self.psi, self.cell_volume, self.sigma, self.delta)

    def objective(self) -> float:
        """J ~ sum_k psi_k A."""
        return float(self.psi.sum()) * self.cell_volume

    def objective_near(self, p: np.ndarray, radius: float) -> float:
        """Sum of psi_k A over the squares with |p - chi_k| < radius (J_near of Fig. 3b)."""
        g = self.grid
        a0 = max(0, math.floor((p[0] - radius - g.x0) / g.cell))
        a1 = min(g.nx, math.ceil((p[0] + radius - g.x0) / g.cell) + 1)
        b0 = max(0, math.floor((p[1] - radius - g.y0) / g.cell))
        b1 = min(g.ny, math.ceil((p[1] + radius - g.y0) / g.cell) + 1)
        if a0 >= a1 or b0 >= b1:
            return 0.0
        dx, dy = g.cx[a0:a1] - p[0], g.cy[b0:b1] - p[1]
        inside = np.add.outer(dx * dx, dy * dy) < radius * radius
        return float(self.psi[a0:a1, b0:b1][inside].sum()) * self.cell_volume

    def partition_sums(self, positions: np.ndarray, i: int) -> tuple[float, float, float, float]:
        """Over Vbar_i, (sum hbar psi, sum (chi_x - p_x) hbar psi, sum (chi_y - p_y) hbar psi,
        sum hbar^2 psi): what (7) needs. Only squares with hbar >= H_CUTOFF enter; the rest
        change xi by less than H_CUTOFF delta (1 + a) J. Drones farther than 2 sqrt(2) times
        the cutoff radius cannot own a square of drone i's window and are not compared."""
        g = self.grid
        return partition_window_sums(self.psi, g.x0, g.y0, g.cell,
                                     np.ascontiguousarray(positions, dtype=float).reshape(-1, 2),
                                     int(i), self.sigma, self._radius,
                                     2.0 * math.sqrt(2.0) * self._radius)[:4]

    def cell_moments(self, positions: np.ndarray, covering: np.ndarray | None = None) -> np.ndarray:
        """Per drone, over its whole cell of the partition among the covering drones
        (default all): (sum psi_k, sum psi_k chi_x, sum psi_k chi_y), shape (n, 3)."""
        positions = np.ascontiguousarray(positions, dtype=float).reshape(-1, 2)
        covering = covering_mask(covering, len(positions))
        g = self.grid
        return cell_moments(self.psi, g.x0, g.y0, g.cell, positions, covering)

    def block_mass(self) -> tuple[Blocks, np.ndarray]:
        """psi summed over Blocks.of(grid, sigma)."""
        if self._blocks is None:
            self._blocks = Blocks.of(self.grid, self.sigma)
        return self._blocks, block_sums(self.psi, self._blocks.size)

    def team_sums(self, positions: np.ndarray, dt: float = 0.0) -> np.ndarray:
        """partition_sums of every drone, (n, 4); then, with dt > 0, decay over dt."""
        positions = np.ascontiguousarray(positions, dtype=float).reshape(-1, 2)
        g = self.grid
        args = (self.psi, g.x0, g.y0, g.cell, positions, self.sigma, self._radius,
                2.0 * math.sqrt(2.0) * self._radius)
        if not dt > 0:
            return team_window_sums(*args)
        if len(positions) < CONCURRENT_TEAM:
            sums = team_window_sums(*args)
            self.decay(positions, dt)
            return sums
        # Large teams: the sums read psi while the decay's factors are found (they read only
        # the positions), each compiled loop without the GIL; psi changes after both.
        pending = _worker().submit(team_window_sums, *args)
        index, factors = self._decay_factors(positions, dt)
        sums = pending.result()
        scale_at(self._flat_psi(), index, factors)
        return sums

    def covering_sums(self, positions: np.ndarray, covering: np.ndarray | None, dt: float) -> np.ndarray:
        """What each drone's controller needs, (n, 4): drone i's partition_sums over its cell
        of the partition among the covering drones and i itself (DroneController.command's
        partition), the drones without a finite position taking no part (their row 0); then
        psi decays over dt with every drone. The importance node sends these instead of psi
        (ros.controller_input sums)."""
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        n = len(positions)
        known = np.isfinite(positions).all(axis=1)
        covering = np.ones(n, dtype=bool) if covering is None else np.asarray(covering, dtype=bool)
        if covering.all() and known.all():
            return self.team_sums(positions, dt)
        sums = np.zeros((n, 4))
        for i in np.flatnonzero(known):
            keep = covering & known
            keep[i] = True
            sums[i] = self.partition_sums(positions[keep], int(np.count_nonzero(keep[:i])))
        if dt > 0:
            self.decay(positions, dt)
        return sums

    def per_square(self) -> np.ndarray:
        """psi on the squares of P (a copy)."""
        return self.psi.copy()

    def decay(self, positions: np.ndarray, dt: float) -> None:
        """psi_k <- psi_k exp(-delta dt max_i hbar(p_i, chi_k)): (2) integrated exactly with
        the drones held at `positions` over dt. Drones with non-finite positions are ignored.

        Squares outside every window have delta dt hbar < 2^-54 (H_CUTOFF and the bound on
        delta dt), so exp(-delta dt hbar) rounds to 1.0 there and skipping them is exact.
        For the same reason the squares of a window where delta dt hbar <= 2^-55 (its corners
        and rim) are skipped too. Each square of the union of the windows decays once, with
        hmax the max over every drone.
        """
        if not dt >= 0:
            raise ValueError(f"dt = {dt!r}: must be >= 0 (psi never rises)")
        index, factors = self._decay_factors(positions, dt)
        scale_at(self._flat_psi(), index, factors)

    def _flat_psi(self) -> np.ndarray:
        """psi as one flat view to write through (psi made C-contiguous first if a caller
        set it to another layout: a reshape would then copy and the decay be lost)."""
        if not (self.psi.flags.c_contiguous and self.psi.flags.writeable):
            self.psi = np.ascontiguousarray(self.psi, dtype=float).copy()
        return self.psi.reshape(-1)

    def _decay_factors(self, positions: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The flat indices of the squares decay() changes and their factors
        exp(-delta dt hmax); psi is not touched."""
        g = self.grid
        positions = np.ascontiguousarray(positions, dtype=float).reshape(-1, 2)
        side = 2 * int(self._radius / g.cell) + 3      # a window's squares along x or y, at most
        if len(self._touched) < len(positions) * side * side:
            self._touched = np.empty(len(positions) * side * side, dtype=np.int64)
        rate = self.delta * dt
        _, k = accumulate_hmax(self._hmax, g.x0, g.y0, g.cell, positions, self.sigma,
                               self._radius, self._touched,
                               UNIT_ROUNDING / rate if rate > 0 else math.inf)
        index, values = self._touched[:k], np.empty(k)
        spend_touched(self._hmax, index, -self.delta * dt, values)
        return index, np.exp(values, out=values)
