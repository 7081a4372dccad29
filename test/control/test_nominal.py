"""The nominal input (coverage.nominal) and lost drones: the QP with eps |u - u_nom|^2 + w^2
against a general solver and its optimality conditions, the cell moments and the richest-
soonest target against brute force over every square, and drones lost offline."""
import json

import numpy as np
import pytest

from angle_coverage_ros.analysis.reference import reference_decay, reference_qp, reference_terms
from angle_coverage_ros.control.angle_aware import DroneController, NominalInput
from angle_coverage_ros.core.exact import ExactImportance
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.kernels import block_sums
from angle_coverage_ros.core.parameters import (SOLVERS, MissionParameters, ParameterError,
                                                load_importance_map, load_parameters)
from angle_coverage_ros.core.qp import closed_form_nominal
from angle_coverage_ros.paths import share_dir
from angle_coverage_ros.sim.cli import main as sim_main
from angle_coverage_ros.sim.mission import CONTROLLERS, run_mission
from support import DISTANCE_SLACK, qp_for

FAST = share_dir() / "config" / "fast.yaml"


def objective(u, w, u_nom, eps):
    return eps * float(np.sum((np.asarray(u) - u_nom) ** 2)) + w * w


def nominal_qp(xi1, xi2, positions, i, p, u_nom):
    """(8) with eps |u - u_nom|^2 + w^2 through qpsolvers' quadprog, the rows as
    reference_qp (analysis/reference.py) writes them: u_nom only adds -2 eps u_nom . u."""
    import qpsolvers
    P = np.diag([2 * p.epsilon, 2 * p.epsilon, 2.0])
    q = np.array([-2 * p.epsilon * u_nom[0], -2 * p.epsilon * u_nom[1], 0.0])
    G, h = [[-xi1[0], -xi1[1], 1.0]], [xi2]
    for j in range(len(positions)):
        d = positions[i] - positions[j]
        if j != i and d @ d <= p.sensing_radius ** 2:
            G.append([-2 * d[0], -2 * d[1], 0.0])
            h.append(0.5 * p.barrier_gain * (d @ d - p.barrier_distance() ** 2))
    x = qpsolvers.solve_qp(P, q, np.array(G), np.array(h), lb=np.array([*p.velocity_min, -1e9]),
                           ub=np.array([*p.velocity_max, 1e9]), solver="quadprog")
    return x[:2]


def toward(target, p, gain, speed):
    """u_nom by hand: gain (target - p), scaled down to `speed` when longer."""
    u = gain * (np.asarray(target, dtype=float) - p)
    norm = np.linalg.norm(u)
    return u if norm <= speed else u * speed / norm


def first_time(t, reached):
    """The first t where `reached` holds, None when it never does."""
    hit = np.flatnonzero(reached)
    return float(t[hit[0]]) if len(hit) else None


def test_closed_form_is_the_optimum_of_the_soft_problem():
    """Without box and rows the optimum is u_nom when it meets the coverage row, else
    u_nom - s xi1: no feasible (u, w) nearby does better, and the row holds."""
    eps = 1e-2
    rng = np.random.default_rng(3)
    for _ in range(300):
        xi1, xi2, u_nom = rng.normal(0, 1, 2), float(rng.normal(0, 1)), rng.normal(0, 0.3, 2)
        u, w = closed_form_nominal(xi1, xi2, eps, u_nom)
        assert w <= xi1 @ u + xi2 + 1e-12
        if xi1 @ u_nom + xi2 >= 0:
            np.testing.assert_array_equal(u, u_nom)
            assert w == 0.0
        best = objective(u, w, u_nom, eps)
        for du in rng.normal(0, 1e-3, (50, 2)):
            v = u + du
            wv = min(0.0, xi1 @ v + xi2)          # the best slack for v
            assert objective(v, wv, u_nom, eps) >= best - 1e-15


