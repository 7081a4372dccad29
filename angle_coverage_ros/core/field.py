"""Virtual field, monitoring positions, performance function and compression onto P."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from angle_coverage_ros.core.parameters import (MissionParameters, ParameterError, cell_count,
                                                load_importance_map)


def monitoring_position(q: np.ndarray, altitude: float) -> np.ndarray:
    """zeta(q): where on the drone plane z = altitude a camera sees q = (x, y, z, th_h, th_v).

    Section III-A. `q` has shape (..., 5); the result has shape (..., 2).
    """
    q = np.asarray(q, dtype=float)
    x, y, z, th_h, th_v = np.moveaxis(q, -1, 0)
    r = (altitude - z) * np.tan(np.pi / 2 - th_v)
    return np.stack((x - r * np.cos(th_h), y - r * np.sin(th_h)), axis=-1)


def performance(p: np.ndarray, zeta: np.ndarray, sigma: float) -> np.ndarray:
    """h(p, q) = exp(-|p - zeta(q)|^2 / (2 sigma^2)), eq. (1); broadcasts over leading axes."""
    d = np.asarray(p, dtype=float) - np.asarray(zeta, dtype=float)
    return np.exp(-np.einsum("...k,...k->...", d, d) / (2.0 * sigma * sigma))


def _centres(lo: float, hi: float, cell: float) -> np.ndarray:
    n = cell_count(lo, hi, cell)
    return lo + cell * (np.arange(n) + 0.5)


@dataclass(frozen=True)
class SquareGrid:
    """The drone field P cut into equal squares A_k with centres chi_k (Section V-A).

    Arrays over the grid have shape (nx, ny) and are indexed [ix, iy].
    """

    x0: float
    y0: float
    cell: float
    nx: int
    ny: int

    @classmethod
    def from_parameters(cls, p: MissionParameters) -> "SquareGrid":
        (x0, x1), (y0, y1) = p.field_x_range, p.field_y_range
        return cls(x0, y0, p.field_cell, cell_count(x0, x1, p.field_cell),
                   cell_count(y0, y1, p.field_cell))

    @property
    def l(self) -> int:
        return self.nx * self.ny

    @property
    def shape(self) -> tuple[int, int]:
        return (self.nx, self.ny)

    @property
    def cx(self) -> np.ndarray:
        return self.x0 + self.cell * (np.arange(self.nx) + 0.5)

    @property
    def cy(self) -> np.ndarray:
        return self.y0 + self.cell * (np.arange(self.ny) + 0.5)

    @property
    def x1(self) -> float:
        return self.x0 + self.cell * self.nx

    @property
    def y1(self) -> float:
        return self.y0 + self.cell * self.ny

    def centres(self) -> np.ndarray:
        """chi_k as an (nx, ny, 2) array."""
        return np.stack(np.meshgrid(self.cx, self.cy, indexing="ij"), axis=-1)

    def bin_index(self, v: np.ndarray, axis: int) -> np.ndarray:
        """Square index along x (axis 0) or y (axis 1); -1 outside. The upper edge is inside."""
        lo, n, hi = (self.x0, self.nx, self.x1) if axis == 0 else (self.y0, self.ny, self.y1)
        v = np.asarray(v, dtype=float)
        k = np.floor((v - lo) / self.cell).astype(np.int64)
        k[v == hi] = n - 1  # a point on the far edge belongs to the last square
        k[(k < 0) | (k >= n)] = -1
        return k

    def contains(self, p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return ((p[..., 0] >= self.x0) & (p[..., 0] <= self.x1)
                & (p[..., 1] >= self.y0) & (p[..., 1] <= self.y1))


@dataclass(frozen=True)
class VirtualField:
    """The 5-D grid of cells q_j = (x, y, z, th_h, th_v) over B x Theta_h x Theta_v (III-A/B).

    Cells are the centres of a regular grid; index order is (x, y, z, th_h, th_v).
    """

    xs: np.ndarray
    ys: np.ndarray
    zs: np.ndarray
    ths_h: np.ndarray
    ths_v: np.ndarray
    cell_volume: float
    altitude: float

    @classmethod
    def from_parameters(cls, p: MissionParameters) -> "VirtualField":
        deg = math.pi / 180.0
        (h0, h1), (v0, v1) = p.theta_h_range_deg, p.theta_v_range_deg
        dh, dv = p.cell_theta_h_deg * deg, p.cell_theta_v_deg * deg
        ths_h = h0 * deg + dh * (np.arange(cell_count(h0, h1, p.cell_theta_h_deg)) + 0.5)
        ths_v = v0 * deg + dv * (np.arange(cell_count(v0, v1, p.cell_theta_v_deg)) + 0.5)
        return cls(
            xs=_centres(*p.target_x_range, p.target_cell_xy),
            ys=_centres(*p.target_y_range, p.target_cell_xy),
            zs=_centres(*p.target_z_range, p.target_cell_z),
            ths_h=ths_h, ths_v=ths_v,
            cell_volume=p.target_cell_xy ** 2 * p.target_cell_z * dh * dv,
            altitude=p.altitude,
        )

    @property
    def shape(self) -> tuple[int, ...]:
        return (len(self.xs), len(self.ys), len(self.zs), len(self.ths_h), len(self.ths_v))

    @property
    def m(self) -> int:
        return int(np.prod(self.shape))

    def cells(self, index: np.ndarray) -> np.ndarray:
        """q_j for multi-indices of shape (..., 5)."""
        index = np.asarray(index)
        axes = (self.xs, self.ys, self.zs, self.ths_h, self.ths_v)
        return np.stack([axes[k][index[..., k]] for k in range(5)], axis=-1)

    def view_offsets(self) -> np.ndarray:
        """(x, y) - zeta(q) for every (z, th_h, th_v): shape (nz, nh, nv, 2).

        zeta only shifts (x, y) by an amount that depends on (z, th_h, th_v), which is what
        makes the compression separable.
        """
        z = self.zs[:, None, None]
        r = (self.altitude - z) * np.tan(np.pi / 2 - self.ths_v[None, None, :])
        return np.stack(np.broadcast_arrays(r * np.cos(self.ths_h)[None, :, None],
                                            r * np.sin(self.ths_h)[None, :, None]), axis=-1)


@dataclass(frozen=True)
class Compression:
    psi: np.ndarray          # (nx, ny) summed importance per square
    cells_outside: int       # cells whose monitoring position is outside P (dropped)
    importance_outside: float


def compress_importance(field: VirtualField, grid: SquareGrid,
                        phi: float | np.ndarray = 1.0) -> Compression:
    """psi_k(t0) = sum of phi_j(t0) over the cells with zeta(q_j) in A_k, eq. (6).

    A scalar phi (the same importance everywhere) takes a separable path: per view offset
    the cells' squares are an outer product of an x and a y histogram, so the whole
    compression is one (nx x O) @ (O x ny) product. An array phi of field.shape is binned
    one (z, th_v) slab at a time so memory stays at a few slabs.
    """
    off = field.view_offsets().reshape(-1, 2)                     # (O, 2)
    ix = grid.bin_index(field.xs[None, :] - off[:, :1], 0)        # (O, nxt)
    iy = grid.bin_index(field.ys[None, :] - off[:, 1:], 1)        # (O, nyt)
    if np.ndim(phi) == 0:
        hx = _histogram_rows(ix, grid.nx)
        hy = _histogram_rows(iy, grid.ny)
        counts = hx.T @ hy
        total = float(field.m)
        psi = float(phi) * counts
        inside = counts.sum()
        outside = int(round(total - inside))
        return Compression(psi, outside, float(phi) * outside)

    phi = np.asarray(phi, dtype=float)
    if phi.shape != field.shape:
        raise ValueError(f"phi has shape {phi.shape}, the virtual field {field.shape}")
    nz, nh, nv = len(field.zs), len(field.ths_h), len(field.ths_v)
    ix = ix.reshape(nz, nh, nv, -1)
    iy = iy.reshape(nz, nh, nv, -1)
    flat = np.zeros(grid.l)
    outside_cells = 0
    outside_mass = 0.0
    for z in range(nz):
        for v in range(nv):
            bx, by = ix[z, :, v], iy[z, :, v]                          # (nh, nxt), (nh, nyt)
            k = bx[:, :, None] * grid.ny + by[:, None, :]              # (nh, nxt, nyt)
            ok = (bx[:, :, None] >= 0) & (by[:, None, :] >= 0)
            w = np.moveaxis(phi[:, :, z, :, v], 2, 0)                 # (nh, nxt, nyt)
            flat += np.bincount(k[ok], weights=w[ok], minlength=grid.l)
            outside_cells += int(ok.size - ok.sum())
            outside_mass += float(w[~ok].sum())
    return Compression(flat.reshape(grid.shape), outside_cells, outside_mass)


def compress_target_map(field: VirtualField, grid: SquareGrid, phi0: np.ndarray) -> Compression:
    """(6) for phi_j(t0) = phi0[ix, iy], a function of the cell's target point only (an
    importance map): per view offset o the squares are an x bin times a y bin, so psi =
    sum_o Hx_o^T phi0 Hy_o with Hx_o, Hy_o the 0/1 bin matrices; this adds phi0[a, b] into
    square (ix_o[a], iy_o[b]) directly, m additions and no m-sized array.
    cells_outside counts only cells with phi0 > 0 (the others carry nothing to drop)."""
    from angle_coverage_ros.core.kernels import bin_target_map
    phi0 = np.ascontiguousarray(phi0, dtype=float)
    if phi0.shape != (len(field.xs), len(field.ys)):
        raise ValueError(f"phi0 has shape {phi0.shape}, the target's x-y cells "
                         f"{(len(field.xs), len(field.ys))}")
    off = field.view_offsets().reshape(-1, 2)
    ix = np.ascontiguousarray(grid.bin_index(field.xs[None, :] - off[:, :1], 0))
    iy = np.ascontiguousarray(grid.bin_index(field.ys[None, :] - off[:, 1:], 1))
    psi = np.zeros(grid.shape)
    cells_out, mass_out = bin_target_map(phi0, ix, iy, psi)
    return Compression(psi, int(cells_out), float(mass_out))


def _histogram_rows(idx: np.ndarray, n: int) -> np.ndarray:
    """Per row of idx, the count of each value 0..n-1 (-1 ignored): shape (rows, n)."""
    rows = idx.shape[0]
    ok = idx >= 0
    flat = (np.arange(rows)[:, None] * n + idx)[ok]
    return np.bincount(flat, minlength=rows * n).reshape(rows, n).astype(float)


def check_target_seen(p: MissionParameters) -> None:
    """ParameterError when no importance is seen from inside the drone field P: every
    monitoring position (6) of a cell of positive weight lies outside P, so J0 would count
    importance no drone can ever photograph. Exact and cheap: for each view offset, the cells
    inside P are those whose x and whose y both fall inside (counted per axis)."""
    w = load_importance_map(p)
    field, grid = VirtualField.from_parameters(p), SquareGrid.from_parameters(p)
    offsets = field.view_offsets().reshape(-1, 2)

    def inside(centres, offset, lo, hi):          # (offsets, cells along the axis)
        with np.errstate(invalid="ignore", over="ignore"):
            v = centres[None, :] - offset[:, None]
            return (v >= lo) & (v <= hi)
    in_x = inside(field.xs, offsets[:, 0], grid.x0, grid.x1)
    in_y = inside(field.ys, offsets[:, 1], grid.y0, grid.y1)
    weights = (np.ones((len(field.xs), len(field.ys))) if w is None else w) > 0
    seen_x = in_x.astype(np.float64) @ weights.astype(np.float64)     # (offsets, ny)
    if not float((seen_x * in_y).sum()) > 0:
        raise ParameterError(
            "target.x_range", list(p.target_x_range), "no cell of the target"
            + (" of positive weight" if w is not None else "") + " is seen from inside the "
            f"drone field P (from team.altitude = {p.altitude:g} m every monitoring position "
            "lies outside P): move the target under P, widen drone_field or fly lower")
