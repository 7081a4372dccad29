"""What both importance models (core/importance.py, core/exact.py) share about the drone
field: blocks of squares about sigma wide (where coverage.nominal "rich" and "ahead" look), the radius
beyond which h is negligible, and which drones take part in the partition."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from angle_coverage_ros.core.field import SquareGrid
from angle_coverage_ros.core.parameters import H_CUTOFF


def cutoff_radius(sigma: float, h_min: float = H_CUTOFF) -> float:
    """Distance beyond which h (or hbar) < h_min."""
    return sigma * math.sqrt(2.0 * math.log(1.0 / h_min))


@dataclass(frozen=True)
class Blocks:
    """The squares of P grouped size x size (about sigma wide): where coverage.nominal
    "rich" and "ahead" look for importance. cx, cy: the blocks' centres; the last row and column of
    blocks may hold fewer squares."""

    cx: np.ndarray
    cy: np.ndarray
    cell: float
    size: int

    @classmethod
    def of(cls, grid: SquareGrid, sigma: float) -> "Blocks":
        size = max(1, int(sigma / grid.cell + 1e-9))

        def centres(origin, n):
            starts = np.arange(0, n, size)
            return origin + grid.cell * (starts + 0.5 * np.minimum(size, n - starts))
        return cls(centres(grid.x0, grid.nx), centres(grid.y0, grid.ny), size * grid.cell, size)


def covering_mask(covering, n: int) -> np.ndarray:
    """Which drones take part in the partition, as a bool array (None: all)."""
    if covering is None:
        return np.ones(n, dtype=np.bool_)
    return np.ascontiguousarray(covering, dtype=np.bool_).reshape(n)
