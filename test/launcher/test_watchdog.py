"""Which node the watchdog takes for hung, on real processes and hand-set clocks and counts."""
import subprocess

import pytest

from angle_coverage_ros.launcher.supervisor import Child
from angle_coverage_ros.launcher.watchdog import RESTART_ALLOWANCE, Watchdog


@pytest.fixture
def children(tmp_path):
    made = []

    def make(*names):
        for name in names:
            c = Child(name, ["sleep", "60"], tmp_path / f"{name}.log")
            c.proc = subprocess.Popen(c.argv)
            made.append(c)
        return made
    yield make
    for c in made:
        c.proc.kill()
        c.proc.wait()


def test_the_longest_silence_beyond_the_limit_is_blamed(children):
    """Limit 3 + 1 s. Every node sends until t = 10; then the importance node goes silent, and
    the controller it feeds half a second later: at t = 13.9 neither is past the limit, at
    t = 14.4 the importance node is (4.4 s) and the controller not yet (3.9 s); later both
    are, and the importance node, silent longer, is still the one blamed."""
    sim, imp, ctl = children("simulator_node", "importance_node", "drone1/controller_node")
    sent = {sim.name: 0, imp.name: 0, ctl.name: 0}
    dog = Watchdog(3.0, 1.0)
    assert dog.limit == 4.0
    for t in range(11):
        for name in sent:
            sent[name] += 1
        assert dog.hung([sim, imp, ctl], lambda c: sent[c.name], float(t)) is None
    sent[ctl.name] += 1                     # its answer to the last psi, at t = 10.5
    sent[sim.name] += 1
    assert dog.hung([sim, imp, ctl], lambda c: sent[c.name], 10.5) is None
    assert dog.hung([sim, imp, ctl], lambda c: sent[c.name], 13.9) is None
    sent[sim.name] += 1                     # the simulator's rounds go on, held
    assert dog.hung([sim, imp, ctl], lambda c: sent[c.name], 14.4) == (imp, pytest.approx(4.4), False)
    assert dog.hung([sim, imp, ctl], lambda c: sent[c.name], 20.0) == (imp, pytest.approx(10.0), False)


def test_a_restarted_node_is_watched_from_its_first_message(children):
    """After a kill the watch restarts for every node; the restarted one (a new process) has
    RESTART_ALLOWANCE to send its first message, then the normal limit; an abandoned or dead
    node is not watched."""
    imp, ctl, other = children("importance_node", "drone1/controller_node",
                               "drone2/controller_node")
    sent = {imp.name: 1, ctl.name: 1, other.name: 1}
    dog = Watchdog(3.0, 0.0)
    count = lambda c: sent[c.name]          # noqa: E731
    assert dog.hung([imp, ctl, other], count, 0.0) is None
    assert dog.hung([imp, ctl, other], count, 3.5)[0] is imp      # all silent: the first seen
    ctl.proc.kill()
    ctl.proc.wait()
    dog.restart()
    assert dog.hung([imp, ctl, other], count, 4.0) is None        # the watch starts again
    ctl.proc = subprocess.Popen(["sleep", "60"])                    # restarted
    other.abandoned = True
    sent[imp.name] += 1
    assert dog.hung([imp, ctl, other], count, 5.0) is None
    at = 5.0 + RESTART_ALLOWANCE
    sent[imp.name] += 1
    assert dog.hung([imp, ctl, other], count, at - 0.5) is None     # still starting
    sent[imp.name] += 1
    assert dog.hung([imp, ctl, other], count, at + 0.5) == (ctl, pytest.approx(RESTART_ALLOWANCE + 0.5), True)
    sent[ctl.name] += 1                                             # its first command
    assert dog.hung([imp, ctl, other], count, at + 1.0) is None
    sent[imp.name] += 1
    assert dog.hung([imp, ctl, other], count, at + 4.5) == (ctl, pytest.approx(3.5), False)
