"""The per-drone QP (8): soft coverage row (7), input box and collision-avoidance rows.

Variables x = (u_x, u_y, w). minimise eps |u - u_nom|^2 + w^2 subject to
    xi1 . u + xi2 >= w                               (soft: w is free)
    2 (p_i - p_j) . u + share * beta(b_ij) >= 0      for each neighbour j, b_ij = |p_i - p_j|^2 - d_ca^2
    u_min <= u <= u_max
    geofence (one barrier per wall of P, shrunk by the margin): for the wall x >= x_lo,
    u_x >= -barrier_gain (x_i - x_lo), and likewise for the other three walls

The wall barriers are bounds on one component of u, so they tighten the box instead of
adding rows; inside the fence the tightened box still holds u = 0, so it is never empty.
With barrier_gain * dt <= 1 a drone inside the fence stays inside after the step, exactly:
x_lo <= x + dt u_x because x + dt u_x - x_lo >= (1 - barrier_gain dt)(x - x_lo) >= 0.

When a back end returns no answer, or one that misses a row or the box by more than
FEASIBILITY_TOL, the exact enumeration of core/active_set.py decides instead. When the rows
cannot all hold (only possible once some b_ij < 0, since u = 0 meets every row with
b_ij >= 0), or a solver raises, the drone brakes to u = 0 (hover): it never moves toward
anyone, and the result says so. No exception leaves solve(), no NaN is returned.

u_nom is the nominal input (docs/design.md, "A nominal input"): 0 is the paper's (8); a
nonzero u_nom only adds the linear term -2 eps u_nom . u to the objective, so every row and
its guarantee is unchanged.
"""
from __future__ import annotations

import itertools
import math
from functools import cached_property
from dataclasses import dataclass

import numpy as np

from angle_coverage_ros.core import active_set
from angle_coverage_ros.core.parameters import SOLVERS, MissionParameters

FEASIBILITY_TOL = active_set.FEASIBILITY_TOL  # rows may be violated by this much


@dataclass(frozen=True)
class QPResult:
    u: np.ndarray
    w: float
    fallback: bool = False
    reason: str = ""


@dataclass(frozen=True)
class SafetyRows:
    """Collision rows G u <= h in the solver's sign convention (G = -2 (p_i - p_j))."""

    G: np.ndarray       # (k, 2)
    h: np.ndarray       # (k,)


