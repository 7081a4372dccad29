import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.analysis.metrics import pair_distances, wall_distances
from angle_coverage_ros.analysis.summary import build_summary
from angle_coverage_ros.sim.mission import run_mission
from support import DISTANCE_SLACK, assert_report


@pytest.fixture(scope="module")
def paper_run(paper):
    rec, info = run_mission(paper, duration=40.0)
    return rec, info, build_summary(rec, info, paper, evaluation=None)


def test_objective_never_rises_and_falls_far(paper_run):
    rec, info, s = paper_run
    assert rec.J[0] == pytest.approx(info["J0"], rel=1e-12)
    assert np.all(np.diff(rec.J) <= 0.0)
    assert rec.J[-1] / rec.J[0] < 0.1       # well below the 0.2 the paper's Fig. 3a shows
    assert s["J_final"] == rec.J[-1]


def test_speed_falls_where_importance_is_high(paper_run):
    assert paper_run[2]["corr_u1_Jnear"] < -0.5


def test_no_two_drones_closer_than_d_ca(paper_run, paper):
    rec, _, s = paper_run
    assert pair_distances(rec.positions).min() >= paper.collision_distance - DISTANCE_SLACK
    assert s["qp_fallbacks"] == 0


def test_commands_stay_in_the_box(paper_run):
    u = paper_run[0].commands
    assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= 0.5 + 1e-12)


def test_paper_nearest_only_rows_let_drones_closer(paper, paper_run):
    """The paper's (8) constrains only the nearest drone: on its own case two drones then come
    closer than d_ca (docs/design.md section 4); one row per neighbour (the default) keeps them apart."""
    rec, _ = run_mission(paper.replace(collision_mode="nearest"))
    assert pair_distances(rec.positions).min() < paper.collision_distance - 0.01
    assert pair_distances(paper_run[0].positions).min() >= paper.collision_distance - DISTANCE_SLACK


def test_crowded_start_keeps_distance():
    crowded = MissionParameters(initial_positions=(0.0, 0.0, 0.6, 0.0, 0.3, 0.52, -0.3, 0.52,
                                                   -0.6, 0.0, 0.3, -0.52), duration=20.0)
    rec, _ = run_mission(crowded)
    assert pair_distances(rec.positions).min() >= crowded.collision_distance - DISTANCE_SLACK
    assert rec.fallbacks == 0


def test_cli_writes_summary_and_timeseries(tmp_path):
    """--no-report: the summary and the time series, nothing else."""
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.sim.cli", "--config",
                           str(default_config()), "--duration", "2", "--dt", "0.1", "--solver",
                           "daqp", "--out", str(out), "--no-report"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "[sim] t =" in proc.stderr           # progress line
    # then the exact pass along the trajectory, with its own progress
    assert "[sim] C(t) and J_phi(t) along the flown trajectory, on all 15000000 cells" in proc.stderr
    assert "[sim] t =    2.0 / 2 s  C = 0.0" in proc.stderr
    assert sorted(p.name for p in out.glob("[!.]*")) == ["summary.json", "timeseries.csv"]
    s = json.loads((out / "summary.json").read_text())
    for key in ("m", "l", "A", "J0", "J_final", "duration", "dt", "n", "min_pair_distance",
                "corr_u1_Jnear", "mean_step_ms", "solver", "t_J_0.1", "t_J_0.05", "C_final",
                "t_C_0.9", "t_C_0.95", "distance_flown", "J_phi_final", "max_abs_J_error",
                "max_abs_J_error_over_J0", "model"):
        assert key in s, key
    assert s["solver"] == "daqp" and s["duration"] == 2.0 and s["n"] == 3
    rows = list(csv.reader((out / "timeseries.csv").open()))
    assert rows[0][:9] == ["t", "J", "J_near", "u1_norm", "J_phi", "x1", "y1", "ux1", "uy1"]
    assert len(rows[0]) == 5 + 4 * 3
    assert float(rows[-1][4]) == pytest.approx(s["J_phi_final"], rel=1e-15)
    assert len(rows) == 1 + 21
    assert float(rows[-1][1]) == pytest.approx(s["J_final"], rel=1e-15)


