"""After-mission evaluation: every cell while cheap, a sample beyond; the sample's 95 %
interval holds the exact answer on the paper's case."""
import pytest

from angle_coverage_ros.analysis.evaluation import evaluation_for, trajectory_summary
from angle_coverage_ros.sim.mission import run_mission


def test_auto_keeps_the_paper_s_40_s_mission_exact_and_samples_beyond(paper):
    assert evaluation_for(paper, 401) == "exact"          # m = 1.5e7 cells, 401 rows
    assert evaluation_for(paper, 801) == "sampled"        # the 80 s mission: 1.2e10 cell-steps
    big = paper.replace(field_x_range=[-7.5, 7.5], field_y_range=[-7.5, 7.5],
                        target_x_range=[-6.5, 6.5], target_y_range=[-6.5, 6.5])
    assert evaluation_for(big, 2) == "sampled"            # phi alone would take 5 GB
    assert evaluation_for(paper, 801, "exact") == "exact"
    assert evaluation_for(paper, 2, "sampled") == "sampled"
    with pytest.raises(ValueError, match="evaluation 'fast'"):
        evaluation_for(paper, 2, "fast")


def test_sampled_summary_holds_the_exact_one_within_its_interval(paper):
    short = paper.replace(duration=8.0)
    rec, info = run_mission(short)
    exact = trajectory_summary(short, rec, info["J0"], "exact")
    J_phi_exact = rec.J_phi.copy()
    sampled = trajectory_summary(short, rec, info["J0"], "sampled")
    assert exact["evaluation"] == "exact" and sampled["evaluation"] == "sampled"
    assert sampled["evaluation_sample_size"] == 100_000 and sampled["evaluation_seed"] == 0
    assert abs(sampled["C_final"] - exact["C_final"]) <= sampled["C_final_half_width"]
    assert abs(sampled["J_phi_final"] - J_phi_exact[-1]) <= sampled["J_phi_final_half_width"]
    assert 0 < sampled["C_final_half_width"] < 0.005
