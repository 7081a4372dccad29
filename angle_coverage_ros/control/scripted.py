"""Controllers that ignore importance: the survey pattern a practitioner flies (lawnmower) and
a random walk, as baselines."""
from __future__ import annotations

import numpy as np

from angle_coverage_ros.core.field import VirtualField
from angle_coverage_ros.core.parameters import MissionParameters, load_importance_map
from angle_coverage_ros.core.qp import QPResult


def _top_speed_towards(d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The fastest velocity along direction d that the input box allows."""
    scale = np.inf
    for k in range(2):
        if d[k] > 0:
            scale = min(scale, hi[k] / d[k])
        elif d[k] < 0:
            scale = min(scale, lo[k] / d[k])
    return d * scale if np.isfinite(scale) else np.zeros(2)


def monitoring_box(p: MissionParameters) -> tuple[float, float, float, float]:
    """The rectangle holding every cell's monitoring position zeta, within P; with an
    importance map, of the cells whose weight is positive (what a survey planner would
    cover). zeta = (x, y) - offset, so per axis the box is the points' range minus the
    offsets' range."""
    field = VirtualField.from_parameters(p)
    off = field.view_offsets().reshape(-1, 2)
    xs, ys = field.xs, field.ys
    w = load_importance_map(p)
    if w is not None:
        xs, ys = xs[(w > 0).any(axis=1)], ys[(w > 0).any(axis=0)]
    x0 = max(p.field_x_range[0], xs.min() - off[:, 0].max())
    x1 = min(p.field_x_range[1], xs.max() - off[:, 0].min())
    y0 = max(p.field_y_range[0], ys.min() - off[:, 1].max())
    y1 = min(p.field_y_range[1], ys.max() - off[:, 1].min())
    return x0, x1, y0, y1


def lawnmower_tracks(p: MissionParameters, spacing: float | None = None) -> list[np.ndarray]:
    """Boustrophedon routes, one strip of the monitoring box per drone (left to right in the
    order of the drones' initial x). Rule: tracks at most 2 sigma apart, spread evenly over
    the strip, so no point of the box is farther than sigma from a track (there
    hbar >= exp(-1/2))."""
    spacing = 2.0 * p.sigma if spacing is None else spacing
    x0, x1, y0, y1 = monitoring_box(p)
    n = p.n
    width = (x1 - x0) / n
    order = np.argsort(p.initial_positions_array()[:, 0], kind="stable")
    routes: list[np.ndarray] = [np.zeros((0, 2))] * n
    for strip, drone in enumerate(order):
        lo = x0 + strip * width
        k = max(1, int(np.ceil(width / spacing - 1e-12)))
        xs = lo + (np.arange(k) + 0.5) * width / k
        pts = []
        for j, x in enumerate(xs):
            ends = (y0, y1) if j % 2 == 0 else (y1, y0)
            pts += [(x, ends[0]), (x, ends[1])]
        routes[drone] = np.array(pts)
    return routes


class ScriptedController:
    """A controller that ignores importance: a velocity per drone from its own rule."""

    def __init__(self, p: MissionParameters):
        self.lo, self.hi = np.asarray(p.velocity_min, float), np.asarray(p.velocity_max, float)
        self.dt = p.dt

    def team_commands(self, importance, positions) -> list:
        return [QPResult(u, 0.0) for u in self.velocities(np.asarray(positions, float))]

    def step(self, importance, positions: np.ndarray, dt: float, covering=None) -> list:
        """TeamController: the rule's velocities (a lost drone's track is simply lost); the
        mission's importance is decayed over dt."""
        out = self.team_commands(importance, positions)
        if dt:
            importance.decay(positions, dt)
        return out


class LawnmowerController(ScriptedController):
    """The survey pattern mapping software plans: each drone sweeps its strip at top speed,
    or at most `speed` m/s (None: the fastest the input box allows)."""

    def __init__(self, p: MissionParameters, spacing: float | None = None,
                 speed: float | None = None):
        super().__init__(p)
        if speed is not None and not speed > 0:
            raise ValueError(f"lawnmower speed = {speed!r}: must be > 0 m/s")
        self.routes = lawnmower_tracks(p, spacing)
        self.next = [0] * p.n
        self.speed = speed

    def velocities(self, positions: np.ndarray) -> list[np.ndarray]:
        out = []
        for i, pos in enumerate(positions):
            u = np.zeros(2)
            while self.next[i] < len(self.routes[i]):
                d = self.routes[i][self.next[i]] - pos
                fast = _top_speed_towards(d, self.lo, self.hi)
                if self.speed is not None and np.linalg.norm(fast) > self.speed:
                    fast = fast * (self.speed / np.linalg.norm(fast))
                if np.all(np.abs(d) <= np.abs(fast) * self.dt + 1e-12):
                    self.next[i] += 1          # reached within this step
                    if np.linalg.norm(d) > 1e-12:
                        u = d / self.dt
                        break
                    continue
                u = fast
                break
            out.append(u)
        return out


class RandomWalkController(ScriptedController):
    """A bounded random walk at top speed: the heading turns by N(0, turn) each step and the
    walk reflects off the walls of P. Seeded: the same seed flies the same walk."""

    def __init__(self, p: MissionParameters, seed: int = 0, turn: float = 0.6):
        super().__init__(p)
        self.rng = np.random.default_rng(seed)
        self.heading = self.rng.uniform(-np.pi, np.pi, p.n)
        self.turn = turn
        self.box = (p.field_x_range, p.field_y_range)

    def velocities(self, positions: np.ndarray) -> list[np.ndarray]:
        self.heading += self.rng.normal(0.0, self.turn, len(self.heading))
        out = []
        for i, pos in enumerate(positions):
            u = _top_speed_towards(np.array([np.cos(self.heading[i]), np.sin(self.heading[i])]),
                                   self.lo, self.hi)
            nxt = pos + self.dt * u
            for k, (lo, hi) in enumerate(self.box):
                if not lo <= nxt[k] <= hi:
                    u[k] = -u[k]
            self.heading[i] = np.arctan2(u[1], u[0])
            out.append(u)
        return out