@pytest.mark.parametrize("solver", SOLVERS)
def test_nominal_qp_with_box_and_rows_inactive_equals_the_closed_form(solver):
    qp = qp_for(solver)
    rng = np.random.default_rng(21)
    lone = np.array([[0.0, 0.0]])
    checked = 0
    for _ in range(200):
        xi1, xi2, u_nom = rng.normal(0, 1, 2), float(rng.uniform(-0.6, 0.6)), rng.uniform(-0.4, 0.4, 2)
        u, w = closed_form_nominal(xi1, xi2, qp.epsilon, u_nom)
        if np.any(np.abs(u) > 0.49):
            continue
        checked += 1
        r = qp.solve(xi1, xi2, lone, 0, u_nom)
        assert not r.fallback, r.reason
        np.testing.assert_allclose(r.u, u, atol=2e-6)
    assert checked > 50


@pytest.mark.parametrize("solver", SOLVERS)
def test_nominal_qp_meets_the_box_and_the_collision_rows_when_they_bind(solver):
    """u_nom straight at a neighbour 0.55 m away and far outside the box: the answer stays
    in the box and meets the collision row, and every solver finds the same optimum."""
    qp = qp_for(solver)
    ref = qp_for("quadprog")
    pos = np.array([[0.0, 0.0], [0.55, 0.0]])
    u_nom = np.array([3.0, 0.4])
    xi1, xi2 = np.array([0.2, 0.1]), 0.5
    r = qp.solve(xi1, xi2, pos, 0, u_nom)
    assert not r.fallback, r.reason
    assert np.all(r.u >= -0.5 - 1e-9) and np.all(r.u <= 0.5 + 1e-9)
    rows = qp.safety_rows(pos, 0)
    assert np.all(rows.G @ r.u <= rows.h + 1e-7)
    # the row binds: 2 (p_i - p_j) . u + beta b / 2 = 0 gives u_x = (5/2)(0.55^2 - 0.25)/1.1
    assert r.u[0] == pytest.approx(2.5 * (0.55 ** 2 - 0.25) / 1.1, abs=1e-6)
    assert r.u[1] == pytest.approx(0.4, abs=1e-6)
    np.testing.assert_allclose(r.u, ref.solve(xi1, xi2, pos, 0, u_nom).u, atol=1e-6)


def test_nominal_velocity_points_at_the_target_and_is_capped():
    nom = NominalInput("centroid", gain=5.0, speed=0.7)
    assert nom.velocity((2.0, 2.0 * 0.1, 2.0 * -0.04), (0.0, 0.0)) == pytest.approx((0.5, -0.2))
    ux, uy = nom.velocity((1.0, 3.0, 4.0), (0.0, 0.0))
    assert (ux, uy) == pytest.approx((0.7 * 0.6, 0.7 * 0.8))
    assert nom.velocity((0.0, 0.0, 0.0), (0.3, 0.3)) == (0.0, 0.0)


def test_velocities_pair_each_drones_moments_with_its_own_position():
    """Four drones, no two alike, so any other pairing of rows changes the answer."""
    nom = NominalInput("centroid", gain=5.0, speed=0.7)
    pos = np.array([[0.9, 0.2], [-1.0, -0.2], [0.0, 0.5], [0.6, -0.8]])
    targets = np.array([[0.95, 0.25], [-0.4, 0.6], [0.0, 0.44], [0.3, 0.3]])
    mass = np.array([2.0, 0.5, 4.0, 0.0])
    moments = np.column_stack([mass, mass * targets[:, 0], mass * targets[:, 1]])
    # 5 (0.05, 0.05) is under the cap; 5 (0.6, 0.8) = (3, 4) is capped to 0.7 (0.6, 0.8);
    # 5 (0, -0.06); an empty cell has no preferred direction
    want = [[0.25, 0.25], [0.42, 0.56], [0.0, -0.3], [0.0, 0.0]]
    np.testing.assert_allclose(nom.velocities(moments, pos), want, rtol=0, atol=1e-12)


