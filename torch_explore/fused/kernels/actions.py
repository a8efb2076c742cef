"""The action-space kernels (:mod:`torch_explore.fused.actions`): the line of sight, the
stencil's candidate cells and centres, compaction, and the cell-centred action space in one
pass (``centred_action_space``)."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from torch_explore.fused.kernels.common import all_centred, fused_multiply_add, grid_xy, u64

__all__ = [
    "centred_action_space",
    "centred_action_space_parallel",
    "compact_actions",
    "line_of_sight",
    "line_of_sight_parallel",
    "stencil_centres",
]


@njit(cache=True)
def line_of_sight(*args):
    """``ok[b, a] &=`` candidate ``a``'s cell and every cell its segment enters before its end
    are free in robot ``b``'s window ``free`` (`B x Ww^2` bool; ``target`` `A`, ``path`` and
    ``on_seg`` `A x P` of the action space's sight stencil): the eager test, stopping at the
    first cell that is not free. Arguments ``(free, target, path, on_seg, ok)``."""
    for b in range(args[0].shape[0]):
        _line_of_sight_item(b, *args)


@njit(cache=True, parallel=True)
def line_of_sight_parallel(*args):
    """``line_of_sight`` with its items in parallel (``prange``; large batches only)."""
    for b in prange(args[0].shape[0]):
        _line_of_sight_item(b, *args)


@njit(cache=True)
def _line_of_sight_item(b, free, target, path, on_seg, ok):
    """One item (b) of ``line_of_sight``."""
    na, npath = target.shape[0], path.shape[1]
    for a in range(na):
        if not ok[b, a]:
            continue
        clear = free[b, target[a]]
        p = 0
        while clear and p < npath:
            if on_seg[a, p] and not free[b, path[a, p]]:
                clear = False
            p += 1
        ok[b, a] = clear


@njit(cache=True)
def stencil_centres(rc, off, res, ox, oy, cells, centres):
    """The candidate cells ``rc[b] + off[a]`` (`Bf x A x 2` int64 ``(row, col)``) and their
    centres (`Bf x A x 2` ``(x, y)``, the caller's dtype) as ``cell_to_world`` computes them:
    ``(cell + 0.5) * res + origin`` in float64, then rounded to the dtype."""
    for b in range(rc.shape[0]):
        for a in range(off.shape[0]):
            r = rc[b, 0] + off[a, 0]
            c = rc[b, 1] + off[a, 1]
            cells[b, a, 0] = r
            cells[b, a, 1] = c
            centres[b, a, 0] = (np.float64(c) + 0.5) * res + ox
            centres[b, a, 1] = (np.float64(r) + 0.5) * res + oy


@njit(cache=True)
def compact_actions(ok, cells, rc, res, ox, oy, mask, out_cells, positions):
    """The action space's compaction: per item, the valid candidates (``ok`` `Bf x A`) first in
    stencil order into ``out_cells`` (`Bf x A x 2`), the other slots the robot's cell ``rc``
    (`Bf x 2`), ``mask`` True on the valid ones, ``positions`` the slots' cell centres (as
    ``cell_to_world``). Returns the largest number of valid candidates of an item (the
    slots the caller keeps), as the eager stable argsort and gathers order them."""
    most = 0
    for b in range(ok.shape[0]):
        j = 0
        for a in range(ok.shape[1]):
            if ok[b, a]:
                out_cells[b, j, 0] = cells[b, a, 0]
                out_cells[b, j, 1] = cells[b, a, 1]
                mask[b, j] = True
                j += 1
        most = max(most, j)
        for a in range(j, ok.shape[1]):
            out_cells[b, a, 0] = rc[b, 0]
            out_cells[b, a, 1] = rc[b, 1]
            mask[b, a] = False
        for a in range(ok.shape[1]):
            positions[b, a, 0] = (np.float64(out_cells[b, a, 1]) + 0.5) * res + ox
            positions[b, a, 1] = (np.float64(out_cells[b, a, 0]) + 0.5) * res + oy
    return most


@njit(cache=True)
def centred_action_space(*args):
    """The action space of robots at their cells' centres (``decision.action_space_unchecked``
    without a footprint, its sight stencil small enough to cache), in one pass per robot:
    each candidate ``rc + off[a]`` within reach (its centre's distance from the robot, the
    eager 2-norm's rounding in the dtype, at most ``bound``) whose cell and every cell its
    segment enters (``path`` / ``on_seg``, window indices of the stencil) lie in the map and
    are believed free (log-odds below ``free_below``, the eager sigmoid test's boundary in the
    dtype), compacted as ``compact_actions`` does. Arguments ``(lo, robot, geo, off, path,
    on_seg, m, free_below, bound, rc, mask, cells, positions)``: ``lo`` `B x H x W`,
    ``robot`` `B x 2` (the dtype), ``geo`` the origin, ``1 / resolution``, the centre tolerance and
    the resolution; writes ``rc`` (`B x 2`, the robots' cells), ``mask`` (`B x A`),
    ``cells`` (`B x A x 2`) and ``positions`` (`B x A x 2`). Returns the largest number of
    actions of an item, or -1 (nothing written but ``rc``) where a robot is not at its cell's
    centre (the caller takes the general path)."""
    if not all_centred(args[1], args[2]):
        return -1
    most = 0
    for b in range(args[0].shape[0]):
        most = max(most, _centred_action_space_item(b, *args))
    return most


@njit(cache=True, parallel=True)
def centred_action_space_parallel(*args):
    """``centred_action_space`` with its items in parallel (``prange``; large batches only)."""
    if not all_centred(args[1], args[2]):
        return -1
    nb = args[0].shape[0]
    counts = np.zeros(nb, dtype=np.int64)
    for b in prange(nb):
        counts[b] = _centred_action_space_item(b, *args)
    return counts.max() if nb else 0


@njit(cache=True, inline="always")
def _free(lo, b, r, c, free_below):
    """Cell ``(r, c)`` of map ``b`` lies in the map and is believed free."""
    return 0 <= r < lo.shape[1] and 0 <= c < lo.shape[2] and lo[u64(b), u64(r), u64(c)] < free_below


@njit(cache=True)
def _centred_action_space_item(b, lo, robot, geo, off, path, on_seg, m, free_below, bound, rc,
                               mask, cells, positions):  # fmt: skip
    """One item (b) of ``centred_action_space``; returns its number of actions."""
    dt = positions.dtype.type
    gx, gy = grid_xy(robot, b, geo)
    row, col = np.int64(np.floor(gy)), np.int64(np.floor(gx))
    rc[b, 0], rc[b, 1] = row, col
    res, ox, oy = geo[4], geo[0], geo[1]
    lim, below = dt(bound), lo.dtype.type(free_below)
    ww = 2 * m + 1
    # each window index's row and column offset (a division a path cell costs ~20 cycles)
    win_r = np.empty(ww * ww, dtype=np.int64)
    win_c = np.empty(ww * ww, dtype=np.int64)
    for y in range(ww):
        for x in range(ww):
            win_r[y * ww + x] = y - m
            win_c[y * ww + x] = x - m
    n = 0
    for a in range(off.shape[0]):
        r, c = row + off[a, 0], col + off[a, 1]
        dx = dt((np.float64(c) + 0.5) * res + ox) - robot[b, 0]
        dy = dt((np.float64(r) + 0.5) * res + oy) - robot[b, 1]
        if not np.sqrt(fused_multiply_add(dy, dy, dx * dx)) <= lim or not _free(lo, b, r, c, below):
            continue
        clear = True
        p = 0
        while clear and p < path.shape[1]:
            if on_seg[a, p]:
                q = u64(path[a, p])
                clear = _free(lo, b, row + win_r[q], col + win_c[q], below)
            p += 1
        if clear:
            cells[b, n, 0], cells[b, n, 1] = r, c
            mask[b, n] = True
            n += 1
    for a in range(n, off.shape[0]):
        cells[b, a, 0], cells[b, a, 1] = row, col
        mask[b, a] = False
    for a in range(off.shape[0]):
        positions[b, a, 0] = (np.float64(cells[b, a, 1]) + 0.5) * res + ox
        positions[b, a, 1] = (np.float64(cells[b, a, 0]) + 0.5) * res + oy
    return n
