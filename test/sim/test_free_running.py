"""Late and noisy poses (docs/design.md section 4): the barrier rule checked by brute force on
the delay equation it comes from, then at one setting on the emulated free-running graph, and
config/realistic.yaml against the rule."""
import dataclasses
import math

import numpy as np
import pytest

from angle_coverage_ros.core.parameters import load_parameters
from angle_coverage_ros.core.qp import delayed_barrier_gain, noise_margins
from angle_coverage_ros.experiments.latency import REALISTIC, derived_barrier
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.ros.settings import load_settings
from angle_coverage_ros.sim.emulator import pose_age
from angle_coverage_ros.sim.free_running import (closeness_warning, emulator_tick,
                                                 fly_free_running, pose_every, safety_summary)

REALISTIC_CONFIG = default_config().parent / "realistic.yaml"


def closest_approach(a: float, l: int, steps: int = 4000) -> float:
    """A pair closing along its line as fast as its rows allow, on gaps l steps old, at most
    c per step: x_{k+1} = x_k - min(a x_{k-l}, c), from 3 m away at full speed."""
    c = 0.14
    x = [3.0 + c * (l - j) for j in range(l + 1)]
    for _ in range(steps):
        x.append(x[-1] - min(a * x[-1 - l], c))
    return min(x)


@pytest.mark.parametrize("l", range(5))
def test_the_gain_rule_is_where_a_late_barrier_starts_to_overshoot(l):
    dt = 0.1
    gain = delayed_barrier_gain(dt, l * dt)
    assert closest_approach(0.99 * gain * dt, l) >= 0.0
    assert closest_approach(1.2 * gain * dt, l) < -1e-3
    if l == 0:
        assert gain == pytest.approx(1 / dt)         # lock-step's barrier_gain dt <= 1


def test_noise_margins_cover_three_standard_deviations():
    """The relative position of two drones with independent noise sigma per coordinate has
    sigma sqrt(2) along any line: the collision margin holds 99.87 % of single draws."""
    sigma = 0.005
    collision, fence = noise_margins(sigma)
    rng = np.random.default_rng(0)
    rel = rng.normal(0, sigma, (200_000, 2)) - rng.normal(0, sigma, (200_000, 2))
    assert np.mean(rel[:, 0] > collision) == pytest.approx(0.00135, abs=4e-4)
    assert fence == pytest.approx(3 * sigma)


def test_ticks_divide_the_step():
    assert emulator_tick(0.1) == (pytest.approx(0.01), 10)
    assert emulator_tick(0.07) == (pytest.approx(0.01), 7)
    assert emulator_tick(0.025) == (pytest.approx(0.025 / 3), 3)
    assert pose_every(0.02, 0.01) == 2 and pose_every(0.001, 0.01) == 1


def test_at_one_setting_the_derived_barrier_keeps_the_true_distance_and_the_paper_s_does_not(paper):
    """Realistic drones (50 ms latency, 5 mm noise, 5 % drops, 0.1 s lag, 50 Hz poses), 20 s,
    two seeds: with the derived barrier no true pair comes closer than d_ca and no drone
    leaves P; the paper's barrier on the same drones comes closer than d_ca."""
    short = paper.replace(duration=20.0)
    for seed in range(2):
        s = dataclasses.replace(REALISTIC, seed=seed)
        fenced = derived_barrier(short, s, 0.02)
        assert fenced.barrier_gain == pytest.approx(delayed_barrier_gain(0.1, 0.17))
        safe = safety_summary(fly_free_running(fenced, s, 0.02, 0.5)[0].tick_positions, short)
        assert not safe["closer_than_collision_distance"], safe
        assert safe["max_outside_drone_field"] == 0.0
        bare = safety_summary(fly_free_running(short, s, 0.02, 0.5)[0].tick_positions, short)
        assert bare["min_pair_distance"] < short.collision_distance - 0.01, bare
        # what the launcher tells the user of each: the breach with its distance, and the fix
        assert closeness_warning(safe, short) is None
        said = closeness_warning(bare, short)
        assert said.startswith(f"two drones came {bare['min_pair_distance']:.4f} m apart, closer "
                               "than safety.collision_distance = 0.5 m")
        assert "safety.collision_margin" in said and "safety.barrier_gain" in said


