"""Scripted controllers, as baselines: the survey pattern a practitioner flies (lawnmower), the
survey a planner with the importance map would fly (map sweep: a central plan made once at
t0), and a random walk."""
from __future__ import annotations

import numpy as np

from angle_coverage_ros.core.field import SquareGrid, VirtualField
from angle_coverage_ros.core.importance import ImportanceGrid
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


MAP_SWEEP_KEEP = 0.96      # of psi(t0) the map sweep covers: a margin over C >= 0.95


def photographing_spacing(p: MissionParameters, speed: float) -> float:
    """The widest spacing of straight passes at `speed` that photographs the line midway
    between two neighbouring passes (docs/design.md section 7): one pass gives a point d off
    its track delta-free exposure sqrt(2 pi) sigma / speed exp(-d^2 / (2 sigma^2)), so two
    passes s apart give the midline 2 sqrt(2 pi) sigma / speed exp(-s^2 / (8 sigma^2)), which
    must reach ln(10) / delta. 0.0 when even coincident passes would fall short."""
    ratio = 2.0 * np.sqrt(2.0 * np.pi) * p.sigma * p.delta / (speed * np.log(10.0))
    return 2.0 * p.sigma * float(np.sqrt(2.0 * np.log(ratio))) if ratio > 1.0 else 0.0


def balanced_groups(seconds: np.ndarray, n: int) -> np.ndarray:
    """The group (0..n-1) of each of the items, in order, so that the groups are contiguous
    and the largest group sum is the least possible (dynamic programming over the cuts)."""
    k = len(seconds)
    edge = np.concatenate([[0.0], np.cumsum(seconds)])
    worst = np.full((n + 1, k + 1), np.inf)    # worst[m, j]: items [0, j) in m groups
    cut = np.zeros((n + 1, k + 1), dtype=int)
    worst[0, 0] = 0.0
    for m in range(1, n + 1):
        for j in range(k + 1):
            for i in range(j + 1):             # the m-th group holds items [i, j)
                w = max(worst[m - 1, i], edge[j] - edge[i])
                if w < worst[m, j]:
                    worst[m, j], cut[m, j] = w, i
    group, j = np.zeros(k, dtype=int), k
    for m in range(n, 0, -1):
        group[cut[m, j]:j] = m - 1
        j = cut[m, j]
    return group


def sweep_axes(p: MissionParameters, angle_deg: float, spacing: float | None):
    """(along, across, top speed along, top speed across, spacing) of tracks along angle_deg
    (from +x); spacing None: 0.96 x photographing_spacing at the top speed along. ValueError
    when no spacing photographs at that speed."""
    a = np.radians(angle_deg)
    along, across = np.array([np.cos(a), np.sin(a)]), np.array([np.sin(a), -np.cos(a)])
    lo_u, hi_u = np.asarray(p.velocity_min, float), np.asarray(p.velocity_max, float)
    v_along = float(np.linalg.norm(_top_speed_towards(along, lo_u, hi_u)))
    v_across = float(np.linalg.norm(_top_speed_towards(across, lo_u, hi_u)))
    if spacing is None:
        spacing = 0.96 * photographing_spacing(p, v_along)
    if not (spacing > 0 and v_along > 0 and v_across > 0):
        raise ValueError(f"map sweep: no photographing spacing at {v_along:g} m/s along "
                         f"{angle_deg:g} degrees (spacing {spacing!r})")
    return along, across, v_along, v_across, spacing


