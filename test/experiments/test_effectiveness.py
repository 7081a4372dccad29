import itertools
import json
import math

import numpy as np
import pytest
import yaml

from angle_coverage_ros.analysis.sampled import exposure_bound
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.experiments.effectiveness import (Case, _case_summary, main, random_starts,
                                                          ratio_interval, stats)


def test_random_starts_are_inside_P_and_apart(paper):
    p = paper.replace(geofence_margin=0.2)
    starts = random_starts(p, 25, seed=4)
    assert starts.shape == (25, p.n, 2)
    assert np.all(starts[..., 0] >= -1.3) and np.all(starts[..., 0] <= 1.3)
    assert np.all(starts[..., 1] >= -1.3) and np.all(starts[..., 1] <= 1.3)
    for s in starts:
        for a, b in itertools.combinations(s, 2):
            assert math.dist(a, b) >= 0.5 + 0.1
    assert np.array_equal(starts, random_starts(p, 25, seed=4))
    assert len({tuple(s.ravel()) for s in starts}) == 25
    for s in starts:        # each is a valid configuration
        p.replace(initial_positions=tuple(s.ravel()))


def test_quick_ensemble_writes_every_controller(tmp_path, paper):
    # a companion config that differs from the paper's in one coverage value, as fast.yaml will
    doc = yaml.safe_load(default_config().read_text())
    doc["/**"]["ros__parameters"]["coverage"]["a"] = 3.0
    fast = tmp_path / "fast.yaml"
    fast.write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    main(["--quick", "--starts", "2", "--duration", "4", "--sample-size", "4000",
          "--fast-config", str(fast), "--configs", str(default_config()), "--out", str(out)])
    md = (out / "effectiveness.md").read_text()
    summary = json.loads((out / "summary.json").read_text())
    assert (out / "fig_J_paper.png").stat().st_size > 1000
    # unreached in 4 s, so the exposure is drawn at the horizon; 4 s cannot photograph 95 %
    assert (out / "fig_exposure_paper.png").stat().st_size > 1000
    assert "![exposure at t = 4.0 s, paper](fig_exposure_paper.png)" in md
    assert "(the horizon: the fast controller did not reach C>=0.95" in md
    # the compressed model's photographed share is one the squares' budget allows in 4 s
    bound = exposure_bound(paper)
    for run in summary["cases"]["paper"]["exposure_figure"]["runs"]:
        assert 0.0 < run["photographed"] and bound.t_C(run["photographed"]) <= 4.0
        assert 0.0 <= run["spent"] < 1.0
    assert summary["settings"]["fast_controller_diff"] == {"a": 3.0}
    case = summary["cases"]["paper"]
    assert set(case["controllers"]) == {"paper", "fast", "angle_unaware", "lawnmower 0",
                                        "map_sweep 0"}
    for label in ("paper", "fast", "angle_unaware", "lawnmower", "map sweep"):
        assert f"| {label}" in md
    # the paper's case's exposure bound (docs/design.md section 7): 19.6 s and 12.1 s
    assert abs(case["exposure_bound"]["t_J_0.05"] - 19.6) < 0.1
    assert abs(case["exposure_bound"]["t_C_0.95"] - 12.1) < 0.1
    # holding J at its floor photographs the rim late: 21.3 s, past the C goal of 19.2 s
    assert abs(case["exposure_bound"]["t_C_0.95_on_floor"] - 21.35) < 0.05
    assert "photographs C>=0.95 only at 21.3 s" in md
    # 4 s of teleporting photographs neither 95 % nor brings J to 5 %
    assert case["exposure_bound"]["teleporting"]["C"] == {"t_J_0.05": None, "t_C_0.95": None}
    assert "aimed at J, t(J<=0.05 J0) not reached" in md
    # no run beats the bound: J(4 s) / J0 >= J_floor(4) = 0.46, and C(4 s) of the cells at
    # most 0.95 * 4 / 9.28 (the weighted budget, which holds cell by cell)
    floor, c_most = float(bound.J_floor(4.0)), 0.95 * 4.0 / 9.28
    for label, c in case["controllers"].items():
        assert len(c["J_end"]["values"]) == 3
        assert all(floor <= v < 1.0 for v in c["J_end"]["values"])
        assert all(0.0 < v < c_most for v in c["C_end"]["values"])
        for key in ("t_J_0.05", "t_J_0.02", "t_C_0.95"):   # the bound's 19.6, 27.2, 12.1 s > 4 s
            assert c[key] == {"median": None, "worst": None, "values": [None] * 3}
        assert c["min_wall"]["worst"] >= 0.0
        if label not in ("lawnmower 0", "map_sweep 0"):
            assert c["min_pair"]["worst"] >= paper.collision_distance - 1e-3
            assert c["fallbacks"]["worst"] == 0
    # nothing reached, so no ratio and no interval; the one setting flown is every pick
    assert case["fast_over_best_lawnmower"] == dict.fromkeys(("t_J_0.05", "t_J_0.02", "t_C_0.95"))
    assert case["fast_over_best_lawnmower_interval"] == case["fast_over_best_lawnmower"]
    for key, best in case["best_lawnmower"].items():
        assert (best["label"], best["setting"]) == ("lawnmower 0", [0.2, None]), key
    # uniform importance: each run's C half-width is the binomial one, 1.96 sqrt(C (1 - C) / N)
    C = case["controllers"]["lawnmower 0"]["C_end"]["median"]
    hw = 1.96 * math.sqrt(C * (1 - C) / 4000)
    assert case["lawnmower_C_end_half_width"] == pytest.approx([hw, hw], rel=1e-3)
    # drone 1 would be lost at 10 s, after the 4 s horizon: it is lost half-way instead, so
    # every controller flies another mission (the scripted ones without drone 1's track)
    loss = summary["drone_loss"]
    assert loss["loss"] == [1, 2.0] and loss["duration"] == 4.0
    assert "## paper, drone 1 lost at 2 s (half-way: the 4 s horizon ends before 10 s)" in md
    assert (loss["lawnmower_setting"], loss["map_sweep_setting"]) == ([0.2, None], [90.0, None])
    for label, flown in (("paper", "paper"), ("fast", "fast"), ("lawnmower", "lawnmower 0"),
                         ("map_sweep", "map_sweep 0")):
        assert loss["controllers"][label]["values"] != case["controllers"][flown]["C_end"]["values"]
    # a lower gain a makes a different controller: not the same runs
    assert case["controllers"]["fast"]["J_end"]["values"] != case["controllers"]["paper"]["J_end"]["values"]


