"""The simulator's lock-step rounds (ros/lockstep.py) without ROS, on a clock the test sets:
every answer below is worked out by hand from p(t + dt) = p(t) + dt u."""
import numpy as np
import pytest

from angle_coverage_ros.ros.lockstep import FIRST_ROUND_TIMEOUT, LockstepRounds

DT = 0.1
START = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def rounds(duration=0.3, timeout=0.5):
    clock = Clock()
    r = LockstepRounds(START, DT, duration, timeout, clock)
    assert r.open_round().kind == "open"
    return r, clock


def answer(r, i, u, k=None):
    return r.command(i, np.array(u, float), (r.k if k is None else k) * 100_000_000)


def test_a_round_closes_when_every_drone_answered_and_the_drones_fly_dt_u():
    r, _ = rounds()
    assert answer(r, 0, [0.5, 0.0]).kind is None and answer(r, 2, [0.0, -0.2]).kind is None
    assert r.awaiting == {1} and r.k == 0
    assert answer(r, 1, [-0.1, 0.3]).kind == "open"
    assert r.k == 1 and r.t_ns == 100_000_000
    np.testing.assert_allclose(r.positions, [[0.05, 0.0], [0.99, 0.03], [0.0, 0.98]], rtol=0, atol=1e-15)
    assert r.awaiting == {0, 1, 2}


def test_late_early_and_duplicate_commands_are_not_flown():
    r, _ = rounds()
    answer(r, 0, [0.5, 0.0])
    assert answer(r, 0, [-0.5, 0.0]).kind is None         # duplicate: the first one stands
    assert answer(r, 1, [0.5, 0.5], k=1).kind is None     # early: for a round not yet open
    assert r.awaiting == {1, 2}
    answer(r, 1, [0.0, 0.0])
    answer(r, 2, [0.0, 0.0])
    assert answer(r, 1, [0.3, 0.3], k=0).kind is None     # late: round 0 is closed
    np.testing.assert_allclose(r.positions[0], [0.05, 0.0])
    assert r.awaiting == {0, 1, 2}


def test_the_first_round_waits_for_discovery_however_short_the_timeout():
    r, clock = rounds(timeout=0.05)
    clock.now += FIRST_ROUND_TIMEOUT - 0.01
    assert r.tick().kind is None and r.tick().kind is None and not r.held.any()
    clock.now += 0.02
    assert r.tick().kind is None                          # overdue: queued commands first
    step = r.tick()
    assert step.kind == "open" and step.held == [0, 1, 2] and step.held_at == 0
    assert r.held.all() and r.k == 1


def test_a_silent_drone_is_held_after_the_timeout_and_stays_where_it_is():
    r, clock = rounds(timeout=0.5)
    answer(r, 0, [0.5, 0.0]); answer(r, 1, [0.5, 0.0]); answer(r, 2, [0.5, 0.0])
    answer(r, 0, [0.5, 0.0]); answer(r, 1, [0.5, 0.0])    # round 1: drone 3 silent
    clock.now += 0.49
    assert r.tick().kind is None
    clock.now += 0.02
    assert r.tick().kind is None and not r.held.any()     # one tick for queued commands
    step = r.tick()
    assert step.kind == "open" and step.held == [2] and step.held_at == 100_000_000
    assert r.held.tolist() == [False, False, True] and r.held_steps.tolist() == [0, 0, 1]
    np.testing.assert_allclose(r.positions[2], [0.05, 1.0])   # moved in round 0 only
    np.testing.assert_allclose(r.positions[0], [0.1, 0.0])
    assert r.awaiting == {0, 1}                           # no longer waited for


def test_a_held_drone_rejoins_with_its_current_command():
    r, clock = rounds(timeout=0.5)
    answer(r, 0, [0.0, 0.0]); answer(r, 1, [0.0, 0.0])
    clock.now += 20.0
    r.tick(); r.tick()                                    # round 0: drone 3 held
    assert r.held.tolist() == [False, False, True] and r.k == 1
    step = answer(r, 2, [0.0, 0.4])                       # its controller is back, for t = 0.1
    assert step.rejoined == 2 and step.kind is None and not r.held.any()
    answer(r, 0, [0.0, 0.0])
    assert answer(r, 1, [0.0, 0.0]).kind == "open"
    np.testing.assert_allclose(r.positions[2], [0.0, 1.04])   # its command was flown
    assert r.held_steps.tolist() == [0, 0, 1] and r.accepted.tolist() == [2, 2, 1]


