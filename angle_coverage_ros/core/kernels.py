"""Compiled inner loops (numba, cached on disk after the first run).

Each loop is the plain sum that its numpy caller documents; it exists because the numpy form
of the partition test costs several array passes per drone and step.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


@njit(cache=True, nogil=True)
def _first_own(c, two_ey, dy, strict, lo, hi):
    """Smallest b in [lo, hi) with c + two_ey dy[b] (>, or >= if not strict) 0; hi if none.
    The test is monotone increasing in b (two_ey > 0, dy ascending), so bisection is exact."""
    while lo < hi:
        mid = (lo + hi) // 2
        v = c + two_ey * dy[mid]
        if v > 0.0 or (not strict and v == 0.0):
            hi = mid
        else:
            lo = mid + 1
    return lo


@njit(cache=True, nogil=True)
def _last_own(c, two_ey, dy, strict, lo, hi):
    """One past the largest b in [lo, hi) passing the test, which decreases in b (two_ey < 0)."""
    while lo < hi:
        mid = (lo + hi) // 2
        v = c + two_ey * dy[mid]
        if v > 0.0 or (not strict and v == 0.0):
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, nogil=True)
def _window(fx, fy, r, nx, ny):
    """Index bounds [a0, a1) x [b0, b1) of the squares whose centres lie within r (in cells)
    of the fractional index (fx, fy), clipped to the grid (empty if it misses)."""
    return (max(0, math.ceil(fx - r)), min(nx, math.floor(fx + r) + 1),
            max(0, math.ceil(fy - r)), min(ny, math.floor(fy + r) + 1))


@njit(cache=True, nogil=True)
def _own_range(c, two_ey, dy, strict, lo, hi):
    """Narrow the column range [lo, hi) to the squares passing c + two_ey dy[b] >= 0 (> 0 if
    strict): one neighbour's half-plane on one row of a window."""
    if two_ey > 0.0:
        lo = _first_own(c, two_ey, dy, strict, lo, hi)
    elif two_ey < 0.0:
        hi = _last_own(c, two_ey, dy, strict, lo, hi)
    elif c < 0.0 or (strict and c == 0.0):
        hi = lo
    return lo, hi


@njit(cache=True, nogil=True)
def partition_window_sums(psi, x0, y0, cell, positions, i, sigma, radius, reach):
    """Over drone i's window (squares within `radius` of p_i along x and y) and its Voronoi
    cell Vbar_i, return (sum hbar psi, sum (chi_x - p_x) hbar psi, sum (chi_y - p_y) hbar psi,
    sum hbar^2 psi) and the window's bounds (a0, a1, b0, b1).

    Square k is drone i's when, for every other drone j within `reach`, with d = chi_k - p_i
    and e = p_i - p_j, 2 e.d + |e|^2 >= 0 (|d| <= |d + e|), strictly when j < i, so ties go
    to the lower index. Per row of the window that is a half-line in the column index,
    found by bisection; the sums then run over one contiguous range per row.
    """
    nx, ny = psi.shape
    n = positions.shape[0]
    px, py = positions[i, 0], positions[i, 1]
    inv = 1.0 / (2.0 * sigma * sigma)
    fx = (px - x0) / cell - 0.5
    fy = (py - y0) / cell - 0.5
    r = radius / cell
    a0, a1, b0, b1 = _window(fx, fy, r, nx, ny)
    s0 = 0.0
    sx = 0.0
    sy = 0.0
    s2 = 0.0
    if a0 >= a1 or b0 >= b1:
        return s0, sx, sy, s2, a0, a0, b0, b0
    nb = b1 - b0
    gy = np.empty(nb)
    dy = np.empty(nb)
    for b in range(nb):
        d = (y0 + cell * (b0 + b + 0.5)) - py
        dy[b] = d
        gy[b] = math.exp(-inv * d * d)
    ex = np.empty(n)
    ey2 = np.empty(n)
    e2 = np.empty(n)
    nbr = np.empty(n, np.int64)
    m = 0
    for k in range(n):
        if k != i:
            dxk = px - positions[k, 0]
            dyk = py - positions[k, 1]
            if dxk * dxk + dyk * dyk <= reach * reach:
                nbr[m] = k
                ex[m] = dxk
                ey2[m] = 2.0 * dyk
                e2[m] = dxk * dxk + dyk * dyk
                m += 1
    for a in range(a0, a1):
        dxa = (x0 + cell * (a + 0.5)) - px
        lo = 0
        hi = nb
        for q in range(m):
            lo, hi = _own_range(2.0 * ex[q] * dxa + e2[q], ey2[q], dy, nbr[q] < i, lo, hi)
            if lo >= hi:
                break
        if lo >= hi:
            continue
        r0 = 0.0
        r1 = 0.0
        r2 = 0.0
        for b in range(lo, hi):
            w = psi[a, b0 + b] * gy[b]
            r0 += w
            r1 += w * dy[b]
            r2 += w * gy[b]
        gxa = math.exp(-inv * dxa * dxa)
        s0 += gxa * r0
        sx += gxa * dxa * r0
        sy += gxa * r1
        s2 += gxa * gxa * r2
    return s0, sx, sy, s2, a0, a1, b0, b1