def test_ratio_interval_picks_the_best_setting_again_in_each_resample():
    # Constant values: every resample gives the same ratio, a zero-width interval.
    assert ratio_interval([2.0] * 3, [[4.0] * 3, [8.0] * 3]) == (0.5, 0.5)
    # Setting A = (1, 10, 10) has median 10, B = (5, 5, 5) median 5: over all starts B is the
    # best and the ratio 1 / 5. A resample that draws start 1 at least twice (7 / 27 of them)
    # makes A's median 1 and the ratio 1 / 1; the other 20 / 27 keep B. So the 2.5 % and
    # 97.5 % points are 0.2 and 1.0; a bootstrap that kept B would say 0.2 to 0.2.
    assert ratio_interval([1.0] * 3, [[1.0, 10.0, 10.0], [5.0] * 3]) == (0.2, 1.0)
    # an unreached time (None) in a resample's median: no interval
    assert ratio_interval([None] * 3, [[1.0] * 3]) is None


def test_stats_count_an_unreached_time_as_infinite():
    assert stats([None, 2.0, 1.0], "min") == {"median": 2.0, "worst": math.inf,
                                              "values": [None, 2.0, 1.0]}
    assert stats([0.3, None, 0.5], "max") == {"median": 0.5, "worst": 0.3,
                                              "values": [0.3, None, 0.5]}


