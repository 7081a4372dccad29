"""The importance a mission integrates, behind one protocol: ImportanceGrid (psi on the
squares of P, the paper's compression (6)) and ExactImportance (phi on every cell of the
virtual field) both implement ImportanceModel, and importance_model() makes the one that
coverage.model names."""
from __future__ import annotations

from typing import Protocol

import numpy as np

from angle_coverage_ros.core.blocks import Blocks
from angle_coverage_ros.core.exact import ExactImportance
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.field import check_target_seen
from angle_coverage_ros.core.parameters import MissionParameters, check_memory


class ImportanceModel(Protocol):
    sigma: float

    def objective(self) -> float:
        """J (4) of the current importance."""

    def objective_near(self, p: np.ndarray, radius: float) -> float:
        """The part of J within `radius` of p (J_near of Fig. 3b)."""

    def partition_sums(self, positions: np.ndarray, i: int) -> tuple[float, float, float, float]:
        """Drone i's sums of (5) over its cell of the partition: (s, sx, sy, I)."""

    def team_sums(self, positions: np.ndarray, dt: float = 0.0) -> np.ndarray:
        """Every drone's sums, (n, 4); with dt > 0 then decayed over dt in the same pass."""

    def covering_sums(self, positions: np.ndarray, covering: np.ndarray | None,
                      dt: float) -> np.ndarray:
        """Each drone's sums over its cell among the covering drones and itself, (n, 4); then
        decayed over dt with every drone (what the importance node sends as /coverage_sums)."""

    def cell_moments(self, positions: np.ndarray, covering: np.ndarray | None = None) -> np.ndarray:
        """Each drone's (mass, mass x, mass y) over its cell, (n, 3)."""

    def block_mass(self) -> tuple[Blocks, np.ndarray]:
        """The importance gathered on blocks about sigma wide."""

    def per_square(self) -> np.ndarray:
        """The importance on the squares of P (psi; the exact model compresses phi by (6))."""

    def decay(self, positions: np.ndarray, dt: float) -> None:
        """(2) over dt with the drones held at positions."""

    def copy(self) -> "ImportanceModel":
        ...


def importance_model(params: MissionParameters) -> tuple[ImportanceModel, dict]:
    """The model coverage.model chooses ("compressed": psi; "exact": phi), and facts about
    the field (m, l, A, J0, cells_outside)."""
    if params.model == "exact":
        return ExactImportance.from_parameters(params)
    return ImportanceGrid.from_parameters(params)


def check_mission(p: MissionParameters, per_step: int = 0) -> None:
    """What every command checks before any work, beyond the file's own values: that the
    mission fits in memory (check_memory) and that a drone can see its target at all
    (check_target_seen); ParameterError naming the key otherwise."""
    check_memory(p, per_step=per_step)
    check_target_seen(p)