@dataclass(frozen=True)
class CoverageQP:
    epsilon: float
    u_min: np.ndarray
    u_max: np.ndarray
    collision_distance: float
    barrier_gain: float
    collision_mode: str = "all_within_radius"
    sensing_radius: float = math.inf
    solver: str = "daqp"
    closed_form_first: bool = True
    geofence: tuple[float, float, float, float] | None = None   # x_lo, x_hi, y_lo, y_hi

    @classmethod
    def from_parameters(cls, p: MissionParameters, solver: str | None = None) -> "CoverageQP":
        solver = solver or p.solver
        if solver not in SOLVERS:
            raise ValueError(f"solver {solver!r}: must be one of {', '.join(SOLVERS)}")
        return cls(p.epsilon, np.asarray(p.velocity_min, float), np.asarray(p.velocity_max, float),
                   p.barrier_distance(), p.barrier_gain, p.collision_mode, p.sensing_radius, solver,
                   geofence=p.geofence())

    @cached_property
    def _sensing_radius_squared(self) -> float:
        r = self.sensing_radius         # past 1e154, r ** 2 raises instead of reading inf
        return r ** 2 if r < 1e150 else math.inf

    def input_bounds(self, x: float, y: float) -> tuple[list, list]:
        """The input box tightened by the geofence's wall barriers at (x, y).

        Outside the fence the bound pointing back in is capped by the box, so the drone
        returns at full speed and the bounds never cross."""
        lo, hi = self._box
        if self.geofence is None:
            return lo, hi
        g = self.barrier_gain
        x_lo, x_hi, y_lo, y_hi = self.geofence
        lo = [min(max(lo[0], -g * (x - x_lo)), hi[0]), min(max(lo[1], -g * (y - y_lo)), hi[1])]
        hi = [max(min(hi[0], g * (x_hi - x)), lo[0]), max(min(hi[1], g * (y_hi - y)), lo[1])]
        return lo, hi

    def safety_rows(self, positions: np.ndarray, i: int) -> SafetyRows:
        """One row per neighbour within sensing_radius, each taking half of the barrier, or
        (collision_mode 'nearest', the paper's (8)) one row for the nearest drone only."""
        G, h = self._rows(np.asarray(positions, dtype=float).tolist(), i)
        return SafetyRows(np.array(G, dtype=float).reshape(-1, 2), np.array(h, dtype=float))

    def _rows(self, pts: list, i: int, arr: np.ndarray | None = None) -> tuple[list, list]:
        # Plain Python for small teams: this runs every step for every drone.
        xi, yi = pts[i]
        d2ca = self.collision_distance ** 2
        if self.collision_mode == "nearest":
            best = None
            for k, (xk, yk) in enumerate(pts):
                if k != i:
                    dx, dy = xi - xk, yi - yk
                    d2 = dx * dx + dy * dy
                    if best is None or d2 < best[0]:
                        best = (d2, dx, dy)
            if best is None:
                return [], []
            d2, dx, dy = best
            return [(-2.0 * dx, -2.0 * dy)], [self.barrier_gain * (d2 - d2ca)]
        r2 = self._sensing_radius_squared
        half = 0.5 * self.barrier_gain
        G, h = [], []
        if len(pts) > 16:        # many drones: find the neighbours at once (the same arithmetic)
            arr = np.array(pts) if arr is None else arr.reshape(-1, 2)
            dx, dy = xi - arr[:, 0], yi - arr[:, 1]
            d2 = dx * dx + dy * dy
            near = d2 <= r2
            near[i] = False
            for k in np.flatnonzero(near).tolist():
                G.append((-2.0 * float(dx[k]), -2.0 * float(dy[k])))
                h.append(half * (float(d2[k]) - d2ca))
            return G, h
        for k, (xk, yk) in enumerate(pts):
            if k != i:
                dx, dy = xi - xk, yi - yk
                d2 = dx * dx + dy * dy
                if d2 <= r2:
                    G.append((-2.0 * dx, -2.0 * dy))
                    h.append(half * (d2 - d2ca))
        return G, h

    def solve(self, xi1: np.ndarray, xi2: float, positions: np.ndarray, i: int,
              u_nom: tuple[float, float] | None = None) -> QPResult:
        """u_i of (8), with the nominal input u_nom (None: 0, the paper's); never raises,
        never returns a non-finite command.

        When the closed-form optimum of the soft problem (7) meets the box and every
        collision row it is the optimum of (8) too (the feasible set only shrank), so the
        solver is called only when a hard row binds.
        """
        try:
            arr = np.asarray(positions, dtype=float)
            x1, x2 = float(xi1[0]), float(xi1[1])
            xi2 = float(xi2)
            n0, n1 = (0.0, 0.0) if u_nom is None else (float(u_nom[0]), float(u_nom[1]))
            if not (math.isfinite(x1) and math.isfinite(x2) and math.isfinite(xi2)
                    and math.isfinite(n0) and math.isfinite(n1) and np.isfinite(arr).all()):
                return self._brake("non-finite input")
            if self.solver == "active_set":
                return self._compiled_one(x1, x2, xi2, n0, n1, arr, i)
            pts = arr.tolist()
            rows_G, rows_h = self._rows(pts, i, arr)
            return self._optimum(x1, x2, xi2, (n0, n1), u_nom is not None, rows_G, rows_h,
                                 *self.input_bounds(*pts[i]))
        except Exception as e:  # a control loop must keep running whatever a solver does
            return self._brake(f"{self.solver}: {type(e).__name__}: {e}")

    def solve_team(self, xi1: np.ndarray, xi2: np.ndarray, positions: np.ndarray,
                   u_nom: np.ndarray | None = None) -> list[QPResult]:
        """solve() for every drone i of the team, xi1 (n, 2), xi2 (n,), u_nom (n, 2) or None,
        bit for bit the same results: the neighbours' rows come from one pass over all pairs
        (the same arithmetic as _rows) instead of one per drone."""
        arr = np.asarray(positions, dtype=float)
        n = len(arr)
        if (self.solver == "active_set" and self.collision_mode != "nearest"
                and np.isfinite(arr).all()):
            nom = np.zeros((n, 2)) if u_nom is None else u_nom
            return self._compiled(xi1, xi2, nom, arr, -1)
        if self.collision_mode == "nearest" or not np.isfinite(arr).all():
            return [self.solve(xi1[i], xi2[i], arr, i, None if u_nom is None else u_nom[i])
                    for i in range(n)]
        dx = arr[:, 0][:, None] - arr[:, 0][None, :]      # dx[i, k] = x_i - x_k
        dy = arr[:, 1][:, None] - arr[:, 1][None, :]
        d2 = dx * dx + dy * dy
        near = d2 <= self._sensing_radius_squared
        np.fill_diagonal(near, False)
        gx, gy = -2.0 * dx, -2.0 * dy
        hk = 0.5 * self.barrier_gain * (d2 - self.collision_distance ** 2)
        xi1 = np.asarray(xi1, dtype=float).reshape(n, 2)
        xi2 = np.asarray(xi2, dtype=float).reshape(n)
        nom = np.zeros((n, 2)) if u_nom is None else np.asarray(u_nom, dtype=float).reshape(n, 2)
        free = self._closed_form_fits(xi1, xi2, nom, u_nom is not None, arr, near,
                                      gx, gy, hk) if self.closed_form_first else None
        xs, x2s, noms = xi1.tolist(), xi2.tolist(), nom.tolist()
        out = []
        for i, ((x1, x2), c2, (n0, n1), (px, py)) in enumerate(zip(xs, x2s, noms, arr.tolist())):
            try:
                if not (math.isfinite(x1) and math.isfinite(x2) and math.isfinite(c2)
                        and math.isfinite(n0) and math.isfinite(n1)):
                    out.append(self._brake("non-finite input"))
                    continue
                if free is not None and free[0][i]:
                    u0, u1 = free[1][i], free[2][i]
                    out.append(QPResult(np.array([u0, u1]), min(0.0, x1 * u0 + x2 * u1 + c2)))
                    continue
                ks = np.flatnonzero(near[i])
                rows_G = list(zip(gx[i, ks].tolist(), gy[i, ks].tolist()))
                rows_h = hk[i, ks].tolist()
                out.append(self._optimum(x1, x2, c2, (n0, n1), u_nom is not None, rows_G,
                                         rows_h, *self.input_bounds(px, py)))
            except Exception as e:  # as in solve(): the loop keeps running
                out.append(self._brake(f"{self.solver}: {type(e).__name__}: {e}"))
        return out

    def _closed_form_fits(self, xi1, xi2, nom, nominal, arr, near, gx, gy, h):
        """For solve_team: each drone's closed-form optimum (the arithmetic of _closed_form
        and _closed_form_nominal, elementwise) and whether it meets its box and rows, as
        _optimum tests it. Returns (fits, u_x, u_y) as lists."""
        x1, x2 = xi1[:, 0], xi1[:, 1]
        with np.errstate(all="ignore"):     # non-finite drones are refused by the caller
            if nominal:
                n0, n1 = nom[:, 0], nom[:, 1]
                c = x1 * n0 + x2 * n1 + xi2
                s = c / (self.epsilon + x1 * x1 + x2 * x2)
                u0 = np.where(c >= 0, n0, n0 - s * x1)
                u1 = np.where(c >= 0, n1, n1 - s * x2)
            else:
                s = -xi2 / (self.epsilon + x1 * x1 + x2 * x2)
                u0 = np.where(xi2 >= 0, 0.0, s * x1)
                u1 = np.where(xi2 >= 0, 0.0, s * x2)
            (lo0, lo1), (hi0, hi1) = self._box
            if self.geofence is None:
                lx, ly, hx, hy = lo0, lo1, hi0, hi1
            else:
                g = self.barrier_gain
                f_lo_x, f_hi_x, f_lo_y, f_hi_y = self.geofence
                x, y = arr[:, 0], arr[:, 1]
                lx = np.minimum(np.maximum(lo0, -g * (x - f_lo_x)), hi0)
                ly = np.minimum(np.maximum(lo1, -g * (y - f_lo_y)), hi1)
                hx = np.maximum(np.minimum(hi0, g * (f_hi_x - x)), lx)
                hy = np.maximum(np.minimum(hi1, g * (f_hi_y - y)), ly)
            fits = (lx <= u0) & (u0 <= hx) & (ly <= u1) & (u1 <= hy)
            broken = near & ~(gx * u0[:, None] + gy * u1[:, None] <= h)
        fits &= ~broken.any(axis=1)
        return fits.tolist(), u0.tolist(), u1.tolist()

    def _optimum(self, x1, x2, xi2, u_nom, nominal, rows_G, rows_h, lo, hi) -> QPResult:
        """The QP's answer from finite inputs, the rows and the (fenced) box; nominal: u_nom
        was given (else it is 0, the paper's objective)."""
        n0, n1 = u_nom
        if self.closed_form_first:
            if not nominal:
                u0, u1 = _closed_form(x1, x2, xi2, self.epsilon)
            else:
                u0, u1 = _closed_form_nominal(x1, x2, xi2, self.epsilon, n0, n1)
            if (lo[0] <= u0 <= hi[0] and lo[1] <= u1 <= hi[1]
                    and all(g0 * u0 + g1 * u1 <= hk for (g0, g1), hk in zip(rows_G, rows_h))):
                return QPResult(np.array([u0, u1]), min(0.0, x1 * u0 + x2 * u1 + xi2))
        x = _SOLVE[self.solver](self.epsilon, (x1, x2, xi2), rows_G, rows_h, lo, hi,
                                (n0, n1))
        if not self._meets(x, rows_G, rows_h, lo, hi):
            # The back end found no answer, or one outside the rows by more than the
            # tolerance (DAQP's own tolerance is looser, in crowded teams): the exact
            # enumeration decides whether the rows can hold, and where.
            x = np.zeros(3)
            if not active_set.enumerate_qp(self.epsilon, x1, x2, xi2, n0, n1,
                                           np.array(rows_G, dtype=float).reshape(-1, 2),
                                           np.array(rows_h, dtype=float), lo[0], lo[1], hi[0],
                                           hi[1], x):
                return self._brake(f"{self.solver}: no solution (rows infeasible)")
            if not self._meets(x, rows_G, rows_h, lo, hi):
                return self._brake(f"{self.solver}: solution violates a collision row or the box")
        u0 = min(max(float(x[0]), lo[0]), hi[0])
        u1 = min(max(float(x[1]), lo[1]), hi[1])
        return QPResult(np.array([u0, u1]), min(0.0, float(x[2]), x1 * u0 + x2 * u1 + xi2))

    @staticmethod
    def _meets(x, rows_G, rows_h, lo, hi) -> bool:
        """x = (u, w) is finite and meets the box and every collision row within
        FEASIBILITY_TOL, u clamped to the box first (as the command will be)."""
        if x is None or not all(math.isfinite(v) for v in x):
            return False
        u0, u1, tol = float(x[0]), float(x[1]), FEASIBILITY_TOL
        if not (lo[0] - tol <= u0 <= hi[0] + tol and lo[1] - tol <= u1 <= hi[1] + tol):
            return False
        u0, u1 = min(max(u0, lo[0]), hi[0]), min(max(u1, lo[1]), hi[1])
        return all(g0 * u0 + g1 * u1 <= hk + tol for (g0, g1), hk in zip(rows_G, rows_h))

    def _compiled_one(self, x1, x2, xi2, n0, n1, arr, i) -> QPResult:
        """solve() with the active_set solver, finite inputs: one drone's share of
        _compiled (collision_mode nearest: its one row, built here)."""
        if self.collision_mode != "nearest":
            n = len(arr)
            xi1, xi2s, nom = np.zeros((n, 2)), np.zeros(n), np.zeros((n, 2))
            xi1[i], xi2s[i], nom[i] = (x1, x2), xi2, (n0, n1)
            return self._compiled(xi1, xi2s, nom, arr, i)[i]
        G, h = self._rows(arr.tolist(), i, arr)
        (lo0, lo1), (hi0, hi1) = self.input_bounds(*arr[i].tolist())
        x = np.zeros(3)
        status = active_set.rows_qp(self.epsilon, x1, x2, xi2, n0, n1,
                                    np.array(G, dtype=float).reshape(-1, 2),
                                    np.array(h, dtype=float), lo0, lo1, hi0, hi1,
                                    self.closed_form_first, x)
        return self._result(status, x[0], x[1], x[2])

    def _compiled(self, xi1, xi2, nom, arr, only) -> list[QPResult]:
        """Every drone's (only < 0) or drone `only`'s answer from active_set.team_qp: the
        rows, the fenced box, the closed form and the solver in one compiled call."""
        n = len(arr)
        u, w, status = np.zeros((n, 2)), np.zeros(n), np.zeros(n, np.int64)
        try:
            active_set.team_qp(
                self.epsilon, np.ascontiguousarray(xi1, dtype=float).reshape(n, 2),
                np.ascontiguousarray(xi2, dtype=float).reshape(n),
                np.ascontiguousarray(nom, dtype=float).reshape(n, 2),
                np.ascontiguousarray(arr, dtype=float).reshape(n, 2), only,
                self._sensing_radius_squared, 0.5 * self.barrier_gain, self.collision_distance ** 2,
                self._box_array, self._fence_array, self.barrier_gain, self.closed_form_first,
                u, w, status)
        except Exception as e:  # as in solve(): the loop keeps running
            return [self._brake(f"{self.solver}: {type(e).__name__}: {e}")] * n
        return [self._result(int(status[i]), u[i, 0], u[i, 1], w[i]) if only < 0 or i == only
                else None for i in range(n)]

    def _result(self, status: int, u0, u1, w) -> QPResult:
        if status == active_set.OK:
            return QPResult(np.array([float(u0), float(u1)]), float(w))
        return self._brake(_COMPILED_FAILURES[status])

    def __post_init__(self):
        # the box as Python floats, once: solve() compares scalars every step
        object.__setattr__(self, "_box", (self.u_min.tolist(), self.u_max.tolist()))
        object.__setattr__(self, "_box_array",
                           np.concatenate([self.u_min, self.u_max]).astype(float))
        object.__setattr__(self, "_fence_array", np.full(4, np.nan) if self.geofence is None
                           else np.asarray(self.geofence, dtype=float))

    def _brake(self, reason: str) -> QPResult:
        return QPResult(np.zeros(2), 0.0, True, reason)


