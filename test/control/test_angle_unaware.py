"""The angle-unaware baseline (control/angle_unaware.py): the paper's [16]."""
import numpy as np
import pytest

from angle_coverage_ros.analysis.metrics import pair_distances
from angle_coverage_ros.sim.mission import run_mission


def test_angle_unaware_baseline_keeps_the_safety_rows(paper):
    rec, info = run_mission(paper, controller="angle_unaware")
    assert info["controller"] == "angle_unaware"
    assert info["J0"] == pytest.approx(6.57974, rel=1e-5)    # J is the angle-aware objective
    assert np.all(np.diff(rec.J) <= 0)
    assert pair_distances(rec.positions).min() >= paper.collision_distance - 1e-3
