"""The nominal input (coverage.nominal) and lost drones: the QP with eps |u - u_nom|^2 + w^2
against a general solver and its optimality conditions, the cell moments and the richest-
soonest target against brute force over every square, and drones lost offline."""
import json

import numpy as np
import pytest

from angle_coverage_ros.control.angle_aware import DroneController, NominalInput
from angle_coverage_ros.core.exact import ExactImportance
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.kernels import block_sums
from angle_coverage_ros.core.parameters import (SOLVERS, MissionParameters, ParameterError,
                                                load_importance_map, load_parameters)
from angle_coverage_ros.core.qp import closed_form_nominal
from angle_coverage_ros.paths import share_dir
from angle_coverage_ros.sim.cli import main as sim_main
from angle_coverage_ros.sim.mission import run_mission
from support import qp_for

FAST = share_dir() / "config" / "fast.yaml"


def objective(u, w, u_nom, eps):
    return eps * float(np.sum((np.asarray(u) - u_nom) ** 2)) + w * w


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


def targets_and_brute_force_rate(imp, mode):
    """The first three POSITIONS, their targets under `mode`, the blocks and R by brute force."""
    pos = POSITIONS[:3]
    got = NominalInput(mode, gain=10.0, speed=0.7, horizon=1.0).moments(imp, pos)
    blocks, mass = imp.block_mass()
    return pos, got, blocks, blurred_brute_force(mass, blocks.cell, imp.sigma)


def test_rich_target_maximises_the_discounted_blurred_importance_over_the_own_cell(paper_importance):
    pos, got, blocks, R = targets_and_brute_force_rate(paper_importance, "rich")
    centres = np.stack(np.meshgrid(blocks.cx, blocks.cy, indexing="ij"), -1).reshape(-1, 2)
    own = owner_brute_force(centres, pos, np.ones(3, bool))
    for i in range(3):
        d = np.linalg.norm(centres - pos[i], axis=1)
        score = np.where(own == i, R.ravel() * np.exp(-d / 0.7), -1)
        j = int(np.argmax(score))
        assert got[i, 0] == 1.0
        np.testing.assert_allclose(got[i, 1:], centres[j], atol=1e-12)


def test_ahead_takes_the_heading_whose_path_in_the_own_cell_passes_the_most_importance(paper_importance):
    pos, got, blocks, R = targets_and_brute_force_rate(paper_importance, "ahead")
    reach, steps = 0.7, round(0.7 / blocks.cell)
    d = blocks.cell * np.arange(1, steps + 1)
    for i in range(3):
        scores = []
        for h in range(16):
            heading = np.array([np.cos(np.pi * h / 8), np.sin(np.pi * h / 8)])
            pts = pos[i] + d[:, None] * heading
            inside = np.all((pts >= -1.5) & (pts < 1.5), axis=1)      # P of the paper's case
            mine = owner_brute_force(pts, pos, np.ones(3, bool)) == i
            a = np.clip(((pts[:, 0] + 1.5) // blocks.cell).astype(int), 0, R.shape[0] - 1)
            b = np.clip(((pts[:, 1] + 1.5) // blocks.cell).astype(int), 0, R.shape[1] - 1)
            scores.append(float(np.sum(np.where(inside & mine, R[a, b] * np.exp(-d / reach), 0))))
        h = int(np.argmax(scores))
        assert sorted(scores)[-1] > 1.0001 * sorted(scores)[-2]        # no near tie
        heading = np.array([np.cos(np.pi * h / 8), np.sin(np.pi * h / 8)])
        assert got[i, 0] == 1.0
        np.testing.assert_allclose(got[i, 1:], pos[i] + reach * heading, atol=1e-12)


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


def test_nominal_none_is_the_paper_controller_bit_for_bit(paper, paper_importance):
    """With every nominal parameter changed but the mode left at none, the commands are the
    paper's (u_nom = 0 takes the paper's closed form and objective)."""
    a = DroneController.from_parameters(paper)
    b = DroneController.from_parameters(paper.replace(nominal_gain=9.0, nominal_speed=0.2,
                                                      nominal_horizon=3.0))
    for i in range(3):
        np.testing.assert_array_equal(a.command(paper_importance, POSITIONS[:3], i)[0].u,
                                      b.command(paper_importance, POSITIONS[:3], i)[0].u)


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
    assert (d + np.eye(3) * 9).min() >= fast.collision_distance - 1e-3
    assert np.all(np.abs(rec.positions) <= 1.5)
    assert np.all(np.abs(rec.commands) <= 0.5 + 1e-12)
    assert np.all(np.diff(rec.J) <= 0)


def test_a_lost_drone_stays_put_and_owns_no_square(paper):
    fast = load_parameters(FAST)
    rec, info = run_mission(fast, duration=6.0, losses=[(2, 3.0)])
    k = round(3.0 / fast.dt)
    assert np.all(rec.positions[k:, 1] == rec.positions[k, 1])
    assert np.all(rec.commands[k:, 1] == 0.0)
    assert np.any(rec.positions[k:, 0] != rec.positions[k, 0])      # the others fly on
    assert info["losses"] == [{"drone": 2, "t": 3.0}]
    # its squares went to the others: they own all the importance between them
    imp, _ = ImportanceGrid.from_parameters(fast)
    covering = np.array([True, False, True])
    m = imp.cell_moments(rec.positions[-1], covering)
    assert m[1, 0] == 0.0 and m[0, 0] + m[2, 0] == pytest.approx(imp.psi.sum(), rel=1e-12)


def test_a_lost_drone_stays_put_under_every_controller(paper):
    for controller in ("angle_unaware", "lawnmower"):
        rec, _ = run_mission(paper, duration=4.0, controller=controller, losses=[(1, 1.0)])
        assert np.all(rec.positions[10:, 0] == rec.positions[10, 0]), controller


def test_cli_lose_drone_records_the_loss_and_refuses_bad_ones(tmp_path, capsys):
    out = tmp_path / "run"
    assert sim_main(["--config", str(FAST), "--duration", "2", "--lose-drone", "3@1.0",
                     "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["losses"] == [{"drone": 3, "t": 1.0}] and s["nominal"] == "ahead"
    capsys.readouterr()
    for bad, says in (("4@1", "drone 4 does not exist"), ("2", "must be I@T"),
                      ("1@50", "must lie within the mission")):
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
    assert rec.t[np.argmax(J <= 0.05)] < 1.5 * b.t_J(0.05)       # reached, near the bound
    s = sampled_exact_along(p, rec.positions, sample_size=20000, seed=0,
                            weights=load_importance_map(p))
    assert np.all(s.C_lower[rec.t < b.t_C(0.95)] < 0.95)
