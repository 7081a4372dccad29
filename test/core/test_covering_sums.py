"""ImportanceGrid.covering_sums, what the importance node sends each drone under
ros.controller_input sums: the sums each drone's own command would take from psi, for every
partition (all covering, one drone held, one position unknown), then the decay."""
import numpy as np

from angle_coverage_ros.control.angle_aware import DroneController
from angle_coverage_ros.core.coverage import terms_from_sums
from angle_coverage_ros.core.importance import ImportanceGrid


def test_covering_sums_are_the_sums_of_each_drone_s_own_command(paper):
    controller = DroneController.from_parameters(paper)
    rng = np.random.default_rng(5)
    for covering in (None, np.array([True, False, True, True]), np.array([False, True, True, True])):
        grid, _ = ImportanceGrid.from_parameters(paper)
        grid.decay(rng.uniform(-1, 1, (3, 2)), 0.5)            # some psi already photographed
        positions = rng.uniform(-1, 1, (4, 2))
        before = grid.copy()
        sums = grid.covering_sums(positions, covering, paper.dt)
        for i in range(4):
            _, terms = controller.command(before, positions, i, covering)
            mine = terms_from_sums(sums[i], before, controller.gamma, controller.a)
            np.testing.assert_array_equal(mine.xi1, terms.xi1)
            assert mine.xi2 == terms.xi2
        before.decay(positions, paper.dt)                       # then psi decays with all four
        np.testing.assert_array_equal(grid.psi, before.psi)


def test_a_drone_without_a_position_gets_no_sums_and_takes_no_square(paper):
    grid, _ = ImportanceGrid.from_parameters(paper)
    positions = np.array([[0.2, 0.1], [np.nan, np.nan], [0.25, 0.1]])
    sums = grid.covering_sums(positions, None, 0.0)
    assert np.all(sums[1] == 0)
    alone = grid.covering_sums(positions[[0, 2]], None, 0.0)
    np.testing.assert_array_equal(sums[[0, 2]], alone)