def solve_coverage_qp(qp: CoverageQP, xi1: np.ndarray, xi2: float, positions: np.ndarray,
                      i: int) -> QPResult:
    """Functional form of CoverageQP.solve."""
    return qp.solve(xi1, xi2, positions, i)


def closed_form_unconstrained(xi1: np.ndarray, xi2: float, epsilon: float) -> tuple[np.ndarray, float]:
    """The QP (7) without box and safety rows: u = 0 if xi2 >= 0, else
    u = -xi2 xi1 / (eps + |xi1|^2), w = xi1 . u + xi2."""
    x1, x2 = float(xi1[0]), float(xi1[1])
    u0, u1 = _closed_form(x1, x2, float(xi2), epsilon)
    return np.array([u0, u1]), (x1 * u0 + x2 * u1 + xi2) if xi2 < 0 else 0.0


def _closed_form(x1: float, x2: float, xi2: float, epsilon: float) -> tuple[float, float]:
    if xi2 >= 0:
        return 0.0, 0.0
    s = -xi2 / (epsilon + x1 * x1 + x2 * x2)
    return s * x1, s * x2


def closed_form_nominal(xi1: np.ndarray, xi2: float, epsilon: float,
                        u_nom: np.ndarray) -> tuple[np.ndarray, float]:
    """The QP with objective eps |u - u_nom|^2 + w^2, without box and safety rows:
    u = u_nom if xi1 . u_nom + xi2 >= 0, else u = u_nom - s xi1 with
    s = (xi1 . u_nom + xi2) / (eps + |xi1|^2); w = min(0, xi1 . u + xi2)."""
    x1, x2 = float(xi1[0]), float(xi1[1])
    u0, u1 = _closed_form_nominal(x1, x2, float(xi2), epsilon, float(u_nom[0]), float(u_nom[1]))
    return np.array([u0, u1]), min(0.0, x1 * u0 + x2 * u1 + xi2)


