"""Metrics and the summary on hand-built records with answers known by hand, and phi along
a trajectory against the closed-form decay."""
import numpy as np
import pytest

from angle_coverage_ros.analysis.metrics import wall_distances
from angle_coverage_ros.analysis.summary import build_summary
from angle_coverage_ros.core.parameters import MissionParameters


def hand_built_flight():
    """3.2 s at dt = 0.1 s of a record with known answers: drone 1 walks the square
    [-1.2, -0.8]^2 once at 0.5 m/s (1.6 m, 0.3 m from the walls), drone 2 goes once round
    the 32-gon inscribed in the circle of radius 0.3 about (1.0, 0.0) (2 N R sin(pi / N) m,
    a vertex at (1.3, 0.0): 0.2 m from the wall x = 1.5), drone 3 hovers at the origin
    (0.7 m from drone 2's vertex at (0.7, 0.0)); J = J0 exp(-t / 1 s)."""
    from angle_coverage_ros.analysis.record import MissionRecord
    t = np.round(np.arange(33) * 0.1, 12)
    side = np.arange(8) * 0.05
    square = np.concatenate([np.column_stack([-1.2 + side, np.full(8, -1.2)]),
                             np.column_stack([np.full(8, -0.8), -1.2 + side]),
                             np.column_stack([-0.8 - side, np.full(8, -0.8)]),
                             np.column_stack([np.full(8, -1.2), -0.8 - side]),
                             [[-1.2, -1.2]]])
    a = 2 * np.pi * np.arange(33) / 32
    circle = np.column_stack([1.0 + 0.3 * np.cos(a), 0.3 * np.sin(a)])
    positions = np.stack([square, circle, np.zeros((33, 2))], axis=1)
    commands = np.zeros_like(positions)
    commands[:-1] = np.diff(positions, axis=0) / 0.1
    speed1 = np.linalg.norm(commands[:, 0], axis=1)
    J0 = 6.0
    rec = MissionRecord(t, J0 * np.exp(-t), 1.0 - 2.0 * speed1, positions, commands,
                        np.full(33, 0.002))
    info = {"m": 100, "l": 10, "A": 0.06, "J0": J0, "cells_outside": 0, "losses": []}
    return rec, info


def test_summary_of_a_hand_built_flight():
    rec, info = hand_built_flight()
    p = MissionParameters()
    s = build_summary(rec, info, p.replace(duration=3.2, dt=0.1, solver="daqp"), evaluation=None)
    # J = J0 exp(-t): first grid time with exp(-t) <= 0.1 (t >= ln 10 = 2.303) and <= 0.05
    # (t >= ln 20 = 2.996)
    assert s["t_J_0.1"] == pytest.approx(2.4) and s["t_J_0.05"] == pytest.approx(3.0)
    assert s["t_J_0.02"] is None                     # ln 50 = 3.91 s: after the 3.2 s flown
    assert s["J_final_over_J0"] == pytest.approx(np.exp(-3.2), rel=1e-12)
    np.testing.assert_allclose(s["distance_flown"], [1.6, 2 * 32 * 0.3 * np.sin(np.pi / 32), 0.0],
                               rtol=1e-12, atol=1e-15)
    assert s["min_pair_distance"] == pytest.approx(0.7, rel=1e-12)
    assert s["min_wall_distance"] == pytest.approx(0.2, rel=1e-12)
    assert s["corr_u1_Jnear"] == pytest.approx(-1.0, rel=1e-12)     # J_near = 1 - 2 |u1|
    assert s["steps"] == 32 and s["n"] == 3
    assert s["mean_step_ms"] == pytest.approx(2.0, rel=1e-12)


def test_wall_distance_is_signed_and_to_the_nearest_wall():
    """P = [-1.5, 1.5]^2: distances by hand, negative outside P."""
    p = MissionParameters()
    pts = np.array([[[0.0, 0.0], [1.2, -0.4], [-1.5, 0.3], [1.6, 0.0], [-1.7, 1.9]]])
    np.testing.assert_allclose(wall_distances(pts, p), [[1.5, 0.3, 0.0, -0.1, -0.4]],
                               rtol=0, atol=1e-15)
    # one lone drone: no pair, and the summary says so
    rec, info = hand_built_flight()
    rec.positions, rec.commands = rec.positions[:, :1], rec.commands[:, :1]
    s = build_summary(rec, info, p.replace(initial_positions=(0.0, 0.0), duration=3.2, dt=0.1, solver="daqp"), evaluation=None)
    assert s["min_pair_distance"] is None and s["min_wall_distance"] == pytest.approx(0.3)


def test_phi_along_a_trajectory_is_the_exact_decay():
    from angle_coverage_ros.core.field import monitoring_position
    from angle_coverage_ros.analysis.angle_maps import angle_cells, phi_along_trajectory
    q = angle_cells((0.1, -0.2, 0.0), np.array([-1.0, 0.5]), np.array([1.2, 1.5])).reshape(-1, 5)
    hold = np.array([[0.15, -0.1], [1.4, 1.4]])             # drone 2 far away
    steps = np.repeat(hold[None], 11, axis=0)               # held for 10 steps of 0.1 s
    phi = phi_along_trajectory(q, steps, 0.1, 0.1, 5.0, 1.0)
    h = np.exp(-((monitoring_position(q, 1.0) - hold[0]) ** 2).sum(-1) / (2 * 0.1 ** 2))
    np.testing.assert_allclose(phi, np.exp(-5.0 * 1.0 * h), rtol=1e-12)