def test_cli_refuses_a_bad_parameter(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(default_config().read_text().replace("sigma: 0.1", "sigma: -0.1"))
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.sim.cli", "--config", str(bad),
                           "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "'coverage.sigma'" in proc.stderr and "must be > 0" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_cli_writes_figures_and_report(tmp_path, paper):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.sim.cli", "--duration", "10",
                           "--out", str(out), "--quiet"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert_report(out, json.loads((out / "summary.json").read_text()))
    # beside it, flown from the same start: the fast controller and the lawnmower
    from angle_coverage_ros.experiments.compare import fast_variant
    text = (out / "report.md").read_text()
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ")[1:]
            for line in text[text.index("## Beside"):].splitlines() if line.startswith("| ")}
    assert list(rows) == ["controller", "paper's (7)/(8): this run", "fast (nominal ahead)",
                          "lawnmower"]
    fast, info = run_mission(fast_variant(paper), duration=10.0)
    lawn, _ = run_mission(paper, duration=10.0, controller="lawnmower")
    assert rows["fast (nominal ahead)"][0] == f"{fast.J[-1] / info['J0']:.4f}"
    assert rows["lawnmower"][0] == f"{lawn.J[-1] / info['J0']:.4f}"


def test_fig4_claim_proposed_sees_more_angles_than_angle_unaware(paper_run, paper):
    """At t = 40 s the proposed controller leaves less importance over the viewing-angle cells
    of the paper's three points (all 900 of them) than the angle-unaware controller of [16],
    and in particular at (0.7, 0.7, 0), the point the paper names."""
    from angle_coverage_ros.analysis.angle_maps import angle_maps
    baseline, _ = run_mission(paper, controller="angle_unaware")
    maps = angle_maps({"proposed": paper_run[0], "unaware": baseline}, paper)
    assert all(m.shape == (60, 5) for m in maps.phi["proposed"])
    assert sum(m.sum() for m in maps.phi["proposed"]) < sum(m.sum() for m in maps.phi["unaware"])
    assert maps.mean["proposed"][2] < maps.mean["unaware"][2]
    # 60 horizontal cells of 6 degrees over -180..180, 5 vertical ones over 60..90
    assert maps.extent_deg == pytest.approx((-180.0, 180.0, 60.0, 90.0))


def test_angle_coverage_and_compression_error_of_the_paper_mission(paper_run, paper):
    """Along the paper's trajectory: C rises to most cells, and the compressed J_psi stays
    within 1 % of J0 of the exact J_phi at every step (the fidelity goal); the exact pass's
    J_phi(t) and C(40) lie within two 95 % half-widths of a sample of 1e5 cells, each cell's
    exposure summed on its own (seeded, so the same every run)."""
    from angle_coverage_ros.analysis.evaluation import trajectory_summary
    from angle_coverage_ros.analysis.sampled import sampled_exact_along
    rec, info, _ = paper_run
    s = trajectory_summary(paper, rec, info["J0"])
    J_phi = rec.J_phi
    assert J_phi[0] == pytest.approx(6.57974, rel=1e-5)
    sample = sampled_exact_along(paper, rec.positions, sample_size=100_000)
    assert np.all(np.abs(sample.J_phi - J_phi) <= 2 * sample.J_phi_half_width + 1e-12 * J_phi)
    assert abs(sample.C[-1] - s["C_final"]) <= 2 * sample.C_half_width[-1]
    assert 0 < s["max_abs_J_error_over_J0"] < 0.01
    assert s["C_final"] > 0.8
    # no flight beats the exposure bound (docs/design.md section 7)
    from angle_coverage_ros.analysis.sampled import exposure_bound
    bound = exposure_bound(paper)
    reached = np.flatnonzero(J_phi <= 0.1 * info["J0"])
    assert len(reached) and rec.t[reached[0]] >= bound.t_J(0.1)
    assert np.all(rec.J / info["J0"] >= bound.J_floor(rec.t) * (1 - 1e-12))   # at every step
    assert s["t_C_0.9"] is None or s["t_C_0.9"] >= bound.t_C(0.9)


