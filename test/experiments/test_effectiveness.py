import itertools
import json
import math

import numpy as np
import yaml

from angle_coverage_ros.paths import default_config
from angle_coverage_ros.experiments.effectiveness import main, random_starts, ratio_interval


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
    for run in summary["cases"]["paper"]["exposure_figure"]["runs"]:
        assert 0.0 <= run["photographed"] < 0.5 and 0.0 <= run["spent"] < 1.0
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
    for label, c in case["controllers"].items():
        assert len(c["J_end"]["values"]) == 3
        # 4 s of flight: J falls, but nowhere near 5 % of J0, and C is between 0 and 1
        assert 0.3 < c["J_end"]["median"] < 1.0
        assert 0.0 < c["C_end"]["median"] < 0.5
        assert c["t_J_0.05"]["median"] is None            # unreached: +inf, null in JSON
        assert c["min_wall"]["worst"] >= 0.0
        if label not in ("lawnmower 0", "map_sweep 0"):
            assert c["min_pair"]["worst"] >= paper.collision_distance - 1e-3
            assert c["fallbacks"]["worst"] == 0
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
