"""ImportanceGrid.covering_sums, what the importance node sends each drone under
ros.controller_input sums: the sums each drone's own command would take from psi, for every
partition (all covering, one drone held, one position unknown), then the decay."""
import numpy as np

from angle_coverage_ros.analysis.reference import reference_decay, reference_terms
from angle_coverage_ros.control.angle_aware import DroneController
from angle_coverage_ros.core.coverage import terms_from_sums
from angle_coverage_ros.core.importance import ImportanceGrid


def brute_sums(psi, centres, positions, covering, sigma):
    """Every square, every drone: drone i's (h psi, dx h psi, dy h psi, h^2 psi) over the
    squares nearest it among the covering drones and i itself (ties to the lower index)."""
    chi, ps = centres.reshape(-1, 2), psi.reshape(-1)
    out = np.zeros((len(positions), 4))
    for i in range(len(positions)):
        members = np.flatnonzero(covering | (np.arange(len(positions)) == i))
        d2 = ((chi[None] - positions[members][:, None]) ** 2).sum(-1)
        own = np.searchsorted(members, i)
        mine = np.argmin(d2, axis=0) == own
        d = chi[mine] - positions[i]
        h = np.exp(-d2[own, mine] / (2 * sigma ** 2))
        w = h * ps[mine]
        out[i] = (w.sum(), (d[:, 0] * w).sum(), (d[:, 1] * w).sum(), (h * w).sum())
    return out


def test_covering_sums_are_the_sums_of_each_drone_s_own_command(paper):
    controller = DroneController.from_parameters(paper)
    rng = np.random.default_rng(5)
    for covering in (None, np.array([True, False, True, True]), np.array([False, True, True, True]),
                     np.array([False, True, False, True])):
        grid, info = ImportanceGrid.from_parameters(paper)
        grid.decay(rng.uniform(-1, 1, (3, 2)), 0.5)            # some psi already photographed
        positions = rng.uniform(-1, 1, (4, 2))
        before = grid.copy()
        centres = grid.grid.centres()
        sums = grid.covering_sums(positions, covering, paper.dt)
        mask = np.ones(4, bool) if covering is None else covering
        expected = brute_sums(before.psi, centres, positions, mask, paper.sigma)
        np.testing.assert_allclose(sums, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())
        for i in range(4):
            members = np.flatnonzero(mask | (np.arange(4) == i))
            xi1, xi2, _ = reference_terms(before.psi, centres, positions[members],
                                          int(np.searchsorted(members, i)), paper, info["A"])
            mine = terms_from_sums(sums[i], before, controller.gamma, controller.a)
            _, terms = controller.command(before, positions, i, covering)
            for t in (mine, terms):
                np.testing.assert_allclose(t.xi1, xi1, rtol=1e-9, atol=1e-12 * np.abs(xi1).max())
                assert abs(t.xi2 - xi2) <= 1e-9 * abs(xi2)
        # then psi decays with all four, held ones included
        np.testing.assert_allclose(grid.psi, reference_decay(before.psi, centres, positions, paper,
                                                             paper.dt), rtol=1e-12, atol=0)


def test_a_drone_without_a_position_gets_no_sums_and_takes_no_square(paper):
    grid, _ = ImportanceGrid.from_parameters(paper)
    positions = np.array([[0.2, 0.1], [np.nan, np.nan], [0.25, 0.1]])
    psi = grid.psi.copy()
    sums = grid.covering_sums(positions, None, 0.0)
    assert np.all(sums[1] == 0)
    # the other two split every square between themselves, as if drone 2 were not there
    alone = brute_sums(psi, grid.grid.centres(), positions[[0, 2]], np.ones(2, bool), paper.sigma)
    np.testing.assert_allclose(sums[[0, 2]], alone, rtol=1e-12, atol=1e-12 * np.abs(alone).max())
