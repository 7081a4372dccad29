"""A node that is alive but has sent nothing for too long during the mission is hung.

Each node answers the one before it: the simulator's /clock starts a round, the importance
node answers the poses with psi, each controller answers pose and psi with its command. In
lock-step a silent controller keeps the simulator, and so every other node, waiting for up to
ros.lockstep_timeout, so that much silence is anyone's share of a round; beyond it, silence
for --hang-timeout is a hang. The longest silence is blamed: when the importance node hangs,
the controllers it starves went quiet just after it."""
from __future__ import annotations

from collections.abc import Callable, Iterable

from angle_coverage_ros.launcher.hosts import DISCOVERY_SERVER_NAME
from angle_coverage_ros.launcher.supervisor import Child

DEFAULT_HANG_TIMEOUT = 30.0     # wall seconds; a control step or psi update takes milliseconds
# a restarted node starts Python, loads its kernels and is discovered anew (DDS: up to a few
# seconds) before its first message; it is watched from that message on, or hung after this
RESTART_ALLOWANCE = 60.0


class Watchdog:
    """hung(children, sent, fed, now): the child silent longest beyond its limit while fed,
    for how long, and whether it is still starting after a restart.

    sent(child) counts what the child has sent so far (its clocks, psi messages or commands),
    fed(child) what it answers (poses, psi; None: the simulator, which answers no one). A
    child is silent since that count last grew or since the watch (re)started, and hung only
    if what it answers kept coming meanwhile: controllers starved by a hung importance node on
    another host are not blamed for it. A restarted child (its process changed) has
    RESTART_ALLOWANCE, or the limit if longer, until its first message."""

    def __init__(self, hang_timeout: float, round_wait: float):
        self.hang_timeout = hang_timeout
        self.limit = hang_timeout + round_wait
        # name -> (pid, sent, what it had been fed then, since, answered since it started)
        self._since: dict[str, tuple] = {}

    def restart(self) -> None:
        """Watch afresh: after a kill, the others wait for the node's restart or its hold."""
        self._since = {name: (pid, sent, fed, None, up) for name, (pid, sent, fed, _, up)
                       in self._since.items()}

    def hung(self, children: Iterable[Child], sent: Callable[[Child], int],
             fed: Callable[[Child], int | None], now: float) -> tuple[Child, float, bool] | None:
        worst = None
        for c in children:
            if (c.proc is None or c.abandoned or c.proc.poll() is not None
                    or c.name == DISCOVERY_SERVER_NAME):       # it answers no round
                continue
            count, given = sent(c), fed(c)
            pid, seen, had, since, up = self._since.get(c.name, (c.proc.pid, count, given,
                                                                  None, True))
            if pid != c.proc.pid:               # restarted: not up until it sends
                self._since[c.name] = (c.proc.pid, count, given, now, False)
                continue
            if since is None or count != seen:
                self._since[c.name] = (pid, count, given, now, up or count != seen)
                continue
            silent = now - since
            if (silent > (self.limit if up else max(self.limit, RESTART_ALLOWANCE))
                    and (given is None or given != had)
                    and (worst is None or silent > worst[1])):
                worst = (c, silent, not up)
        return worst
