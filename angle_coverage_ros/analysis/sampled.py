"""Angle coverage C(t) and the exact objective J_phi(t) along a flown trajectory, estimated
from a seeded uniform sample of virtual-field cells with a 95 % interval, and the exposure
bound on how soon any team can reach a given C or J (docs/design.md section 7).

angle_coverage.exact_along integrates phi over all m cells (about 6 s for the paper's 40 s);
over an ensemble of hundreds of runs that dominates. Each cell's phi depends on the
trajectory only, never on other cells, so a uniform sample of N cells gives unbiased sums:

    phi_j(t_k) = phi_j(t0) exp(-delta dt sum_{l<k} max_i h(p_i(t_l), q_j)),

the drones held at positions[l] over step l as exact_along integrates, and terms with h <
H_EXACT (1e-6) dropped as exact_along drops them, so both estimate the same quantity.

Sampling: N multi-indices drawn uniformly with replacement over the 5-D grid (independent
draws, so the usual i.i.d. formulas hold exactly); sample_size=None takes every cell once
(a census: the estimates are then exact, the half-widths 0).

Estimators, x_s = phi_s(t0), y_s = x_s [s photographed: phi_s <= PHOTOGRAPHED phi_s(t0)]:
    J_phi = A (m / N) sum_s phi_s(t)                 (Horvitz-Thompson; 95 %: 1.96 A m sd / sqrt N)
    C     = sum_s y_s / sum_s x_s                    (ratio estimator)
    95 % half-width of C by the delta method: 1.96 sqrt(sum_s (y_s - C x_s)^2) / sum_s x_s,
which for uniform importance is the binomial 1.96 sqrt(C (1 - C) / N). The delta method was
chosen over sampling x-y points in proportion to w because one uniform sample then serves
every weight map and the uniform case keeps its textbook interval.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field as dataclass_field
from functools import cached_property

import numpy as np
from numba import njit

from angle_coverage_ros.analysis.photographed import PHOTOGRAPHED
from angle_coverage_ros.core.exact import exact_cutoff_radius
from angle_coverage_ros.core.field import SquareGrid, VirtualField
from angle_coverage_ros.core.parameters import MissionParameters

Z95 = 1.959963984540054     # two-sided 95 % normal quantile


@dataclass(frozen=True)
class SampledCoverage:
    """Estimates at t = k dt for every row k of the positions, with 95 % half-widths."""

    t: np.ndarray
    J_phi: np.ndarray
    J_phi_half_width: np.ndarray
    C: np.ndarray
    C_half_width: np.ndarray
    sample_size: int          # cells in the sample (m for a census)
    seed: int | None          # None for a census
    census: bool              # every cell once: the estimates are exact

    @property
    def C_lower(self) -> np.ndarray:
        return np.clip(self.C - self.C_half_width, 0.0, 1.0)

    @property
    def C_upper(self) -> np.ndarray:
        return np.clip(self.C + self.C_half_width, 0.0, 1.0)


@njit(cache=True, nogil=True)
def sampled_exposure_sums(zeta, phi0, positions, sigma, radius, rate, log_threshold):
    """For cells with monitoring positions zeta (N, 2) and initial importance phi0 (N,),
    along positions (K, n, 2) held over steps of exposure rate = delta dt, the per-row sums
    (sum phi, sum phi^2, sum phi0 [photographed], sum phi0^2 [photographed]), each (K,).
    A cell is photographed once delta dt sum max_i h >= log_threshold = ln(1 / PHOTOGRAPHED).
    Drones with non-finite positions take no part, as in exact_pass."""
    K, n = positions.shape[0], positions.shape[1]
    inv = 1.0 / (2.0 * sigma * sigma)
    r2 = radius * radius
    out = np.zeros((4, K))
    for j in range(zeta.shape[0]):
        zx, zy, x0 = zeta[j, 0], zeta[j, 1], phi0[j]
        e = 0.0                      # delta times the exposure so far
        phi = x0                     # x0 exp(-e), updated only when e grows (exp is the cost)
        for k in range(K):
            if k:
                best = r2 + 1.0      # squared distance to the nearest finite drone
                for i in range(n):
                    dx = positions[k - 1, i, 0] - zx
                    dy = positions[k - 1, i, 1] - zy
                    d2 = dx * dx + dy * dy
                    if d2 < best:    # NaN compares false: unknown drones skipped
                        best = d2
                if best <= r2:       # h >= H_EXACT
                    de = rate * math.exp(-inv * best)
                    e += de
                    phi *= math.exp(-de)
            out[0, k] += phi
            out[1, k] += phi * phi
            if e >= log_threshold:
                out[2, k] += x0
                out[3, k] += x0 * x0
    return out


def sample_cells(field: VirtualField, sample_size: int | None, seed: int = 0) -> np.ndarray:
    """Multi-indices (N, 5) into field.shape: N uniform draws with replacement from
    default_rng(seed), or every cell once for sample_size=None."""
    if sample_size is None:
        flat = np.arange(field.m)
    else:
        if sample_size < 1:
            raise ValueError(f"sample_size = {sample_size!r}: must be >= 1 (or None for every cell)")
        flat = np.random.default_rng(seed).integers(0, field.m, size=int(sample_size))
    return np.stack(np.unravel_index(flat, field.shape), axis=-1)


def sampled_exact_along(params: MissionParameters, positions: np.ndarray,
                        sample_size: int | None = 20000, seed: int = 0,
                        weights: np.ndarray | None = None) -> SampledCoverage:
    """C(t) and J_phi(t) at every row of positions (steps + 1, n, 2) from a sample of cells
    (see the module's docstring). weights: an (nx, ny) importance map w >= 0 over the
    target's x-y points, phi_j(t0) = initial_importance w(x_j, y_j); None is uniform."""
    field = VirtualField.from_parameters(params)
    positions = np.ascontiguousarray(positions, dtype=float)
    if positions.ndim != 3 or positions.shape[2] != 2:
        raise ValueError(f"positions has shape {positions.shape}: must be (steps + 1, n, 2)")
    idx = sample_cells(field, sample_size, seed)
    offsets = field.view_offsets()                                        # (nz, nh, nv, 2)
    xy = np.stack((field.xs[idx[:, 0]], field.ys[idx[:, 1]]), axis=-1)
    zeta = np.ascontiguousarray(xy - offsets[idx[:, 2], idx[:, 3], idx[:, 4]])
    phi0 = np.full(len(idx), float(params.initial_importance))
    if weights is not None:
        w = np.asarray(weights, dtype=float)
        if w.shape != (len(field.xs), len(field.ys)) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"weights: must be a finite (nx, ny) = ({len(field.xs)}, "
                             f"{len(field.ys)}) array >= 0, got shape {w.shape}")
        phi0 = phi0 * w[idx[:, 0], idx[:, 1]]
    sums = sampled_exposure_sums(zeta, np.ascontiguousarray(phi0), positions, params.sigma,
                                 exact_cutoff_radius(params.sigma), params.delta * params.dt,
                                 math.log(1.0 / PHOTOGRAPHED))
    s_phi, s_phi2, s_y, s_y2 = sums
    N, m, A = len(idx), field.m, field.cell_volume
    census = sample_size is None
    J = A * m / N * s_phi
    x_sum, x2_sum = float(phi0.sum()), float((phi0 * phi0).sum())
    C = s_y / x_sum if x_sum > 0 else np.zeros_like(s_y)
    if census:
        hw_J, hw_C = np.zeros_like(J), np.zeros_like(C)
    else:
        var_phi = np.maximum(s_phi2 / N - (s_phi / N) ** 2, 0.0)
        hw_J = Z95 * A * m * np.sqrt(var_phi / N)
        # sum (y - C x)^2 with y = x [photographed]: sum y^2 (1 - 2C) + C^2 sum x^2
        resid = np.maximum(s_y2 * (1.0 - 2.0 * C) + C * C * x2_sum, 0.0)
        hw_C = Z95 * np.sqrt(resid) / x_sum if x_sum > 0 else np.zeros_like(C)
    t = np.arange(len(positions)) * params.dt
    return SampledCoverage(t, J, hw_J, C, hw_C, N, None if census else seed, census)


