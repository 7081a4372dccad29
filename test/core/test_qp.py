import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from angle_coverage_ros.core.parameters import SOLVERS, MissionParameters
from angle_coverage_ros.core.qp import CoverageQP, closed_form_unconstrained
from support import qp_for


@pytest.mark.parametrize("solver", SOLVERS)
def test_box_inactive_equals_closed_form(solver):
    qp = qp_for(solver)
    rng = np.random.default_rng(11)
    lone = np.array([[0.0, 0.0]])
    checked = 0
    for _ in range(200):
        xi1 = rng.normal(0, 1, 2)
        xi2 = rng.uniform(-0.6, 0.6)
        u, w = closed_form_unconstrained(xi1, xi2, qp.epsilon)
        if np.any(np.abs(u) > 0.5):
            continue
        checked += 1
        r = qp.solve(xi1, xi2, lone, 0)
        assert not r.fallback
        np.testing.assert_allclose(r.u, u, atol=1e-6)
        assert r.w == pytest.approx(w, abs=1e-6)
        if xi2 >= 0:
            np.testing.assert_allclose(r.u, 0.0, atol=1e-6)
    assert checked > 50


def random_problem(rng, n=4, d_ca=0.5):
    while True:
        pos = rng.uniform(-0.8, 0.8, (n, 2))
        d = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(n) * 9
        if d.min() >= d_ca:
            return rng.normal(0, 0.6, 2), float(rng.uniform(-1, 0.5)), pos


@pytest.mark.parametrize("mode", ["all_within_radius", "nearest"])
def test_solvers_agree_and_meet_every_row(mode):
    rng = np.random.default_rng(12)
    qps = {s: qp_for(s, collision_mode=mode, initial_positions=(0.0, 0.0)) for s in SOLVERS}
    active = 0
    for _ in range(60):
        xi1, xi2, pos = random_problem(rng)
        results = {s: qp.solve(xi1, xi2, pos, 0) for s, qp in qps.items()}
        ref = results["quadprog"].u
        rows = qps["quadprog"].safety_rows(pos, 0)
        for s, r in results.items():
            assert not r.fallback, (s, r.reason)
            np.testing.assert_allclose(r.u, ref, atol=1e-6, err_msg=s)
            assert np.all(r.u >= -0.5) and np.all(r.u <= 0.5)
            assert np.all(rows.G @ r.u <= rows.h + 1e-7)
        free, _ = closed_form_unconstrained(xi1, xi2, 1e-4)
        active += not np.allclose(free, ref, atol=1e-9)
    assert active >= 10  # the test exercised binding rows, not only the closed form


def test_closed_form_shortcut_gives_the_solver_answer():
    rng = np.random.default_rng(13)
    fast = CoverageQP.from_parameters(MissionParameters())
    slow = dataclasses.replace(fast, closed_form_first=False)
    for _ in range(100):
        xi1, xi2, pos = random_problem(rng, n=3)
        np.testing.assert_allclose(fast.solve(xi1, xi2, pos, 1).u, slow.solve(xi1, xi2, pos, 1).u,
                                   atol=1e-9)


def test_rows_per_mode():
    pos = np.array([[0.0, 0.0], [0.6, 0.0], [0.0, 0.8], [5.0, 5.0]])
    p = MissionParameters()
    rows = CoverageQP.from_parameters(p).safety_rows(pos, 0)
    assert len(rows.h) == 2                       # the drone at (5, 5) is beyond sensing_radius
    np.testing.assert_allclose(rows.h, 0.5 * 5.0 * (np.array([0.36, 0.64]) - 0.25))
    nearest = CoverageQP.from_parameters(p.replace(collision_mode="nearest")).safety_rows(pos, 0)
    assert len(nearest.h) == 1
    np.testing.assert_allclose(nearest.G, [[1.2, 0.0]])   # -2 (p_i - p_j)
    assert nearest.h[0] == pytest.approx(5.0 * (0.36 - 0.25))


@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_rows_brake_safely(solver):
    qp = CoverageQP.from_parameters(MissionParameters(), solver)
    # drone 0 squeezed between two drones already inside d_ca: no u in the box separates both
    pos = np.array([[0.0, 0.0], [0.3, 0.0], [-0.3, 0.0]])
    r = qp.solve(np.array([1.0, 0.0]), -1.0, pos, 0)
    assert r.fallback and "infeasible" in r.reason
    np.testing.assert_array_equal(r.u, [0.0, 0.0])


def test_non_finite_input_brakes():
    qp = CoverageQP.from_parameters(MissionParameters())
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    for xi1, xi2, p in [([np.nan, 0.0], -1.0, pos), ([1.0, 0.0], np.inf, pos),
                        ([1.0, 0.0], -1.0, np.array([[0.0, np.nan], [1.0, 0.0]]))]:
        r = qp.solve(np.array(xi1), xi2, p, 0)
        assert r.fallback and np.all(np.isfinite(r.u))


finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(finite, finite), min_size=1, max_size=6),
       st.tuples(finite, finite), finite, st.sampled_from(SOLVERS))
def test_any_input_gives_a_finite_command_in_the_box(points, xi1, xi2, solver):
    qp = CoverageQP.from_parameters(MissionParameters(), solver)
    r = qp.solve(np.array(xi1), xi2, np.array(points, float), 0)
    assert np.all(np.isfinite(r.u)) and np.all(np.abs(r.u) <= 0.5)


@pytest.mark.parametrize("solver", SOLVERS)
def test_geofence_wall_barrier_binds_with_its_closed_form(solver):
    """A drone 1 cm inside the wall x >= -1.5, pulled outward: w = -u_x - 1 < 0 over the box, so
    the problem is eps |u|^2 + (u_x + 1)^2, whose minimiser u_x = -1 / (1 + eps) lies beyond the
    wall barrier u_x >= -barrier_gain * 0.01: the bound binds and u = (-0.05, 0)."""
    qp = qp_for(solver, initial_positions=(0.0, 0.0))
    pos = np.array([[-1.49, 0.0]])
    r = qp.solve(np.array([-1.0, 0.0]), -1.0, pos, 0)
    assert not r.fallback
    np.testing.assert_allclose(r.u, [-0.05, 0.0], atol=1e-7)
    unfenced = dataclasses.replace(qp, geofence=None).solve(np.array([-1.0, 0.0]), -1.0, pos, 0)
    np.testing.assert_allclose(unfenced.u, [-0.5, 0.0], atol=1e-7)   # the box alone lets it out


def test_geofence_margin_moves_the_walls_inward():
    qp = CoverageQP.from_parameters(MissionParameters(geofence_margin=0.2))
    assert qp.geofence == (-1.3, 1.3, -1.3, 1.3)
    lo, hi = qp.input_bounds(1.25, -1.28)
    assert hi[0] == pytest.approx(5.0 * 0.05) and lo[1] == pytest.approx(-5.0 * 0.02)
    assert lo[0] == -0.5 and hi[1] == 0.5
    lo, hi = qp.input_bounds(1.45, 0.0)         # outside: pushed back at full speed, never crossed
    assert lo[0] == hi[0] == -0.5


inside = st.floats(-1.5, 1.5, allow_nan=False)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(inside, inside), min_size=1, max_size=5),
       st.tuples(finite, finite), finite, st.sampled_from(SOLVERS))
def test_a_drone_inside_the_fence_is_inside_after_the_step(points, xi1, xi2, solver):
    p = MissionParameters()
    qp = CoverageQP.from_parameters(p, solver)
    pos = np.array(points, float)
    r = qp.solve(np.array(xi1), xi2, pos, 0)
    nxt = pos[0] + p.dt * r.u
    assert np.all(np.isfinite(r.u)) and np.all(np.abs(r.u) <= 0.5)
    assert -1.5 - 1e-12 <= nxt[0] <= 1.5 + 1e-12 and -1.5 - 1e-12 <= nxt[1] <= 1.5 + 1e-12


def crowded_problem(rng):
    """Drone 0 among 1..5 others, most of them 0.5-0.6 m from some drone (collision rows
    near binding), anywhere in P (box faces tightened by the geofence), |xi1| from 1e-3 to
    1e2 (u flat in the directions across xi1 when |xi1| is small)."""
    n = int(rng.integers(2, 7))
    pts = []
    while len(pts) < n:
        if pts and rng.random() < 0.7:
            a, r = rng.uniform(0, 2 * np.pi), rng.uniform(0.5, 0.6)
            q = pts[rng.integers(len(pts))] + r * np.array([np.cos(a), np.sin(a)])
        else:
            q = rng.uniform(-1.5, 1.5, 2)
        if np.all(np.abs(q) <= 1.5) and all(np.linalg.norm(q - x) >= 0.5 for x in pts):
            pts.append(q)
    xi1 = rng.normal(0, 1, 2) * 10 ** rng.uniform(-3, 2)
    return xi1, float(rng.uniform(-2, 0.5)), np.array(pts)


