"""The MI kernels (:mod:`torch_explore.fused.mi`): cell-centred poses on the stencil tries
(``stencil_mi``) and poses anywhere in their cells on the exact traversal (``general_mi``)."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from torch_explore.fused.kernels.common import (
    SLOTS,
    beams_reached,
    crop_box,
    fill_crop,
    lookup,
    u64,
)

__all__ = [
    "centred_cells",
    "general_mi",
    "general_mi_parallel",
    "stencil_mi",
    "stencil_mi_item",
    "stencil_mi_parallel",
]


@njit(cache=True)
def stencil_mi(*args):
    """MI of cell-centred poses (the fused path of ``torch_explore.predict_information``).

    Deterministic model: the cells the beams enter, in an order every beam follows
    (``StencilTries.cell_row``), each with the set of beams through it as bits; a cell is
    observed when one of its beams is still going (the pose's own cell always is), and a
    blocking cell stops its beams. Expected model: the beams walked as their trie, each
    beam's terms ``P_k dH_occ(k) + S_k dH_free(k)``, a shared prefix's once, weighted by its
    number of beams.

    Arguments ``(lo, rows, poses, geo, which, *stencil, deterministic, hit, miss, lo_min,
    lo_max, threshold, out)``: the poses `Bf x n x 2|3` in metres (their cells as
    ``floor_coordinates`` rounds them in their dtype; ``geo`` as ``fused.kernel_geometry``),
    ``out`` `Bf x n` (any float dtype: the float64 sums rounded to it). Returns 1; 0,
    writing nothing, where a pose is not at its cell's centre; -1, writing nothing, where a
    pose lies outside the map or is not finite (as ``bounds.check_coordinates_in_map``
    tests them).
    """
    status, cells = centred_cells(args[2], args[3], args[0].shape[1], args[0].shape[2])
    if status == 1:
        for b in range(cells.shape[0]):
            stencil_mi_item(b, args[0], args[1], cells, *args[4:])
    return status


@njit(cache=True, parallel=True)
def stencil_mi_parallel(*args):
    """``stencil_mi`` with its items in parallel (``prange``; large batches only)."""
    status, cells = centred_cells(args[2], args[3], args[0].shape[1], args[0].shape[2])
    if status == 1:
        for b in prange(cells.shape[0]):
            stencil_mi_item(b, args[0], args[1], cells, *args[4:])
    return status


@njit(cache=True)
def centred_cells(poses, geo, h, w):
    """The `Bf x n x 2` int64 ``(column, row)`` cells of poses (`Bf x n x 2|3`, metres;
    ``floor_coordinates``' rounding in the dtype) and a status: -1 where a pose's grid
    coordinates lie outside the `h x w` map (NaN and inf included) or its heading is not
    finite; else 1 where every pose lies within ``geo[3]`` cells of its cell's centre on both
    axes (``_geometry.is_centred``), 0 where one does not or there are none."""
    dt = poses.dtype.type
    inv, ox, oy, half = dt(geo[2]), dt(geo[0]), dt(geo[1]), dt(0.5)
    fw, fh = dt(w), dt(h)
    bf, n = poses.shape[0], poses.shape[1]
    cells = np.empty((bf, n, 2), dtype=np.int64)
    worst = 0.0
    for b in range(bf):
        for i in range(n):
            gx, gy = (poses[b, i, 0] - ox) * inv, (poses[b, i, 1] - oy) * inv
            if not (gx >= 0 and gx < fw and gy >= 0 and gy < fh):
                return -1, cells
            if poses.shape[2] == 3 and not np.isfinite(poses[b, i, 2]):
                return -1, cells
            fx, fy = np.floor(gx), np.floor(gy)
            worst = max(worst, abs(gx - fx - half), abs(gy - fy - half))
            cells[b, i, 0], cells[b, i, 1] = np.int64(fx), np.int64(fy)
    return (1 if bf * n > 0 and worst <= geo[3] else 0), cells


@njit(cache=True)
def stencil_mi_item(b, lo, rows, cells, which, node_row, node_col, node_parent, node_beams,
                     node_start, cell_row, cell_col, cell_start, word_cell, word_mask,
                     word_reset, word_start, cell_pair, extra_cell, extra_entry, extra_start,
                     half, deterministic, hit, miss, lo_min, lo_max, threshold,
                     out):  # fmt: skip
    """One item (b) of ``stencil_mi``."""
    h, w = lo.shape[1], lo.shape[2]
    n = cells.shape[1]
    keys = np.full(SLOTS, np.nan)
    table = np.zeros((SLOTS, 3))
    # deterministic: the cells in beam order; expected: the trie by depth (with the survival
    # probability of each node, and the pose's own cell last)
    list_row = cell_row if deterministic else node_row
    list_col = cell_col if deterministic else node_col
    start = cell_start if deterministic else node_start
    nt = list_row.shape[0]
    survive = np.ones(0 if deterministic else nt + 1)
    reached = np.zeros(word_cell.shape[0] if deterministic else 0, dtype=np.uint8)
    entry_offset = np.empty(word_cell.shape[0] if deterministic else 0, dtype=np.int32)
    offset = np.empty(nt, dtype=np.int32)
    t = rows[b]
    # the trial's crop: its poses' cells and every cell their beams reach
    c0, r0, wc, hc = crop_box(cells, b, half)
    size = hc * wc
    value = np.zeros((3, size))  # planes (what _fill computes); past the map: all 0
    # poses close together: every cell of the crop looked up at once; spread out (the
    # crop much larger than what their beams reach): the cells their beams meet
    dense = size <= 4 * n * (2 * half + 1) ** 2
    done = np.zeros(0 if dense else size, dtype=np.uint8)
    if dense:
        fill_crop(lo, t, c0, r0, wc, hc, value, keys, table, deterministic, hit, miss,
                   lo_min, lo_max, threshold)  # fmt: skip
    for q in range(nt):
        offset[q] = list_row[q] * wc + list_col[q]
    for e in range(entry_offset.shape[0]):  # (an index less to wait for in the walk)
        entry_offset[e] = offset[word_cell[e]]
    gain = value[0]
    blocks = np.zeros(size if deterministic else 0, dtype=np.uint8)  # (compact: stays in L1)
    if dense:
        for j in range(blocks.shape[0]):
            blocks[j] = value[1, j] != 0.0
    paired = deterministic and dense  # two poses of one heading walked at once
    rb = np.zeros(word_cell.shape[0] if paired else 0, dtype=np.uint8)
    i = 0
    while paired and i + 1 < n:
        g = which[b, i]
        ba = (cells[b, i, 1] - r0) * wc + (cells[b, i, 0] - c0)
        bb = (cells[b, i + 1, 1] - r0) * wc + (cells[b, i + 1, 0] - c0)
        if which[b, i + 1] != g or value[1, ba] != 0.0 or value[1, bb] != 0.0:
            break  # (the rest one by one)
        ta, tb = _walk_beams_pair(ba, bb, start[g], start[g + 1], word_start[g],
                                  word_start[g + 1], extra_start[g], extra_start[g + 1],
                                  offset, word_mask, word_reset, entry_offset, cell_pair,
                                  extra_cell, extra_entry, gain, blocks, reached,
                                  rb)  # fmt: skip
        out[b, i] = value[0, ba] + ta  # (the single walk's sum: the own cell's gain first)
        out[b, i + 1] = value[0, bb] + tb
        i += 2
    rest = i
    for i in range(rest, n):
        g = which[b, i]
        base = (cells[b, i, 1] - r0) * wc + (cells[b, i, 0] - c0)
        q0, q1 = start[g], start[g + 1]
        if not dense:
            row, col = cells[b, i, 1], cells[b, i, 0]
            for q in range(q0 - 1, q1):
                own = q < q0
                j = base if own else base + offset[q]
                rr = row if own else row + list_row[q]
                cc = col if own else col + list_col[q]
                if done[j] == 0 and 0 <= rr < h and 0 <= cc < w:
                    lookup(lo[t, rr, cc], value, j, keys, table, deterministic, hit,
                            miss, lo_min, lo_max, threshold)  # fmt: skip
                    if deterministic:
                        blocks[j] = value[1, j] != 0.0
                done[j] = 1
        if deterministic:
            total = value[0, base]  # the own cell is always observed; blocking, it ends every beam
            if value[1, base] == 0.0:
                total += _walk_beams(base, q0, q1, word_start[g], word_start[g + 1],
                                     extra_start[g], extra_start[g + 1], offset, word_mask,
                                     word_reset, entry_offset, cell_pair, extra_cell,
                                     extra_entry, gain, blocks, reached)  # fmt: skip
        else:
            total = _walk_expected(base, q0, q1, offset, node_parent, node_beams, value,
                                   survive)  # fmt: skip
        out[b, i] = total


@njit(cache=True, inline="always")
def _walk_beams(base, c0, c1, e0, e1, x0, x1, offset, word_mask, word_reset, entry_offset,
                pair, extra_cell, extra_entry, gain, blocks, reached):  # fmt: skip
    """The deterministic MI of one pose's beams (its heading's cells ``c0:c1``) past its own
    cell: the gains of the cells some beam reaches (``beams_reached``), each once, times 0
    or 1 (gains are finite), in four partial sums over the cells in beam order so that the
    adds do not wait on each other."""
    beams_reached(e0, e1, x0, x1, word_mask, word_reset, entry_offset, pair, extra_cell,
                   extra_entry, blocks, base, reached)  # fmt: skip
    s0 = s1 = s2 = s3 = 0.0
    c = c0
    while c + 4 <= c1:
        for k in range(4):  # (LLVM unrolls it: one helper call site, the four sums apart)
            v = _reached_gain(base, c + k, offset, pair, gain, reached)
            if k == 0:
                s0 += v
            elif k == 1:
                s1 += v
            elif k == 2:
                s2 += v
            else:
                s3 += v
        c += 4
    while c < c1:
        s0 += _reached_gain(base, c, offset, pair, gain, reached)
        c += 1
    return (s0 + s1) + (s2 + s3)


@njit(cache=True, inline="always")
def _walk_beams_pair(ba, bb, c0, c1, e0, e1, x0, x1, offset, word_mask, word_reset,
                     entry_offset, pair, extra_cell, extra_entry, gain, blocks, ra,
                     rb):  # fmt: skip
    """``_walk_beams`` of two poses of one heading (crop offsets ``ba`` and ``bb``) in one
    pass: the stencil's entries and cells read once for both (~12 % faster than two
    walks), each pose's sums ``_walk_beams``' (the same terms in the same order)."""
    zero = np.uint64(0)
    ga = gb = zero
    for e in range(e0, e1):
        u = u64(e)
        reset, m, eo = word_reset[u], word_mask[u], entry_offset[u]
        ga |= reset
        gb |= reset
        ra[u] = (m & ga) != zero
        rb[u] = (m & gb) != zero
        ga &= ~(m & (zero - np.uint64(blocks[u64(ba + eo)])))
        gb &= ~(m & (zero - np.uint64(blocks[u64(bb + eo)])))
    for x in range(x0, x1):
        first, entry = u64(pair[u64(extra_cell[u64(x)]), 0]), u64(extra_entry[u64(x)])
        ra[first] |= ra[entry]
        rb[first] |= rb[entry]
    a0 = a1 = a2 = a3 = b0 = b1 = b2 = b3 = 0.0
    c = c0
    while c + 4 <= c1:
        for k in range(4):  # as in _walk_beams
            va, vb = _reached_gains(ba, bb, c + k, offset, pair, gain, ra, rb)
            if k == 0:
                a0 += va
                b0 += vb
            elif k == 1:
                a1 += va
                b1 += vb
            elif k == 2:
                a2 += va
                b2 += vb
            else:
                a3 += va
                b3 += vb
        c += 4
    while c < c1:
        va, vb = _reached_gains(ba, bb, c, offset, pair, gain, ra, rb)
        a0 += va
        b0 += vb
        c += 1
    return (a0 + a1) + (a2 + a3), (b0 + b1) + (b2 + b3)


@njit(cache=True, inline="always")
def _reached_gains(ba, bb, c, offset, pair, gain, ra, rb):
    """``_reached_gain`` of cell ``c`` for two poses (``_walk_beams_pair``)."""
    u = u64(c)
    p0, p1, of = u64(pair[u, 0]), u64(pair[u, 1]), offset[u]
    return (gain[u64(ba + of)] * np.float64(ra[p0] | ra[p1]),
            gain[u64(bb + of)] * np.float64(rb[p0] | rb[p1]))  # fmt: skip


@njit(cache=True, inline="always")
def _reached_gain(base, c, offset, pair, gain, reached):
    """Cell ``c``'s gain times 1 where a beam reaches it (``_walk_beams``' term), else 0."""
    u = u64(c)
    got = reached[u64(pair[u, 0])] | reached[u64(pair[u, 1])]
    return gain[u64(base + offset[u])] * np.float64(got)


@njit(cache=True, inline="always")
def _walk_expected(base, q0, q1, offset, parent, beams, value, survive):
    """The expected model's information of one pose's beams (trie nodes ``q0:q1``; a beam's
    first node's parent is the last survival slot, 1.0)."""
    total = 0.0
    for q in range(q0, q1):
        u = u64(q)
        j = u64(base + offset[u])
        o = value[0, j]
        before = survive[u64(parent[u])]
        s = before * (1.0 - o)
        total += beams[u] * (value[2, j] * o * before + value[1, j] * s)
        survive[u] = s
    return total


@njit(cache=True)
def general_mi(*args):
    """MI of poses anywhere in their cells (see ``torch_explore.decision.information``): every beam
    traversed exactly (Amanatides-Woo), its crossings computed in the poses' dtype with the
    eager traversal's expressions and merged in the same order (at an exact corner the beam
    enters the diagonal cell once), so each beam meets the same cells as the eager path."""
    for b in range(args[3].shape[0]):
        _general_mi_item(b, *args)


@njit(cache=True, parallel=True)
def general_mi_parallel(*args):
    """``general_mi`` with its items in parallel (``prange``; large batches only)."""
    for b in prange(args[3].shape[0]):
        _general_mi_item(b, *args)


@njit(cache=True)
def _general_mi_item(b, lo, rows, coords, cells, dirs, res, tiny, max_range, num_k,
                     deterministic, hit, miss, lo_min, lo_max, threshold, out):  # fmt: skip
    """One item (b) of ``general_mi``."""
    h, w = lo.shape[1], lo.shape[2]
    n = cells.shape[1]
    nr = dirs.shape[0]
    one = coords.dtype.type(1.0)
    half = num_k
    keys = np.full(SLOTS, np.nan)
    table = np.zeros((SLOTS, 3))
    t = rows[b]
    c0, r0, wc, hc = crop_box(cells, b, half)
    size = hc * wc
    value = np.zeros((3, size))  # planes; past the map: all 0
    done = np.zeros(size, dtype=np.uint8)
    stamp = np.zeros(size, dtype=np.int32)
    new = np.empty(nr * 2 * num_k if deterministic else 0, dtype=np.int64)
    filled = size <= 4 * n * (2 * half + 1) ** 2
    if filled:  # poses close together: the crop at once
        fill_crop(lo, t, c0, r0, wc, hc, value, keys, table, deterministic, hit, miss,
                   lo_min, lo_max, threshold)  # fmt: skip
        done[:] = 1
    for i in range(n):
        row0, col0 = cells[b, i, 1], cells[b, i, 0]
        fx = coords[b, i, 0] - coords.dtype.type(col0)
        fy = coords[b, i, 1] - coords.dtype.type(row0)
        base = (row0 - r0) * wc + (col0 - c0)
        total = 0.0
        if deterministic:
            _cell(lo, t, row0, col0, h, w, base, done, value, keys, table, True, hit,
                  miss, lo_min, lo_max, threshold)  # fmt: skip
            if value[1, base] != 0.0:
                # in a blocking cell every range is 0: each beam's end point is observed
                # occupied, in the cell a crossing at distance 0 enters (a pose on a
                # cell boundary) or the own cell
                for r in range(nr):
                    dx, dy = dirs[r, 0], dirs[r, 1]
                    rr = row0 - 1 if dy < 0 and fy == 0 else row0
                    cc = col0 - 1 if dx < 0 and fx == 0 else col0
                    j = base + (rr - row0) * wc + (cc - col0)
                    _cell(lo, t, rr, cc, h, w, j, done, value, keys, table, True, hit,
                          miss, lo_min, lo_max, threshold)  # fmt: skip
                    if stamp[j] != i + 1:
                        stamp[j] = i + 1
                        total += value[2, j]
                out[b, i] = total
                continue
            stamp[base] = i + 1
        seen = False  # some beam has a range > 0: the own cell is observed free
        count = 0  # deterministic: the cells reached, in the order first reached (``new``)
        for r in range(nr):
            dx, dy = dirs[r, 0], dirs[r, 1]
            sx = 1 if dx > 0 else (-1 if dx < 0 else 0)
            sy = 1 if dy > 0 else (-1 if dy < 0 else 0)
            first_x = one - fx if dx > 0 else (fx if dx < 0 else one)
            first_y = one - fy if dy > 0 else (fy if dy < 0 else one)
            delta_x = res / max(abs(dx), tiny)
            delta_y = res / max(abs(dy), tiny)
            row_step = sy * wc
            ix, iy = 0, 0
            j = base
            survive = 1.0
            # the next crossing of each axis, as the eager traversal computes crossing k
            tx = first_x * delta_x
            ty = first_y * delta_y
            while ix < num_k or iy < num_k:
                if iy >= num_k or (ix < num_k and tx <= ty):
                    tt = tx
                    corner = iy < num_k and ty == tx
                    ix += 1
                    j += sx
                    tx = (first_x + coords.dtype.type(ix)) * delta_x
                    if corner:  # both crossings of a corner at once: the diagonal cell once
                        iy += 1
                        j += row_step
                        ty = (first_y + coords.dtype.type(iy)) * delta_y
                else:
                    tt = ty
                    iy += 1
                    j += row_step
                    ty = (first_y + coords.dtype.type(iy)) * delta_y
                if tt >= max_range:
                    seen = True  # nothing blocks within range
                    break
                uj = u64(j)  # (j is never negative: the crop holds every cell reached)
                if not filled and done[uj] == 0:  # (the test here: a call costs 3x the walk)
                    _cell(lo, t, row0 + sy * iy, col0 + sx * ix, h, w, j, done, value, keys,
                          table, deterministic, hit, miss, lo_min, lo_max, threshold)  # fmt: skip
                if deterministic:  # each cell once a pose, without a branch on it
                    first = stamp[uj] != i + 1
                    stamp[uj] = i + 1
                    new[u64(count)] = j
                    count += 1 if first else 0
                    if value[1, uj] != 0.0:
                        seen = seen or tt > 0
                        break
                else:
                    o = value[0, uj]
                    s = survive * (1.0 - o)
                    total += value[2, uj] * o * survive + value[1, uj] * s
                    survive = s
        for k in range(count):  # the gains summed in the order first reached
            total += value[0, u64(new[k])]
        if deterministic and seen:
            total += value[0, base]
        out[b, i] = total


@njit(cache=True, inline="always")
def _cell(lo, t, rr, cc, h, w, j, done, value, keys, table, deterministic, hit, miss, lo_min,
          lo_max, threshold):  # fmt: skip
    """Look cell ``(rr, cc)`` of belief ``t`` up into ``value[j]`` once (0 past the map)."""
    if done[j] == 0:
        done[j] = 1
        if 0 <= rr < h and 0 <= cc < w:
            lookup(lo[t, rr, cc], value, j, keys, table, deterministic, hit, miss, lo_min,
                    lo_max, threshold)  # fmt: skip