def photographing_exposure(delta: float) -> float:
    """E = ln(1 / PHOTOGRAPHED) / delta [s]: the exposure that photographs a cell."""
    return math.log(1.0 / PHOTOGRAPHED) / delta


def _hover_rate(grid: SquareGrid, sigma: float, points) -> np.ndarray:
    """max_i hbar(p_i, chi_k) on every square for drones at `points` ((x, y) pairs);
    non-finite points count nothing."""
    inv = 1.0 / (2.0 * sigma ** 2)
    h = np.zeros(grid.shape)
    for px, py in points:
        if math.isfinite(px) and math.isfinite(py):
            np.maximum(h, np.outer(np.exp(-inv * (grid.cx - px) ** 2),
                                   np.exp(-inv * (grid.cy - py) ** 2)), out=h)
    return h


def square_exposure(params: MissionParameters, positions: np.ndarray, steps: int) -> np.ndarray:
    """e_k = sum over the first `steps` steps l of dt max_i hbar(p_i(t_l), chi_k): the exposure
    of each square of P, (nx, ny), the drones held at positions[l] over step l as the
    simulator holds them, so the compressed model's psi_k(t) = psi_k(t0) exp(-delta e_k).
    A square is photographed once e_k >= ln(10) / delta. Non-finite positions count nothing."""
    grid = SquareGrid.from_parameters(params)
    e = np.zeros(grid.shape)
    for row in np.asarray(positions, dtype=float)[:steps]:
        e += params.dt * _hover_rate(grid, params.sigma, row.reshape(-1, 2))
    return e