def owner_brute_force(points, positions, covering):
    d = ((points[:, None, :] - positions[None]) ** 2).sum(-1)
    d[:, ~covering] = np.inf
    return d.argmin(axis=1)      # ties to the lower index, as the partition


# positions off the grid's symmetry lines, so no square is equidistant from two drones
POSITIONS = np.array([[0.9123, 0.2071], [-1.0317, -0.1893], [0.0411, 0.5377], [0.61, -0.83]])


@pytest.mark.parametrize("covering", [(1, 1, 1, 1), (1, 0, 1, 1)])
def test_cell_moments_are_the_sums_over_each_drones_whole_cell(paper_importance, covering):
    covering = np.array(covering, dtype=bool)
    imp = paper_importance
    got = imp.cell_moments(POSITIONS, covering)
    c = imp.grid.centres().reshape(-1, 2)
    psi = imp.psi.ravel()
    own = owner_brute_force(c, POSITIONS, covering)
    for i in range(len(POSITIONS)):
        sel = own == i if covering[i] else np.zeros(len(psi), bool)
        want = [psi[sel].sum(), (psi * c[:, 0])[sel].sum(), (psi * c[:, 1])[sel].sum()]
        np.testing.assert_allclose(got[i], want, rtol=1e-12, atol=1e-9)
    assert got[:, 0].sum() == pytest.approx(psi.sum(), rel=1e-12)   # nothing unowned


def test_team_commands_solve_each_drones_qp_toward_its_own_centroid(paper_importance):
    """The team's commands with coverage.nominal centroid: each drone's QP on the brute-force
    terms, u_nom toward the psi-weighted centroid of its own cell from its own position."""
    p = load_parameters(FAST).replace(nominal="centroid")
    imp = paper_importance
    got = DroneController.from_parameters(p).team_commands(imp.copy(), POSITIONS)
    c, psi = imp.grid.centres().reshape(-1, 2), imp.psi.ravel()
    own = owner_brute_force(c, POSITIONS, np.ones(4, bool))
    for i in range(4):
        sel = own == i
        u_nom = toward(psi[sel] @ c[sel] / psi[sel].sum(), POSITIONS[i], p.nominal_gain,
                       p.nominal_speed)
        xi = reference_terms(imp.psi, imp.grid.centres(), POSITIONS, i, p, imp.cell_volume)[:2]
        np.testing.assert_allclose(got[i].u, nominal_qp(*xi, POSITIONS, i, p, u_nom), atol=1e-8)


def small_exact_case():
    return MissionParameters(initial_positions=(0.3123, 0.2071, -0.4317, -0.1893),
                             cell_theta_h_deg=30.0, cell_theta_v_deg=10.0, target_cell_xy=0.05)


def test_exact_cell_moments_are_the_sums_over_each_drones_cell_of_monitoring_positions():
    p = small_exact_case()
    ex = ExactImportance(p)
    rng = np.random.default_rng(4)
    ex.phi *= rng.uniform(0, 1, ex.shape)
    pos = p.initial_positions_array()
    got = ex.cell_moments(pos)
    f = ex.field
    zeta = (np.stack(np.meshgrid(f.xs, f.ys, indexing="ij"), -1)[None] - ex.offsets[:, None, None, :])
    zeta, phi = zeta.reshape(-1, 2), ex.phi.ravel()
    own = owner_brute_force(zeta, pos, np.ones(2, bool))
    for i in range(2):
        sel = own == i
        want = [phi[sel].sum(), (phi * zeta[:, 0])[sel].sum(), (phi * zeta[:, 1])[sel].sum()]
        np.testing.assert_allclose(got[i], want, rtol=1e-12)


def test_exact_block_mass_is_the_compression_of_phi_summed_per_block():
    p = small_exact_case()
    ex = ExactImportance(p)
    ex.phi *= np.random.default_rng(5).uniform(0, 1, ex.shape)
    blocks, mass = ex.block_mass()
    psi = ex.per_square()                    # eq. (6) on the current phi
    s = blocks.size
    want = np.add.reduceat(np.add.reduceat(psi, np.arange(0, psi.shape[0], s), 0),
                           np.arange(0, psi.shape[1], s), 1)
    np.testing.assert_allclose(mass, want, rtol=1e-12)