def _closed_form_nominal(x1, x2, xi2, epsilon, n0, n1) -> tuple[float, float]:
    c = x1 * n0 + x2 * n1 + xi2
    if c >= 0:
        return n0, n1
    s = c / (epsilon + x1 * x1 + x2 * x2)
    return n0 - s * x1, n1 - s * x2


# -- solver back ends ---------------------------------------------------------------------
# Each gets xi = (xi1_x, xi1_y, xi2), the collision rows G u <= h (lists), the box on u and
# the nominal input, and returns x = (u_x, u_y, w) or None. The coverage row is
# -xi1 . u + w <= xi2; the objective 1/2 x'Hx + q'x with q = (-2 eps u_nom, 0).

def _hessian(eps: float) -> np.ndarray:
    return np.diag([2.0 * eps, 2.0 * eps, 2.0])


def _linear(eps: float, u_nom) -> np.ndarray:
    if u_nom[0] == 0.0 and u_nom[1] == 0.0:
        return np.zeros(3)          # the paper's objective, exactly as the solvers had it
    return np.array([-2.0 * eps * u_nom[0], -2.0 * eps * u_nom[1], 0.0])


def _stacked_rows(xi, G, h, lo, hi, with_box=True):
    """All rows as C x <= b: coverage, collisions, then (optionally) the four box faces."""
    k = len(h)
    C = np.zeros((1 + k + 4 * with_box, 3))
    b = np.empty(len(C))
    C[0] = (-xi[0], -xi[1], 1.0)
    b[0] = xi[2]
    if k:
        C[1:1 + k, :2] = G
        b[1:1 + k] = h
    if with_box:
        C[1 + k:, :2] = ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))
        b[1 + k:] = (hi[0], hi[1], -lo[0], -lo[1])
    return C, b


