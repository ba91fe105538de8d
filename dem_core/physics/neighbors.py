"""Verlet neighbour lists built from a cell list, with tangential history carried across rebuilds.

The list is a *half* list in CSR form: the partners j > i of body i are
``nbr_j[start[i]:start[i+1]]``, each with its tangential spring ``nbr_xi``. A pair is listed when
its gap is below the skin, so no contact can form between rebuilds as long as no body moves more
than skin/2; the integrator tracks that displacement and asks for a rebuild when it exceeds it.

Bodies much larger than the grains (the intruder) would force a huge cell size, so they are kept
out of the cell grid: "small" bodies are binned in cells of side 2 r_small_max + skin, and each
large body is tested against every other body directly (O(N) per large body and rebuild).
"""

from __future__ import annotations

import math

import numpy as np

from ..support.jit import njit
from .walls import build_wall_candidates


@njit
def build_half_list(x, y, radius, is_large, skin, r_small_max, start, nbr_j, pair_i, pair_j):
    """Fill the CSR half list; returns the number of pairs, or -(needed) if capacity is short.

    ``pair_i`` and ``pair_j`` are scratch arrays of the same capacity as ``nbr_j``.
    """
    n = x.shape[0]
    cap = nbr_j.shape[0]
    cell = 2.0 * r_small_max + skin
    xmin = np.inf
    ymin = np.inf
    xmax = -np.inf
    ymax = -np.inf
    for i in range(n):
        if not is_large[i]:
            xmin = min(xmin, x[i])
            xmax = max(xmax, x[i])
            ymin = min(ymin, y[i])
            ymax = max(ymax, y[i])
    n_pairs = 0
    if xmin <= xmax:
        nx = int((xmax - xmin) / cell) + 1
        ny = int((ymax - ymin) / cell) + 1
        # Bodies sorted by cell (counting sort, increasing index within a cell): each cell's
        # members are a contiguous run of `order`, read without the dependent loads of a chain.
        cell_of = np.empty(n, dtype=np.int64)
        cell_start = np.zeros(nx * ny + 1, dtype=np.int64)
        for i in range(n):
            if is_large[i]:
                continue
            c = int((x[i] - xmin) / cell) + nx * int((y[i] - ymin) / cell)
            cell_of[i] = c
            cell_start[c + 1] += 1
        for c in range(nx * ny):
            cell_start[c + 1] += cell_start[c]
        order = np.empty(cell_start[nx * ny], dtype=np.int64)
        fill = cell_start[:-1].copy()
        for i in range(n):
            if not is_large[i]:
                order[fill[cell_of[i]]] = i
                fill[cell_of[i]] += 1
        # Half stencil: each pair is met once, from the earlier cell in (y, x) order, or within a
        # cell from the member that comes first; it is stored as (min, max) index.
        for c in range(nx * ny):
            cx = c % nx
            cy = c // nx
            for p in range(cell_start[c], cell_start[c + 1]):
                i = order[p]
                for dcy in range(0, 2):
                    jy = cy + dcy
                    if jy >= ny:
                        continue
                    for dcx in range(-1, 2):
                        jx = cx + dcx
                        if jx < 0 or jx >= nx or (dcy == 0 and dcx < 0):
                            continue
                        c2 = jx + nx * jy
                        q0 = p + 1 if c2 == c else cell_start[c2]
                        for q in range(q0, cell_start[c2 + 1]):
                            j = order[q]
                            dx = x[i] - x[j]
                            dy = y[i] - y[j]
                            reach = radius[i] + radius[j] + skin
                            if dx * dx + dy * dy < reach * reach:
                                if n_pairs < cap:
                                    pair_i[n_pairs] = min(i, j)
                                    pair_j[n_pairs] = max(i, j)
                                n_pairs += 1
    for big in range(n):
        if not is_large[big]:
            continue
        for j in range(n):
            if j == big or (is_large[j] and j < big):
                continue
            dx = x[big] - x[j]
            dy = y[big] - y[j]
            reach = radius[big] + radius[j] + skin
            if dx * dx + dy * dy < reach * reach:
                if n_pairs < cap:
                    pair_i[n_pairs] = min(big, j)
                    pair_j[n_pairs] = max(big, j)
                n_pairs += 1
    if n_pairs > cap:
        return -n_pairs
    # Counting sort into CSR by the first index, keeping emission order within a row.
    start[:] = 0
    for k in range(n_pairs):
        start[pair_i[k] + 1] += 1
    for i in range(n):
        start[i + 1] += start[i]
    fill = start[:-1].copy()
    for k in range(n_pairs):
        i = pair_i[k]
        nbr_j[fill[i]] = pair_j[k]
        fill[i] += 1
    return n_pairs


