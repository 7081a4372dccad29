"""Along a flown trajectory, the exact phi of every virtual-field cell (core/exact.py): the
angle coverage C(t), the fraction of the m cells photographed well enough (phi_j <=
PHOTOGRAPHED phi_j(t0)), and J_phi(t), the exact objective, against which a compressed run's
J_psi(t) is measured.

With an importance map (core/sites.py) a cell is photographed when phi_j <= PHOTOGRAPHED
phi_j(t0), and C weighs each cell by phi_j(t0): C = sum of phi_j(t0) over photographed cells
/ sum of phi_j(t0), so cells of weight 0 do not count (docs/design.md section 7).

The drones are held at p(t_k) over each step, as the simulators integrate. Terms with h <
1e-6 are skipped (exact.H_EXACT): over a 40 s mission at dt = 0.1 that leaves each phi_j
high by at most 2e-4 relative, against the factor 10 that separates "photographed" from not.
"""
from __future__ import annotations

import numpy as np

from angle_coverage_ros.core.exact import ExactImportance
from angle_coverage_ros.core.kernels import count_at_most, count_at_most_per_point
from angle_coverage_ros.core.parameters import MissionParameters, load_importance_map

PHOTOGRAPHED = 0.1     # phi_j <= 0.1 phi_j(t0): photographed well enough from that angle


def exact_along(params: MissionParameters, positions: np.ndarray,
                progress=None) -> tuple[np.ndarray, np.ndarray]:
    """(J_phi, C) at every row of positions (steps, n, 2): row 0 at t = 0, row k after k
    steps. progress(t, end, C) after each row, if given."""
    exact = ExactImportance(params)
    w = load_importance_map(params)
    if w is not None:
        phi0 = params.initial_importance * w
        total0 = float(phi0.sum()) * exact.shape[0]
        # phi >= 0, so a threshold of -1 counts no cell of a point of weight 0
        threshold = np.ascontiguousarray(np.where(phi0 > 0, PHOTOGRAPHED * phi0, -1.0))
    J, C = np.zeros(len(positions)), np.zeros(len(positions))
    for k in range(len(positions)):
        if k:
            exact.decay(positions[k - 1], params.dt)
        J[k] = exact.objective()
        if w is None:
            C[k] = (count_at_most(exact.phi, PHOTOGRAPHED * params.initial_importance)
                    / exact.field.m)
        else:
            counts = count_at_most_per_point(exact.phi, threshold)
            C[k] = float((counts * phi0).sum()) / total0 if total0 > 0 else 0.0
        if progress is not None:
            progress(k * params.dt, (len(positions) - 1) * params.dt, C[k])
    return J, C


def angle_coverage(params: MissionParameters, positions: np.ndarray) -> np.ndarray:
    """C at every row of positions."""
    return exact_along(params, positions)[1]


def coverage_summary(t: np.ndarray, C: np.ndarray) -> dict:
    """C_final and the first times C >= 0.9 and 0.95 (None when not reached)."""
    def first(level):
        idx = np.flatnonzero(C >= level)
        return float(t[idx[0]]) if len(idx) else None
    return {"C_final": float(C[-1]), "t_C_0.9": first(0.9), "t_C_0.95": first(0.95)}