def _quadprog(eps, xi, G, h, lo, hi, u_nom=(0.0, 0.0)):
    import quadprog
    C, b = _stacked_rows(xi, G, h, lo, hi)
    try:  # quadprog: min 1/2 x'Hx - a'x  s.t.  C'x >= b
        return quadprog.solve_qp(_hessian(eps), -_linear(eps, u_nom), -C.T, -b, 0)[0]
    except ValueError:  # "constraints are inconsistent, no solution"
        return None


def _daqp(eps, xi, G, h, lo, hi, u_nom=(0.0, 0.0)):
    import daqp
    C, b = _stacked_rows(xi, G, h, lo, hi, with_box=False)
    upper = np.concatenate([hi, b])           # the first two bounds are simple bounds on u
    lower = np.concatenate([lo, np.full(len(b), -1e30)])
    x, _, flag, _ = daqp.solve(_hessian(eps), _linear(eps, u_nom), C, upper, lower,
                               np.zeros(len(upper), dtype=np.int32))
    return np.asarray(x) if flag >= 1 else None


def _cvxopt(eps, xi, G, h, lo, hi, u_nom=(0.0, 0.0)):
    from cvxopt import matrix, solvers
    C, b = _stacked_rows(xi, G, h, lo, hi)
    H, q = _hessian(eps), _linear(eps, u_nom)
    # The objective is flat along u (eps is small): an interior point method stops where
    # the gap is small, which can be far from the minimiser along a flat direction. So
    # CVXOPT solves for y = D^-1 x with D = H^-1/2 (its Hessian the identity) and unit rows,
    # and its answer is then polished to the exact optimum (_polish). Should that scaling
    # end in a "domain error", the problem as stated is tried.
    d = 1.0 / np.sqrt(np.diag(H))
    scaled = C * d
    norm = np.linalg.norm(scaled, axis=1)
    norm[norm == 0.0] = 1.0
    opts = {"show_progress": False, "abstol": 1e-12, "reltol": 1e-12, "feastol": 1e-12,
            "maxiters": 100}
    for P, c, A, rhs, back in ((np.eye(3), q * d, scaled / norm[:, None], b / norm, d),
                               (H, q, C, b, np.ones(3))):
        try:
            sol = solvers.qp(matrix(P), matrix(c), matrix(A), matrix(rhs), options=opts)
        except (ValueError, ArithmeticError):
            continue
        if sol["x"] is None:
            continue
        x = np.array(sol["x"]).ravel() * back
        polished = _polish(H, q, C, b, x)
        if polished is not None:
            return polished
        if sol["status"] == "optimal" and np.all(C @ x <= b + FEASIBILITY_TOL):
            return x
    return None