def map_sweep_tracks(p: MissionParameters, angle_deg: float = 90.0, spacing: float | None = None,
                     keep: float = MAP_SWEEP_KEEP,
                     psi0: np.ndarray | None = None) -> list[np.ndarray]:
    """Boustrophedon routes over the squares of P that together hold `keep` of psi(t0), the
    densest first (the monitoring positions that matter; the sparse rest is left out), with
    tracks along the direction angle_deg (from +x), at most `spacing` apart (default 0.96 x
    photographing_spacing at the input box's top speed along them), the outermost a square
    inside the region's edge, each as long as the region's part of its strip. The tracks are
    split into contiguous groups whose longest flight time is the least possible, one per
    drone in the order of the drones' initial positions across the tracks (sweep_routes).
    psi0: psi(t0) on the squares of P, if the caller holds it (else compressed here)."""
    if not 0.0 < keep <= 1.0:
        raise ValueError(f"map sweep keep = {keep!r}: must be in (0, 1]")
    along, across, v_along, v_across, spacing = sweep_axes(p, angle_deg, spacing)
    g = SquareGrid.from_parameters(p)
    psi = ImportanceGrid.from_parameters(p)[0].psi if psi0 is None else psi0
    flat = np.sort(psi, axis=None)[::-1]
    level = flat[min(flat.size - 1, int(np.searchsorted(np.cumsum(flat), keep * flat.sum())))]
    dense = (psi >= level) & (psi > 0)
    xs = g.x0 + g.cell * (np.arange(g.nx) + 0.5)
    ys = g.y0 + g.cell * (np.arange(g.ny) + 0.5)
    x, y = np.meshgrid(xs, ys, indexing="ij")
    s_along = (x * along[0] + y * along[1])[dense]
    s_across = (x * across[0] + y * across[1])[dense]
    first, last = s_across.min() + g.cell, s_across.max() - g.cell
    k = 1 if last <= first else int(np.ceil((last - first) / spacing - 1e-9)) + 1
    offsets = np.linspace(first, last, k) if k > 1 else [0.5 * (first + last)]
    tracks = []                                  # (offset, start, end) along the track
    for o in offsets:
        on = np.abs(s_across - o) <= 0.5 * spacing + g.cell     # the strip it photographs
        if on.any():
            tracks.append((o, s_along[on].min(), s_along[on].max()))
    seconds = np.array([(hi - lo) / v_along + spacing / v_across for _, lo, hi in tracks])
    return sweep_routes(tracks, balanced_groups(seconds, p.n), along, across,
                        p.initial_positions_array())


def sweep_routes(tracks: list, group: np.ndarray, along: np.ndarray, across: np.ndarray,
                 starts: np.ndarray) -> list[np.ndarray]:
    """Boustrophedon waypoints per drone: group g's tracks (offset, start, end) go to the
    drone of rank g across, each group flown from the end nearest its drone. Every group is
    swept the same way across, so two neighbouring groups fly their common edge at different
    times (flown at once, (2)'s max over drones would give the strip between them only one
    pass); of the two ways, the one whose longest approach is shorter."""
    owner = np.argsort(starts @ across, kind="stable")     # group rank -> drone
    plans = []
    for way in (1, -1):
        routes: list[np.ndarray] = [np.zeros((0, 2))] * len(starts)
        for rank, drone in enumerate(owner):
            mine = [t for t, gr in zip(tracks, group) if gr == rank][::way]
            best = None
            for flip in (0, 1):
                pts = []
                for j, (o, lo, hi) in enumerate(mine):
                    ends = (lo, hi) if (j + flip) % 2 == 0 else (hi, lo)
                    pts += [e * along + o * across for e in ends]
                if pts and (best is None or np.linalg.norm(pts[0] - starts[drone]) <
                            np.linalg.norm(best[0] - starts[drone])):
                    best = np.array(pts)
            if best is not None:
                routes[drone] = best
        approach = max((np.linalg.norm(r[0] - s) for r, s in zip(routes, starts) if len(r)),
                       default=0.0)
        plans.append((approach, way, routes))
    return min(plans, key=lambda plan: plan[:2])[2]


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


class RouteController(ScriptedController):
    """Each drone flies its route (waypoints) at top speed, or at most `speed` m/s (None:
    the fastest the input box allows), and then stays where it is."""

    def __init__(self, p: MissionParameters, routes: list[np.ndarray], speed: float | None = None):
        super().__init__(p)
        if speed is not None and not speed > 0:
            raise ValueError(f"survey speed = {speed!r}: must be > 0 m/s")
        self.routes = routes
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


class LawnmowerController(RouteController):
    """The survey pattern mapping software plans: each drone sweeps its strip of the
    monitoring box (lawnmower_tracks)."""

    def __init__(self, p: MissionParameters, spacing: float | None = None,
                 speed: float | None = None):
        super().__init__(p, lawnmower_tracks(p, spacing), speed)


class MapSweepController(RouteController):
    """The survey a planner that holds the importance map would fly: map_sweep_tracks, at
    top speed. A central plan made once, at the first step from the mission's psi(t0),
    without collision rows: a reference for what planning buys, not a controller that
    adapts."""

    def __init__(self, p: MissionParameters, angle_deg: float = 90.0,
                 spacing: float | None = None):
        sweep_axes(p, angle_deg, spacing)           # a bad setting is refused now
        super().__init__(p, [], None)
        self.p, self.angle_deg, self.spacing = p, angle_deg, spacing

    def team_commands(self, importance, positions) -> list:
        if not self.routes:
            self.routes = map_sweep_tracks(self.p, self.angle_deg, self.spacing,
                                           psi0=importance.per_square())
        return super().team_commands(importance, positions)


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