@pytest.mark.parametrize("mode", ["all_within_radius", "nearest"])
def test_cvxopt_finds_the_optimum_of_problems_with_binding_rows(mode):
    """On 300 seeded crowded problems CVXOPT's command is quadprog's and DAQP's to 1e-9
    m/s, and each meets the optimality conditions: no feasible point nearby does better.
    (Before polishing, CVXOPT stopped up to 0.49 m/s off along a flat direction.)"""
    solver = "cvxopt"
    rng = np.random.default_rng(7)
    qps = {s: qp_for(s, collision_mode=mode, initial_positions=(0.0, 0.0))
           for s in (solver, "quadprog", "daqp")}
    binding = solved = 0
    for _ in range(300):
        xi1, xi2, pos = crowded_problem(rng)
        r = {s: qp.solve(xi1, xi2, pos, 0) for s, qp in qps.items()}
        if r["quadprog"].fallback:          # rows infeasible: every solver brakes
            assert r[solver].fallback and r["daqp"].fallback
            continue
        solved += 1
        assert not r[solver].fallback, r[solver].reason
        np.testing.assert_allclose(r[solver].u, r["quadprog"].u, rtol=0, atol=1e-9)
        np.testing.assert_allclose(r[solver].u, r["daqp"].u, rtol=0, atol=1e-9)
        rows = qps[solver].safety_rows(pos, 0)
        lo, hi = qps[solver].input_bounds(*pos[0])
        u = r[solver].u
        slack = np.concatenate([rows.h - rows.G @ u, u - lo, np.asarray(hi) - u])
        assert slack.min() >= -1e-9
        binding += slack.min() <= 1e-9
        # no feasible point around u does better on eps |u|^2 + min(0, xi1 . u + xi2)^2
        best = objective(u, xi1, xi2)
        for v in u + rng.normal(0, 1, (40, 2)) * 10.0 ** rng.uniform(-4, -1, (40, 1)):
            if (np.all(rows.G @ v <= rows.h) and np.all(v >= lo) and np.all(v <= hi)):
                assert objective(v, xi1, xi2) >= best - 1e-15
    assert solved >= 250 and binding >= 100


def objective(u, xi1, xi2, eps=1e-4):
    """(8)'s objective with the best slack w for u (the paper's epsilon)."""
    return eps * float(u @ u) + min(0.0, float(xi1 @ u) + xi2) ** 2


@pytest.mark.parametrize("solver", ["daqp", "active_set"])
@pytest.mark.parametrize("closed_form_first", [True, False])
@pytest.mark.parametrize("n", [5, 30])
def test_a_team_solved_at_once_equals_each_drone_solved_alone(n, closed_form_first, solver):
    """solve_team builds every drone's rows from one pass over the pairs: the commands must be
    those of solve() drone by drone, bit for bit, with binding rows, nominal inputs, the
    geofence, a non-finite xi and a non-finite position among them."""
    rng = np.random.default_rng(n)
    qp = dataclasses.replace(qp_for(solver, initial_positions=(0.0, 0.0), geofence_margin=0.1),
                             closed_form_first=closed_form_first)
    bound = 0
    for trial in range(20):
        pos = rng.uniform(-1.4, 1.4, (n, 2))
        xi1 = rng.normal(0, 0.6, (n, 2))
        xi2 = rng.uniform(-1, 0.5, n)
        u_nom = rng.normal(0, 0.4, (n, 2)) if trial % 2 else None
        if trial == 3:
            xi2[1] = np.nan
        if trial == 5:
            pos[2] = np.inf
        team = qp.solve_team(xi1, xi2, pos, u_nom)
        for i in range(n):
            alone = qp.solve(xi1[i], xi2[i], pos, i, None if u_nom is None else u_nom[i])
            assert np.array_equal(team[i].u, alone.u) and team[i].w == alone.w, (trial, i)
            assert (team[i].fallback, team[i].reason) == (alone.fallback, alone.reason)
            if trial != 5:
                bound += len(qp.safety_rows(pos, i).h) > 0 and not alone.fallback
    assert bound > 20     # rows were present, not only lone drones


@pytest.mark.parametrize("solver", SOLVERS)
def test_three_rows_bind_at_the_corner_of_the_box(solver):
    """eps = 1, u_nom = (1, 1), xi1 = (1, 0), xi2 = -1, box [-0.5, 0.5]^2, one drone: the
    objective (u_x - 1)^2 + (u_y - 1)^2 + w^2 with w <= u_x - 1 is least at the box's
    corner u = (0.5, 0.5) with w = -0.5, where the coverage row and two faces of the box are
    active (by hand: for u_x <= 0.5 the best w is u_x - 1, and every term falls as u grows)."""
    qp = dataclasses.replace(qp_for(solver, initial_positions=(0.0, 0.0)), epsilon=1.0,
                             closed_form_first=False)
    r = qp.solve(np.array([1.0, 0.0]), -1.0, np.array([[0.0, 0.0]]), 0, (1.0, 1.0))
    assert not r.fallback, r.reason
    np.testing.assert_allclose(r.u, [0.5, 0.5], atol=1e-7)
    assert r.w == pytest.approx(-0.5, abs=1e-7)