def _polish(H, q, C, b, x):
    """The minimiser of 1/2 x'Hx + q'x s.t. C x <= b from an approximate one x, or None.

    H is positive definite, so a KKT point is the optimum; at the optimum some at most 3
    linearly independent active rows carry nonnegative multipliers (Caratheodory), so the
    optimum solves the equality-constrained problem of one set of at most 3 rows. The sets
    of the coverage row and the rows nearly active at x are tried first, then all of them;
    the first whose KKT point meets every row and has multipliers >= 0 is returned."""
    scale = np.maximum(1.0, np.abs(b))
    slack = (b - C @ x) / scale
    near = sorted({0} | {k for k in np.argsort(slack).tolist()[:6] if slack[k] <= 1e-2})
    tried = set()
    for act in itertools.chain(*(itertools.combinations(near, r) for r in range(4)),
                               *(itertools.combinations(range(len(b)), r) for r in range(4))):
        if act in tried:
            continue
        tried.add(act)
        k = len(act)
        K = np.zeros((3 + k, 3 + k))
        K[:3, :3] = H
        K[:3, 3:] = C[list(act)].T
        K[3:, :3] = C[list(act)]
        try:
            sol = np.linalg.solve(K, np.concatenate([-q, b[list(act)]]))
        except np.linalg.LinAlgError:       # dependent rows: a smaller set carries them
            continue
        xp, lam = sol[:3], sol[3:]
        if (np.all(C @ xp <= b + 1e-12 * scale)
                and np.all(lam >= -1e-12 * max(1.0, np.abs(lam).max(initial=0.0)))):
            return xp
    return None