@njit(cache=True, nogil=True)
def team_window_sums(psi, x0, y0, cell, positions, sigma, radius, reach):
    """partition_window_sums of every drone, (n, 4): one call for the team."""
    n = positions.shape[0]
    out = np.zeros((n, 4))
    for i in range(n):
        s0, sx, sy, s2, _, _, _, _ = partition_window_sums(psi, x0, y0, cell, positions, i,
                                                           sigma, radius, reach)
        out[i, 0] = s0
        out[i, 1] = sx
        out[i, 2] = sy
        out[i, 3] = s2
    return out


@njit(cache=True, nogil=True)
def xi_from_sums(sums, delta, sigma, A, gamma, a):
    """xi1 (n, 2) and xi2 (n,) of (7) from each drone's sums (h psi, dx h psi, dy h psi,
    h^2 psi, ...) over its cell (coverage.team_xi)."""
    n = sums.shape[0]
    k1 = delta * A / (sigma * sigma)
    xi1 = np.empty((n, 2))
    xi2 = np.empty(n)
    for i in range(n):
        xi1[i, 0] = k1 * sums[i, 1]
        xi1[i, 1] = k1 * sums[i, 2]
        xi2[i] = -a * gamma + A * (a * delta * sums[i, 0] - delta * delta * sums[i, 3])
    return xi1, xi2


@njit(cache=True, nogil=True)
def accumulate_hmax(hmax, x0, y0, cell, positions, sigma, radius, touched, h_min):
    """hmax <- max(hmax, hbar(p_i, chi)) over each drone's window (squares within `radius`
    along x and y), hbar = gx gy separably, where hbar > h_min (the rest are left as they
    are). The flat index of each square that leaves 0 goes to touched (sized for every
    window's squares). Returns each window's bounds (a0, a1, b0, b1), empty for drones whose
    window misses the grid, and how many squares were touched."""
    nx, ny = hmax.shape
    n = positions.shape[0]
    inv = 1.0 / (2.0 * sigma * sigma)
    r = radius / cell
    boxes = np.zeros((n, 4), np.int64)
    count = 0
    for i in range(n):
        px, py = positions[i, 0], positions[i, 1]
        fx = (px - x0) / cell - 0.5
        fy = (py - y0) / cell - 0.5
        if not (math.isfinite(fx) and math.isfinite(fy)):
            continue
        a0, a1, b0, b1 = _window(fx, fy, r, nx, ny)
        if a0 >= a1 or b0 >= b1:
            continue
        boxes[i, 0] = a0
        boxes[i, 1] = a1
        boxes[i, 2] = b0
        boxes[i, 3] = b1
        gy = np.empty(b1 - b0)
        for b in range(b0, b1):
            d = (y0 + cell * (b + 0.5)) - py
            gy[b - b0] = math.exp(-inv * d * d)
        for a in range(a0, a1):
            d = (x0 + cell * (a + 0.5)) - px
            gxa = math.exp(-inv * d * d)
            for b in range(b0, b1):
                h = gxa * gy[b - b0]
                if h > hmax[a, b] and h > h_min:
                    if hmax[a, b] == 0.0:
                        touched[count] = a * ny + b
                        count += 1
                    hmax[a, b] = h
    return boxes, count