def teleporting_greedy(params: MissionParameters, aim: str, psi0: np.ndarray | None = None,
                       horizon: float | None = None) -> dict:
    """A reference, not a controller: every dt the n drones are placed anew, one after the
    other, on the square centre at least d_ca from those already placed where a hover does the
    most for `aim`: "J", the most blurred remaining importance sum_k hbar psi_k(t) (J's
    steepest fall); "C", the most blurred psi_k(t0) of the squares not yet photographed. With
    no path between places it measures what the choice of places alone reaches. Returns
    {"t_J_0.05", "t_C_0.95"} on the squares of the compressed model, None where not reached
    within horizon (default the mission's duration)."""
    from scipy.signal import fftconvolve

    if aim not in ("J", "C"):
        raise ValueError(f"aim = {aim!r}: must be 'J' or 'C'")
    grid = SquareGrid.from_parameters(params)
    if psi0 is None:
        from angle_coverage_ros.core.importance import ImportanceGrid
        psi0 = ImportanceGrid.from_parameters(params)[0].psi
    inv = 1.0 / (2.0 * params.sigma ** 2)
    E = photographing_exposure(params.delta)
    side = int(6 * params.sigma / grid.cell)                 # hbar < 2e-8 beyond 6 sigma
    offsets = np.arange(-side, side + 1) * grid.cell
    kernel = np.exp(-inv * (offsets[:, None] ** 2 + offsets[None, :] ** 2))
    cx, cy = grid.cx, grid.cy
    total, e, psi = float(psi0.sum()), np.zeros(grid.shape), psi0
    out: dict = {"t_J_0.05": None, "t_C_0.95": None}
    for step in range(1, int(round((params.duration if horizon is None else horizon) / params.dt)) + 1):
        weight = np.where(e < E, psi0, 0.0) if aim == "C" else psi
        score = fftconvolve(weight, kernel, mode="same")
        placed = []
        for _ in range(params.n):
            a, b = np.unravel_index(np.argmax(score), score.shape)
            placed.append((cx[a], cy[b]))
            near = np.add.outer((cx - cx[a]) ** 2, (cy - cy[b]) ** 2) < params.collision_distance ** 2
            score[near] = -np.inf
        e += params.dt * _hover_rate(grid, params.sigma, placed)
        psi = psi0 * np.exp(-params.delta * e)
        t = round(step * params.dt, 9)
        if out["t_J_0.05"] is None and psi.sum() <= 0.05 * total:
            out["t_J_0.05"] = t
        if out["t_C_0.95"] is None and psi0[e >= E].sum() >= 0.95 * total:
            out["t_C_0.95"] = t
        if None not in out.values():
            break
    return out