def _osqp(eps, xi, G, h, lo, hi, u_nom=(0.0, 0.0)):
    import osqp
    from scipy import sparse
    C, b = _stacked_rows(xi, G, h, lo, hi, with_box=False)
    A = np.vstack([C, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    l = np.concatenate([np.full(len(b), -np.inf), lo])
    u = np.concatenate([b, hi])
    solver = osqp.OSQP()
    solver.setup(sparse.csc_matrix(np.triu(_hessian(eps))), _linear(eps, u_nom),
                 sparse.csc_matrix(A), l, u,
                 eps_abs=1e-12, eps_rel=1e-12, max_iter=50000, polishing=False, verbose=False)
    res = solver.solve(raise_error=False)
    if res.info.status_val not in (1, 2):  # solved, solved inaccurate
        return None
    return np.asarray(res.x)


_SOLVE = {"quadprog": _quadprog, "daqp": _daqp, "cvxopt": _cvxopt, "osqp": _osqp}
_COMPILED_FAILURES = {active_set.NON_FINITE: "non-finite input",
                      active_set.INFEASIBLE: "active_set: no solution (rows infeasible)",
                      active_set.OUTSIDE_BOX: "active_set: solution outside the input box",
                      active_set.VIOLATES_ROW: "active_set: solution violates a collision row"}


# -- late and noisy poses (docs/design.md section 4) ----------------------------------------
NOISE_SIGMAS = 3.0      # a margin covers this many standard deviations of the pose noise


def pose_age_steps(dt: float, age: float) -> int:
    """l = ceil(age / dt): how many control steps old the poses a controller acts on may be."""
    return max(0, math.ceil(age / dt - 1e-9))


def delayed_barrier_gain(dt: float, age: float) -> float:
    """The largest barrier_gain for which a pair closing as fast as its rows allow, on poses
    l = ceil(age / dt) steps old, does not overshoot: x_{k+1} = x_k - a x_{k-l} (a = gain dt)
    has solutions that stay positive iff a <= l^l / (l + 1)^(l + 1) (l = 0: the lock-step
    condition gain dt <= 1)."""
    l = pose_age_steps(dt, age)
    return l ** l / (l + 1) ** (l + 1) / dt


def noise_margins(noise: float) -> tuple[float, float]:
    """(collision_margin, geofence_margin) for pose noise of standard deviation `noise` per
    coordinate: NOISE_SIGMAS standard deviations of the relative position of two drones along
    any line (sqrt 2 noise) and of one coordinate of one drone (noise)."""
    return NOISE_SIGMAS * math.sqrt(2.0) * noise, NOISE_SIGMAS * noise
