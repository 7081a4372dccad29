"""The angle-unaware baseline (control/angle_unaware.py): the paper's [16]."""
import numpy as np
import pytest

from angle_coverage_ros.analysis.metrics import pair_distances
from angle_coverage_ros.analysis.reference import reference_decay, reference_qp, reference_terms
from angle_coverage_ros.sim.mission import run_mission
from support import DISTANCE_SLACK


def test_angle_unaware_baseline_keeps_the_safety_rows(paper):
    rec, info = run_mission(paper, controller="angle_unaware")
    assert info["controller"] == "angle_unaware"
    assert info["J0"] == pytest.approx(6.57974, rel=1e-5)    # J is the angle-aware objective
    assert pair_distances(rec.positions).min() >= paper.collision_distance - DISTANCE_SLACK


def test_angle_unaware_baseline_flies_the_papers_qp_on_the_ground_plane(paper):
    """Its first steps are the paper's QP (8) over a ground plane written here by hand: one
    square per target x-y cell, uniform, its squares weighing the 5-D field's whole mass
    J0 (the paper's 6.57974) between them, seen from straight above (brute force over every square,
    quadprog), and the ground plane decayed along the flown positions."""
    steps = 5
    rec, info = run_mission(paper.replace(duration=steps * paper.dt), controller="angle_unaware")
    (x0, x1), (y0, y1), c = paper.target_x_range, paper.target_y_range, paper.target_cell_xy
    xs = np.arange(x0 + c / 2, x1, c)
    ys = np.arange(y0 + c / 2, y1, c)
    centres = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1)
    psi = np.full(centres.shape[:2], paper.initial_importance)
    assert info["J0"] == pytest.approx(6.57974, rel=1e-5)
    A = info["J0"] / psi.sum()              # the ground plane carries J0
    pos = np.array(paper.initial_positions_array(), dtype=float)
    for k in range(steps):
        np.testing.assert_allclose(rec.positions[k], pos, rtol=0, atol=1e-9)
        u = np.array([reference_qp(*reference_terms(psi, centres, pos, i, paper, A)[:2], pos, i,
                                   paper, solver="quadprog") for i in range(paper.n)])
        psi = reference_decay(psi, centres, pos, paper, paper.dt)
        pos = pos + paper.dt * u
    np.testing.assert_allclose(rec.positions[steps], pos, rtol=0, atol=1e-9)
