"""Controllers to compare against: the angle-unaware coverage controller of the paper's [16].

It is the same QP controller, but its importance lives on the ground plane only: one cell per
(x, y) square of the target box, initially uniform, seen best from straight above
(zeta = (x, y)). Each ground cell weighs nz nh nv = m / l_ground cells of volume A, so the
ground plane carries the 5-D field's whole mass J0 and gamma needs no rescaling (gamma scales
with the total mass, whose ratio is 1). With unit weight instead (mass J0 / 1500) gamma would
have to be divided by 1500, and the QP's terms would be 1500 times smaller against the same
epsilon: the drones then barely move (0.007 m in the paper's 40 s).
"""
from __future__ import annotations

import numpy as np

from angle_coverage_ros.control.angle_aware import DroneController
from angle_coverage_ros.core.field import SquareGrid, VirtualField
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.parameters import MissionParameters, cell_count, load_importance_map


def ground_plane_importance(p: MissionParameters) -> tuple[ImportanceGrid, float]:
    """The angle-unaware importance and its gamma."""
    field = VirtualField.from_parameters(p)
    (x0, x1), (y0, y1) = p.target_x_range, p.target_y_range
    grid = SquareGrid(x0, y0, p.target_cell_xy, cell_count(x0, x1, p.target_cell_xy),
                      cell_count(y0, y1, p.target_cell_xy))
    w = load_importance_map(p)
    psi = np.full(grid.shape, p.initial_importance) if w is None else p.initial_importance * w
    weight = field.m / grid.l
    return ImportanceGrid(grid, psi, field.cell_volume * weight, p.sigma, p.delta), p.gamma


def angle_unaware_controller(p: MissionParameters) -> tuple[ImportanceGrid, DroneController]:
    importance, gamma = ground_plane_importance(p)
    ctl = DroneController.from_parameters(p)
    return importance, DroneController(ctl.qp, gamma, ctl.a)


class AngleUnawareController:
    """TeamController: the paper's QP controller reading the ground-plane importance, which it
    decays along the flown positions itself; the mission's (angle-aware) importance is decayed
    too, so that it measures this controller like every other."""

    def __init__(self, p: MissionParameters):
        self.ground, self.controller = angle_unaware_controller(p)

    def step(self, importance, positions: np.ndarray, dt: float, covering=None) -> list:
        out = self.controller.team_commands(self.ground, positions, 0.0, covering)
        if dt:
            importance.decay(positions, dt)
            self.ground.decay(positions, dt)
        return out