# -- the exposure bound ------------------------------------------------------------------------

@dataclass(frozen=True)
class ExposureBound:
    """Lower bounds on the time any team of n drones needs (docs/design.md section 7), from
    two budgets of exposure that hold at once (exposure_bound derives them):

    H_max: the most importance-weighted exposure one drone delivers per second, in cells of
    mean initial importance; at: where (the drone position p maximising it).
    S_max: the most squares' worth of exposure one drone delivers per second, counting the
    squares of positive psi(t0) only (2 pi sigma^2 / cell^2 inside a large one).
    psi0: the positive psi_k(t0), largest first; total: Phi0, the importance of every cell
    (psi0.sum() unless cells fall outside P).

    Each time is the larger of the two budgets' times."""

    H_max: float
    at: tuple[float, float]
    m: int
    n: int
    delta: float
    S_max: float
    psi0: np.ndarray = dataclass_field(repr=False, compare=False)
    total: float

    @cached_property
    def _cumulative(self) -> np.ndarray:
        """psi0 summed over the K largest squares, K = 1 .. l."""
        return np.cumsum(self.psi0)

    @property
    def _photographing(self) -> float:
        return photographing_exposure(self.delta)

    def _densest_holding(self, c: float) -> tuple[float, int] | None:
        """(need, k): the importance inside P that C >= c needs (cells outside P count as
        photographed for free) and the index of the densest square at which the cumulative
        sum first reaches it; None when nothing inside P is needed."""
        need = c * self.total - (self.total - float(self.psi0.sum()))
        if need <= 0:
            return None
        return need, min(int(np.searchsorted(self._cumulative, need)), len(self.psi0) - 1)

    def t_C(self, c: float) -> float:
        """t(C >= c) >= max(c m E / (n H_max), K_c E / (n S_max)), E the photographing
        exposure and K_c the fewest squares that hold c of Phi0 (the densest first, the last
        one in part; cells outside P counted as photographed for free)."""
        by_mass = c * self.m * self._photographing / (self.n * self.H_max)
        densest = self._densest_holding(c)
        if densest is None:
            return by_mass
        need, k = densest
        squares = k + (need - (self._cumulative[k - 1] if k else 0.0)) / self.psi0[k]
        return max(by_mass, squares * self._photographing / (self.n * self.S_max))

    def t_J(self, r: float) -> float:
        """t(J <= r J0) >= max(m ln(1/r) / (delta n H_max), B_r / (n S_max)), B_r the least
        total exposure of the squares that brings sum_k psi_k(t0) exp(-delta e_k) to r Phi0:
        water-filling, every square above a level L brought down to it."""
        by_mass = self.m * math.log(1.0 / r) / (self.delta * self.n * self.H_max)
        q, target = self.psi0, r * self.total
        tail = self._cumulative[-1] - self._cumulative          # sum of q_k beyond the K largest
        at_level = np.arange(1, len(q) + 1) * q + tail          # sum_k min(q_k, q_K), falling
        if target >= at_level[0]:
            return by_mass
        # the squares above the level: at_level[top - 1] >= target > at_level[top]
        top = int(np.searchsorted(-at_level, -target, side="right"))
        level = (target - tail[top - 1]) / top
        budget = float(np.log(q[:top] / level).sum()) / self.delta
        return max(by_mass, budget / (self.n * self.S_max))

    def t_C_on_floor(self, c: float) -> float:
        """When the exposure that attains the per-square J floor (the water-filling of J_floor
        with the whole budget n S_max t) first photographs c of Phi0: not a bound for every
        team, but the C a team that keeps J at its floor reaches. That exposure brings every
        square above a level L down to L, so it photographs exactly the squares with
        psi_k(t0) >= 10 L; C >= c once L <= q_K / 10, q_K the K-th densest square and K the
        fewest (whole) squares that hold c of Phi0, which takes the budget
        sum over q_k > q_K / 10 of ln(10 q_k / q_K) / delta."""
        densest = self._densest_holding(c)
        if densest is None:
            return 0.0
        level = PHOTOGRAPHED * self.psi0[densest[1]]
        above = self.psi0[self.psi0 > level]
        return float(np.log(above / level).sum()) / (self.delta * self.n * self.S_max)

    def J_floor(self, t) -> np.ndarray:
        """The least J / J0 any team can reach by time t (an array for an array of t): the
        larger of exp(-delta n H_max t / m) (Jensen) and the water-filling minimum of
        sum_k psi_k(t0) exp(-delta e_k) / Phi0 with sum_k e_k = n S_max t."""
        t = np.asarray(t, dtype=float)
        jensen = np.exp(-self.delta * self.n * self.H_max * t / self.m)
        q, budget = self.psi0, self.delta * self.n * self.S_max * t    # delta sum_k e_k
        logs = np.cumsum(np.log(q))
        K = np.arange(1, len(q) + 1)
        needed = logs - K * np.log(q)            # delta * budget that brings the top K to q_K
        top = np.searchsorted(needed, budget, side="right")    # squares above the level
        level = np.exp((logs[top - 1] - budget) / top)
        tail = self._cumulative[-1] - self._cumulative
        floor = (top * level + tail[top - 1]) / self.total
        return np.maximum(jensen, floor)


