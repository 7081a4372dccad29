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
            c = Child(name, ["sleep", "60"], tmp_path / f"{name.replace('/', '_')}.log")
            c.proc = subprocess.Popen(c.argv)
            made.append(c)
        return made[-len(names):]
    yield make
    for c in made:
        c.proc.kill()
        c.proc.wait()


class Graph:
    """Counts of what each node sent; each node is fed what the one before it sent (the
    simulator's clocks feed the importance node, its psi the controller)."""

    def __init__(self, sim, imp, ctl):
        self.sent = {sim.name: 0, imp.name: 0, ctl.name: 0}
        self.feeds = {sim.name: None, imp.name: sim.name, ctl.name: imp.name}

    def send(self, *names):
        for name in names:
            self.sent[name] += 1

    def count(self, child):
        return self.sent[child.name]

    def fed(self, child):
        before = self.feeds[child.name]
        return None if before is None else self.sent[before]


def test_the_longest_silence_beyond_the_limit_is_blamed(children):
    """Limit 3 + 1 s. Every node sends until t = 10; then the importance node goes silent, and
    the controller it feeds half a second later: at t = 13.9 neither is past the limit, at
    t = 14.4 the importance node is (4.4 s), fed by the simulator's rounds meanwhile; the
    controller, starved of psi, is never blamed."""
    sim, imp, ctl = trio = children("simulator_node", "importance_node", "drone1/controller_node")
    g = Graph(sim, imp, ctl)
    dog = Watchdog(3.0, 1.0)
    assert dog.limit == 4.0
    for t in range(11):
        g.send(sim.name, imp.name, ctl.name)
        assert dog.hung(trio, g.count, g.fed, float(t)) is None
    g.send(ctl.name, sim.name)              # its answer to the last psi, at t = 10.5
    assert dog.hung(trio, g.count, g.fed, 10.5) is None
    assert dog.hung(trio, g.count, g.fed, 13.9) is None
    g.send(sim.name)                        # the simulator's rounds go on, held
    assert dog.hung(trio, g.count, g.fed, 14.4) == (imp, pytest.approx(4.4), False)
    assert dog.hung(trio, g.count, g.fed, 20.0) == (imp, pytest.approx(10.0), False)
    g.send(sim.name)
    assert dog.hung([sim, ctl], g.count, g.fed, 30.0) is None    # starved, not hung


def test_a_node_that_is_fed_nothing_is_not_blamed_but_the_simulator_is(children):
    """The simulator answers no one: silent past the limit, it is hung; the nodes after it
    were fed nothing meanwhile."""
    sim, imp, ctl = trio = children("simulator_node", "importance_node", "drone1/controller_node")
    g = Graph(sim, imp, ctl)
    dog = Watchdog(2.0, 0.0)
    g.send(sim.name, imp.name, ctl.name)
    assert dog.hung(trio, g.count, g.fed, 0.0) is None
    assert dog.hung([imp, ctl], g.count, g.fed, 10.0) is None
    assert dog.hung(trio, g.count, g.fed, 10.0) == (sim, pytest.approx(10.0), False)


def test_a_restarted_node_is_watched_from_its_first_message(children):
    """After a kill the watch restarts for every node; the restarted one (a new process) has
    RESTART_ALLOWANCE to send its first message, then the normal limit; an abandoned or dead
    node is not watched."""
    sim, imp, ctl = trio = children("simulator_node", "importance_node", "drone1/controller_node")
    other, = children("drone2/controller_node")
    g = Graph(sim, imp, ctl)
    g.feeds[other.name] = imp.name
    g.sent[other.name] = 0
    everyone = [*trio, other]
    dog = Watchdog(3.0, 0.0)
    g.send(sim.name, imp.name, ctl.name, other.name)
    assert dog.hung(everyone, g.count, g.fed, 0.0) is None
    g.send(sim.name, imp.name)
    assert dog.hung(everyone, g.count, g.fed, 3.5)[0] is ctl       # psi came, no command
    ctl.proc.kill()
    ctl.proc.wait()
    dog.restart()
    assert dog.hung(everyone, g.count, g.fed, 4.0) is None        # the watch starts again
    ctl.proc = subprocess.Popen(["sleep", "60"])                    # restarted
    other.abandoned = True
    assert dog.hung(everyone, g.count, g.fed, 5.0) is None
    at = 5.0 + RESTART_ALLOWANCE
    g.send(sim.name, imp.name)
    assert dog.hung(everyone, g.count, g.fed, at - 0.5) is None     # still starting
    g.send(sim.name, imp.name)
    assert dog.hung(everyone, g.count, g.fed, at + 0.5) == (ctl, pytest.approx(RESTART_ALLOWANCE + 0.5), True)
    g.send(ctl.name)                                                # its first command
    assert dog.hung(everyone, g.count, g.fed, at + 1.0) is None
    g.send(sim.name, imp.name)
    assert dog.hung(everyone, g.count, g.fed, at + 4.5) == (ctl, pytest.approx(3.5), False)
