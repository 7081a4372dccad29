"""The drone emulator (sim/emulator.py) against answers worked out by hand: the first-order
step response, the delivery times of late poses, and the rates of drops and noise."""
import math

import numpy as np
import pytest

from angle_coverage_ros.sim.emulator import DroneEmulator, EmulatorSettings


def test_step_response_is_the_first_order_lag_exactly():
    """From rest under a constant u: v(t) = u (1 - e^(-t/tau)),
    p(t) = u (t - tau (1 - e^(-t/tau))), whatever the step."""
    tau, u = 0.3, np.array([[0.5, -0.2]])
    for dt in (0.1, 0.05, 0.013):
        emu = DroneEmulator(np.zeros((1, 2)), EmulatorSettings(time_constant=tau))
        steps = round(1.3 / dt)
        for _ in range(steps):
            emu.step(u, dt)
        t = steps * dt
        np.testing.assert_allclose(emu.velocities, u * (1 - math.exp(-t / tau)), rtol=1e-12)
        np.testing.assert_allclose(emu.positions, u * (t - tau * (1 - math.exp(-t / tau))),
                                   rtol=1e-12)


def test_no_lag_is_the_kinematic_model():
    emu = DroneEmulator(np.array([[1.0, 2.0]]), EmulatorSettings())
    emu.step(np.array([[0.5, -0.5]]), 0.1)
    np.testing.assert_array_equal(emu.positions, [[1.05, 1.95]])


def test_late_poses_arrive_latency_later_with_their_true_stamp_and_the_clock_offset():
    emu = DroneEmulator(np.array([[0.0, 0.0], [1.0, 0.0]]),
                        EmulatorSettings(latency=0.05, clock_offset=-2.0))
    emu.sample(10.0)
    assert emu.due(10.049) == []
    got = emu.due(10.05)
    assert [r.drone for r in got] == [0, 1] and all(r.stamp == 8.0 for r in got)
    np.testing.assert_array_equal(got[1].position, [1.0, 0.0])


def test_jitter_reorders_poses_and_drops_and_noise_have_their_rates():
    s = EmulatorSettings(jitter=0.2, drop=0.05, noise=0.005, seed=3)
    emu = DroneEmulator(np.zeros((1, 2)), s)
    n = 20_000
    for k in range(n):
        emu.sample(k * 0.01)
    got = emu.due(math.inf)
    stamps = [r.stamp for r in got]
    assert stamps != sorted(stamps)                        # some arrive out of order
    # drops: binomial(n, 0.05), 5 standard deviations either side
    sd = math.sqrt(n * 0.05 * 0.95)
    assert abs(emu.dropped - n * 0.05) < 5 * sd and len(got) == n - emu.dropped
    xy = np.array([r.position for r in got])
    assert xy.std(axis=0) == pytest.approx([0.005, 0.005], rel=0.03)
    again = DroneEmulator(np.zeros((1, 2)), s)            # seeded: the same run again
    for k in range(100):
        again.sample(k * 0.01)
    first = [(r.stamp, *r.position) for r in again.due(math.inf)]
    repeat = DroneEmulator(np.zeros((1, 2)), s)
    for k in range(100):
        repeat.sample(k * 0.01)
    assert first == [(r.stamp, *r.position) for r in repeat.due(math.inf)]


@pytest.mark.parametrize("bad", [{"drop": 1.0}, {"latency": -0.1}, {"noise": float("nan")},
                                 {"time_constant": -1.0}])
def test_bad_settings_are_refused_by_name(bad):
    (name,) = bad
    with pytest.raises(ValueError, match=name):
        EmulatorSettings(**bad)