def bound_summary(bound: ExposureBound, summary: dict) -> dict:
    """The bound's times and, where this run reached them, its times as multiples of them:
    {"H_max", "S_max", "t_J_0.05", "t_J_0.02", "t_C_0.95": (bound, this run's or None,
    multiple or None)}."""
    out: dict = {"H_max": bound.H_max, "S_max": bound.S_max}
    for key, limit in (("t_J_0.05", bound.t_J(0.05)), ("t_J_0.02", bound.t_J(0.02)),
                       ("t_C_0.95", bound.t_C(0.95))):
        t = summary.get(key)
        out[key] = (limit, t, None if t is None else t / limit)
    return out


def exposure_bound(params: MissionParameters, psi0: np.ndarray | None = None,
                   total: float | None = None, refine: int = 5) -> ExposureBound:
    """The exposure bound of the compressed model.

    Derivation (any phi_j(t0) >= 0, mass Phi0 = sum_j phi_j(t0), phi0_mean = Phi0 / m). Let
    e_j(t) = integral of max_i h(p_i, q_j), so phi_j(t) = phi_j(t0) exp(-delta e_j); a cell
    is photographed when delta e_j >= ln 10. Since max_i h <= sum_i h, for any weights
    lambda_j >= 0
        sum_j lambda_j e_j(t) <= n t max_p sum_j lambda_j h(p, q_j).
    Two weightings give two budgets that hold at once:
    - lambda_j = phi_j(t0): sum_j phi_j(t0) e_j <= n H_w t, H_w = max_p sum_j h(p, q_j)
      phi_j(t0). The photographed mass C Phi0 <= delta n H_w t / ln 10, so C >= c needs
      t >= c Phi0 ln 10 / (delta n H_w); by Jensen (exp convex, weights phi_j(t0) / Phi0),
      J / J0 >= exp(-delta n H_w t / Phi0). With H_max = H_w / phi0_mean (cells of mean
      importance): t_C = c m ln 10 / (delta n H_max), t_J = m ln(1/r) / (delta n H_max).
    - lambda_j = 1 for the cells of square k: sum_k e_k <= n S_max t, S_max = max_p
      sum_k hbar(p, chi_k) over the squares of positive psi_k(t0) (each cell at its square's
      centre, as the compressed model puts it). Each square must get its own exposure, so
      photographing c of Phi0 takes at least E on each of the fewest squares that hold it
      (E = ln 10 / delta), and the least J with sum_k e_k = B is the water-filling minimum of
      sum_k psi_k(t0) exp(-delta e_k): the squares above a level L brought down to it
      (KKT of a convex problem). This budget is the tighter one wherever psi(t0) is not
      uniform: sparse squares need as much exposure as dense ones.
    For a uniform psi(t0) the two coincide.

    psi0: psi_k(t0) on the squares of P (default: the parameters' own compression, with its
    J0 = A Phi0 giving phi0_mean); total: Phi0, the importance of every cell (default:
    psi0.sum(), the cells whose zeta falls in P; pass it when cells fall outside). Each
    maximum is searched over every square centre (separable Gaussian products, exact sums
    over the whole grid) and then refined by a local search from the best `refine` centres.
    """
    from angle_coverage_ros.core.importance import ImportanceGrid

    field, grid = VirtualField.from_parameters(params), SquareGrid.from_parameters(params)
    if psi0 is None:
        model, info = ImportanceGrid.from_parameters(params)
        psi0 = model.psi
        total = info["J0"] / info["A"]                   # J0 = A Phi0, for any phi(t0)
    else:
        psi0 = np.asarray(psi0, dtype=float)
        total = float(psi0.sum()) if total is None else float(total)
    if psi0.shape != grid.shape:
        raise ValueError(f"psi0 has shape {psi0.shape}, the grid {grid.shape}")
    if not total > 0:
        raise ValueError("the initial importance is zero everywhere: no bound")
    H_w, at = _peak_rate(params, grid, psi0, refine)
    S_max, _ = _peak_rate(params, grid, (psi0 > 0).astype(float), refine)
    positive = np.sort(psi0[psi0 > 0])[::-1]
    return ExposureBound(H_w / (total / field.m), at, field.m, params.n, params.delta,
                         S_max, positive, total)


