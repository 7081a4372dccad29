import math

import numpy as np
import pytest

from angle_coverage_ros.core.coverage import coverage_terms
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.kernels import accumulate_hmax
from angle_coverage_ros.core.parameters import H_CUTOFF
from angle_coverage_ros.analysis.reference import reference_decay, reference_terms
from test_parameters import PAPER

POSITIONS = [
    np.array([[0.31, -0.12]]),
    np.array([[1.0031, 0.2017], [-0.9987, -0.2031], [0.0123, 0.5047]]),  # near the paper start, off grid ties
    np.array([[0.11, 0.07], [0.52, 0.33], [-0.27, 0.61], [0.4, -0.45]]),
]


def owners(imp, positions):
    chi = imp.grid.centres().reshape(-1, 2)
    return np.argmin(((chi[None] - positions[:, None]) ** 2).sum(-1), axis=0)


def rate(imp, positions, i, paper):
    return coverage_terms(imp, positions, i, paper.gamma, paper.a).rate


@pytest.mark.parametrize("positions", POSITIONS, ids=["n1", "paper", "n4"])
def test_terms_equal_the_full_grid_computation(paper, paper_importance, positions):
    for i in range(len(positions)):
        t = coverage_terms(paper_importance, positions, i, paper.gamma, paper.a)
        xi1, xi2, I = reference_terms(paper_importance.psi, paper_importance.grid.centres(),
                                      positions, i, paper, paper_importance.cell_volume)
        np.testing.assert_allclose(t.xi1, xi1, rtol=1e-10, atol=1e-14)
        assert t.xi2 == pytest.approx(xi2, rel=1e-10, abs=1e-14)
        assert t.rate == pytest.approx(I, rel=1e-10, abs=1e-14)


