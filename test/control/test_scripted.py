"""The scripted baselines (control/scripted.py): the lawnmower, the map sweep and the random
walk, checked by brute force over the points and cells they must cover and by quadrature."""
import itertools

import numpy as np
import pytest

from angle_coverage_ros.sim.mission import run_mission


def test_lawnmower_spacing_rule_leaves_no_strip_unvisited(paper):
    from angle_coverage_ros.control.scripted import lawnmower_tracks, monitoring_box
    x0, x1, y0, y1 = monitoring_box(paper)
    routes = lawnmower_tracks(paper)
    tracks = np.unique(np.concatenate([r[:, 0] for r in routes]))
    xs = np.linspace(x0, x1, 2001)
    assert np.abs(xs[:, None] - tracks[None, :]).min(axis=1).max() <= paper.sigma + 1e-12
    for r in routes:
        assert r[:, 1].min() == pytest.approx(y0) and r[:, 1].max() == pytest.approx(y1)
    # and the team really flies it within the mission: every point of the box comes within
    # sigma (plus one step's travel) of a drone
    rec, _ = run_mission(paper, controller="lawnmower")
    gx, gy = np.meshgrid(np.linspace(x0, x1, 60), np.linspace(y0, y1, 60))
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    flown = rec.positions.reshape(-1, 2)
    reach = np.sqrt(((pts[:, None] - flown[None]) ** 2).sum(-1)).min(axis=1)
    assert reach.max() <= paper.sigma + 0.5 * paper.dt * 0.5 + 1e-9
    assert np.all(np.abs(rec.commands) <= 0.5 + 1e-12)


def test_lawnmower_speed_caps_the_command(paper):
    rec, info = run_mission(paper, duration=3.0, controller="lawnmower", lawnmower=(0.15, 0.3))
    speed = np.linalg.norm(rec.commands, axis=-1)
    assert speed.max() <= 0.3 + 1e-12
    assert speed.max() >= 0.3 - 1e-9                 # it does fly at the cap
    assert info["lawnmower"] == [0.15, 0.3]
    fast, _ = run_mission(paper, duration=3.0, controller="lawnmower")
    assert np.linalg.norm(fast.commands, axis=-1).max() > 0.3 + 0.1


def test_random_walk_is_seeded_bounded_and_at_top_speed(paper):
    a, _ = run_mission(paper, controller="random", seed=3)
    b, _ = run_mission(paper, controller="random", seed=3)
    c, _ = run_mission(paper, controller="random", seed=4)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert not np.array_equal(a.positions, c.positions)
    (x0, x1), (y0, y1) = paper.field_x_range, paper.field_y_range
    assert a.positions[..., 0].min() >= x0 and a.positions[..., 0].max() <= x1
    assert a.positions[..., 1].min() >= y0 and a.positions[..., 1].max() <= y1
    speed = np.abs(a.commands).max(axis=-1)
    np.testing.assert_allclose(speed, 0.5, rtol=1e-12)      # one component always at the box


def test_photographing_spacing_gives_the_midline_exactly_its_exposure(paper):
    """Two straight passes at speed v, s apart: the point midway gets, by quadrature over
    each pass, 2 int exp(-((v t)^2 + (s/2)^2) / (2 sigma^2)) dt, which at the spacing the
    rule gives must be ln(10) / delta; a wider spacing falls short."""
    from angle_coverage_ros.control.scripted import photographing_spacing
    for v in (0.5, 0.5 * np.sqrt(2.0)):
        s = photographing_spacing(paper, v)
        t = np.linspace(-3.0, 3.0, 600001)

        def exposure(spacing):
            h = np.exp(-((v * t) ** 2 + (spacing / 2) ** 2) / (2 * paper.sigma ** 2))
            return 2 * np.trapezoid(h, t)
        assert exposure(s) == pytest.approx(np.log(10) / paper.delta, rel=1e-9)
        assert exposure(1.01 * s) < np.log(10) / paper.delta
    assert photographing_spacing(paper, 0.5) == pytest.approx(0.2495, abs=1e-4)
    assert photographing_spacing(paper, 100.0) == 0.0          # no pass is slow enough


