"""Controllers to compare against: the angle-unaware coverage controller of the paper's [16].

It is the same QP controller, but its importance lives on the ground plane only: one cell per
(x, y) square of the target box, initially uniform, seen best from straight above
(zeta = (x, y)). Cells keep the virtual field's volume A, so the ground plane holds
1 / (nz nh nv) of the 5-D field's mass J0; gamma is scaled by the same ratio so that
I_i >= gamma asks for the same share of the mass per drone as in the angle-aware case.
"""
from __future__ import annotations

import numpy as np

from .controller import DroneController
from .field import SquareGrid, VirtualField
from .importance import ImportanceGrid
from .parameters import MissionParameters, cell_count


def ground_plane_importance(p: MissionParameters) -> tuple[ImportanceGrid, float]:
    """The angle-unaware importance and its gamma."""
    field = VirtualField.from_parameters(p)
    (x0, x1), (y0, y1) = p.target_x_range, p.target_y_range
    grid = SquareGrid(x0, y0, p.target_cell_xy, cell_count(x0, x1, p.target_cell_xy),
                      cell_count(y0, y1, p.target_cell_xy))
    psi = np.full(grid.shape, p.initial_importance)
    share = grid.l / field.m
    return ImportanceGrid(grid, psi, field.cell_volume, p.sigma, p.delta), p.gamma * share


def angle_unaware_controller(p: MissionParameters) -> tuple[ImportanceGrid, DroneController]:
    importance, gamma = ground_plane_importance(p)
    ctl = DroneController.from_parameters(p)
    return importance, DroneController(ctl.qp, gamma, ctl.a)