@pytest.mark.parametrize("positions", POSITIONS, ids=["n1", "paper", "n4"])
def test_xi1_is_the_gradient_of_I(paper, paper_importance, positions):
    h = 1e-6
    for i in range(len(positions)):
        grad = np.zeros(2)
        for axis in range(2):
            plus, minus = positions.copy(), positions.copy()
            plus[i, axis] += h
            minus[i, axis] -= h
            # the partition must not change inside the difference, or I jumps
            assert np.array_equal(owners(paper_importance, plus), owners(paper_importance, minus))
            grad[axis] = (rate(paper_importance, plus, i, paper)
                          - rate(paper_importance, minus, i, paper)) / (2 * h)
        xi1 = coverage_terms(paper_importance, positions, i, paper.gamma, paper.a).xi1
        np.testing.assert_allclose(xi1, grad, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("positions", POSITIONS, ids=["n1", "paper", "n4"])
def test_constraint_is_b_dot_plus_a_b(paper, paper_importance, positions):
    """xi1 . u + xi2 = b' + a b, with b = I_i - gamma, psi decaying and p_i moving by u."""
    rng = np.random.default_rng(5)
    chi = paper_importance.grid.centres()
    tau = 1e-6
    for i in range(len(positions)):
        t = coverage_terms(paper_importance, positions, i, paper.gamma, paper.a)
        for _ in range(3):
            u = rng.uniform(-0.5, 0.5, 2)

            def b_at(s):
                moved = positions.copy()
                moved[i] += s * u
                imp = paper_importance.copy()
                imp.psi = reference_decay(paper_importance.psi, chi, positions, paper, s)
                return rate(imp, moved, i, paper) - paper.gamma

            b_dot = (b_at(tau) - b_at(-tau)) / (2 * tau)
            lhs = t.xi1 @ u + t.xi2
            assert lhs == pytest.approx(b_dot + paper.a * b_at(0.0), rel=1e-6, abs=1e-9)


def test_decay_equals_full_grid_and_never_rises(paper, paper_importance):
    chi = paper_importance.grid.centres()
    for positions in POSITIONS:
        imp = paper_importance.copy()
        imp.decay(positions, 0.1)
        expected = reference_decay(paper_importance.psi, chi, positions, paper, 0.1)
        np.testing.assert_allclose(imp.psi, expected, rtol=1e-14, atol=0)
        assert np.all(imp.psi <= paper_importance.psi)
    with pytest.raises(ValueError, match="dt"):
        paper_importance.copy().decay(POSITIONS[0], -0.1)


def test_decay_is_exact_decay_of_the_ode(paper):
    """Held still for T, psi_k(T) = psi_k(0) exp(-delta T max_i hbar): steps compose exactly."""
    imp, _ = ImportanceGrid.from_parameters(paper)
    psi0 = imp.psi.copy()
    pos = POSITIONS[1]
    for _ in range(10):
        imp.decay(pos, 0.1)
    expected = reference_decay(psi0, imp.grid.centres(), pos, paper, 1.0)
    np.testing.assert_allclose(imp.psi, expected, rtol=1e-13)


def test_windows_keep_every_square_above_the_cutoff(paper, paper_importance):
    """The decay's windows hold exactly max_i hbar wherever it is >= H_CUTOFF."""
    g = paper_importance.grid
    chi = g.centres()
    pos = np.array([[0.0, 0.0], [1.49, -1.49], [0.37, 0.91], [3.0, 0.0], [-9.0, 9.0]])
    hmax = np.zeros(g.shape)
    touched = np.empty(hmax.size, dtype=np.int64)
    boxes, count = accumulate_hmax(hmax, g.x0, g.y0, g.cell, pos, paper.sigma,
                                   paper_importance.cutoff_radius, touched, 0.0)
    exact = np.exp(-((chi[None] - pos[:, None, None]) ** 2).sum(-1) / (2 * paper.sigma ** 2)).max(0)
    keep = exact >= H_CUTOFF
    np.testing.assert_allclose(hmax[keep], exact[keep], rtol=1e-12)
    assert np.all(hmax <= exact * (1 + 1e-12))
    assert boxes[4].tolist() == [0, 0, 0, 0]           # far outside: no window
    # every square above 0 is listed once, and only those
    assert sorted(touched[:count].tolist()) == np.flatnonzero(hmax).tolist()


@pytest.mark.parametrize("delta_dt", [0.5, 50.0])       # the paper's, and the largest allowed
def test_the_decay_skips_only_squares_whose_factor_is_exactly_one(paper_importance, delta_dt):
    """decay() leaves out the squares of the windows where delta dt hbar <= 2^-55, since
    exp(-x) rounds to 1.0 there: psi must be bit for bit that of the decay of every square
    of the windows, and some squares must have been left out."""
    imp = paper_importance.copy()
    g, dt = imp.grid, delta_dt / imp.delta
    pos = np.array([[0.0, 0.0], [1.2, -0.4], [0.37, 0.91]])
    hmax = np.zeros(g.shape)
    touched = np.empty(hmax.size, dtype=np.int64)
    _, k = accumulate_hmax(hmax, g.x0, g.y0, g.cell, pos, imp.sigma, imp.cutoff_radius,
                           touched, 0.0)
    every = imp.psi.copy()
    index = touched[:k]
    every.reshape(-1)[index] *= np.exp(-delta_dt * hmax.reshape(-1)[index])
    skipped = np.count_nonzero((hmax > 0) & (delta_dt * hmax <= 2.0 ** -55))
    imp.decay(pos, dt)
    assert skipped > 100
    assert np.array_equal(imp.psi, every)


def test_objective_near(paper):
    imp, _ = ImportanceGrid.from_parameters(paper)
    chi = imp.grid.centres()
    p = np.array([0.013, -0.2])
    near = ((chi - p) ** 2).sum(-1) < (2 * paper.sigma) ** 2
    assert imp.objective_near(p, 2 * paper.sigma) == pytest.approx(
        imp.psi[near].sum() * imp.cell_volume, rel=1e-12)


def test_a_held_drone_leaves_its_squares_to_the_covering_drones(paper, paper_importance):
    """With drone 2 held (not covering), drone 1's terms are those of the team without drone 2
    (the full-grid reference), and drone 1 gains the squares drone 2 owned next to it."""
    from angle_coverage_ros.control.angle_aware import DroneController
    pos = np.array([[0.11, 0.07], [0.28, 0.07], [-0.6, 0.5]])
    ctl = DroneController.from_parameters(paper)
    covering = np.array([True, False, True])
    _, with_held = ctl.command(paper_importance, pos, 0, covering)
    xi1, xi2, I = reference_terms(paper_importance.psi, paper_importance.grid.centres(),
                                  pos[[0, 2]], 0, paper, paper_importance.cell_volume)
    np.testing.assert_allclose(with_held.xi1, xi1, rtol=1e-10, atol=1e-14)
    assert with_held.xi2 == pytest.approx(xi2, rel=1e-10)
    _, everyone = ctl.command(paper_importance, pos, 0)
    assert with_held.rate > 1.1 * everyone.rate
    # the held drone's own controller, if it answers, still covers from where it is
    _, own = ctl.command(paper_importance, pos, 1, covering)
    own_rate = reference_terms(paper_importance.psi, paper_importance.grid.centres(), pos, 1,
                               paper, paper_importance.cell_volume)[2]
    assert own.rate == pytest.approx(own_rate, rel=1e-10)


def one_square(paper, c, ix=53, iy=47):
    """psi = c on square (ix, iy) of the paper's P, 0 elsewhere; its centre from P's literal
    geometry ([-1.5, 1.5]^2 in squares of 0.03 m)."""
    imp, _ = ImportanceGrid.from_parameters(paper)
    imp.psi[:] = 0.0
    imp.psi[ix, iy] = c
    chi = np.array([-1.5 + 0.03 * (ix + 0.5), -1.5 + 0.03 * (iy + 0.5)])
    np.testing.assert_allclose(imp.grid.centres()[ix, iy], chi, rtol=0, atol=1e-15)
    return imp, chi


def one_square_index(chi, c):
    """I_1 along p(s) = p + s u while psi decays by (2), for one drone over one square, from
    the paper's (1), (2) and I_i = sum delta h psi A with its numbers (b = I_1 - gamma)."""
    sigma, delta, A = PAPER["sigma"], PAPER["delta"], PAPER["A"]

    def h(p):
        return math.exp(-float(((p - chi) ** 2).sum()) / (2 * sigma ** 2))

    def index(p, u, s):
        psi = c * math.exp(-delta * h(p) * s)          # held at p: exact to first order in s
        return delta * h(p + s * u) * psi * A
    return index


def barrier_row(index, p, u, step=1e-6):
    """b' + a b at p moving with u, b = I_1 - gamma: b' by central differences."""
    b_dot = (index(p, u, step) - index(p, u, -step)) / (2 * step)
    return b_dot + PAPER["a"] * (index(p, u, 0.0) - PAPER["gamma"])


def test_one_square_terms_are_the_papers_barrier(paper):
    """One drone, psi on one square: I_1 = delta hbar psi A, xi1 = grad I_1 and
    xi1 . u + xi2 = b' + a b for b = I_1 - gamma (the ZCBF condition (4b) the row encodes),
    with the paper's sigma, delta, gamma, a and A written in test_parameters.PAPER."""
    c = 3.0e4                                  # I_1 about 0.05: b' and a b both count
    imp, chi = one_square(paper, c)
    index = one_square_index(chi, c)
    p, still = chi + np.array([0.07, -0.04]), np.zeros(2)
    t = coverage_terms(imp, p[None], 0, paper.gamma, paper.a)
    assert t.rate == pytest.approx(index(p, still, 0.0), rel=1e-12)
    assert 0.03 < t.rate < 0.1
    step = 1e-6
    grad = [(index(p + e, still, 0.0) - index(p - e, still, 0.0)) / (2 * step)
            for e in np.eye(2) * step]
    np.testing.assert_allclose(t.xi1, grad, rtol=1e-7)
    for u in ([0.3, -0.2], [-0.5, 0.5], [0.0, 0.0]):
        u = np.array(u)
        assert t.xi1 @ u + t.xi2 == pytest.approx(barrier_row(index, p, u), rel=1e-8)


def test_command_is_the_minimiser_of_the_papers_objective(paper):
    """Late in a mission (one square left, psi = 1) the row wants a drone 0.08 m away to
    move toward the square, and the QP's answer is the brute-force minimiser over U of
    epsilon |u|^2 + min(0, b' + a b)^2 with the paper's epsilon: here |xi1|^2 << epsilon,
    so u scales as 1 / epsilon."""
    from angle_coverage_ros.control.angle_aware import DroneController
    imp, chi = one_square(paper, 1.0)
    index = one_square_index(chi, 1.0)
    p = chi + np.array([0.07, -0.04])
    r, _ = DroneController.from_parameters(paper).command(imp, p[None], 0)
    assert not r.fallback
    # the row b' + a b is affine in u: xi2 its value at 0, xi1 its slope
    xi2 = barrier_row(index, p, np.zeros(2))
    xi1 = np.array([barrier_row(index, p, e) - xi2 for e in np.eye(2)])

    def gain(u, u0):
        """f(u) - f(u0) for f(u) = epsilon |u|^2 + min(0, xi1 . u + xi2)^2, in a form that
        keeps the digits (f itself is about 0.25 and varies by 1e-4 |du|^2)."""
        r, r0 = u @ xi1 + xi2, u0 @ xi1 + xi2
        w, w0 = np.minimum(0.0, r), np.minimum(0.0, r0)
        dw = np.where((r < 0) & (r0 < 0), (u - u0) @ xi1, w - w0)
        return PAPER["epsilon"] * ((u - u0) * (u + u0)).sum(-1) + dw * (w + w0)

    (ulo, uhi), (vlo, vhi) = PAPER["U"]
    best, half = np.array([(ulo + uhi) / 2, (vlo + vhi) / 2]), (uhi - ulo) / 2
    for _ in range(10):                         # f is convex: zoom in on the best grid point
        g = np.linspace(-half, half, 41)
        cand = np.stack(np.meshgrid(best[0] + g, best[1] + g), -1).reshape(-1, 2)
        cand = cand[(cand[:, 0] >= ulo) & (cand[:, 0] <= uhi) & (cand[:, 1] >= vlo)
                    & (cand[:, 1] <= vhi)]
        best = cand[np.argmin(gain(cand, best))]
        half /= 5
    np.testing.assert_allclose(r.u, best, rtol=0, atol=1e-8)
    assert 0.02 < np.linalg.norm(r.u) < 0.5 and r.u @ (chi - p) > 0      # toward the square


def test_decay_of_a_psi_given_in_another_layout(paper, paper_importance):
    """A caller may set psi to any array (a transposed message buffer, read-only): the decay
    must still land in it, as the full-grid reference says."""
    from angle_coverage_ros.analysis.reference import reference_decay
    pos = np.array(paper.initial_positions).reshape(-1, 2)
    expected = reference_decay(paper_importance.psi, paper_importance.grid.centres(), pos, paper, 0.1)
    for layout in (np.asfortranarray, lambda a: np.require(a, requirements="C").copy()):
        imp = paper_importance.copy()
        psi = layout(imp.psi)
        psi.flags.writeable = False
        imp.psi = psi
        imp.decay(pos, 0.1)
        np.testing.assert_allclose(imp.psi, expected, rtol=1e-14, atol=0)
