"""The paths taken for many drones (more than 8 decay windows, more than 16 drones in the
collision rows) against the brute-force references: the full-grid decay, and the rows as
docs/design.md section 4 states them."""
import numpy as np

from angle_coverage_ros.analysis.reference import reference_decay, reference_terms
from angle_coverage_ros.core.coverage import team_xi
from angle_coverage_ros.core.qp import CoverageQP


def test_decay_of_many_overlapping_windows_equals_the_full_grid(paper, paper_importance):
    rng = np.random.default_rng(2)
    chi = paper_importance.grid.centres()
    # 40 drones in three clusters and a scatter: windows overlap in groups and chains
    centres = np.array([[-1.0, -1.0], [0.8, 0.6], [0.0, 1.1]])
    positions = np.vstack([c + rng.normal(0, 0.15, (10, 2)) for c in centres]
                          + [rng.uniform(-1.4, 1.4, (10, 2))])
    imp = paper_importance.copy()
    imp.decay(positions, 0.1)
    expected = reference_decay(paper_importance.psi, chi, positions, paper, 0.1)
    np.testing.assert_allclose(imp.psi, expected, rtol=1e-14, atol=0)


def test_sums_of_a_large_team_read_psi_before_its_decay(paper, paper_importance):
    """From CONCURRENT_TEAM drones team_sums finds the sums while the decay's factors are
    computed: the sums must be those of psi before the step (xi against the brute-force
    terms over the whole grid) and psi after it the full-grid decay."""
    rng = np.random.default_rng(5)
    positions = rng.uniform(-1.4, 1.4, (24, 2))
    chi = paper_importance.grid.centres()
    A = paper_importance.cell_volume
    imp = paper_importance.copy()
    for step in range(3):           # later steps start from a psi the earlier ones decayed
        before = imp.psi.copy()
        xi1, xi2 = team_xi(imp.team_sums(positions, 0.1), imp, paper.gamma, paper.a)
        for i in range(len(positions)):
            want1, want2, _ = reference_terms(before, chi, positions, i, paper, A)
            np.testing.assert_allclose(xi1[i], want1, rtol=1e-9, atol=1e-12)
            assert abs(xi2[i] - want2) <= 1e-9 * max(1.0, abs(want2))
        np.testing.assert_allclose(imp.psi, reference_decay(before, chi, positions, paper, 0.1),
                                   rtol=1e-14, atol=0)
        positions = positions + rng.normal(0, 0.05, positions.shape)


def test_rows_of_many_drones_are_every_neighbour_within_the_sensing_radius(paper):
    rng = np.random.default_rng(4)
    positions = rng.uniform(-1.5, 1.5, (30, 2))
    qp = CoverageQP.from_parameters(paper)
    for i in range(30):
        rows = qp.safety_rows(positions, i)
        want_G, want_h = [], []
        for j in range(30):
            d = positions[i] - positions[j]
            if j != i and d @ d <= paper.sensing_radius ** 2:
                want_G.append(-2 * d)
                want_h.append(0.5 * paper.barrier_gain * (d @ d - paper.collision_distance ** 2))
        np.testing.assert_allclose(rows.G, np.array(want_G).reshape(-1, 2), rtol=1e-15)
        np.testing.assert_allclose(rows.h, want_h, rtol=1e-12, atol=1e-15)