@pytest.mark.parametrize("shape, size", [((100, 100), 3), ((97, 95), 3), ((7, 5), 2),
                                         ((5, 8), 1), ((6, 6), 7)])
def test_block_mass_sums_each_block_of_squares(shape, size):
    """Blocks of size x size squares, the last row and column of blocks smaller where the
    grid does not divide: each block's psi added square by square."""
    psi = np.random.default_rng(9).uniform(0, 1, shape) ** 3
    got = block_sums(psi, size)
    nbx, nby = -(-shape[0] // size), -(-shape[1] // size)
    assert got.shape == (nbx, nby)
    for ba in range(nbx):
        for bb in range(nby):
            want = sum(float(v) for v in psi[ba * size:(ba + 1) * size, bb * size:(bb + 1) * size].ravel())
            assert got[ba, bb] == pytest.approx(want, rel=1e-13)


def blurred_brute_force(mass, bcell, sigma):
    """R(c) = sum_b hbar(c, c_b) mass_b over blocks on a regular lattice of side bcell, one
    block at a time (kernel cut where hbar < 3e-4, as documented)."""
    k = np.arange(-50, 51)
    g = np.exp(-(k * bcell) ** 2 / (2 * sigma ** 2))
    g[np.abs(k) > np.ceil(4 * sigma / bcell)] = 0
    R = np.zeros_like(mass)
    nbx, nby = mass.shape
    for a in range(nbx):
        for b in range(nby):
            R += mass[a, b] * np.outer(g[50 - a:50 - a + nbx], g[50 - b:50 - b + nby])
    return R


# The paper's drone field, -1.5..1.5 m in 100 squares of 0.03 m, with sigma = 0.1: blocks of
# 3 x 3 squares (0.09 m, the most squares not wider than sigma), 34 a side: 33 full ones
# centred -1.455 + 0.09 k, then square 99 alone, centred -1.5 + 99.5 * 0.03 = 1.485.
BLOCK = 0.09
BLOCK_CENTRES = np.append(-1.455 + BLOCK * np.arange(33), 1.485)
CENTRES = np.stack(np.meshgrid(BLOCK_CENTRES, BLOCK_CENTRES, indexing="ij"), -1).reshape(-1, 2)


def paper_block_mass(psi):
    """psi of the paper's 100 x 100 squares added into the blocks above, square by square."""
    mass = np.zeros((34, 34))
    k = np.arange(100) // 3
    np.add.at(mass, (k[:, None], k[None, :]), psi)
    return mass


def paper_rate(psi, sigma):
    return blurred_brute_force(paper_block_mass(psi), BLOCK, sigma)


def rich_brute_force(R, pos, covering, i, reach=0.7):
    """The block centre of drone i's cell (among the covering drones) maximising
    R(c) exp(-|c - p_i| / reach)."""
    own = owner_brute_force(CENTRES, pos, covering)
    d = np.linalg.norm(CENTRES - pos[i], axis=1)
    score = np.where(own == i, R.ravel() * np.exp(-d / reach), -1)
    return CENTRES[int(np.argmax(score))]


def ahead_brute_force(R, pos, covering, i, reach=0.7):
    """p_i + reach h for the heading h (of 16) whose points 0.09 m, 0.18 m, ... ahead, in P
    and in drone i's cell, pass the most R exp(-d / reach); the rich target if none passes any."""
    d = BLOCK * np.arange(1, round(reach / BLOCK) + 1)
    headings = np.array([[np.cos(np.pi * h / 8), np.sin(np.pi * h / 8)] for h in range(16)])
    scores = []
    for heading in headings:
        pts = pos[i] + d[:, None] * heading
        inside = np.all((pts >= -1.5) & (pts < 1.5), axis=1)      # P of the paper's case
        mine = owner_brute_force(pts, pos, covering) == i
        a = np.clip(((pts[:, 0] + 1.5) // BLOCK).astype(int), 0, 33)
        b = np.clip(((pts[:, 1] + 1.5) // BLOCK).astype(int), 0, 33)
        scores.append(float(np.sum(np.where(inside & mine, R[a, b] * np.exp(-d / reach), 0))))
    best = np.sort(scores)
    if best[-1] == 0.0:
        return rich_brute_force(R, pos, covering, i, reach)
    assert best[-1] > 1.0001 * best[-2]        # no near tie
    return pos[i] + reach * headings[int(np.argmax(scores))]


def test_the_paper_grid_has_34_blocks_a_side_the_last_one_square_wide(paper_importance):
    blocks, mass = paper_importance.block_mass()
    assert blocks.size == 3 and blocks.cell == pytest.approx(BLOCK, rel=1e-12)
    np.testing.assert_allclose(blocks.cx, BLOCK_CENTRES, rtol=0, atol=1e-12)
    np.testing.assert_allclose(blocks.cy, BLOCK_CENTRES, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mass, paper_block_mass(paper_importance.psi), rtol=1e-12)


@pytest.mark.parametrize("mode, brute_force", [("rich", rich_brute_force),
                                               ("ahead", ahead_brute_force)], ids=["rich", "ahead"])
def test_targets_are_the_brute_force_ones_over_the_own_cell(paper_importance, mode, brute_force):
    """rich: the block of the own cell maximising the discounted blurred importance; ahead:
    the heading whose path in the own cell passes the most of it."""
    pos = POSITIONS[:3]
    got = NominalInput(mode, gain=10.0, speed=0.7, horizon=1.0).moments(paper_importance, pos)
    R = paper_rate(paper_importance.psi, paper_importance.sigma)
    for i in range(3):
        assert got[i, 0] == 1.0
        np.testing.assert_allclose(got[i, 1:], brute_force(R, pos, np.ones(3, bool), i),
                                   atol=1e-12)


@pytest.mark.parametrize("mode, brute_force", [("rich", rich_brute_force),
                                               ("ahead", ahead_brute_force)], ids=["rich", "ahead"])
def test_targets_of_the_drones_flying_on_come_from_their_partition_alone(paper_importance,
                                                                           mode, brute_force):
    """Drone 2 is out of the partition: drones 1 and 3 share its cell, with psi depleted round
    drone 1 and doubled below y = -0.5 (drone 2's cell if it covered), so drone 1's target
    with drone 2 covering would lie elsewhere. Each command is the QP on the brute-force
    terms of the covering drones, u_nom toward the brute-force target over their partition."""
    p = load_parameters(FAST).replace(nominal=mode)
    imp = paper_importance.copy()
    chi = imp.grid.centres()
    imp.psi *= np.where(np.linalg.norm(chi, axis=-1) < 0.45, 0.01, 1.0)
    imp.psi *= np.where(chi[..., 1] < -0.5, 2.0, 1.0)
    pos = np.array([[0.0, 0.0], [0.05, -0.6], [-0.9, 0.9]])
    flying = np.array([True, False, True])
    ctl = DroneController.from_parameters(p)
    R = paper_rate(imp.psi, imp.sigma)
    for i, own in ((0, 0), (2, 1)):
        target = brute_force(R, pos, flying, i)
        xi = reference_terms(imp.psi, chi, pos[flying], own, p, imp.cell_volume)[:2]
        u_nom = toward(target, pos[i], p.nominal_gain, p.nominal_speed)
        want = nominal_qp(*xi, pos, i, p, u_nom)
        np.testing.assert_allclose(ctl.command(imp, pos, i, flying)[0].u, want, atol=1e-8)
    # with drone 2 in the partition drone 1 would head elsewhere, so the case tells them apart
    every = brute_force(R, pos, np.ones(3, bool), 0)
    assert np.linalg.norm(every - brute_force(R, pos, flying, 0)) > 0.1


def one_patch(paper, at):
    """Importance on the one square holding `at`, psi = 1 there and 0 elsewhere."""
    imp, _ = ImportanceGrid.from_parameters(paper)
    imp.psi[:] = 0.0
    g = imp.grid
    imp.psi[int((at[0] - g.x0) / g.cell), int((at[1] - g.y0) / g.cell)] = 1.0
    return imp


def test_ahead_heads_for_importance_in_reach_and_falls_back_to_the_rich_target(paper):
    nom = NominalInput("ahead", gain=10.0, speed=0.7, horizon=1.0)
    pos = np.array([[0.0, 0.0], [-1.2, -1.2]])
    # a patch 0.4 m straight up: heading 90 degrees, u_nom at full speed along it
    got = nom.moments(one_patch(paper, (0.0, 0.4)), pos)
    np.testing.assert_allclose(got[0], [1.0, 0.0, 0.7], atol=1e-12)
    assert nom.velocity(got[0], pos[0]) == pytest.approx((0.0, 0.7), abs=1e-12)
    # beyond reach (1.2 m away, blurred importance there is 0 within 0.7 m): the rich target,
    # the patch's block
    far = one_patch(paper, (1.2, 0.0))
    rich = NominalInput("rich", gain=10.0, speed=0.7, horizon=1.0).moments(far, pos)
    np.testing.assert_array_equal(nom.moments(far, pos), rich)
    assert rich[0, 0] == 1.0 and abs(rich[0, 1] - 1.2) < 0.09 and abs(rich[0, 2]) < 0.09
    # in the other drone's cell only, its blur too (cut 5 blocks = 0.45 m away along x and y,
    # so it reaches (-0.8, -0.8) at most, short of the cells' border x + y = -1.45): drone 1
    # finds nothing in its cell, drone 2 goes
    pos = np.array([[0.0, 0.0], [-1.45, -1.45]])
    theirs = nom.moments(one_patch(paper, (-1.25, -1.25)), pos)
    assert theirs[0, 0] == 0.0 and nom.velocity(theirs[0], pos[0]) == (0.0, 0.0)
    np.testing.assert_allclose(theirs[1, 1:], pos[1] + 0.7 * np.array([1, 1]) / np.sqrt(2),
                               atol=1e-12)


# states where the paper's commands are inside the box (most of POSITIONS' are at its corners,
# where u_nom could not show): fresh importance where u = 0 meets the row, three drones
# 0.55 m and more apart, and a row met strictly inside the box
@pytest.mark.parametrize("pos", [POSITIONS, [[-0.4, -0.7], [0.15, -0.75], [-0.1, -0.2]],
                                 [[0.8, 0.45], [1.1, 1.1], [-0.9, 0.2]]],
                         ids=["n4", "close", "inside"])
def test_nominal_none_is_the_paper_controller(paper, paper_importance, pos):
    """With every nominal parameter changed but the mode left at none, each command is the
    paper's QP (8), u_nom = 0, on the brute-force terms over the whole grid."""
    pos = np.asarray(pos, dtype=float)
    ctl = DroneController.from_parameters(paper.replace(nominal_gain=9.0, nominal_speed=0.2,
                                                        nominal_horizon=3.0))
    imp = paper_importance
    team = ctl.team_commands(imp.copy(), pos)
    for i in range(len(pos)):
        xi = reference_terms(imp.psi, imp.grid.centres(), pos, i, paper, imp.cell_volume)[:2]
        want = reference_qp(*xi, pos, i, paper, solver="quadprog")
        np.testing.assert_allclose(ctl.command(imp, pos, i)[0].u, want, rtol=0, atol=1e-9)
        np.testing.assert_allclose(team[i].u, want, rtol=0, atol=1e-9)


def test_bad_nominal_parameters_are_refused_naming_them(paper):
    for key, value in (("nominal", "greedy"), ("nominal_gain", 0.0), ("nominal_speed", -1.0),
                       ("nominal_horizon", 0.0)):
        with pytest.raises(ParameterError, match=f"coverage.{key}"):
            paper.replace(**{key: value})


def test_fast_config_is_the_paper_case_with_a_nominal_input(paper):
    """fast.yaml is the paper's case; only the nominal input, its weight eps and the QP
    solver differ."""
    fast = load_parameters(FAST)
    assert fast.nominal == "ahead" and fast.epsilon == 0.03 and fast.solver == "active_set"

    def case(p):
        return {k: v for k, v in p.to_dict().items()
                if not k.startswith("coverage.nominal") and k not in ("coverage.epsilon",
                                                                      "control.solver")}
    assert case(fast) == case(paper)


def test_the_paper_variant_of_a_fast_run_is_the_papers_controller(paper):
    from angle_coverage_ros.experiments.compare import paper_variant
    fast = load_parameters(FAST).replace(model="exact")
    back = paper_variant(fast)
    assert back.nominal == "none" and back.epsilon == 1e-4 and back.model == "exact"
    assert back == paper.replace(model="exact")


@pytest.mark.parametrize("model", ["compressed", "exact"])
def test_fast_controller_flies_safely_in_both_models(paper, model):
    fast = load_parameters(FAST).replace(model=model)
    rec, info = run_mission(fast, duration=3.0 if model == "exact" else 10.0)
    assert rec.fallbacks == 0
    d = np.linalg.norm(rec.positions[:, :, None] - rec.positions[:, None], axis=-1)
    assert (d + np.eye(3) * 9).min() >= fast.collision_distance - DISTANCE_SLACK
    assert np.all(np.abs(rec.positions) <= 1.5)
    assert np.all(np.abs(rec.commands) <= 0.5 + 1e-12)
    # the track is the commands integrated (p' = u over each dt), so the box bounds its speed
    np.testing.assert_allclose(rec.positions[1:], rec.positions[:-1] + fast.dt * rec.commands[:-1],
                               rtol=0, atol=1e-12)


def test_a_lost_drone_stays_put_and_owns_no_square(paper):
    """Drones about 0.6 m apart, so drone 2's cell borders both others well within the reach
    of h. From its loss on, the others' commands are the QP (8) on the terms over the
    partition of drones 1 and 3 alone, psi decayed along the flown track with all three
    photographing, everything by brute force; with drone 2 still covering they would differ."""
    p = paper.replace(initial_positions=(0.3, 0.0, -0.3, 0.05, 0.0, 0.6))
    rec, info = run_mission(p, duration=1.5, losses=[(2, 0.5)])
    k0 = 5
    assert info["losses"] == [{"drone": 2, "t": 0.5}]
    assert np.all(rec.positions[k0:, 1] == rec.positions[k0, 1])
    assert np.all(rec.commands[k0:, 1] == 0.0)
    imp, _ = ImportanceGrid.from_parameters(p)
    chi, A, psi = imp.grid.centres(), imp.cell_volume, imp.psi.copy()
    flying = np.array([True, False, True])
    gap = 0.0
    for k, pos in enumerate(rec.positions):
        if k >= k0:
            for i, own in ((0, 0), (2, 1)):
                want = reference_qp(*reference_terms(psi, chi, pos[flying], own, p, A)[:2],
                                    pos, i, p, solver="quadprog")
                every = reference_qp(*reference_terms(psi, chi, pos, i, p, A)[:2],
                                     pos, i, p, solver="quadprog")
                np.testing.assert_allclose(rec.commands[k, i], want, rtol=0, atol=1e-9)
                gap = max(gap, float(np.abs(every - want).max()))
        psi = reference_decay(psi, chi, pos, p, p.dt)
    assert gap > 1e-3


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_a_lost_drone_stays_put_under_every_controller(paper, controller):
    rec, _ = run_mission(paper, duration=4.0, controller=controller, losses=[(1, 1.0)])
    after = rec.positions[10:]
    assert np.all(after[:, 0] == after[0, 0]) and np.all(rec.commands[10:, 0] == 0.0)
    flown = np.linalg.norm(np.diff(after, axis=0), axis=-1).sum(axis=0)
    assert np.all(flown[1:] > 0.1), flown         # the others fly on (0.37 m and more)


def timeseries_tracks(out):
    """t and every drone's (x, y) from a run's timeseries.csv, (steps, n, 2)."""
    path = out / "timeseries.csv"
    header = path.read_text().splitlines()[0].split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    col = {name: k for k, name in enumerate(header)}
    n = sum(1 for name in header if name.startswith("ux"))
    xy = np.stack([data[:, [col[f"x{i}"], col[f"y{i}"]]] for i in range(1, n + 1)], axis=1)
    return data[:, col["t"]], xy


def assert_held_from(out, losses):
    """Each lost drone's x and y constant from its loss time on, while a drone never lost
    moves after the last loss."""
    t, xy = timeseries_tracks(out)
    for drone, when in losses:
        k = int(np.flatnonzero(t >= when - 1e-9)[0])
        assert np.all(xy[k:, drone - 1] == xy[k, drone - 1]), drone
        assert np.any(xy[:k + 1, drone - 1] != xy[0, drone - 1])     # it flew until then
    k = int(np.flatnonzero(t >= max(w for _, w in losses) - 1e-9)[0])
    others = [j for j in range(xy.shape[1]) if j + 1 not in dict(losses)]
    assert max(np.ptp(xy[k:, j], axis=0).max() for j in others) > 0.05


def test_cli_lose_drone_records_the_loss_and_refuses_bad_ones(tmp_path, capsys):
    out = tmp_path / "run"
    assert sim_main(["--config", str(FAST), "--duration", "2", "--lose-drone", "3@1.0",
                     "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["losses"] == [{"drone": 3, "t": 1.0}] and s["nominal"] == "ahead"
    assert_held_from(out, [(3, 1.0)])
    two = tmp_path / "two"
    assert sim_main(["--config", str(FAST), "--duration", "1.5", "--lose-drone", "1@0.5",
                     "--lose-drone", "3@1.0", "--out", str(two), "--quiet", "--no-report"]) == 0
    s = json.loads((two / "summary.json").read_text())
    assert s["losses"] == [{"drone": 1, "t": 0.5}, {"drone": 3, "t": 1.0}]
    assert_held_from(two, [(1, 0.5), (3, 1.0)])
    capsys.readouterr()
    for bad, says in (("4@1", "drone 4 does not exist"), ("2", "must be I@T"),
                      ("1@50", "must lie within the mission"),
                      ("-1@1", "'-1@1': must be I@T, a drone 1..3")):   # not "expected one argument"
        assert sim_main(["--config", str(FAST), "--duration", "2", "--lose-drone", bad,
                         "--out", str(tmp_path / "bad"), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert says in err and err.count("\n") == 1
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("config", [FAST, share_dir() / "config" / "sites" / "building_pair.yaml"])
def test_fast_controller_never_beats_the_exposure_bound(config):
    """The fast controller comes within 20 % of the bound's times, so it is the flight most
    likely to expose a wrong bound: at every step J / J0 stays above the floor, and C >= 0.95
    comes no sooner than t_C (docs/design.md section 7)."""
    from angle_coverage_ros.analysis.sampled import exposure_bound, sampled_exact_along
    from angle_coverage_ros.experiments.compare import fast_variant
    p = fast_variant(load_parameters(config))
    rec, info = run_mission(p, duration=30.0)
    b = exposure_bound(p)
    J = rec.J / info["J0"]
    assert np.all(J >= b.J_floor(rec.t) * (1 - 1e-12))    # (psi0 sums to J0 / A to rounding)
    reached = first_time(rec.t, J <= 0.05)
    assert reached is not None and reached < 1.5 * b.t_J(0.05)       # reached, near the bound
    s = sampled_exact_along(p, rec.positions, sample_size=20000, seed=0,
                            weights=load_importance_map(p))
    assert np.all(s.C_lower[rec.t < b.t_C(0.95)] < 0.95)
