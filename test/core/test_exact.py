"""The exact 5-D model against brute force over every cell and every drone."""
import math

import numpy as np
import pytest

from angle_coverage_ros.core.coverage import coverage_terms
from angle_coverage_ros.core.exact import H_EXACT, ExactImportance, exact_cutoff_radius
from angle_coverage_ros.core.field import VirtualField, monitoring_position
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.kernels import POLY_EXP_LIMIT, _exp_neg_poly
from angle_coverage_ros.core.parameters import MissionParameters


def small_case(**kw):
    """57 600 cells, x-y cells of sigma / 2.5 as in the paper's case; most of the field lies
    beyond the cutoff of every drone."""
    base = dict(target_x_range=(-0.4, 0.4), target_y_range=(-0.4, 0.4), target_cell_xy=0.02,
                target_z_range=(0.0, 0.5), target_cell_z=0.25, cell_theta_h_deg=60.0,
                cell_theta_v_deg=10.0, theta_v_range_deg=(60.0, 90.0), sigma=0.05,
                field_x_range=(-1.2, 1.2), field_y_range=(-1.2, 1.2), field_cell=0.05,
                initial_positions=(0.1, 0.0, -0.3, 0.2, 0.25, -0.32), collision_distance=0.2,
                model="exact")
    base.update(kw)
    return MissionParameters(**base)


def brute_zeta(p):
    """zeta of every cell, in the exact model's (offset, x, y) order: (O, nx, ny, 2)."""
    field = VirtualField.from_parameters(p)
    idx = np.stack(np.meshgrid(*[np.arange(s) for s in field.shape], indexing="ij"), -1)
    z = monitoring_position(field.cells(idx), field.altitude)           # (x, y, z, h, v, 2)
    nx, ny = field.shape[:2]
    return np.moveaxis(z, (0, 1), (3, 4)).reshape(-1, nx, ny, 2)


def brute_step(p, zeta, phi, positions, dt, cutoff=0.0):
    """Every cell, every drone: the sums of (5) over V_i, then the decay (2); terms with
    h < cutoff dropped."""
    d = zeta[None] - positions[:, None, None, None, :]                  # (n, O, nx, ny, 2)
    h = np.exp(-(d ** 2).sum(-1) / (2 * p.sigma ** 2))
    h[h < cutoff] = 0.0
    owner = np.argmin((d ** 2).sum(-1), axis=0)                        # ties to the lower index
    sums = np.zeros((len(positions), 4))
    for i in range(len(positions)):
        mine = owner == i
        w = (h[i] * phi)[mine]
        sums[i] = (w.sum(), (d[i, ..., 0][mine] * w).sum(), (d[i, ..., 1][mine] * w).sum(),
                   (h[i][mine] * w).sum())
    return sums, phi * np.exp(-p.delta * dt * h.max(axis=0))


