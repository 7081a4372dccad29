"""The QP (8) solved exactly by enumerating active sets, compiled (control.solver active_set).

The problem has three variables x = (u_x, u_y, w) and a diagonal Hessian, so its optimum is
the minimiser of eps |u - u_nom|^2 + w^2 on the affine set of at most three linearly
independent active rows (Caratheodory; the objective is strictly convex, so the optimum is
unique). In z = (sqrt(eps) u, w) the objective is |z - z0|^2, z0 = (sqrt(eps) u_nom, 0), and
with every row scaled to unit length each set S of at most three rows is tried: its candidate
is the projection of z0 onto the affine set of S, z = z0 - A_S' lam (three rows: the point
they fix). The first candidate that meets every row with lam >= 0 (the KKT point) is the
optimum, so the sets are tried by size and the search stops there; should rounding leave no
such candidate, the feasible one nearest z0 is taken. No feasible candidate at all means the
rows cannot all hold. A drone of a team of n has at most 1 + (n - 1) + 4 rows,
so n = 3 tries at most 64 sets: a few microseconds, against the tens that a call into a
general solver costs from Python.

team_qp builds each drone's rows exactly as CoverageQP._rows and input_bounds do (the same
arithmetic in the same order); CoverageQP.solve() of one drone calls it for that drone only,
so a drone solved alone and the whole team solved at once give the same bits.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

OK, NON_FINITE, INFEASIBLE, OUTSIDE_BOX, VIOLATES_ROW = 0, 1, 2, 3, 4
FEASIBILITY_TOL = 1e-7   # rows may be violated by this much before a solution is refused
_ROW_TOL = 1e-10         # a candidate meets a unit row within this, relative to max(1, |c|)
_SINGULAR = 1e-12        # unit rows whose determinant is below this are dependent


@njit(cache=True, nogil=True)
def _cross(p, q):
    return p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0]


@njit(cache=True, nogil=True)
def _dot(p, q):
    return p[0] * q[0] + p[1] * q[1] + p[2] * q[2]


@njit(cache=True, nogil=True)
def _candidate(A, c, z0, s0, s1, s2, size, z):
    """The point of the affine set of the unit rows (s0, s1, s2)[:size] nearest z0, into z;
    returns (found, the smallest multiplier lam of z0 - z = A_S' lam)."""
    a = A[s0]
    if size == 1:
        lam = _dot(a, z0) - c[s0]
        for v in range(3):
            z[v] = z0[v] - a[v] * lam
        return True, lam
    b = A[s1]
    if size == 2:                        # the Gram matrix of two unit rows: [[1, g], [g, 1]]
        g = _dot(a, b)
        det = 1.0 - g * g
        if not det > _SINGULAR:
            return False, 0.0
        ra, rb = _dot(a, z0) - c[s0], _dot(b, z0) - c[s1]
        la, lb = (ra - g * rb) / det, (rb - g * ra) / det
        for v in range(3):
            z[v] = z0[v] - a[v] * la - b[v] * lb
        return True, min(la, lb)
    # three rows fix z by themselves: the inverse of the matrix of rows a, b, d has the
    # columns b x d, d x a, a x b over det
    d = A[s2]
    bd, da, ab = _cross(b, d), _cross(d, a), _cross(a, b)
    det = _dot(a, bd)
    if not abs(det) > _SINGULAR:
        return False, 0.0
    for v in range(3):
        z[v] = (c[s0] * bd[v] + c[s1] * da[v] + c[s2] * ab[v]) / det
    e = (z0[0] - z[0], z0[1] - z[1], z0[2] - z[2])
    return True, min(_dot(e, bd) / det, min(_dot(e, da) / det, _dot(e, ab) / det))


@njit(cache=True, nogil=True)
def _feasible(A, c, tol, m, z):
    for a in range(m):
        if A[a, 0] * z[0] + A[a, 1] * z[1] + A[a, 2] * z[2] > c[a] + tol[a]:
            return False
    return True


@njit(cache=True, nogil=True)
def _try(A, c, tol, z0, m, s0, s1, s2, size, z, best, kkt_z, any_z):
    """Keep the candidate on rows (s0, s1, s2)[:size] if it meets every row: into kkt_z if
    lam >= 0 (then it is the optimum: True), else into any_z if it is nearer z0 than the
    best such so far (best[0])."""
    ok, low = _candidate(A, c, z0, s0, s1, s2, size, z)
    if not ok or not _feasible(A, c, tol, m, z):
        return False
    if low >= -_ROW_TOL:
        for v in range(3):
            kkt_z[v] = z[v]
        return True
    cost = (z[0] - z0[0]) ** 2 + (z[1] - z0[1]) ** 2 + (z[2] - z0[2]) ** 2
    if cost < best[0]:
        best[0] = cost
        for v in range(3):
            any_z[v] = z[v]
    return False


@njit(cache=True, nogil=True)
def _search(A, c, tol, z0, m, kkt_z, any_z, best):
    """The sets of one row, then of two, then of three, until the KKT point: True if found
    (in kkt_z); otherwise the nearest feasible candidate, if any, is in any_z (best[0] < inf)."""
    z = np.empty(3)
    for s0 in range(m):
        if _try(A, c, tol, z0, m, s0, 0, 0, 1, z, best, kkt_z, any_z):
            return True
    for s0 in range(m):
        for s1 in range(s0 + 1, m):
            if _try(A, c, tol, z0, m, s0, s1, 0, 2, z, best, kkt_z, any_z):
                return True
    for s0 in range(m):
        for s1 in range(s0 + 1, m):
            for s2 in range(s1 + 1, m):
                if _try(A, c, tol, z0, m, s0, s1, s2, 3, z, best, kkt_z, any_z):
                    return True
    return False


@njit(cache=True, nogil=True)
def enumerate_qp(eps, x1, x2, xi2, n0, n1, G, h, lo0, lo1, hi0, hi1, out):
    """min eps |u - (n0, n1)|^2 + w^2 s.t. xi1 . u + xi2 >= w, G u <= h, lo <= u <= hi:
    x = (u_x, u_y, w) into out; False if the rows cannot all hold. Solved in z = (sqrt(eps)
    u, w), where the objective is |z - z0|^2, with every row scaled to unit length."""
    k = G.shape[0]
    m = 5 + k
    A = np.zeros((m, 3))
    c = np.empty(m)
    A[0, 0], A[0, 1], A[0, 2], c[0] = -x1, -x2, 1.0, xi2
    for j in range(k):
        A[1 + j, 0], A[1 + j, 1], c[1 + j] = G[j, 0], G[j, 1], h[j]
    A[1 + k, 0], c[1 + k] = 1.0, hi0
    A[2 + k, 1], c[2 + k] = 1.0, hi1
    A[3 + k, 0], c[3 + k] = -1.0, -lo0
    A[4 + k, 1], c[4 + k] = -1.0, -lo1
    root = math.sqrt(eps)
    tol = np.empty(m)
    for a in range(m):
        A[a, 0] /= root
        A[a, 1] /= root
        norm = math.sqrt(A[a, 0] ** 2 + A[a, 1] ** 2 + A[a, 2] ** 2)
        tol[a] = 0.0
        if norm > 0.0:
            for v in range(3):
                A[a, v] /= norm
            c[a] /= norm
            # relative on the unit row, but never more than a tenth of FEASIBILITY_TOL on the
            # row as given (a unit row's violation is the given row's over its norm)
            tol[a] = min(_ROW_TOL * max(1.0, abs(c[a])), 0.1 * FEASIBILITY_TOL / norm)
    z0 = np.array([root * n0, root * n1, 0.0])
    kkt_z, any_z = np.empty(3), np.empty(3)
    best = np.array([math.inf])
    if _feasible(A, c, tol, m, z0):          # no row active
        keep = z0
    elif _search(A, c, tol, z0, m, kkt_z, any_z, best):
        keep = kkt_z
    elif best[0] < math.inf:
        keep = any_z
    else:
        return False
    out[0], out[1], out[2] = keep[0] / root, keep[1] / root, keep[2]
    return True


@njit(cache=True, nogil=True)
def _drone(eps, x1, x2, c2, n0, n1, G, h, lo0, lo1, hi0, hi1, closed_form_first, out):
    """One drone's answer as CoverageQP._optimum gives it: (u_x, u_y, w) into out and a
    status (OK or why the drone brakes)."""
    if closed_form_first:
        c = x1 * n0 + x2 * n1 + c2
        if c >= 0:
            u0, u1 = n0, n1
        else:
            s = c / (eps + x1 * x1 + x2 * x2)
            u0, u1 = n0 - s * x1, n1 - s * x2
        fits = lo0 <= u0 <= hi0 and lo1 <= u1 <= hi1
        for j in range(G.shape[0]):
            if not G[j, 0] * u0 + G[j, 1] * u1 <= h[j]:
                fits = False
        if fits:
            out[0], out[1], out[2] = u0, u1, min(0.0, x1 * u0 + x2 * u1 + c2)
            return OK
    x = np.empty(3)
    if not enumerate_qp(eps, x1, x2, c2, n0, n1, G, h, lo0, lo1, hi0, hi1, x):
        return INFEASIBLE
    u0, u1, w = x[0], x[1], x[2]
    tol = FEASIBILITY_TOL
    if not (lo0 - tol <= u0 <= hi0 + tol and lo1 - tol <= u1 <= hi1 + tol):
        return OUTSIDE_BOX
    u0, u1 = min(max(u0, lo0), hi0), min(max(u1, lo1), hi1)
    for j in range(G.shape[0]):
        if not G[j, 0] * u0 + G[j, 1] * u1 <= h[j] + tol:
            return VIOLATES_ROW
    out[0], out[1], out[2] = u0, u1, min(min(0.0, w), x1 * u0 + x2 * u1 + c2)
    return OK


@njit(cache=True, nogil=True)
def rows_qp(eps, x1, x2, c2, n0, n1, G, h, lo0, lo1, hi0, hi1, closed_form_first, out):
    """_drone for rows built elsewhere (collision_mode nearest); NON_FINITE for non-finite
    coefficients."""
    if not (math.isfinite(x1) and math.isfinite(x2) and math.isfinite(c2)
            and math.isfinite(n0) and math.isfinite(n1)):
        return NON_FINITE
    return _drone(eps, x1, x2, c2, n0, n1, G, h, lo0, lo1, hi0, hi1, closed_form_first, out)


@njit(cache=True, nogil=True)
def team_qp(eps, xi1, xi2, nom, positions, only, r2, half_gain, d2ca, box, fence, gain,
            closed_form_first, u, w, status):
    """Every drone's QP (or only drone `only`, if >= 0), its rows one per neighbour within
    sqrt(r2), G = -2 (p_i - p_k), h = half_gain (d^2 - d2ca), and its box (lo0, lo1, hi0,
    hi1) tightened by the geofence (x_lo, x_hi, y_lo, y_hi; NaN for none) with the wall
    barriers' gain. Writes u (n, 2), w (n,) and status (n,)."""
    n = positions.shape[0]
    G = np.empty((max(n - 1, 1), 2))
    h = np.empty(max(n - 1, 1))
    x = np.empty(3)
    for i in range(n):
        if only >= 0 and i != only:
            continue
        u[i, 0] = u[i, 1] = w[i] = 0.0
        x1, x2, c2, n0, n1 = xi1[i, 0], xi1[i, 1], xi2[i], nom[i, 0], nom[i, 1]
        if not (math.isfinite(x1) and math.isfinite(x2) and math.isfinite(c2)
                and math.isfinite(n0) and math.isfinite(n1)):
            status[i] = NON_FINITE
            continue
        xi, yi = positions[i, 0], positions[i, 1]
        k = 0
        for j in range(n):
            if j != i:
                dx, dy = xi - positions[j, 0], yi - positions[j, 1]
                d2 = dx * dx + dy * dy
                if d2 <= r2:
                    G[k, 0], G[k, 1] = -2.0 * dx, -2.0 * dy
                    h[k] = half_gain * (d2 - d2ca)
                    k += 1
        lo0, lo1, hi0, hi1 = box[0], box[1], box[2], box[3]
        if not math.isnan(fence[0]):
            lo0 = min(max(box[0], -gain * (xi - fence[0])), box[2])
            lo1 = min(max(box[1], -gain * (yi - fence[2])), box[3])
            hi0 = max(min(box[2], gain * (fence[1] - xi)), lo0)
            hi1 = max(min(box[3], gain * (fence[3] - yi)), lo1)
        status[i] = _drone(eps, x1, x2, c2, n0, n1, G[:k], h[:k], lo0, lo1, hi0, hi1,
                           closed_form_first, x)
        if status[i] == OK:
            u[i, 0], u[i, 1], w[i] = x[0], x[1], x[2]


def warm_up() -> None:
    """Load (or compile) the solver now, so that the first control step is not slowed."""
    pos = np.array([[0.0, 0.0], [0.3, 0.0]])
    team_qp(0.1, np.ones((2, 2)), -np.ones(2), np.zeros((2, 2)), pos, -1, 1.0, 2.5, 0.25,
            np.array([-0.5, -0.5, 0.5, 0.5]), np.array([-1.0, 1.0, -1.0, 1.0]), 5.0, True,
            np.zeros((2, 2)), np.zeros(2), np.zeros(2, np.int64))
    rows_qp(0.1, 1.0, 1.0, -1.0, 0.0, 0.0, np.zeros((1, 2)), np.ones(1), -0.5, -0.5, 0.5, 0.5,
            True, np.zeros(3))