@njit(cache=True, nogil=True)
def spend_touched(hmax, touched, c, values):
    """values[k] = c hmax at touched[k], and hmax back to 0 there. The exponential is left to
    numpy, so that psi decays bit for bit as numpy's exp says."""
    flat = hmax.reshape(-1)
    for k in range(touched.shape[0]):
        values[k] = c * flat[touched[k]]
        flat[touched[k]] = 0.0


@njit(cache=True, nogil=True)
def scale_at(flat, index, factors):
    """flat[index[k]] *= factors[k]."""
    for k in range(index.shape[0]):
        flat[index[k]] *= factors[k]


@njit(cache=True, nogil=True)
def _owner(zx, zy, positions, covering):
    """The covering drone nearest (zx, zy), ties to the lower index; -1 if none covers."""
    best = -1
    bd = math.inf
    for k in range(positions.shape[0]):
        if covering[k]:
            dx = zx - positions[k, 0]
            dy = zy - positions[k, 1]
            d = dx * dx + dy * dy
            if d < bd:
                bd = d
                best = k
    return best


@njit(cache=True, nogil=True)
def cell_moments(psi, x0, y0, cell, positions, covering):
    """Per drone, over its whole cell of the partition among the covering drones (every
    square, no window; ties to the lower index): (sum psi_k, sum psi_k chi_x,
    sum psi_k chi_y), shape (n, 3); zero for a drone that does not cover.

    As in partition_window_sums, each row of a drone's cell is one range of columns,
    found by bisection against every other covering drone's half-plane."""
    nx, ny = psi.shape
    n = positions.shape[0]
    out = np.zeros((n, 3))
    cy = np.empty(ny)
    for b in range(ny):
        cy[b] = y0 + cell * (b + 0.5)
    dy = np.empty(ny)
    for i in range(n):
        if not covering[i]:
            continue
        px, py = positions[i, 0], positions[i, 1]
        for b in range(ny):
            dy[b] = cy[b] - py
        for a in range(nx):
            cx = x0 + cell * (a + 0.5)
            dxa = cx - px
            lo = 0
            hi = ny
            for k in range(n):
                if k == i or not covering[k]:
                    continue
                ex = px - positions[k, 0]
                ey = py - positions[k, 1]
                lo, hi = _own_range(2.0 * ex * dxa + ex * ex + ey * ey, 2.0 * ey, dy, k < i,
                                    lo, hi)
                if lo >= hi:
                    break
            r0 = 0.0
            r1 = 0.0
            for b in range(lo, hi):
                v = psi[a, b]
                r0 += v
                r1 += v * cy[b]
            out[i, 0] += r0
            out[i, 1] += r0 * cx
            out[i, 2] += r1
    return out