def test_the_exact_model_flies_the_mission(paper):
    """coverage.model: exact, offline, for 3 s: J along the first second equals a census of
    every cell (the sampled estimate's own kernel, each cell's exposure summed on its own)
    to rounding, nothing collides."""
    from angle_coverage_ros.analysis.sampled import sampled_exact_along
    p = paper.replace(model="exact", duration=3.0)
    rec, info = run_mission(p)
    assert info["m"] == 15_000_000 and rec.J[0] == pytest.approx(6.57974, rel=1e-5)
    census = sampled_exact_along(p, rec.positions[:11], sample_size=None)
    assert census.census
    np.testing.assert_allclose(census.J_phi, rec.J[:11], rtol=1e-11)
    compressed, _ = run_mission(paper.replace(duration=3.0))
    # the two controllers start alike (same gradients to the compression's accuracy)
    np.testing.assert_allclose(rec.positions[:5], compressed.positions[:5], atol=2e-3)
    assert pair_distances(rec.positions).min() >= p.collision_distance - DISTANCE_SLACK
    assert build_summary(rec, info, p, evaluation=None)["model"] == "exact"


def test_comparison_table_has_every_controller(paper):
    from angle_coverage_ros.experiments.compare import columns, compare
    from angle_coverage_ros.report import comparison_table
    short = paper.replace(duration=5.0)
    # the paper's three points head the phi columns, as in its Fig. 4
    COLUMNS = columns(short)
    assert COLUMNS[6:9] == ("phi(-0.5,-0.2,0)", "phi(0,0,0)", "phi(0.7,0.7,0)")
    rows = compare(short, seeds=2)
    assert list(rows) == ["paper's (7)/(8): this run", "fast (nominal ahead)", "angle_unaware",
                          "lawnmower", "random (mean of 2 seeds)"]
    proposed, _ = run_mission(short)
    assert rows["paper's (7)/(8): this run"]["J/J0"] == pytest.approx(proposed.J[-1] / proposed.J[0], rel=1e-12)
    from angle_coverage_ros.core.parameters import load_parameters
    fast, _ = run_mission(load_parameters(default_config().parent / "fast.yaml"), duration=5.0)
    assert rows["fast (nominal ahead)"]["J/J0"] == pytest.approx(fast.J[-1] / fast.J[0], rel=1e-12)
    table = comparison_table(rows, COLUMNS)
    assert table.count("\n") == 1 + len(rows) and all(c in table for c in COLUMNS)


@pytest.mark.parametrize("cols,rows", [(5, 2), (5, 4)], ids=["10 drones", "20 drones"])
def test_crowded_teams_keep_their_distance_in_discrete_time(cols, rows):
    """Started 0.55 m apart on a lattice (d_ca = 0.5 m): no pair ever comes closer than
    d_ca by more than the solvers' row tolerance allows (DISTANCE_SLACK), and the QP never has to brake."""
    xs = (np.arange(cols) - (cols - 1) / 2) * 0.55
    ys = (np.arange(rows) - (rows - 1) / 2) * 0.55
    p = MissionParameters(initial_positions=tuple(c for x in xs for y in ys for c in (x, y)),
                          duration=20.0)
    rec, _ = run_mission(p)
    assert pair_distances(rec.positions).min() >= p.collision_distance - DISTANCE_SLACK
    assert rec.fallbacks == 0
    assert wall_distances(rec.positions, p).min() >= 0.0


def test_geofence_holds_the_team_inside_the_shrunk_field(paper):
    """The oblique views of B's edge draw the drones beyond |x| = 1.05 m when the fence is P
    itself; with a 0.45 m margin they reach the fence and never cross it."""
    free, _ = run_mission(paper.replace(duration=15.0))
    assert np.abs(free.positions).max() > 1.05
    fenced_p = paper.replace(duration=15.0, geofence_margin=0.45)
    fenced, _ = run_mission(fenced_p)
    inset = wall_distances(fenced.positions, fenced_p) - 0.45
    assert inset.min() >= -1e-12
    assert inset.min() < 1e-3               # it did bind
    assert fenced.fallbacks == 0


def test_every_controller_of_the_comparison_loses_the_runs_drones(paper):
    """Drone 3 lost at t = 0: the scripted drones left fly their own tracks as before, so the
    lawnmower's and the random walk's mean distance lose exactly drone 3's third."""
    from angle_coverage_ros.experiments.compare import compare
    short = paper.replace(duration=1.0)
    lost = compare(short, seeds=1, losses=[(3, 0.0)])
    for controller, row in (("lawnmower", "lawnmower"), ("random", "random (mean of 1 seed)")):
        whole, info = run_mission(short, controller=controller, seed=0)
        flown = build_summary(whole, info, short)["distance_flown"]
        assert flown[2] > 0.1
        assert lost[row]["flown [m]"] == pytest.approx((flown[0] + flown[1]) / 3, rel=1e-12), row