def _peak_rate(params: MissionParameters, grid: SquareGrid, weights: np.ndarray,
               refine: int) -> tuple[float, tuple[float, float]]:
    """max over p in P of sum_k hbar(p, chi_k) weights_k, and where."""
    from scipy.optimize import minimize

    inv = 1.0 / (2.0 * params.sigma ** 2)
    cx, cy = grid.cx, grid.cy
    gx = np.exp(-inv * (cx[:, None] - cx[None, :]) ** 2)          # hbar along x between centres
    gy = np.exp(-inv * (cy[:, None] - cy[None, :]) ** 2)
    rate = gx @ weights @ gy.T                                     # at every square centre

    def neg_rate(p):
        return -float(np.exp(-inv * (cx - p[0]) ** 2) @ weights @ np.exp(-inv * (cy - p[1]) ** 2))

    best_val = float(rate.max())
    best_at = tuple(grid.centres()[np.unravel_index(rate.argmax(), rate.shape)])
    for flat in np.argsort(rate, axis=None)[::-1][:max(0, refine)]:
        a, b = np.unravel_index(flat, rate.shape)
        res = minimize(neg_rate, np.array([cx[a], cy[b]]), method="Nelder-Mead",
                       options={"xatol": 1e-6, "fatol": 1e-9 * best_val})
        if -res.fun > best_val and grid.contains(res.x):
            best_val, best_at = -float(res.fun), (float(res.x[0]), float(res.x[1]))
    return best_val, (float(best_at[0]), float(best_at[1]))
