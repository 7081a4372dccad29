"""The animation's psi (analysis/frames.py): replaying the decay along the recorded positions
gives the straightforward decay (2) of psi over every square, and the psi the mission itself
recorded at Fig. 2's snapshot times."""
import numpy as np

from angle_coverage_ros.analysis.frames import psi_frames
from angle_coverage_ros.analysis.reference import reference_decay
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.sim.mission import run_mission


def test_replayed_psi_is_the_missions_own_at_every_snapshot(paper):
    rec, _ = run_mission(paper, duration=2.0)
    steps, frames = psi_frames(rec, paper, period=0.5)
    assert steps.tolist() == [0, 5, 10, 15, 20]
    assert sorted(rec.psi_snapshots) == [0.0, 0.5, 1.0, 1.5, 2.0]      # the same steps
    grid, _ = ImportanceGrid.from_parameters(paper)
    psi, centres, want = grid.psi.copy(), grid.grid.centres(), {}
    for k in range(steps[-1] + 1):
        want[k] = psi
        psi = reference_decay(psi, centres, rec.positions[k], paper, paper.dt)
    for k, frame in zip(steps, frames):
        np.testing.assert_allclose(frame, want[k], rtol=1e-11, atol=1e-300)
        np.testing.assert_allclose(frame, rec.psi_snapshots[float(rec.t[k])], rtol=1e-12, atol=0)
    assert frames[-1].sum() < 0.99 * frames[0].sum()                   # it did decay


def test_the_last_step_is_a_frame_even_off_the_period(paper):
    rec, _ = run_mission(paper, duration=0.7)
    steps, frames = psi_frames(rec, paper, period=0.5)
    assert steps.tolist() == [0, 5, 7] and len(frames) == 3
