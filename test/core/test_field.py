import numpy as np
import pytest

from angle_coverage_ros.core.field import (SquareGrid, VirtualField, compress_importance,
                                           monitoring_position, performance)
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.parameters import MissionParameters


def test_zeta_from_straight_above_is_the_point():
    rng = np.random.default_rng(1)
    q = rng.uniform(-1, 1, (50, 5))
    q[:, 4] = np.pi / 2
    np.testing.assert_allclose(monitoring_position(q, 1.0), q[:, :2], atol=1e-15)


def test_zeta_matches_geometry():
    # A camera at zeta(q) on z = z_c looking at (x, y, z) sees it at elevation th_v, azimuth th_h.
    rng = np.random.default_rng(2)
    q = np.column_stack([rng.uniform(-1, 1, 100), rng.uniform(-1, 1, 100), rng.uniform(0, 0.5, 100),
                         rng.uniform(-np.pi, np.pi, 100), rng.uniform(np.pi / 3, np.pi / 2, 100)])
    zc = 1.0
    z = monitoring_position(q, zc)
    ray = q[:, :3] - np.column_stack([z, np.full(100, zc)])      # camera -> point
    horiz = np.hypot(ray[:, 0], ray[:, 1])
    np.testing.assert_allclose(np.arctan2(-ray[:, 2], horiz), q[:, 4], atol=1e-12)
    far = horiz > 1e-9
    np.testing.assert_allclose(np.cos(np.arctan2(ray[far, 1], ray[far, 0]) - q[far, 3]), 1.0, atol=1e-12)


def test_performance_function():
    assert performance([0.0, 0.0], [0.0, 0.0], 0.1) == 1.0
    assert np.isclose(performance([0.1, 0.0], [0.0, 0.0], 0.1), np.exp(-0.5))


def test_paper_numbers(paper):
    field, grid = VirtualField.from_parameters(paper), SquareGrid.from_parameters(paper)
    assert field.m == 15_000_000
    assert grid.l == 10_000
    assert field.cell_volume == pytest.approx(4.38649e-7, rel=1e-5)
    assert field.cell_volume == pytest.approx(4 * np.pi ** 2 / 9 * 1e-7, rel=1e-12)
    imp, info = ImportanceGrid.from_parameters(paper)
    assert info["cells_outside"] == 0
    assert imp.objective() == pytest.approx(6.57974, rel=1e-5)
    assert imp.objective() == pytest.approx(field.m * field.cell_volume, rel=1e-12)  # J0 = m A


def small_case(**kw):
    base = dict(target_x_range=(-0.4, 0.4), target_y_range=(-0.3, 0.3), target_cell_xy=0.1,
                target_cell_z=0.25, cell_theta_h_deg=30.0, cell_theta_v_deg=10.0,
                field_x_range=(-0.6, 0.6), field_y_range=(-0.6, 0.6), field_cell=0.05,
                theta_v_range_deg=(30.0, 90.0), initial_positions=(0.0, 0.0))
    base.update(kw)
    return MissionParameters(**base)


def brute_force_compression(field, grid, phi):
    idx = np.stack(np.meshgrid(*[np.arange(s) for s in field.shape], indexing="ij"), -1).reshape(-1, 5)
    z = monitoring_position(field.cells(idx), field.altitude)
    a = np.floor((z[:, 0] - grid.x0) / grid.cell).astype(int)
    b = np.floor((z[:, 1] - grid.y0) / grid.cell).astype(int)
    ok = (z[:, 0] >= grid.x0) & (z[:, 0] < grid.x1) & (z[:, 1] >= grid.y0) & (z[:, 1] < grid.y1)
    psi = np.zeros(grid.shape)
    np.add.at(psi, (a[ok], b[ok]), phi.reshape(-1)[ok])
    return psi, int((~ok).sum())


def test_compression_conserves_phi_and_matches_brute_force():
    p = small_case()   # low theta_v sends some cells outside P
    field, grid = VirtualField.from_parameters(p), SquareGrid.from_parameters(p)
    phi = np.random.default_rng(3).uniform(0, 2, field.shape)
    comp = compress_importance(field, grid, phi)
    expected, outside = brute_force_compression(field, grid, phi)
    assert outside > 0
    assert comp.cells_outside == outside
    np.testing.assert_allclose(comp.psi, expected, rtol=1e-12, atol=1e-12)
    assert comp.psi.sum() + comp.importance_outside == pytest.approx(phi.sum(), rel=1e-12)


def test_uniform_path_equals_general_path():
    p = small_case()
    field, grid = VirtualField.from_parameters(p), SquareGrid.from_parameters(p)
    fast = compress_importance(field, grid, 1.5)
    slow = compress_importance(field, grid, np.full(field.shape, 1.5))
    np.testing.assert_array_equal(fast.psi, slow.psi)
    assert fast.cells_outside == slow.cells_outside
    assert fast.psi.sum() + fast.importance_outside == pytest.approx(1.5 * field.m, rel=1e-12)


def test_paper_compression_is_fast_and_lean(paper):
    # Not a timing test: the separable path never materialises an m-sized array.
    import tracemalloc
    field, grid = VirtualField.from_parameters(paper), SquareGrid.from_parameters(paper)
    tracemalloc.start()
    comp = compress_importance(field, grid, 1.0)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 50e6
    assert comp.psi.sum() == field.m


def test_angle_coverage_and_J_phi_against_brute_force():
    """C(t) and J_phi(t) along a trajectory against numpy over all cells and drones."""
    from angle_coverage_ros.analysis.photographed import PHOTOGRAPHED, exact_along
    from angle_coverage_ros.core.exact import H_EXACT
    p = small_case(initial_positions=(0.0, 0.0, 0.35, 0.1), collision_distance=0.2)
    field = VirtualField.from_parameters(p)
    rng = np.random.default_rng(9)
    traj = np.cumsum(rng.uniform(-0.05, 0.05, (30, 2, 2)), axis=0) + np.array([[0.0, 0.0], [0.35, 0.1]])
    idx = np.stack(np.meshgrid(*[np.arange(s) for s in field.shape], indexing="ij"), -1).reshape(-1, 5)
    zeta = monitoring_position(field.cells(idx), field.altitude)
    E = np.zeros(len(zeta))
    J = [field.m * p.initial_importance * field.cell_volume]
    for k in range(len(traj) - 1):
        d2 = ((zeta[None] - traj[k][:, None]) ** 2).sum(-1)
        E += p.dt * np.exp(-d2.min(0) / (2 * p.sigma ** 2))
        J.append((p.initial_importance * np.exp(-p.delta * E)).sum() * field.cell_volume)
    J_phi, C = exact_along(p, traj)
    steps = len(traj) - 1
    np.testing.assert_allclose(J_phi, J, rtol=steps * p.delta * p.dt * H_EXACT)
    assert C[0] == 0.0 and np.all(np.diff(C) >= 0)
    exact = np.mean(p.initial_importance * np.exp(-p.delta * E) <= PHOTOGRAPHED)
    assert abs(C[-1] - exact) <= 2 / field.m     # at most a borderline cell or two
