"""A straightforward implementation of one step, as the paper describes it: numpy over the
whole grid, every drone against every square, CVXOPT through qpsolvers.

It is the yardstick of the benchmark and an independent check in the tests; the product
uses importance.py, coverage.py and qp.py instead.
"""
from __future__ import annotations

import numpy as np

from angle_coverage_ros.core.parameters import MissionParameters


def reference_terms(psi, centres, positions, i, p: MissionParameters, A: float):
    """xi1, xi2, I_i of (7) for drone i over every square of the grid."""
    chi = centres.reshape(-1, 2)
    ps = psi.reshape(-1)
    d2 = ((chi[None, :, :] - positions[:, None, :]) ** 2).sum(-1)     # (n, l)
    owner = np.argmin(d2, axis=0)
    sel = owner == i
    h = np.exp(-d2[i, sel] / (2 * p.sigma ** 2))
    w = h * ps[sel] * A
    xi1 = (-p.delta * (positions[i] - chi[sel]) / p.sigma ** 2 * w[:, None]).sum(0)
    xi2 = -p.a * p.gamma + ((-p.delta ** 2 * h ** 2 + p.a * p.delta * h) * ps[sel] * A).sum()
    return xi1, float(xi2), float(p.delta * w.sum())


def reference_decay(psi, centres, positions, p: MissionParameters, dt: float):
    chi = centres.reshape(-1, 2)
    d2 = ((chi[None, :, :] - positions[:, None, :]) ** 2).sum(-1)
    hmax = np.exp(-d2 / (2 * p.sigma ** 2)).max(axis=0)
    return psi * np.exp(-p.delta * dt * hmax).reshape(psi.shape)


def reference_qp(xi1, xi2, positions, i, p: MissionParameters, solver: str = "cvxopt"):
    """(8) through qpsolvers, rows as docs/design.md section 4 states them."""
    import qpsolvers
    P = np.diag([2 * p.epsilon, 2 * p.epsilon, 2.0])
    G = [[-xi1[0], -xi1[1], 1.0]]
    h = [xi2]
    for j in range(len(positions)):
        if j == i:
            continue
        d = positions[i] - positions[j]
        if d @ d <= p.sensing_radius ** 2:
            G.append([-2 * d[0], -2 * d[1], 0.0])
            h.append(0.5 * p.barrier_gain * (d @ d - p.barrier_distance() ** 2))
    lb = np.array([p.velocity_min[0], p.velocity_min[1], -1e9])
    ub = np.array([p.velocity_max[0], p.velocity_max[1], 1e9])
    x = qpsolvers.solve_qp(P, np.zeros(3), np.array(G), np.array(h), lb=lb, ub=ub, solver=solver)
    return np.zeros(2) if x is None else x[:2]


def reference_step(psi, centres, positions, p: MissionParameters, A: float):
    """Commands for every drone and psi after one step of p.dt."""
    u = np.array([reference_qp(*reference_terms(psi, centres, positions, i, p, A)[:2],
                               positions, i, p) for i in range(len(positions))])
    return u, reference_decay(psi, centres, positions, p, p.dt)
