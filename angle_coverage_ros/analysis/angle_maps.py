"""The exact importance phi of chosen 5-D cells along a recorded trajectory (Fig. 4)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from angle_coverage_ros.core.field import VirtualField, monitoring_position
from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.core.parameters import load_importance_map

FIG4_POINTS = ((-0.5, -0.2, 0.0), (0.0, 0.0, 0.0), (0.7, 0.7, 0.0))   # the paper's Fig. 4


def fig4_points(params: MissionParameters, field: VirtualField | None = None,
                w: np.ndarray | None = None) -> tuple[tuple[float, float, float], ...]:
    """The paper's three points where they lie on the target with importance; each other one
    moved to the nearest target cell centre (x-y; z the nearest layer's) whose weight is
    positive, so that on any site the figure shows points with something to photograph.
    field and w: the case's, when the caller has them already."""
    if field is None:
        field, w = VirtualField.from_parameters(params), load_importance_map(params)
    gx, gy = np.meshgrid(field.xs, field.ys, indexing="ij")
    rich = np.ones(gx.shape, bool) if w is None else w > 0
    half = params.target_cell_xy / 2
    points = []
    for x, y, z in FIG4_POINTS:
        ix, iy = np.argmin(np.abs(field.xs - x)), np.argmin(np.abs(field.ys - y))
        inside = (abs(field.xs[ix] - x) <= half + 1e-12 and abs(field.ys[iy] - y) <= half + 1e-12)
        if not (inside and rich[ix, iy]):
            d2 = np.where(rich, (gx - x) ** 2 + (gy - y) ** 2, np.inf)
            ix, iy = np.unravel_index(np.argmin(d2), d2.shape)
            x, y = float(field.xs[ix]), float(field.ys[iy])
        iz = np.argmin(np.abs(field.zs - z))
        if abs(field.zs[iz] - z) > params.target_cell_z / 2 + 1e-12:
            z = float(field.zs[iz])
        points.append((round(float(x), 12), round(float(y), 12), round(float(z), 12)))
    return tuple(points)


def point_label(point) -> str:
    return f"({point[0]:g}, {point[1]:g}, {point[2]:g})"


def phi_along_trajectory(q: np.ndarray, positions: np.ndarray, dt: float, sigma: float,
                         delta: float, altitude: float, phi0: float = 1.0) -> np.ndarray:
    """phi_j at the last row of `positions` (steps, n, 2) for cells q (N, 5):
    phi_j = phi0 exp(-delta sum_k dt max_i h(p_i(t_k), q_j)), (2) integrated exactly with the
    drones held at p(t_k) over [t_k, t_k + dt) as the simulators do."""
    zeta = monitoring_position(q, altitude)                         # (N, 2)
    exponent = np.zeros(len(zeta))
    inv = 1.0 / (2.0 * sigma * sigma)
    for p in positions[:-1]:                                        # (n, 2) per step
        d2 = ((zeta[None, :, :] - p[:, None, :]) ** 2).sum(-1)      # (n, N)
        exponent += dt * np.exp(-inv * d2.min(axis=0))
    return phi0 * np.exp(-delta * exponent)


def angle_cells(point, ths_h: np.ndarray, ths_v: np.ndarray) -> np.ndarray:
    """Cells at a target point for every (th_h, th_v) centre: shape (nh, nv, 5)."""
    h, v = np.meshgrid(ths_h, ths_v, indexing="ij")
    x, y, z = (np.full(h.shape, c, dtype=float) for c in point)
    return np.stack((x, y, z, h, v), axis=-1)


@dataclass
class AngleMaps:
    """Fig. 4's data: phi at the end over every (th_h, th_v) cell of each point (fig4_points),
    per record ({label: [(nh, nv) array per point]}), its mean per point, the angles the
    cells span, (th_h first edge, last edge, th_v first, last) in degrees, the points and
    each point's phi(t0)."""
    phi: dict[str, list[np.ndarray]]
    mean: dict[str, list[float]]
    extent_deg: tuple[float, float, float, float]
    points: tuple[tuple[float, float, float], ...] = FIG4_POINTS
    phi0: tuple[float, ...] = (1.0, 1.0, 1.0)


def angle_maps(records: dict, params: MissionParameters) -> AngleMaps:
    """AngleMaps of the records ({label: MissionRecord})."""
    field = VirtualField.from_parameters(params)
    w = load_importance_map(params)
    points = fig4_points(params, field, w)
    phi0 = tuple(params.initial_importance * (1.0 if w is None else float(
        w[np.argmin(np.abs(field.xs - x)), np.argmin(np.abs(field.ys - y))]))
        for x, y, _ in points)      # the weight of the target cell nearest the point
    out = {}
    for label, rec in records.items():
        out[label] = []
        for point, start in zip(points, phi0):
            q = angle_cells(point, field.ths_h, field.ths_v)
            phi = phi_along_trajectory(q.reshape(-1, 5), rec.positions, params.dt, params.sigma,
                                       params.delta, params.altitude, start)
            out[label].append(phi.reshape(q.shape[:2]))
    deg = 180.0 / np.pi
    dh, dv = params.cell_theta_h_deg, params.cell_theta_v_deg
    extent = (float(field.ths_h[0] * deg - dh / 2), float(field.ths_h[-1] * deg + dh / 2),
              float(field.ths_v[0] * deg - dv / 2), float(field.ths_v[-1] * deg + dv / 2))
    return AngleMaps(out, {label: [float(m.mean()) for m in maps] for label, maps in out.items()},
                     extent, points, phi0)