@njit(cache=True, nogil=True)
def block_sums(psi, size):
    """psi summed over blocks of size x size squares (the last row and column of blocks
    may be smaller): shape (ceil(nx / size), ceil(ny / size)). Each block adds its rows in
    order, each row's part summed from the left: the order every caller's numbers rest on."""
    nx, ny = psi.shape
    nbx, nby = (nx + size - 1) // size, (ny + size - 1) // size
    full = ny // size                  # blocks of a row that hold `size` columns
    out = np.zeros((nbx, nby))
    for a in range(nx):
        row = psi[a]
        acc = out[a // size]
        for bb in range(full):
            s = 0.0
            for b in range(bb * size, (bb + 1) * size):
                s += row[b]
            acc[bb] += s
        if full < nby:
            s = 0.0
            for b in range(full * size, ny):
                s += row[b]
            acc[full] += s
    return out


@njit(cache=True, nogil=True)
def blurred_rate(mass, bcell, sigma):
    """R: the blocks' mass blurred by hbar (the decay rate a drone at a block centre would
    give, up to the constant delta A), the kernel cut where hbar < 3e-4."""
    nbx, nby = mass.shape
    inv = bcell * bcell / (2.0 * sigma * sigma)
    t = int(math.ceil(4.0 * sigma / bcell))        # hbar >= 3e-4 within the kernel
    g = np.empty(2 * t + 1)
    for k in range(-t, t + 1):
        g[k + t] = math.exp(-inv * k * k)
    # separable blur, output-centric so that the inner loops run along contiguous rows
    tmp = np.zeros((nbx, nby))
    for a in range(nbx):
        for k in range(max(0, a - t), min(nbx, a + t + 1)):
            w = g[k - a + t]
            for b in range(nby):
                tmp[a, b] += w * mass[k, b]
    rate = np.zeros((nbx, nby))
    for a in range(nbx):
        for d in range(-t, t + 1):
            w = g[d + t]
            for b in range(max(0, -d), min(nby, nby - d)):
                rate[a, b] += w * tmp[a, b + d]
    return rate


@njit(cache=True, nogil=True)
def _rich_from_rate(rate, cxs, cys, positions, covering, reach, out):
    n = positions.shape[0]
    best = np.full(n, -1.0)
    for i in range(n):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
        out[i, 2] = 0.0
    for a in range(rate.shape[0]):
        cx = cxs[a]
        for b in range(rate.shape[1]):
            r = rate[a, b]
            if r <= 0.0:
                continue
            cy = cys[b]
            i = _owner(cx, cy, positions, covering)
            if i < 0 or r <= best[i]:      # exp(-d / reach) <= 1: cannot win
                continue
            dx = cx - positions[i, 0]
            dy = cy - positions[i, 1]
            score = r * math.exp(-math.sqrt(dx * dx + dy * dy) / reach)
            if score > best[i]:
                best[i] = score
                out[i, 0] = 1.0
                out[i, 1] = cx
                out[i, 2] = cy
    return out


@njit(cache=True, nogil=True)
def rich_targets(mass, cxs, cys, bcell, sigma, positions, covering, reach, out):
    """For each covering drone, the block centre c of its own cell of the partition (the
    block centres nearest it among the covering drones) that maximises
    R(c) exp(-|c - p_i| / reach), R = blurred_rate: richest soonest. Writes (1, c_x, c_y)
    to out[i], or zeros when the cell holds no importance. cxs, cys: the blocks' centres,
    bcell their (nominal) side."""
    return _rich_from_rate(blurred_rate(mass, bcell, sigma), cxs, cys, positions, covering,
                           reach, out)


@njit(cache=True, nogil=True)
def ahead_targets(mass, cxs, cys, bcell, sigma, positions, covering, reach, headings, out):
    """For each covering drone, the heading (one of `headings` evenly spaced) whose path
    ahead passes the most importance: the score of a heading sums R = blurred_rate at the
    points j bcell ahead, j = 1 .. round(reach / bcell), each weighted exp(-j bcell /
    reach), counting only points inside P and in the drone's own cell. Writes
    (1, p + reach heading) to out[i]; where no heading scores anything, the rich target
    (rich_targets) instead, so a depleted neighbourhood still sends the drone to the nearest
    rich region."""
    rate = blurred_rate(mass, bcell, sigma)
    nbx, nby = rate.shape
    x_lo, y_lo = cxs[0] - 0.5 * bcell, cys[0] - 0.5 * bcell
    # the last block may hold fewer squares: it ends as far past its centre as it starts before
    x_hi = 2.0 * cxs[nbx - 1] - (x_lo + (nbx - 1) * bcell)
    y_hi = 2.0 * cys[nby - 1] - (y_lo + (nby - 1) * bcell)
    steps = max(1, int(round(reach / bcell)))
    # points farther than P's diagonal lie outside P and score nothing: a long reach costs no more
    steps = min(steps, int(math.hypot(x_hi - x_lo, y_hi - y_lo) / bcell) + 2)
    n = positions.shape[0]
    found = np.zeros(n, np.bool_)
    for i in range(n):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
        out[i, 2] = 0.0
        if not covering[i]:
            continue
        best, bx, by = 0.0, 0.0, 0.0
        for h in range(headings):
            ux = math.cos(2.0 * math.pi * h / headings)
            uy = math.sin(2.0 * math.pi * h / headings)
            score = 0.0
            for j in range(1, steps + 1):
                d = j * bcell
                px = positions[i, 0] + d * ux
                py = positions[i, 1] + d * uy
                if not (x_lo <= px < x_hi and y_lo <= py < y_hi):
                    continue
                if _owner(px, py, positions, covering) != i:
                    continue
                a = min(nbx - 1, int((px - x_lo) / bcell))
                b = min(nby - 1, int((py - y_lo) / bcell))
                score += rate[a, b] * math.exp(-d / reach)
            if score > best:
                best, bx, by = score, ux, uy
        if best > 0.0:
            found[i] = True
            out[i, 0] = 1.0
            out[i, 1] = positions[i, 0] + reach * bx
            out[i, 2] = positions[i, 1] + reach * by
    missing = False
    for i in range(n):
        missing = missing or (covering[i] and not found[i])
    if missing:                  # the rich search only for a drone no heading served
        rich = _rich_from_rate(rate, cxs, cys, positions, covering, reach, np.zeros((n, 3)))
        for i in range(n):
            if covering[i] and not found[i]:
                out[i, 0] = rich[i, 0]
                out[i, 1] = rich[i, 1]
                out[i, 2] = rich[i, 2]
    return out


@njit(cache=True, nogil=True, parallel=True)
def exact_block_mass(phi, x0, y0, cell, offsets, gx0, gy0, gcell, gnx, gny, size):
    """phi summed by where its monitoring positions fall on the drone field's gnx x gny
    squares (origin gx0, gy0, side gcell), grouped in blocks of size x size: block_sums of
    the compression (6) of the current phi; monitoring positions outside P are left out."""
    no, nx, ny = phi.shape
    nbx = (gnx + size - 1) // size
    nby = (gny + size - 1) // size
    chunks = 8
    part = np.zeros((chunks, nbx, nby))
    for c in prange(chunks):
        kb = np.empty(ny, np.int64)
        for o in range(c, no, chunks):
            ox = offsets[o, 0]
            oy = offsets[o, 1]
            for b in range(ny):
                k = int(math.floor((y0 + cell * b - oy - gy0) / gcell))
                kb[b] = k // size if 0 <= k < gny else -1
            for a in range(nx):
                ka = int(math.floor((x0 + cell * a - ox - gx0) / gcell))
                if ka < 0 or ka >= gnx:
                    continue
                ka //= size
                for b in range(ny):
                    if kb[b] >= 0:
                        part[c, ka, kb[b]] += phi[o, a, b]
    return part.sum(axis=0)


@njit(cache=True, nogil=True, parallel=True)
def exact_cell_moments(phi, x0, y0, cell, offsets, positions, covering):
    """cell_moments over every cell of the exact model: phi (O, nx, ny) at the monitoring
    positions zeta = (x0 + cell a, y0 + cell b) - offsets[o] (x0, y0: the first centres)."""
    no, nx, ny = phi.shape
    n = positions.shape[0]
    part = np.zeros((no, n, 3))
    for o in prange(no):
        ox = offsets[o, 0]
        oy = offsets[o, 1]
        for a in range(nx):
            zx = x0 + cell * a - ox
            for b in range(ny):
                v = phi[o, a, b]
                if v == 0.0:
                    continue
                zy = y0 + cell * b - oy
                k = _owner(zx, zy, positions, covering)
                if k >= 0:
                    part[o, k, 0] += v
                    part[o, k, 1] += v * zx
                    part[o, k, 2] += v * zy
    return part.sum(axis=0)


def warm_up(exact: bool = True) -> None:
    """Load (or compile) the kernels now, so that the first control step is not slowed;
    exact=False leaves out the exact model's (parallel) kernels."""
    psi = np.ones((4, 4))
    pos = np.array([[0.0, 0.0], [0.05, 0.05]])
    partition_window_sums(psi, -0.1, -0.1, 0.05, pos, 0, 0.05, 0.1, 1.0)
    hmax, touched = np.zeros((4, 4)), np.zeros(16, np.int64)
    _, k = accumulate_hmax(hmax, -0.1, -0.1, 0.05, pos, 0.05, 0.1, touched, 0.0)
    spend_touched(hmax, touched[:k], -0.5, np.empty(k))
    scale_at(psi.reshape(-1), touched[:k], np.ones(k))
    xi_from_sums(team_window_sums(psi, -0.1, -0.1, 0.05, pos, 0.05, 0.1, 1.0), 5.0, 0.1,
                 1e-4, 0.1, 5.0)
    cell_moments(psi, -0.1, -0.1, 0.05, pos, np.ones(2, np.bool_))
    rich_targets(block_sums(psi, 2), np.array([-0.05, 0.05]), np.array([-0.05, 0.05]), 0.1,
                 0.05, pos, np.ones(2, np.bool_), 1.0, np.zeros((2, 3)))
    ahead_targets(block_sums(psi, 2), np.array([-0.05, 0.05]), np.array([-0.05, 0.05]), 0.1,
                  0.05, pos, np.ones(2, np.bool_), 1.0, 16, np.zeros((2, 3)))
    from angle_coverage_ros.core import active_set
    active_set.warm_up()
    if not exact:
        return
    phi, off = np.ones((2, 4, 4)), np.zeros((2, 2))
    for rate in (0.0, 0.5, 1.0):   # each branch of the decay
        exact_pass(phi, -0.1, -0.1, 0.05, off, pos, -1, 0.05, 0.1, rate, np.zeros((2, 2, 4)),
                   np.zeros(2))
    exact_sum_within(phi, -0.1, -0.1, 0.05, off, pos[0], 0.1)
    exact_cell_moments(phi, -0.1, -0.1, 0.05, off, pos, np.ones(2, np.bool_))
    exact_block_mass(phi, -0.1, -0.1, 0.05, off, -0.1, -0.1, 0.05, 4, 4, 2)


@njit(cache=True, nogil=True, parallel=True)
def count_at_most(x, threshold):
    """How many entries of x are <= threshold."""
    flat = x.reshape(-1)
    total = 0
    for j in prange(flat.size):
        if flat[j] <= threshold:
            total += 1
    return total


@njit(cache=True, nogil=True, parallel=True)
def count_at_most_per_point(phi, threshold):
    """For each target point (a, b), how many of its cells phi[o, a, b] (layout (O, nx, ny))
    are <= threshold[a, b]. Blocks of offsets in parallel, each with its own integer counts:
    one sweep through phi in memory order, and a result that does not depend on the
    threads."""
    n_off, nx, ny = phi.shape
    blocks = min(n_off, 32)
    part = np.zeros((blocks, nx, ny), np.int32)
    for k in prange(blocks):
        cnt = part[k]
        for o in range(k * n_off // blocks, (k + 1) * n_off // blocks):
            p = phi[o]
            for a in range(nx):
                for b in range(ny):
                    cnt[a, b] += np.int32(p[a, b] <= threshold[a, b])   # branch-free
    return part.sum(axis=0)


@njit(cache=True, nogil=True)
def bin_target_map(phi0, ix, iy, psi):
    """psi[ix[o, a], iy[o, b]] += phi0[a, b] for every view offset o, skipping cells whose
    square index is -1 (monitoring position outside P): eq. (6) for phi(t0) that depends on
    the target point only. Returns (cells with phi0 > 0 outside P, their phi0 summed)."""
    n_off, nx = ix.shape
    ny = iy.shape[1]
    cells_out = 0
    mass_out = 0.0
    for o in range(n_off):
        for a in range(nx):
            ka = ix[o, a]
            for b in range(ny):
                w = phi0[a, b]
                if w == 0.0:
                    continue
                kb = iy[o, b]
                if ka < 0 or kb < 0:
                    cells_out += 1
                    mass_out += w
                else:
                    psi[ka, kb] += w
    return cells_out, mass_out


# -- the exact 5-D model ---------------------------------------------------------------------
# phi is stored as (O, nx, ny): view offset o = (z, th_h, th_v) first, then the target's x and
# y. Cell (o, a, b) has zeta = (xs[a], ys[b]) - offsets[o], so the cells a drone at p sees
# well, for one offset, are the window around (p + offsets[o]) of the (x, y) grid: finding
# them is index arithmetic.

@njit(cache=True, nogil=True, inline="always", fastmath={"reassoc", "contract"})
def _exp_neg_poly(x, half, e_half):
    """exp(-x) for 0 <= x <= 2 half <= 0.75 as e^-half * exp(half - x), Taylor to degree 13:
    the remainder is below 1e-15 relative. Unlike math.exp it vectorises."""
    y = half - x
    p = 1.0 / 6227020800.0
    p = p * y + 1.0 / 479001600.0
    p = p * y + 1.0 / 39916800.0
    p = p * y + 1.0 / 3628800.0
    p = p * y + 1.0 / 362880.0
    p = p * y + 1.0 / 40320.0
    p = p * y + 1.0 / 5040.0
    p = p * y + 1.0 / 720.0
    p = p * y + 1.0 / 120.0
    p = p * y + 1.0 / 24.0
    p = p * y + 1.0 / 6.0
    p = p * y + 0.5
    p = p * y + 1.0
    p = p * y + 1.0
    return e_half * p


POLY_EXP_LIMIT = 0.75   # delta * dt up to which the decay uses _exp_neg_poly


@njit(cache=True, nogil=True, parallel=True, fastmath={"reassoc", "contract"})
def exact_pass(phi, x0, y0, cell, offsets, positions, only, sigma, radius, rate, sums, removed):
    """One pass over the cells within `radius` of their nearest drone (h >= exp(-radius^2 /
    (2 sigma^2))), each visited once, by its nearest drone (ties to the lower index).

    sums[o, i] += (sum h phi, sum (zeta_x - p_x) h phi, sum (zeta_y - p_y) h phi,
    sum h^2 phi) over drone i's cells of offset o, from phi before the decay; then, if
    rate = delta dt > 0, phi <- phi exp(-rate h) and removed[o] += the phi taken away.
    only >= 0 restricts the pass to that drone's cells (which still depend on every drone).
    """
    n_off, nx, ny = phi.shape
    n = positions.shape[0]
    inv = 1.0 / (2.0 * sigma * sigma)
    r = radius / cell
    r2 = radius * radius
    reach2 = 4.0 * r2            # a drone farther than 2 radius owns none of i's cells
    poly = rate <= POLY_EXP_LIMIT
    half = 0.5 * rate
    e_half = math.exp(-half)
    first = 0 if only < 0 else only
    last = n if only < 0 else only + 1
    for o in prange(n_off):
        ox, oy = offsets[o, 0], offsets[o, 1]
        for i in range(first, last):
            px, py = positions[i, 0], positions[i, 1]
            a0, a1, b0, b1 = _window((px + ox - x0) / cell, (py + oy - y0) / cell, r, nx, ny)
            if a0 >= a1 or b0 >= b1:
                continue
            nb = b1 - b0
            gy = np.empty(nb)
            dy = np.empty(nb)
            for b in range(nb):
                d = (y0 + cell * (b0 + b) - oy) - py
                dy[b] = d
                gy[b] = math.exp(-inv * d * d)
            s0 = 0.0
            sx = 0.0
            sy = 0.0
            s2 = 0.0
            gone = 0.0
            for a in range(a0, a1):
                dxa = (x0 + cell * a - ox) - px
                w2 = r2 - dxa * dxa
                if w2 < 0.0:
                    continue
                wy = math.sqrt(w2)                   # the disc |zeta - p| <= radius on this row
                lo = max(0, math.ceil((-wy - dy[0]) / cell - 1e-9))
                hi = min(nb, math.floor((wy - dy[0]) / cell + 1e-9) + 1)
                for k in range(n):
                    if k == i or lo >= hi:
                        continue
                    ex = px - positions[k, 0]
                    ey = py - positions[k, 1]
                    e2 = ex * ex + ey * ey
                    if e2 > reach2:
                        continue
                    lo, hi = _own_range(2.0 * ex * dxa + e2, 2.0 * ey, dy, k < i, lo, hi)
                if lo >= hi:
                    continue
                gxa = math.exp(-inv * dxa * dxa)
                row = phi[o, a]
                r0 = 0.0
                r1 = 0.0
                rr = 0.0
                g0 = 0.0
                # the sums in one loop, the decay in another: the sums then round the same
                # whether or not this pass decays (the row is in L1 for the second loop)
                for b in range(lo, hi):
                    h = gxa * gy[b]
                    w = row[b0 + b] * h
                    r0 += w
                    r1 += w * dy[b]
                    rr += w * h
                if rate > 0.0 and poly:
                    for b in range(lo, hi):
                        v = row[b0 + b]
                        nv = v * _exp_neg_poly(rate * (gxa * gy[b]), half, e_half)
                        g0 += v - nv
                        row[b0 + b] = nv
                elif rate > 0.0:
                    for b in range(lo, hi):
                        v = row[b0 + b]
                        nv = v * math.exp(-rate * (gxa * gy[b]))
                        g0 += v - nv
                        row[b0 + b] = nv
                s0 += r0
                sx += dxa * r0
                sy += r1
                s2 += rr
                gone += g0
            sums[o, i, 0] += s0
            sums[o, i, 1] += sx
            sums[o, i, 2] += sy
            sums[o, i, 3] += s2
            removed[o] += gone


@njit(cache=True, nogil=True, parallel=True)
def exact_sum_within(phi, x0, y0, cell, offsets, p, radius):
    """Sum of phi over the cells with |p - zeta| < radius."""
    n_off, nx, ny = phi.shape
    r = radius / cell
    total = np.zeros(n_off)
    for o in prange(n_off):
        ox, oy = offsets[o, 0], offsets[o, 1]
        a0, a1, b0, b1 = _window((p[0] + ox - x0) / cell, (p[1] + oy - y0) / cell, r, nx, ny)
        s = 0.0
        for a in range(a0, a1):
            dxa = (x0 + cell * a - ox) - p[0]
            for b in range(b0, b1):
                d = (y0 + cell * b - oy) - p[1]
                if dxa * dxa + d * d < radius * radius:
                    s += phi[o, a, b]
        total[o] = s
    return total.sum()