@pytest.mark.parametrize("angle", [90.0, 45.0])
def test_map_sweep_covers_the_dense_squares_in_balanced_contiguous_groups(paper, angle):
    """Brute force over the squares: every square among those holding 96 % of psi(t0)
    lies within half a spacing (plus a square) across of a track and within its length; tracks are at most the spacing apart; each drone's tracks are contiguous, the
    groups' flight times differ by at most one track's, and every group is swept the same
    way across (the shared edges flown at different times)."""
    from angle_coverage_ros.control.scripted import (MAP_SWEEP_KEEP, map_sweep_tracks,
                                                     photographing_spacing)
    from angle_coverage_ros.core.importance import ImportanceGrid
    a = np.radians(angle)
    along, across = np.array([np.cos(a), np.sin(a)]), np.array([np.sin(a), -np.cos(a)])
    speed = 0.5 / max(abs(along[0]), abs(along[1]))
    spacing = 0.96 * photographing_spacing(paper, speed)
    routes = map_sweep_tracks(paper, angle)
    grid, _ = ImportanceGrid.from_parameters(paper)
    g, psi = grid.grid, grid.psi
    order = np.argsort(psi, axis=None)[::-1]
    top = order[:np.searchsorted(np.cumsum(psi.ravel()[order]), MAP_SWEEP_KEEP * psi.sum()) + 1]
    ix, iy = np.unravel_index(top, psi.shape)
    pts = np.column_stack([g.x0 + g.cell * (ix + 0.5), g.y0 + g.cell * (iy + 0.5)])
    tracks = []            # (offset across, lo, hi along), of every drone, in route order
    for r in routes:
        assert len(r) % 2 == 0 and len(r) > 0
        legs = r.reshape(-1, 2, 2)
        off = legs @ across
        np.testing.assert_allclose(off[:, 0], off[:, 1], atol=1e-9)    # straight along
        tracks.append([(o, *sorted(leg @ along)) for o, leg in zip(off[:, 0], legs)])
    flat = sorted(t for group in tracks for t in group)
    offsets = np.array([t[0] for t in flat])
    assert np.diff(offsets).max() <= spacing + 1e-9
    for q in pts:
        u, v = q @ along, q @ across
        near = [t for t in flat if abs(t[0] - v) <= spacing / 2 + g.cell]
        assert any(t[1] - 1e-9 <= u <= t[2] + 1e-9 for t in near), q
    ranks = sorted(range(paper.n), key=lambda i: tracks[i][0][0])
    ways = set()
    for k in ranks:
        o = [t[0] for t in tracks[k]]
        ways.add(np.sign(o[-1] - o[0]) if len(o) > 1 else 0)
        assert np.all(np.isin(o, offsets[np.argmin(abs(offsets - min(o))):][:len(o)]))
    assert len(ways - {0}) == 1
    # the groups' flight times: their longest is the least of every contiguous split (brute
    # force over the cuts); a track costs its length at top speed plus one turn
    turn = spacing / (0.5 / max(abs(across[0]), abs(across[1])))
    cost = [(hi - lo) / speed + turn for _, lo, hi in flat]
    mine = max(sum((hi - lo) / speed + turn for _, lo, hi in group) for group in tracks)
    best = min(max(sum(cost[:i]), sum(cost[i:j]), sum(cost[j:]))
               for i, j in itertools.combinations(range(len(cost) + 1), 2))
    assert mine == pytest.approx(best, rel=1e-9)


def test_map_sweep_photographs_95_percent_of_the_paper_case(paper):
    """Flown from the paper's start (planned once, top speed): C >= 0.95 by 25 s, beyond
    the sampled estimate's 95 % interval, and not yet at 10 s; it never leaves P."""
    from angle_coverage_ros.analysis.sampled import sampled_exact_along
    p = paper.replace(duration=25.0)
    rec, info = run_mission(p, controller="map_sweep", map_sweep=(90.0, None))
    assert info["map_sweep"] == [90.0, None]
    assert np.abs(rec.commands).max() <= 0.5 + 1e-12
    (x0, x1), (y0, y1) = paper.field_x_range, paper.field_y_range
    assert rec.positions[..., 0].min() >= x0 and rec.positions[..., 0].max() <= x1
    assert rec.positions[..., 1].min() >= y0 and rec.positions[..., 1].max() <= y1
    s = sampled_exact_along(p, rec.positions, sample_size=20000, seed=0)
    assert s.C[-1] - s.C_half_width[-1] >= 0.95
    assert s.C[100] + s.C_half_width[100] < 0.95