@njit
def carry_history(old_start, old_j, old_xi, new_start, new_j, new_xi):
    """Copy each pair's tangential spring from the old list to the new one (0 for new pairs)."""
    n = new_start.shape[0] - 1
    for i in range(n):
        a0 = old_start[i]
        a1 = old_start[i + 1]
        for k in range(new_start[i], new_start[i + 1]):
            j = new_j[k]
            value = 0.0
            for m in range(a0, a1):
                if old_j[m] == j:
                    value = old_xi[m]
                    break
            new_xi[k] = value


@njit
def touching_first(x, y, radius, start, src_j, src_xi, nbr_j, nbr_xi):
    """Copy the list ``src_*`` into ``nbr_*`` with each row's touching pairs first (stable).

    The force loop's contact test then branches the same way in runs within a row, which the
    branch predictor learns: 4% of the step on the paper system.
    """
    n = start.shape[0] - 1
    for i in range(n):
        q = start[i]
        for touching in (True, False):
            for k in range(start[i], start[i + 1]):
                j = src_j[k]
                dx = x[i] - x[j]
                dy = y[i] - y[j]
                r_sum = radius[i] + radius[j]
                if (dx * dx + dy * dy < r_sum * r_sum) == touching:
                    nbr_j[q] = j
                    nbr_xi[q] = src_xi[k]
                    q += 1


@njit
def rebuild_list(x, y, radius, is_large, skin, r_small_max, nlist, buffers, walls, ref):
    """Rebuild the half list in place (springs carried over), the wall candidates and the
    reference positions; returns the number of pairs, or -(needed) if capacity is short (then
    nothing is changed).

    ``nlist`` = (start, nbr_j, nbr_xi), the list; ``buffers`` = (start_b, nbr_j_b, nbr_xi_b,
    pair_i, pair_j), its rebuild buffers; ``walls`` = (has_walls, box, near_wall, n_near), the
    wall candidates; ``ref`` = (x_ref, y_ref), the positions at the rebuild.
    """
    start, nbr_j, nbr_xi = nlist
    start_b, nbr_j_b, nbr_xi_b, pair_i, pair_j = buffers
    has_walls, box, near_wall, n_near = walls
    x_ref, y_ref = ref
    n_pairs = build_half_list(
        x, y, radius, is_large, skin, r_small_max, start_b, nbr_j_b, pair_i, pair_j
    )
    if n_pairs < 0:
        return n_pairs
    carry_history(start, nbr_j, nbr_xi, start_b, nbr_j_b, nbr_xi_b)
    start[:] = start_b
    touching_first(x, y, radius, start, nbr_j_b, nbr_xi_b, nbr_j, nbr_xi)
    if has_walls:
        n_near[0] = build_wall_candidates(x, y, radius, box, skin, near_wall)
    x_ref[:] = x
    y_ref[:] = y
    return n_pairs


def classify_large(radius: np.ndarray) -> tuple[np.ndarray, float]:
    """Bodies with r > 2 x the median radius are "large"; returns the mask and r_small_max."""
    median = float(np.median(radius))
    is_large = radius > 2.0 * median
    r_small_max = float(radius[~is_large].max()) if (~is_large).any() else float(radius.max())
    return is_large, r_small_max


def initial_capacity(n: int) -> int:
    """A generous first guess for the number of listed pairs (grows on demand)."""
    return max(64, 6 * n)


@njit
def grow(capacity: int, needed: int) -> int:
    """The next list capacity when ``needed`` pairs did not fit (Python and kernels)."""
    return max(needed + needed // 4 + 16, int(math.ceil(1.5 * capacity)))