@pytest.mark.parametrize("dt", [0.1, 0.2], ids=["polynomial-exp", "libm-exp"])
def test_exact_model_equals_brute_force(dt):
    p = small_case(dt=dt)
    assert (p.delta * dt <= POLY_EXP_LIMIT) == (dt == 0.1)
    ex, info = ExactImportance.from_parameters(p)
    m, A = 40 * 40 * 2 * 6 * 3, 0.02 ** 2 * 0.25 * (math.pi / 3) * (math.pi / 18)   # x y z h v
    assert (info["m"], info["A"]) == (m, pytest.approx(A, rel=1e-14))
    assert info["J0"] == pytest.approx(m * A * p.initial_importance, rel=1e-14)   # J0 = m A phi0
    assert ex.objective() == pytest.approx(info["J0"], rel=1e-14)
    zeta = brute_zeta(p)
    phi = full = np.full(ex.shape, p.initial_importance)
    fresh = brute_step(p, zeta, phi, np.zeros((1, 2)), 0.0)[0][0, 0]   # sum h phi0, one drone
    rng = np.random.default_rng(11)
    pos = p.initial_positions_array()
    for _ in range(25):
        sums = ex.team_sums(pos, dt)
        # the same definition, cutoff included: equal up to rounding (and cells a hair
        # below the threshold that the kernel's row bounds keep)
        expected, phi = brute_step(p, zeta, phi, pos, dt, H_EXACT)
        np.testing.assert_allclose(sums, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
        np.testing.assert_allclose(ex.phi, phi, rtol=1e-12, atol=0)
        # no cutoff at all: the cutoff drops the Gaussian's tail, H_EXACT of what a drone
        # sees over untouched importance (first moments in units of sigma)
        uncut, full = brute_step(p, zeta, full, pos, dt)
        scale = fresh * np.array([1.0, p.sigma, p.sigma, 1.0])
        assert np.all(np.abs(sums - uncut) <= 2 * H_EXACT * scale), np.abs(sums - uncut) / scale
        np.testing.assert_allclose(ex.phi, full, rtol=25 * p.delta * dt * H_EXACT, atol=0)
        pos = pos + rng.uniform(-0.05, 0.05, pos.shape)
    assert ex.objective() == pytest.approx(phi.sum() * info["A"], rel=1e-6)
    assert ex.objective() == pytest.approx(ex.recount(), rel=1e-12)   # J kept by subtraction


def test_partition_sums_of_one_drone_are_brute_force_over_its_cell():
    """One drone's sums of (5) over V_i, asked alone, on a decayed phi: brute force over every
    cell (the same cutoff)."""
    p = small_case()
    ex = ExactImportance(p)
    zeta, shifted = brute_zeta(p), p.initial_positions_array() + 0.03
    ex.decay(shifted, p.dt)
    _, phi = brute_step(p, zeta, np.full(zeta.shape[:3], p.initial_importance), shifted, p.dt,
                        H_EXACT)
    pos = p.initial_positions_array()
    expected, _ = brute_step(p, zeta, phi, pos, 0.0, H_EXACT)
    for i in range(p.n):
        np.testing.assert_allclose(ex.partition_sums(pos, i), expected[i], rtol=1e-9,
                                   atol=1e-9 * np.abs(expected).max())


def test_the_cutoff_never_drops_a_cell_with_h_above_it():
    p = small_case()
    zeta = brute_zeta(p)
    rng = np.random.default_rng(5)
    for _ in range(20):
        ex = ExactImportance(p)
        pos = rng.uniform(-0.6, 0.6, (3, 2))
        ex.decay(pos, p.dt)
        touched = ex.phi < p.initial_importance
        d2 = ((zeta[None] - pos[:, None, None, None, :]) ** 2).sum(-1).min(axis=0)
        hmax = np.exp(-d2 / (2 * p.sigma ** 2))
        assert np.all(touched[hmax >= H_EXACT])          # every cell above the threshold
        assert not np.any(touched[hmax < 0.999 * H_EXACT])  # and nothing well below it
        assert touched.sum() < touched.size / 2          # the cutoff does cull
    assert exact_cutoff_radius(0.1) == pytest.approx(0.1 * math.sqrt(2 * math.log(1e6)))


def test_polynomial_exp_is_as_good_as_libm():
    for rate in (0.5, POLY_EXP_LIMIT):
        x = np.linspace(0.0, rate, 10001)
        got = np.array([_exp_neg_poly(v, 0.5 * rate, math.exp(-0.5 * rate)) for v in x])
        np.testing.assert_allclose(got, np.exp(-x), rtol=2e-15, atol=0)


def test_xi_of_the_exact_model_is_the_gradient_of_I():
    p = small_case()
    ex = ExactImportance(p)
    ex.decay(p.initial_positions_array() + 0.04, p.dt)     # not uniform
    pos = np.array([[0.12, -0.03]])                         # one drone: V_1 is every cell
    t = coverage_terms(ex, pos, 0, p.gamma, p.a)
    step = 1e-6
    for k in range(2):
        e = np.zeros((1, 2))
        e[0, k] = step
        fd = (coverage_terms(ex, pos + e, 0, p.gamma, p.a).rate
              - coverage_terms(ex, pos - e, 0, p.gamma, p.a).rate) / (2 * step)
        assert t.xi1[k] == pytest.approx(fd, rel=1e-6, abs=1e-12)


def test_per_square_sums_a_decayed_phi_into_the_squares_its_cells_are_seen_from():
    """A non-uniform phi (decayed by two drones) summed per square equals brute force: every
    cell's phi from (2) and its monitoring position's square, added cell by cell."""
    from angle_coverage_ros.core.field import SquareGrid
    p = small_case()
    ex, _ = ExactImportance.from_parameters(p)
    pos = p.initial_positions_array()[:2]
    ex.decay(pos, 0.4)
    zeta = brute_zeta(p)
    phi0 = np.full(zeta.shape[:3], p.initial_importance)
    _, phi = brute_step(p, zeta, phi0, pos, 0.4, H_EXACT)
    grid = SquareGrid.from_parameters(p)
    z = zeta.reshape(-1, 2)
    a = np.floor((z[:, 0] - grid.x0) / grid.cell).astype(int)
    b = np.floor((z[:, 1] - grid.y0) / grid.cell).astype(int)
    inside = (a >= 0) & (a < grid.shape[0]) & (b >= 0) & (b < grid.shape[1])
    expected = np.zeros(grid.shape)
    np.add.at(expected, (a[inside], b[inside]), phi.reshape(-1)[inside])
    assert np.ptp(phi) > 0.1 and inside.all()
    np.testing.assert_allclose(ex.per_square(), expected, rtol=1e-12, atol=1e-15)


def test_compressed_psi_is_the_exact_phi_summed_per_square_at_t0(paper):
    exact = ExactImportance(paper)
    psi, _ = ImportanceGrid.from_parameters(paper)
    np.testing.assert_array_equal(exact.per_square(), psi.psi)
    assert exact.objective() == psi.objective() == pytest.approx(6.57974, rel=1e-5)


def test_positions_that_are_not_finite_take_no_part():
    p = small_case()
    a, b = ExactImportance(p), ExactImportance(p)
    pos = p.initial_positions_array()
    bad = pos.copy()
    bad[1] = np.nan
    sums = a.team_sums(bad, p.dt)
    ref = b.team_sums(pos[[0, 2]], p.dt)
    np.testing.assert_array_equal(sums[[0, 2]], ref)
    assert np.all(sums[1] == 0) and np.isfinite(a.phi).all()
    np.testing.assert_array_equal(a.phi, b.phi)


def test_covering_sums_give_each_held_drones_cell_to_the_others():
    """A held drone's cells go to the covering drones; each held drone still gets its sums
    over the partition of the covering drones and itself; the decay uses every drone."""
    p = small_case()
    zeta = brute_zeta(p)
    pos = p.initial_positions_array()
    for covering in ([True, False, True], [False, True, True], [False, True, False],
                     [True, True, True]):
        covering = np.array(covering)
        a = ExactImportance(p)
        a.decay(pos + 0.05, p.dt)
        phi = a.phi.copy()
        sums = a.covering_sums(pos, covering, p.dt)
        for i in range(p.n):
            members = np.flatnonzero(covering | (np.arange(p.n) == i))
            own = int(np.searchsorted(members, i))
            expected = brute_step(p, zeta, phi, pos[members], 0.0, H_EXACT)[0][own]
            np.testing.assert_allclose(sums[i], expected, rtol=1e-9,
                                       atol=1e-9 * np.abs(expected).max())
        np.testing.assert_allclose(a.phi, brute_step(p, zeta, phi, pos, p.dt, H_EXACT)[1],
                                   rtol=1e-12, atol=0)