def test_the_last_live_drone_rejoining_closes_the_round_at_once():
    r, clock = rounds(duration=1.0, timeout=0.5)
    for k in (1, 2):                                      # rounds 0 and 1: nobody answers
        clock.now += 20.0
        r.tick()
        assert r.tick().kind == "open" and r.k == k and r.held.all()
    step = answer(r, 0, [0.1, 0.0])                       # drone 1 is back, for t = 0.2
    assert step.rejoined == 0 and step.kind == "open" and r.k == 3   # nobody else to wait for
    np.testing.assert_allclose(r.positions[0], [0.01, 0.0])
    step = answer(r, 1, [0.0, 0.2])                       # drone 2 back for t = 0.3: flown,
    assert step.rejoined == 1 and step.kind is None       # waited for from the next round
    assert r.awaiting == {0}
    assert answer(r, 0, [0.1, 0.0]).kind == "open" and r.k == 4
    np.testing.assert_allclose(r.positions[:2], [[0.02, 0.0], [1.0, 0.02]], atol=1e-15)
    assert r.held_steps.tolist() == [2, 3, 4] and r.accepted.tolist() == [2, 1, 0]


def test_the_mission_finishes_after_the_round_at_the_duration_with_the_counts():
    r, clock = rounds(duration=0.3, timeout=0.5)
    for u in ([0.1, 0.0], [0.1, 0.0], [0.1, 0.0]):
        answer(r, 0, u)
        answer(r, 1, u)
    assert r.k == 0
    assert answer(r, 2, [0.1, 0.0]).kind == "open"        # round 0: everyone
    answer(r, 0, [0.1, 0.0]); answer(r, 1, [0.1, 0.0])    # round 1: drone 3 silent
    clock.now += 20.0
    r.tick()
    assert r.tick().held == [2] and r.k == 2
    answer(r, 0, [0.1, 0.0])
    assert answer(r, 1, [0.1, 0.0]).kind == "open"        # round 2: drone 3 held, not awaited
    answer(r, 0, [0.1, 0.0])
    assert answer(r, 1, [0.1, 0.0]).kind == "finish"      # round 3 = the duration: the end
    assert r.finished and r.k == 3
    assert r.accepted.tolist() == [4, 4, 1] and r.held_steps.tolist() == [0, 0, 3]
    np.testing.assert_allclose(r.positions[:, 0], [0.03, 1.03, 0.01], atol=1e-15)
    assert answer(r, 0, [1.0, 1.0], k=3).kind is None and r.tick().kind is None


@pytest.mark.parametrize("stamp", [None])
def test_an_unstamped_command_answers_the_open_round(stamp):
    r, _ = rounds()
    r.command(0, np.array([0.2, 0.0]), stamp)
    r.command(1, np.array([0.0, 0.0]), stamp)
    assert r.command(2, np.array([0.0, 0.0]), stamp).kind == "open"
    np.testing.assert_allclose(r.positions[0], [0.02, 0.0])


def test_paced_rounds_open_at_k_dt_over_pace_and_not_before():
    """pace 2: round k opens 0.05 k wall seconds after round 0; a slower round opens at once."""
    clock = Clock()
    r = LockstepRounds(START, DT, 0.3, 0.5, clock, pace=2.0)
    assert r.open_round().kind == "open"
    for i in range(3):
        step = answer(r, i, [0.1, 0.0])
    assert step.kind is None and r.k == 1 and r.paced       # closed, not yet open
    clock.now = 100.049
    assert r.tick().kind is None
    clock.now = 100.05
    assert r.tick().kind == "open" and not r.paced
    np.testing.assert_allclose(r.positions[:, 0], [0.01, 1.01, 0.01], rtol=0, atol=1e-15)
    clock.now = 100.3                                       # round 1 took longer than 0.05 s
    for i in range(3):
        step = answer(r, i, [0.0, 0.0])
    assert step.kind == "open" and r.k == 2
    assert r.tick().kind is None and r.awaiting == {0, 1, 2}  # no hold: its deadline counts from now


def test_a_command_outside_the_box_is_clamped_and_one_on_its_edge_is_flown_as_it_came():
    from angle_coverage_ros.ros.lockstep import limit_command
    lo, hi = (-0.5, -0.5), (0.5, 0.5)
    u, clamped = limit_command(np.array([1e6, -1e6]), lo, hi)
    assert clamped and u.tolist() == [0.5, -0.5]
    edge = np.array([0.5 + 1e-15, -0.2])                    # a QP's rounding past the edge
    u, clamped = limit_command(edge, lo, hi)
    assert not clamped and u is edge
