"""When the launcher's record of a lock-step run is complete (launcher/completion.py), on
hand-set stamps, commands and statuses, with a hand-set wall clock."""
import pytest

from angle_coverage_ros.launcher.completion import FINAL_DRAIN, LOST_GRACE, LockstepCompletion
from angle_coverage_ros.ros.interface import (MAP_TOPIC, MARKERS_TOPIC, drone_names,
                                              importance_topic, pose_topic)
from angle_coverage_ros.ros.settings import RosSettings

ROUNDS = {k * 100_000_000 for k in range(4)}        # 0.3 s at dt = 0.1 s


@pytest.fixture
def heard(paper):
    r = RosSettings()
    p = paper.replace(duration=0.3)
    stamps = {pose_topic(r, i + 1): set(ROUNDS) for i in range(p.n)}
    stamps[importance_topic(p, r)] = set(ROUNDS)
    stamps[MAP_TOPIC] = stamps[MARKERS_TOPIC] = {max(ROUNDS)}
    status = {name: {"commands_accepted": "4"} for name in drone_names(r, p.n)}
    return p, r, stamps, status


def ask(c, status, stamps, commands=4, importance_died=False, now=0.0, held=frozenset()):
    count = commands if callable(commands) else (lambda i: commands)
    return c.done(status, lambda t: stamps.get(t, set()), count, set(), importance_died, now,
                  held_at_end=held)


def test_complete_once_everything_is_in_and_the_drain_has_passed(heard):
    p, r, stamps, status = heard
    c = LockstepCompletion(p, r)
    assert not ask(c, None, stamps)                      # no final status yet
    assert not ask(c, status, stamps, commands=3)        # a command still on its way
    assert not ask(c, status, stamps, now=1.0)           # complete: the drain starts
    assert ask(c, status, stamps, now=1.0 + FINAL_DRAIN)


def test_a_psi_lost_with_a_killed_importance_node_is_waited_for_only_a_grace_period(heard):
    """The importance node was SIGKILLed after publishing psi(0.2 s) and checkpointing that
    round: the recorder never got that psi, and the restarted node, restored from the
    checkpoint, does not publish it again. With the node alive the run is not complete;
    with it killed, LOST_GRACE seconds after the final status it is."""
    p, r, stamps, status = heard
    stamps[importance_topic(p, r)].discard(200_000_000)
    alive = LockstepCompletion(p, r)
    assert not ask(alive, status, stamps, now=0.0)
    assert not ask(alive, status, stamps, now=10 * LOST_GRACE)
    killed = LockstepCompletion(p, r)
    assert not ask(killed, status, stamps, importance_died=True, now=0.0)
    assert not ask(killed, status, stamps, importance_died=True, now=LOST_GRACE - 0.1)
    assert not ask(killed, status, stamps, importance_died=True, now=LOST_GRACE)  # the drain
    assert ask(killed, status, stamps, importance_died=True, now=LOST_GRACE + FINAL_DRAIN)


def test_a_command_a_hung_controller_never_delivered_to_the_recorder_is_waited_for_a_grace(heard):
    """Drone 3's controller was stopped (SIGSTOP) right after publishing its 4th command: the
    simulator got it and flew it, the recorder's copy was never sent. The final status holds
    drone 3 still; its missing command is waited for LOST_GRACE seconds, then the record is
    complete. A drone flying at the end with a command on its way is waited for as long as
    it takes (its controller is alive and delivers it)."""
    p, r, stamps, status = heard
    short = lambda i: 3 if i == 2 else 4                 # noqa: E731
    hung = LockstepCompletion(p, r)
    assert not ask(hung, status, stamps, commands=short, held=frozenset({3}), now=0.0)
    assert not ask(hung, status, stamps, commands=short, held=frozenset({3}), now=LOST_GRACE - 0.1)
    assert not ask(hung, status, stamps, commands=short, held=frozenset({3}), now=LOST_GRACE)
    assert ask(hung, status, stamps, commands=short, held=frozenset({3}),
               now=LOST_GRACE + FINAL_DRAIN)
    alive = LockstepCompletion(p, r)
    assert not ask(alive, status, stamps, commands=short, held=frozenset({1}), now=0.0)
    assert not ask(alive, status, stamps, commands=short, held=frozenset({1}), now=10 * LOST_GRACE)