def test_a_pair_on_the_barrier_is_not_a_breach_and_a_micrometre_inside_it_is(paper):
    on = np.array([[[0.0, 0.0], [paper.collision_distance, 0.0]]])
    inside = on - np.array([0.0, 0.0, 1e-6, 0.0]).reshape(1, 2, 2)
    assert closeness_warning(safety_summary(on, paper), paper) is None
    assert "0.5000 m apart" in closeness_warning(safety_summary(inside, paper), paper)


def test_with_no_emulation_the_poses_are_the_truth_sampled(paper):
    """No lag, latency, noise or drops, a pose every tick: the controllers act on the true
    positions, so the true pair never comes closer than d_ca (the lock-step proof holds)."""
    tick, _ = emulator_tick(paper.dt)
    fr, _ = fly_free_running(paper.replace(duration=10.0), dataclasses.replace(REALISTIC,
                             time_constant=0.0, latency=0.0, noise=0.0, drop=0.0), tick, 0.5)
    assert fr.poses_dropped == 0 and fr.zero_commands == 0
    assert not safety_summary(fr.tick_positions, paper)["closer_than_collision_distance"]
    # the record's rows are the true positions at t = k dt
    np.testing.assert_array_equal(fr.truth.positions, fr.tick_positions[::10])


def test_realistic_config_is_the_paper_s_case_with_the_derived_barrier(paper):
    p, ros = load_parameters(REALISTIC_CONFIG), load_settings(REALISTIC_CONFIG)
    s = ros.emulator()
    assert (s.latency, s.noise, s.drop) == (0.05, 0.005, 0.05)     # the goal's settings
    assert ros.timing == "free_running"
    age = pose_age(s, ros.emulator_pose_period)
    assert math.isclose(age, 0.17)
    assert p.barrier_gain <= delayed_barrier_gain(p.dt, age)
    collision, fence = noise_margins(s.noise)
    assert p.collision_margin >= collision and p.geofence_margin >= fence
    changed = {k for k, v in p.to_dict().items() if paper.to_dict()[k] != v}
    assert changed == {"safety.barrier_gain", "safety.collision_margin", "safety.geofence_margin"}


@pytest.mark.parametrize("model", ["compressed", "exact"])
def test_the_record_along_true_positions_is_the_offline_mission_of_its_model(paper, model):
    """record_along (how a free-running run is measured) decays the importance of
    coverage.model along the positions: given an offline mission's own positions it gives
    that mission's J and commands, step by step, in either model; and that J is the
    straightforward decay (2) of psi over every square (compressed) or a census of every
    cell (exact) along them."""
    from angle_coverage_ros.analysis.reference import reference_decay
    from angle_coverage_ros.analysis.sampled import sampled_exact_along
    from angle_coverage_ros.core.importance import ImportanceGrid
    from angle_coverage_ros.sim.free_running import record_along
    from angle_coverage_ros.sim.mission import run_mission
    p = paper.replace(model=model, duration=1.0)
    flown, _ = run_mission(p)
    rec, info = record_along(p, flown.positions)
    np.testing.assert_allclose(rec.J, flown.J, rtol=1e-12)
    np.testing.assert_allclose(rec.commands[:-1], flown.commands[:-1], rtol=0, atol=1e-12)
    if model == "exact":
        want = sampled_exact_along(p, flown.positions, sample_size=None).J_phi
    else:
        grid, _ = ImportanceGrid.from_parameters(p)
        psi, centres, want = grid.psi.copy(), grid.grid.centres(), []
        for k in range(len(flown.positions)):
            want.append(psi.sum() * grid.cell_volume)
            psi = reference_decay(psi, centres, flown.positions[k], p, p.dt)
    np.testing.assert_allclose(rec.J, want, rtol=1e-11)