def test_case_summary_picks_each_metrics_best_setting_by_its_median(paper):
    # Three starts. Per metric the lawnmower settings' medians, None unreached (+inf):
    #   t_J_0.05: 0 -> (24, 24, 24) 24, 1 -> (16, None, None) inf: 0, fast 12 / 24 = 0.5
    #   t_J_0.02: 0 -> 30, 1 -> (None, 28, 28) 28: 1, fast never: no ratio
    #   t_C_0.95: 0 never, 1 -> 25: 1, fast 20 / 25 = 0.8
    #   J_end (lower is better): 0 -> 0.25, 1 -> 0.15: 1; C_end (higher): 0 -> 0.6, 1 -> 0.8: 1
    # The map sweep's t_J_0.05 of 5 s is no lawnmower: the ratio stays 12 / 24.
    table = {
        "fast": {"t_J_0.05": [12] * 3, "t_J_0.02": [None] * 3, "t_C_0.95": [20] * 3,
                 "J_end": [0.3] * 3, "C_end": [0.5] * 3},
        "lawnmower 0": {"t_J_0.05": [24] * 3, "t_J_0.02": [30] * 3, "t_C_0.95": [None] * 3,
                        "J_end": [0.2, 0.3, 0.25], "C_end": [0.5, 0.6, 0.7]},
        "lawnmower 1": {"t_J_0.05": [16, None, None], "t_J_0.02": [None, 28, 28],
                        "t_C_0.95": [25] * 3, "J_end": [0.1, 0.4, 0.15], "C_end": [0.9, 0.2, 0.8]},
        "map_sweep 0": {"t_J_0.05": [5] * 3, "t_J_0.02": [6] * 3, "t_C_0.95": [7] * 3,
                        "J_end": [0.01] * 3, "C_end": [0.99] * 3},
    }
    half_width = {"fast": 0.01, "lawnmower 0": 0.02, "lawnmower 1": 0.04, "map_sweep 0": 0.03}
    by_key = {}
    for label, metrics in table.items():
        for k in range(3):
            by_key[("c", label, k)] = {
                **{key: v[k] for key, v in metrics.items()}, "min_pair": 0.6, "min_wall": 0.1,
                "fallbacks": 0, "step_ms": 1.0, "C_end_half_width": half_width[label]}
    bound = type("Bound", (), {"H_max": 1.0, "at": (0.0, 0.0), "S_max": 1.0,
                               "t_J": lambda self, r: 1.0, "t_C": lambda self, c: 1.0,
                               "t_C_on_floor": lambda self, c: 1.0})()
    meta = {"bound": bound, "starts": [None] * 3, "psi0": np.zeros((100, 100)), "duration": 0.1}
    settings = {"lawnmower": ((0.2, None), (0.3, 0.4)), "map_sweep": ((90.0, None),)}
    cs = _case_summary(Case("c", paper, paper), meta, by_key, settings)
    assert cs["controllers"]["lawnmower 1"]["t_J_0.05"] == {
        "median": math.inf, "worst": math.inf, "values": [16, None, None]}
    picks = {key: (best["label"], best["setting"], best["median"])
             for key, best in cs["best_lawnmower"].items()}
    assert picks == {"t_J_0.05": ("lawnmower 0", [0.2, None], 24.0),
                     "t_J_0.02": ("lawnmower 1", [0.3, 0.4], 28.0),
                     "t_C_0.95": ("lawnmower 1", [0.3, 0.4], 25.0),
                     "J_end": ("lawnmower 1", [0.3, 0.4], 0.15),
                     "C_end": ("lawnmower 1", [0.3, 0.4], 0.8)}
    assert cs["fast_over_best_lawnmower"] == {"t_J_0.05": 0.5, "t_J_0.02": None, "t_C_0.95": 0.8}
    # A resample that draws start 0 at least twice (7 / 27 of them, more than 2.5 %) makes
    # setting 1's t_J_0.05 median 16 and the ratio 0.75; the rest keep 0.5.
    assert cs["fast_over_best_lawnmower_interval"] == {"t_J_0.05": (0.5, 0.75), "t_J_0.02": None,
                                                       "t_C_0.95": (0.8, 0.8)}
    assert cs["lawnmower_C_end_half_width"] == [0.02, 0.04]
    assert {b["label"] for b in cs["best_map_sweep"].values()} == {"map_sweep 0"}


def test_ctrl_c_stops_the_workers_and_keeps_the_runs_finished(tmp_path):
    """SIGINT to the benchmark's process group (as Ctrl-C in a shell) after three runs: exit
    130 with one line, the runs finished written to interrupted_runs.json, no worker left."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from angle_coverage_ros.paths import share_dir
    proc = subprocess.Popen([sys.executable, str(share_dir() / "benchmarks" / "effectiveness.py"),
                             "--quick", "--out", str(tmp_path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        finished = 0
        for line in proc.stdout:
            finished += " start " in line
            if finished == 3:
                os.killpg(proc.pid, signal.SIGINT)
                break
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 130, err
        assert err.count("\n") == 1 and "interrupted after " in err, err
        runs = json.loads((tmp_path / "interrupted_runs.json").read_text())
        assert len(runs) >= 3 and all("t_C_0.95" in r and "J_end" in r for r in runs)
        deadline = time.monotonic() + 20       # the group empties: no worker left
        while time.monotonic() < deadline:
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            pytest.fail("a process of the benchmark's group outlived it")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