def _raw_quadprog(qp, xi1, xi2, pos, u_nom=(0.0, 0.0)):
    """quadprog's own answer u (or None), called directly: no closed form, no referee."""
    from angle_coverage_ros.core.qp import _quadprog
    rows = qp.safety_rows(pos, 0)
    lo, hi = qp.input_bounds(*pos[0])
    x = _quadprog(qp.epsilon, (float(xi1[0]), float(xi1[1]), float(xi2)), rows.G.tolist(),
                  rows.h.tolist(), lo, hi, u_nom)
    return None if x is None else np.asarray(x[:2])


@pytest.mark.parametrize("mode", ["all_within_radius", "nearest"])
def test_active_set_is_quadprogs_optimum_on_crowded_problems(mode):
    """On 300 seeded crowded problems, half with a nominal input, the enumeration's command is
    quadprog's own answer to 1e-9 m/s (every one of them can be solved: drones >= d_ca apart)."""
    rng = np.random.default_rng(8)
    qp = qp_for("active_set", collision_mode=mode, initial_positions=(0.0, 0.0))
    binding = 0
    for k in range(300):
        xi1, xi2, pos = crowded_problem(rng)
        u_nom = tuple(rng.normal(0, 0.4, 2)) if k % 2 else (0.0, 0.0)
        ref = _raw_quadprog(qp, xi1, xi2, pos, u_nom)
        r = qp.solve(xi1, xi2, pos, 0, u_nom if k % 2 else None)
        assert ref is not None and not r.fallback, r.reason
        np.testing.assert_allclose(r.u, ref, rtol=0, atol=1e-9)
        rows = qp.safety_rows(pos, 0)
        binding += bool(len(rows.h)) and (rows.h - rows.G @ ref).min() <= 1e-9
    assert binding >= 50


def test_a_back_end_that_fails_is_decided_by_the_enumeration(monkeypatch):
    """DAQP returning nothing, or an answer 1e-3 outside a collision row, no longer brakes the
    drone when the rows can hold: the command is then quadprog's optimum; where they cannot
    hold (drone 0 squeezed between two drones inside d_ca), it still brakes."""
    from angle_coverage_ros.core import qp as qp_module
    real = qp_module._SOLVE["daqp"]
    qp = dataclasses.replace(qp_for("daqp", initial_positions=(0.0, 0.0)), closed_form_first=False)
    pos = np.array([[0.0, 0.0], [0.55, 0.0], [0.0, -0.56]])
    xi1, xi2 = np.array([3.0, -2.0]), -1.0          # the coverage row pulls toward +x: rows bind
    ref = _raw_quadprog(qp, xi1, xi2, pos)
    rows = qp.safety_rows(pos, 0)
    assert ref is not None and np.abs(rows.h - rows.G @ ref).max() < 1e-9   # both rows bind

    def shifted(*args):
        x = np.array(real(*args), dtype=float)
        x[0] += 1e-3                                # beyond FEASIBILITY_TOL toward drone 1
        return x
    for fake in (lambda *args: None, shifted):
        monkeypatch.setitem(qp_module._SOLVE, "daqp", fake)
        r = qp.solve(xi1, xi2, pos, 0)
        assert not r.fallback, r.reason
        np.testing.assert_allclose(r.u, ref, rtol=0, atol=1e-9)
    squeezed = np.array([[0.0, 0.0], [0.3, 0.0], [-0.3, 0.0]])
    monkeypatch.setitem(qp_module._SOLVE, "daqp", lambda *args: None)
    r = qp.solve(np.array([1.0, 0.0]), -1.0, squeezed, 0)
    assert r.fallback and "infeasible" in r.reason


@pytest.mark.parametrize("solver", ["active_set", "quadprog"])
def test_a_sensing_radius_past_float_squares_sees_every_neighbour(solver):
    """1e300 m (its square overflows) rows every neighbour, as an infinite radius does."""
    pos = np.array([[0.0, 0.0], [0.55, 0.0], [-0.2, 0.6]])
    xi1, xi2 = np.array([[0.3, 0.1], [-0.2, 0.0], [0.1, -0.4]]), np.array([-0.5, -0.2, -0.3])
    far = qp_for(solver, sensing_radius=1e300, initial_positions=tuple(pos.ravel()))
    every = dataclasses.replace(far, sensing_radius=float("inf"))
    assert len(far.safety_rows(pos, 0).h) == 2
    for a, b in zip(far.solve_team(xi1, xi2, pos), every.solve_team(xi1, xi2, pos)):
        np.testing.assert_array_equal(a.u, b.u)
