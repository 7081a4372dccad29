import math

import numpy as np
import pytest

from angle_coverage_ros.analysis.photographed import exact_along
from angle_coverage_ros.core.field import VirtualField, monitoring_position, performance
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.analysis.sampled import (exposure_bound, sampled_exact_along, square_exposure,
                                                 teleporting_greedy)
from angle_coverage_ros.sim.mission import run_mission


@pytest.fixture(scope="module")
def paper_flight(paper):
    """10 s of the paper's mission and the exact (J_phi, C) over all 1.5e7 cells along it."""
    rec, _ = run_mission(paper, duration=10.0)
    return rec, exact_along(paper, rec.positions)


def test_sampled_C_and_J_contain_the_exact_values(paper, paper_flight):
    rec, (J, C) = paper_flight
    s = sampled_exact_along(paper, rec.positions, sample_size=50000, seed=3)
    assert s.t == pytest.approx(rec.t)
    for k in (len(rec.t) // 2, len(rec.t) - 1):
        assert 0.1 < C[k] < 0.9                       # neither trivially 0 nor 1
        assert abs(s.C[k] - C[k]) <= s.C_half_width[k]
        assert abs(s.J_phi[k] - J[k]) <= s.J_phi_half_width[k]
    assert s.J_phi[0] == pytest.approx(6.57974, rel=1e-5)     # J0 = m A of the paper's case


def test_uniform_interval_is_the_binomial_one(paper, paper_flight):
    rec, _ = paper_flight
    N = 20000
    s = sampled_exact_along(paper, rec.positions, sample_size=N, seed=1)
    k = len(rec.t) - 1
    assert s.sample_size == N
    assert s.C_half_width[k] == pytest.approx(1.96 * math.sqrt(s.C[k] * (1 - s.C[k]) / N), rel=1e-3)


def test_same_seed_same_estimate(paper, paper_flight):
    rec, _ = paper_flight
    a = sampled_exact_along(paper, rec.positions, sample_size=5000, seed=11)
    b = sampled_exact_along(paper, rec.positions, sample_size=5000, seed=11)
    c = sampled_exact_along(paper, rec.positions, sample_size=5000, seed=12)
    assert np.array_equal(a.C, b.C) and np.array_equal(a.J_phi, b.J_phi)
    assert not np.array_equal(a.J_phi, c.J_phi)


def small_case() -> MissionParameters:
    """m = 4 * 4 * 2 * 6 * 2 = 384 cells: brute force over all of them is cheap."""
    return MissionParameters(
        initial_positions=(0.0, 0.0, 0.4, 0.3), field_x_range=(-0.6, 0.6),
        field_y_range=(-0.6, 0.6), field_cell=0.05, target_x_range=(-0.1, 0.1),
        target_y_range=(-0.1, 0.1), target_cell_xy=0.05, target_z_range=(0.0, 0.5),
        target_cell_z=0.25, cell_theta_h_deg=60.0, theta_v_range_deg=(60.0, 90.0),
        cell_theta_v_deg=15.0, collision_distance=0.3, initial_importance=2.0)


def brute_force(p, positions, weights=None):
    """Every cell's phi by the definition: zeta, h, max over drones, h < 1e-6 dropped."""
    f = VirtualField.from_parameters(p)
    idx = np.stack(np.unravel_index(np.arange(f.m), f.shape), axis=-1)
    zeta = monitoring_position(f.cells(idx), p.altitude)
    phi0 = np.full(f.m, p.initial_importance)
    if weights is not None:
        phi0 = phi0 * weights[idx[:, 0], idx[:, 1]]
    phi, J, C = phi0.copy(), [], []
    for k in range(len(positions)):
        if k:
            h = performance(positions[k - 1][:, None, :], zeta[None], p.sigma).max(axis=0)
            phi = phi * np.exp(-p.delta * p.dt * np.where(h < 1e-6, 0.0, h))
        J.append(phi.sum() * f.cell_volume)
        C.append(phi0[phi <= 0.1 * phi0].sum() / phi0.sum())
    return np.array(J), np.array(C)


def small_trajectory(p, steps=60):
    t = np.arange(steps + 1) * p.dt
    a = np.stack((0.15 * np.cos(t), 0.15 * np.sin(1.3 * t)), axis=-1)
    b = np.stack((0.3 - 0.1 * t / t[-1], 0.2 * np.cos(0.7 * t)), axis=-1)
    return np.stack((a, b), axis=1)


def test_every_cell_gives_the_brute_force_values():
    p = small_case()
    pos = small_trajectory(p)
    J, C = brute_force(p, pos)
    s = sampled_exact_along(p, pos, sample_size=None)
    assert s.census and s.sample_size == 384
    assert 0.2 < C[-1] < 1.0
    assert s.C == pytest.approx(C, abs=1e-12)
    assert s.J_phi == pytest.approx(J, rel=1e-12)
    assert np.all(s.C_half_width == 0) and np.all(s.J_phi_half_width == 0)
    # the full 5-D pass agrees as well, at any phi(t0) (a cell is photographed at 0.1 phi(t0))
    for phi0 in (p.initial_importance, 1e-3, 1e3):
        J, C = brute_force(p.replace(initial_importance=phi0), pos)
        J_exact, C_exact = exact_along(p.replace(initial_importance=phi0), pos)
        assert C_exact == pytest.approx(C, abs=1e-12)
        assert J_exact == pytest.approx(J, rel=1e-9)


def test_weighted_census_gives_the_brute_force_values():
    p = small_case()
    pos = small_trajectory(p)
    w = np.array([[0.0, 1.0, 2.0, 0.5], [3.0, 0.0, 1.0, 1.0], [1.0, 1.0, 0.0, 4.0], [0.2, 2.0, 1.0, 1.0]])
    J, C = brute_force(p, pos, w)
    s = sampled_exact_along(p, pos, sample_size=None, weights=w)
    assert C[-1] != pytest.approx(brute_force(p, pos)[1][-1])   # the weights matter
    assert s.C == pytest.approx(C, abs=1e-12)
    assert s.J_phi == pytest.approx(J, rel=1e-12)


def _bisect(holds, lo, hi):
    """The boundary of a predicate true at lo and false at hi, to rounding."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return lo


def test_paper_exposure_bound(paper):
    b = exposure_bound(paper)
    assert b.H_max == pytest.approx(2.36e5, rel=5e-3)
    assert math.hypot(*b.at) < 0.1                   # at the centre
    # Each budget recomputed from psi(t0) alone (docs/design.md section 7). The weighted
    # one from H_max = m / area * 2 pi sigma^2 (area 4 m2): 12.7 s to J <= 0.05 J0, 9.3 s to
    # C >= 0.95. The squares' one: the squares of psi > 0 get at most n S_max squares'
    # worth of exposure a second, S_max = 2 pi sigma^2 / cell^2 (the lattice sum, as in
    # the uniform test below: every square 15 sigma inside P at the centre).
    model, info = ImportanceGrid.from_parameters(paper)
    q, total, m = model.psi[model.psi > 0], info["J0"] / info["A"], info["m"]
    delta, n, E = paper.delta, paper.n, math.log(10) / paper.delta
    weighted = n * (m / 4.0) * 2 * math.pi * paper.sigma ** 2       # cells a second
    squares = n * SQUARES                                           # squares a second
    assert b.S_max == pytest.approx(SQUARES, rel=1e-12)
    assert 12.7 < m * math.log(20) / (delta * weighted) < 12.8
    assert 9.28 < 0.95 * m * E / weighted < 9.29

    def t_J(r):       # every square above the level L brought down to it: sum min(q, L) = r Phi0
        L = _bisect(lambda L: np.minimum(q, L).sum() <= r * total, 0.0, q.max())
        return max(np.log(q[q > L] / L).sum() / (delta * squares),
                   m * math.log(1 / r) / (delta * weighted))

    def t_C(c):       # E on each of the densest squares holding c Phi0, the last one in part
        held, count = 0.0, 0.0
        for v in sorted(q.tolist(), reverse=True):
            if held + v >= c * total:
                count += (c * total - held) / v
                break
            held, count = held + v, count + 1
        return max(count * E / squares, c * m * E / weighted)

    def t_C_on_floor(c):   # the floor's level L photographs the squares with q >= 10 L
        L = _bisect(lambda L: q[q >= 10 * L].sum() >= c * total, 0.0, q.max())
        return np.log(q[q > L] / L).sum() / (delta * squares)

    def J_floor(t):
        L = _bisect(lambda L: np.log(q[q > L] / L).sum() >= delta * squares * t, 0.0, q.max())
        return max(np.minimum(q, L).sum() / total, math.exp(-delta * weighted * t / m))

    # the times docs/design.md quotes, then the package's to rounding
    assert [round(t_J(0.05), 1), round(t_J(0.02), 1), round(t_C(0.95), 1)] == [19.6, 27.2, 12.1]
    assert round(t_C_on_floor(0.95), 1) == 21.3
    for r in (0.05, 0.02, 0.5):
        assert b.t_J(r) == pytest.approx(t_J(r), rel=1e-9)
    for c in (0.95, 0.5):
        assert b.t_C(c) == pytest.approx(t_C(c), rel=1e-9)
        assert b.t_C_on_floor(c) == pytest.approx(t_C_on_floor(c), rel=1e-9)
    for t in (1.0, 4.0, 19.6):
        assert b.J_floor(t) == pytest.approx(J_floor(t), rel=1e-9)


SQUARES = 2 * math.pi * 0.1 ** 2 / 0.03 ** 2     # 2 pi sigma^2 / cell^2 of the paper's grid


def test_uniform_squares_give_the_same_bound_from_both_budgets(paper):
    # A lattice of Gaussians sums to its integral over the lattice's cell up to terms of
    # exp(-2 pi^2 sigma^2 / cell^2) = exp(-219) (Poisson summation), anywhere 15 sigma
    # inside P: S_max = 2 pi sigma^2 / cell^2. With every square alike, the fewest squares
    # holding c of the mass are c l, and water-filling brings all to r.
    b = exposure_bound(paper, np.ones((100, 100)))
    E, n = math.log(10) / paper.delta, paper.n
    assert b.S_max == pytest.approx(SQUARES, rel=1e-12)
    assert b.t_C(0.95) == pytest.approx(0.95 * 1e4 * E / (n * SQUARES), rel=1e-9)
    assert b.t_J(0.05) == pytest.approx(1e4 * math.log(20) / (paper.delta * n * SQUARES), rel=1e-9)
    assert b.J_floor(3.0) == pytest.approx(math.exp(-paper.delta * n * SQUARES * 3.0 / 1e4), rel=1e-9)


def test_two_levels_of_importance_by_hand(paper):
    # The left half of the squares at 1, the right half at 1/4: Phi0 = 5000 + 1250.
    psi0 = np.ones((100, 100))
    psi0[50:] = 0.25
    b = exposure_bound(paper, psi0)
    delta, n, E = paper.delta, paper.n, math.log(10) / paper.delta
    # C >= 0.95 needs 5937.5 of mass: all 5000 dense squares and 937.5 / 0.25 sparse ones
    assert b.t_C(0.95) == pytest.approx(8750 * E / (n * SQUARES), rel=1e-9)
    # the weighted budget would allow 5937.5 squares' worth: 1.47 times sooner
    assert 0.95 * b.m * E / (n * b.H_max) == pytest.approx(5937.5 * E / (n * SQUARES), rel=1e-6)
    # J <= 0.1 J0: every square brought down to L = 625 / 10000
    L = 0.1 * 6250 / 1e4
    B = (5000 * math.log(1 / L) + 5000 * math.log(0.25 / L)) / delta
    assert b.t_J(0.1) == pytest.approx(B / (n * SQUARES), rel=1e-9)
    # J <= 0.5 J0: only the dense half exposed, to L = (3125 - 1250) / 5000 = 0.375 > 1/4
    assert b.t_J(0.5) == pytest.approx(5000 * math.log(1 / 0.375) / (delta * n * SQUARES), rel=1e-9)
    # the floor at the budget that brings the dense half to 1/4: J = 2500 / 6250
    t = 5000 * math.log(4) / (delta * n * SQUARES)
    assert b.J_floor(t) == pytest.approx(2500 / 6250, rel=1e-9)
    assert b.J_floor(b.t_J(0.1)) == pytest.approx(0.1, rel=1e-9)
    # The exposure at the floor photographs the squares 10 times above its level. C >= 0.95
    # needs a sparse one, so the level must fall to 0.025 and the dense half is exposed to
    # ln(40) / delta meanwhile: 1.49 times the bound's time.
    assert b.t_C_on_floor(0.95) == pytest.approx(
        5000 * (math.log(40) + math.log(10)) / (delta * n * SQUARES), rel=1e-9)
    # C >= 0.7 needs dense squares only (level 0.1), yet the sparse ones, above it, get some
    assert b.t_C_on_floor(0.7) == pytest.approx(
        5000 * (math.log(10) + math.log(2.5)) / (delta * n * SQUARES), rel=1e-9)


def test_the_floors_exposure_photographs_c_when_a_general_solver_says_so(paper):
    # The least J for a given total exposure, found by SLSQP on 12 squares of random
    # importance, photographs C >= c just after t_C_on_floor(c) and not just before.
    from scipy.optimize import minimize

    rng = np.random.default_rng(3)
    psi0 = np.zeros((100, 100))
    psi0[40:43, 40:44] = rng.uniform(0.05, 1.0, (3, 4))
    b = exposure_bound(paper, psi0)
    q, delta, E = psi0[psi0 > 0], paper.delta, math.log(10) / paper.delta

    def photographed(t):
        budget = paper.n * b.S_max * t
        res = minimize(lambda e: float(q @ np.exp(-delta * e)), np.full(q.size, budget / q.size),
                       jac=lambda e: -delta * q * np.exp(-delta * e), method="SLSQP",
                       bounds=[(0.0, None)] * q.size, options={"ftol": 1e-15, "maxiter": 500},
                       constraints=[{"type": "eq", "fun": lambda e: e.sum() - budget}])
        assert res.success
        return q[res.x >= E].sum() / q.sum()

    for c in (0.5, 0.8, 0.95):
        t = b.t_C_on_floor(c)
        assert photographed(1.01 * t) >= c > photographed(0.99 * t)


def test_one_square_one_drone_the_bound_is_a_hover(paper):
    # One square of importance and one drone: S_max = 1 at its centre, so the bound says
    # exp(-delta t), which a drone hovering there reaches exactly.
    p = paper.replace(initial_positions=(-1.485 + 0.03 * 60, -1.485 + 0.03 * 40))
    psi0 = np.zeros((100, 100))
    psi0[60, 40] = 2.0
    b = exposure_bound(p, psi0)
    assert b.S_max == pytest.approx(1.0, rel=1e-9)
    assert b.t_C(1.0) == pytest.approx(math.log(10) / p.delta, rel=1e-9)
    assert b.t_J(0.05) == pytest.approx(math.log(20) / p.delta, rel=1e-9)
    hover = ImportanceGrid(ImportanceGrid.from_parameters(p)[0].grid, psi0.copy(), 1.0,
                           p.sigma, p.delta)
    steps = round(b.t_J(0.05) / p.dt)
    for _ in range(steps):
        hover.decay(np.array([p.initial_positions[:2]]), p.dt)
    assert hover.psi.sum() / 2.0 == pytest.approx(math.exp(-p.delta * steps * p.dt), rel=1e-12)
    assert b.J_floor(steps * p.dt) == pytest.approx(math.exp(-p.delta * steps * p.dt), rel=1e-12)


def test_exposure_bound_is_the_gaussian_integral_over_the_cell_density(paper):
    # Near the centre every view offset's zeta grid covers the drone's Gaussian, so
    # H_max -> m / area(B_xy) * 2 pi sigma^2 = 1.5e7 / 4 * 2 pi 0.01.
    b = exposure_bound(paper)
    assert b.H_max == pytest.approx(1.5e7 / 4.0 * 2 * math.pi * 0.01, rel=1e-4)


def test_exposure_bound_counts_cells_of_mean_importance(paper):
    psi0 = ImportanceGrid.from_parameters(paper)[0].psi
    assert exposure_bound(paper, 3.0 * psi0).H_max == pytest.approx(exposure_bound(paper).H_max, rel=1e-9)


def test_weighted_intervals_hold_the_census_value_95_times_in_100():
    p = small_case()
    pos = small_trajectory(p)
    w = np.outer([0.0, 1.0, 3.0, 1.0], [2.0, 1.0, 0.5, 1.0])
    k = len(pos) - 1
    full = sampled_exact_along(p, pos, sample_size=None, weights=w)
    runs = [sampled_exact_along(p, pos, sample_size=3000, seed=seed, weights=w) for seed in range(400)]
    in_C = np.mean([abs(s.C[k] - full.C[k]) <= s.C_half_width[k] for s in runs])
    in_J = np.mean([abs(s.J_phi[k] - full.J_phi[k]) <= s.J_phi_half_width[k] for s in runs])
    # 400 draws of a 95 % event: 0.95 +- 2.3 standard errors (0.011)
    assert 0.925 <= in_C <= 0.975 and 0.925 <= in_J <= 0.975


def test_square_exposure_of_a_hover_and_of_two_drones_by_hand(paper):
    # Square (60, 40) has its centre at (0.315, -0.285); one drone hovers there for 7 steps
    # and a second one, 0.09 m away along x, joins for the last 3 (max over drones, not sum).
    c = (-1.485 + 0.03 * 60, -1.485 + 0.03 * 40)
    far = (c[0] + 0.09, c[1])
    rows = [[*c, 9.0, 9.0]] * 4 + [[*c, *far]] * 3 + [[*far, *far]] * 5
    e = square_exposure(paper, np.array(rows), 7)
    dt, g = paper.dt, math.exp(-0.09 ** 2 / (2 * 0.1 ** 2))
    assert e[60, 40] == pytest.approx(7 * dt, rel=1e-12)
    assert e[63, 40] == pytest.approx(4 * dt * g + 3 * dt, rel=1e-12)     # under the second
    assert e[57, 40] == pytest.approx(7 * dt * g, rel=1e-12)              # away from both
    assert e[60, 43] == pytest.approx(7 * dt * g, rel=1e-12)
    assert square_exposure(paper, np.array(rows), 0).max() == 0.0


def test_square_exposure_gives_the_compressed_models_psi(paper, paper_flight):
    rec, _ = paper_flight
    steps = len(rec.positions) - 1
    psi0 = ImportanceGrid.from_parameters(paper)[0].psi
    e = square_exposure(paper, rec.positions, steps)
    psi = rec.psi_snapshots[max(rec.psi_snapshots)]             # at t = 10 s, after every step
    assert psi == pytest.approx(psi0 * np.exp(-paper.delta * e), rel=1e-12, abs=0)


@pytest.mark.parametrize("aim", ["J", "C"])
def test_teleporting_greedy_hovers_on_lone_squares_by_hand(paper, aim):
    # Two equal squares of importance 1.2 m apart, two drones: each is placed on one and
    # hovers. E = ln(10) / 5 = 0.46 s photographs (5 steps of 0.1 s); J <= 0.05 J0 needs
    # ln(20) / 5 = 0.60 s (6 steps), which aim "C" never gives: once both are photographed
    # nothing is left to aim at.
    psi0 = np.zeros((100, 100))
    psi0[30, 50] = psi0[70, 50] = 1.0
    p = paper.replace(initial_positions=(0.0, 0.0, 0.0, 1.0))
    assert teleporting_greedy(p, aim, psi0) == {"t_J_0.05": 0.6 if aim == "J" else None,
                                                "t_C_0.95": 0.5}
    # 0.3 m apart, closer than d_ca = 0.5 m. The blurred score is highest on the square with
    # more left (1 + e^-4.5 against 0.98 one square off, 0.65 midway), so one drone sits there;
    # the nearest square centre 0.5 m from it is 17 squares (0.51 m) along the line, 0.21 m
    # beyond the other square (off the line the nearest is sqrt(61) squares away), so the
    # second drone sits there. Per step the first square gets dt, the other dt g with
    # g = exp(-0.21^2 / (2 sigma^2)) = 0.110 (the first drone's e^-4.5 is less: max, not sum).
    # Aim "J": the drones swap every step, so after 2k steps each square has exposure
    # k dt (1 + g) = 0.111 k: both photographed at step 10 (0.555 >= E = 0.461; at step 9 one
    # has 0.444 + 0.011), and sum psi = 2 e^-2.776 = 0.125 > 0.1 at step 10,
    # (e^-0.5 + e^-0.055) e^-2.776 = 0.097 at step 11. Aim "C": the first square is
    # photographed after 5 steps, the other has 5 dt g = 0.055 and needs 5 more (4 give
    # 0.455 < E); then nothing is left to aim at and sum psi stays >= 2 e^-2.776 > 0.1.
    psi0 = np.zeros((100, 100))
    psi0[45, 50] = psi0[55, 50] = 1.0
    assert teleporting_greedy(p, aim, psi0) == {"t_J_0.05": 1.1 if aim == "J" else None,
                                                "t_C_0.95": 1.0}
    with pytest.raises(ValueError, match="aim"):
        teleporting_greedy(p, "K", psi0)


def test_a_drone_without_a_position_takes_no_part_in_the_sample(paper, paper_flight):
    """Drone 2's poses lost (NaN) give the estimate of the team without drone 2."""
    rec, _ = paper_flight
    lost = rec.positions.copy()
    lost[:, 1] = np.nan
    without = np.ascontiguousarray(rec.positions[:, [0, 2]])
    a = sampled_exact_along(paper, lost, sample_size=3000, seed=5)
    b = sampled_exact_along(paper, without, sample_size=3000, seed=5)
    np.testing.assert_array_equal(a.C, b.C)
    np.testing.assert_array_equal(a.J_phi, b.J_phi)
    whole = sampled_exact_along(paper, rec.positions, sample_size=3000, seed=5)
    assert whole.C[-1] > a.C[-1]                 # drone 2 photographed cells of the sample


@pytest.mark.parametrize("kw, says", [
    ({"sample_size": 0}, "sample_size = 0: must be >= 1"),
    ({"weights": np.ones((100, 99))}, r"weights: must be a finite \(nx, ny\) = \(100, 100\)"),
    ({"weights": np.full((100, 100), -1.0)}, "weights: must be a finite"),
    ({"weights": np.full((100, 100), np.nan)}, "weights: must be a finite"),
])
def test_a_bad_sample_size_or_weight_map_is_refused(paper, kw, says):
    with pytest.raises(ValueError, match=says):
        sampled_exact_along(paper, np.zeros((2, 3, 2)), **kw)
    with pytest.raises(ValueError, match=r"must be \(steps \+ 1, n, 2\)"):
        sampled_exact_along(paper, np.zeros((2, 3)))
