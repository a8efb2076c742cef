"""The Numba kernels behind :mod:`torch_explore.fused` (called through its ``launch``).

Each kernel is a loop over trials, poses, beams and cells on NumPy views of the tensors'
memory, compiled by Numba on first use and cached on disk (``cache=True``). The batched ones
compute one item (a trial) in ``_<name>_item``, with its own workspace, and loop over items in
``<name>`` (serial) and ``<name>_parallel`` (``prange``), which ``torch_explore.fused.launch``
picks for large batches when torch runs more than one intra-op thread. Per-cell quantities
(entropy drops, occupancy probabilities) are computed once per call and cell, through a small
table of the log-odds values met.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numba.core.extending import intrinsic

__all__ = [
    "general_mi",
    "general_mi_parallel",
    "gp_fit",
    "gp_fit_predict",
    "gp_fit_predict_parallel",
    "gp_predict",
    "gp_predict_parallel",
    "gp_space_values",
    "gp_space_values_parallel",
    "history_commit",
    "history_decide",
    "history_previous",
    "centred_action_space",
    "centred_action_space_parallel",
    "cells_blocked",
    "choose_best",
    "compact_actions",
    "line_of_sight",
    "line_of_sight_parallel",
    "pair_norms",
    "stencil_centres",
    "ray_march",
    "ray_march_parallel",
    "sample_nearest",
    "sample_nearest_parallel",
    "sample_target_mi",
    "sobol_points",
    "sobol_draw",
    "space_sample_mi",
    "space_sample_mi_parallel",
    "sobol_draw_parallel",
    "sobol_polar",
    "sobol_polar_parallel",
    "sobol_random_bits",
    "stencil_mi",
    "stencil_mi_parallel",
    "svr_dual",
    "svr_dual_parallel",
    "true_scans",
    "true_scans_parallel",
]

#: Inner loops index with ``_u(i)``, the index cast to unsigned: Numba wraps a signed index
#: past negative values on every access (a shift, an and and an add), which more than
#: doubled a walk's inner loop; the indices so given are never negative. (A cast, not an
#: inlined helper: each inlined call is typed again at its call site, which costs compile
#: time.)
_u = np.uint64
_LN2 = math.log(2.0)
#: Slots of the per-call table of log-odds values met and their gains (a power of 2).
_SLOTS = 256
_MIX = np.uint64(0x9E3779B97F4A7C15)  # Fibonacci hashing of the value's bits
_SHIFT = np.uint64(56)  # 64 - log2(_SLOTS)


@njit(cache=True)
def _entropy(lo):
    """Bits of a Bernoulli cell at log-odds ``lo`` (``binary_entropy``'s formula)."""
    a = abs(lo)
    if math.isinf(a):
        return 0.0
    e = math.exp(-a)
    return (math.log1p(e) + a * (e / (1.0 + e))) / _LN2


@njit(cache=True)
def _clamped(lo, inc, lo_min, lo_max):
    v = lo + inc
    return min(max(v, lo_min), lo_max)


@njit(cache=True)
def _fill(x, deterministic, hit, miss, lo_min, lo_max, threshold, table, slot):
    """What the MI needs of a cell at log-odds ``x``, into ``table[slot]`` (3): deterministic,
    the gain if a beam reaches it, 1.0 if it blocks, and the gain if observed occupied;
    expected, the occupancy probability and the gains if observed free and occupied."""
    h0 = _entropy(x)
    if deterministic:
        blocks = x > threshold
        occupied = h0 - _entropy(_clamped(x, hit, lo_min, lo_max))
        table[slot, 0] = occupied if blocks else h0 - _entropy(_clamped(x, miss, lo_min, lo_max))
        table[slot, 1] = 1.0 if blocks else 0.0
        table[slot, 2] = occupied
    else:
        table[slot, 0] = 1.0 / (1.0 + math.exp(-x))
        table[slot, 1] = h0 - _entropy(_clamped(x, miss, lo_min, lo_max))
        table[slot, 2] = h0 - _entropy(_clamped(x, hit, lo_min, lo_max))


@njit(cache=True)
def _crop_box(cells, b, half):
    """``(c0, r0, wc, hc)``: the first column and row and the size of trial ``b``'s crop, its
    poses' cells (`B x n x 2` ``(column, row)``) and ``half`` cells around them."""
    cmin, cmax = cells[b, 0, 0], cells[b, 0, 0]
    rmin, rmax = cells[b, 0, 1], cells[b, 0, 1]
    for i in range(1, cells.shape[1]):
        cmin = min(cmin, cells[b, i, 0])
        cmax = max(cmax, cells[b, i, 0])
        rmin = min(rmin, cells[b, i, 1])
        rmax = max(rmax, cells[b, i, 1])
    return cmin - half, rmin - half, cmax - cmin + 2 * half + 1, rmax - rmin + 2 * half + 1


@njit(cache=True, inline="always")
def _fill_crop(lo, t, c0, r0, wc, hc, value, keys, table, deterministic, hit, miss, lo_min,
               lo_max, threshold):  # fmt: skip
    """Every in-map cell of belief ``t``'s crop looked up into ``value`` (`3 x size` planes;
    the cells past the map keep their zeros: no gain, no probability, not blocking). A run of
    equal log-odds (unknown space, a free corridor seen as often) copies the run's values.
    (The look-up written out: an inlined helper that takes arrays and calls a function
    costs 40-70 ns a call in a loop, against ~5 ns written out.)"""
    h, w = lo.shape[1], lo.shape[2]
    last = np.nan
    v0 = v1 = v2 = 0.0
    for y in range(max(0, -r0), min(hc, h - r0)):
        for x in range(max(0, -c0), min(wc, w - c0)):
            j = _u(y * wc + x)
            v = lo[_u(t), _u(r0 + y), _u(c0 + x)]
            if v != last:
                u = np.float64(v)
                slot = _slot(u)
                if keys[slot] != u:
                    keys[slot] = u
                    _fill(u, deterministic, hit, miss, lo_min, lo_max, threshold, table, slot)
                v0, v1, v2 = table[slot, 0], table[slot, 1], table[slot, 2]
                last = v
            value[0, j] = v0
            value[1, j] = v1
            value[2, j] = v2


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
    status, cells = _centred_cells(args[2], args[3], args[0].shape[1], args[0].shape[2])
    if status == 1:
        for b in range(cells.shape[0]):
            _stencil_mi_item(b, args[0], args[1], cells, *args[4:])
    return status


@njit(cache=True, parallel=True)
def stencil_mi_parallel(*args):
    """``stencil_mi`` with its items in parallel (``prange``; large batches only)."""
    status, cells = _centred_cells(args[2], args[3], args[0].shape[1], args[0].shape[2])
    if status == 1:
        for b in prange(cells.shape[0]):
            _stencil_mi_item(b, args[0], args[1], cells, *args[4:])
    return status


@njit(cache=True)
def _centred_cells(poses, geo, h, w):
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
def _stencil_mi_item(b, lo, rows, cells, which, node_row, node_col, node_parent, node_beams,
                     node_start, cell_row, cell_col, cell_start, word_cell, word_mask,
                     word_reset, word_start, cell_pair, extra_cell, extra_entry, extra_start,
                     half, deterministic, hit, miss, lo_min, lo_max, threshold,
                     out):  # fmt: skip
    """One item (b) of ``stencil_mi``."""
    h, w = lo.shape[1], lo.shape[2]
    n = cells.shape[1]
    keys = np.full(_SLOTS, np.nan)
    table = np.zeros((_SLOTS, 3))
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
    c0, r0, wc, hc = _crop_box(cells, b, half)
    size = hc * wc
    value = np.zeros((3, size))  # planes (what _fill computes); past the map: all 0
    # poses close together: every cell of the crop looked up at once; spread out (the
    # crop much larger than what their beams reach): the cells their beams meet
    dense = size <= 4 * n * (2 * half + 1) ** 2
    done = np.zeros(0 if dense else size, dtype=np.uint8)
    if dense:
        _fill_crop(lo, t, c0, r0, wc, hc, value, keys, table, deterministic, hit, miss,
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
                    _lookup(lo[t, rr, cc], value, j, keys, table, deterministic, hit,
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
def _beams_reached(e0, e1, x0, x1, word_mask, word_reset, entry_offset, pair, extra_cell,
                   extra_entry, blocks, base, reached):  # fmt: skip
    """Which cells of one pose's beams are reached (entries ``e0:e1``, extra rows ``x0:x1``
    of its heading): ``reached[pair[c, 0]] | reached[pair[c, 1]]`` is 1 for a reached cell.

    Word by word (64 beams each), the word's cells in beam order: an entry (a cell in a word)
    is reached when one of the word's beams through the cell is still going, and a blocking
    cell (``blocks[base + entry_offset[e]]`` 1) stops them (it is observed
    itself). The beams of a word live in one register, so the walk is a chain of one AND-NOT
    per entry, writing ``reached`` in order, without a branch; a cell with entries between
    its first and last (next to the pose) has them folded into its first."""
    zero = np.uint64(0)
    going = zero
    for e in range(e0, e1):
        u = _u(e)
        going |= word_reset[u]
        m = word_mask[u]
        reached[u] = (m & going) != zero
        stop = zero - np.uint64(blocks[_u(base + entry_offset[u])])
        going &= ~(m & stop)
    for x in range(x0, x1):
        reached[_u(pair[_u(extra_cell[_u(x)]), 0])] |= reached[_u(extra_entry[_u(x)])]


@njit(cache=True, inline="always")
def _walk_beams(base, c0, c1, e0, e1, x0, x1, offset, word_mask, word_reset, entry_offset,
                pair, extra_cell, extra_entry, gain, blocks, reached):  # fmt: skip
    """The deterministic MI of one pose's beams (its heading's cells ``c0:c1``) past its own
    cell: the gains of the cells some beam reaches (``_beams_reached``), each once, times 0
    or 1 (gains are finite), in four partial sums over the cells in beam order so that the
    adds do not wait on each other."""
    _beams_reached(e0, e1, x0, x1, word_mask, word_reset, entry_offset, pair, extra_cell,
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
        u = _u(e)
        reset, m, eo = word_reset[u], word_mask[u], entry_offset[u]
        ga |= reset
        gb |= reset
        ra[u] = (m & ga) != zero
        rb[u] = (m & gb) != zero
        ga &= ~(m & (zero - np.uint64(blocks[_u(ba + eo)])))
        gb &= ~(m & (zero - np.uint64(blocks[_u(bb + eo)])))
    for x in range(x0, x1):
        first, entry = _u(pair[_u(extra_cell[_u(x)]), 0]), _u(extra_entry[_u(x)])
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
    u = _u(c)
    p0, p1, of = _u(pair[u, 0]), _u(pair[u, 1]), offset[u]
    return (gain[_u(ba + of)] * np.float64(ra[p0] | ra[p1]),
            gain[_u(bb + of)] * np.float64(rb[p0] | rb[p1]))  # fmt: skip


@njit(cache=True, inline="always")
def _reached_gain(base, c, offset, pair, gain, reached):
    """Cell ``c``'s gain times 1 where a beam reaches it (``_walk_beams``' term), else 0."""
    u = _u(c)
    got = reached[_u(pair[u, 0])] | reached[_u(pair[u, 1])]
    return gain[_u(base + offset[u])] * np.float64(got)


@njit(cache=True, inline="always")
def _walk_expected(base, q0, q1, offset, parent, beams, value, survive):
    """The expected model's information of one pose's beams (trie nodes ``q0:q1``; a beam's
    first node's parent is the last survival slot, 1.0)."""
    total = 0.0
    for q in range(q0, q1):
        u = _u(q)
        j = _u(base + offset[u])
        o = value[0, j]
        before = survive[_u(parent[u])]
        s = before * (1.0 - o)
        total += beams[u] * (value[2, j] * o * before + value[1, j] * s)
        survive[u] = s
    return total


@njit(cache=True, inline="always")
def _lookup(x, value, j, keys, table, deterministic, hit, miss, lo_min, lo_max, threshold):
    """Cell values at log-odds ``x`` (any float dtype; computed in float64) into ``value[j]``:
    beliefs hold few distinct log-odds (unknown cells, free cells seen k times...), so a
    small table of the values met spares most cells their transcendental functions (the same
    numbers either way). For rarer calls; ``_fill_crop`` writes it out."""
    v = np.float64(x)
    slot = _slot(v)
    if keys[slot] != v:
        keys[slot] = v
        _fill(v, deterministic, hit, miss, lo_min, lo_max, threshold, table, slot)
    value[0, j] = table[slot, 0]
    value[1, j] = table[slot, 1]
    value[2, j] = table[slot, 2]


@njit(cache=True, inline="always")
def _slot(v):
    """The table slot of log-odds ``v`` (float64): Fibonacci hashing of its bits."""
    return (v.view(np.uint64) * _MIX) >> _SHIFT


@njit(cache=True)
def general_mi(*args):
    """MI of poses anywhere in their cells (see ``torch_explore.information``): every beam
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
    keys = np.full(_SLOTS, np.nan)
    table = np.zeros((_SLOTS, 3))
    t = rows[b]
    c0, r0, wc, hc = _crop_box(cells, b, half)
    size = hc * wc
    value = np.zeros((3, size))  # planes; past the map: all 0
    done = np.zeros(size, dtype=np.uint8)
    stamp = np.zeros(size, dtype=np.int32)
    new = np.empty(nr * 2 * num_k if deterministic else 0, dtype=np.int64)
    filled = size <= 4 * n * (2 * half + 1) ** 2
    if filled:  # poses close together: the crop at once
        _fill_crop(lo, t, c0, r0, wc, hc, value, keys, table, deterministic, hit, miss,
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
                uj = _u(j)  # (j is never negative: the crop holds every cell reached)
                if not filled and done[uj] == 0:  # (the test here: a call costs 3x the walk)
                    _cell(lo, t, row0 + sy * iy, col0 + sx * ix, h, w, j, done, value, keys,
                          table, deterministic, hit, miss, lo_min, lo_max, threshold)  # fmt: skip
                if deterministic:  # each cell once a pose, without a branch on it
                    first = stamp[uj] != i + 1
                    stamp[uj] = i + 1
                    new[_u(count)] = j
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
            total += value[0, _u(new[k])]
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
            _lookup(lo[t, rr, cc], value, j, keys, table, deterministic, hit, miss, lo_min,
                    lo_max, threshold)  # fmt: skip


@njit(cache=True)
def _matern(d, nu_code):
    """The Matérn correlation of a scaled distance (``nu_code`` 0, 1, 2: nu = 1/2, 3/2, 5/2)."""
    if nu_code == 0:
        return math.exp(-d)
    if nu_code == 1:
        s = math.sqrt(3.0) * d
        return (1.0 + s) * math.exp(-s)
    s = math.sqrt(5.0) * d
    return (1.0 + s + s * s / 3.0) * math.exp(-s)


@njit(cache=True, inline="always")
def _kernel(xa, xb, nu_code, lengthscale, outputscale, heading_lengthscale):
    """``matern_kernel`` of two feature rows: ``(x, y)`` or ``(x, y, cos theta, sin theta)``."""
    d = math.sqrt((xa[0] - xb[0]) ** 2 + (xa[1] - xb[1]) ** 2) / lengthscale
    k = outputscale * _matern(d, nu_code)
    if xa.shape[0] == 4:
        dh = math.sqrt((xa[2] - xb[2]) ** 2 + (xa[3] - xb[3]) ** 2) / heading_lengthscale
        k *= _matern(dh, nu_code)
    return k


@njit(cache=True)
def gp_fit(x, y, m, nu_code, lengthscale, outputscale, heading_lengthscale, noise, mean,
           chol, alpha):  # fmt: skip
    """The GP's Cholesky factor ``chol`` (`B x n x n`) and weights ``alpha`` (`B x n`) of
    samples ``x`` (`B x n x F` features), MI ``y`` and mask ``m`` (1.0 / 0.0), as
    ``GPSurrogate.fit`` computes them (jitter from ``1e-6 outputscale`` up, tenfold, where the
    factorisation fails). Returns False where even ``outputscale`` of jitter does not help."""
    ok = True
    for b in range(x.shape[0]):
        ok &= _gp_fit_item(b, x, y, m, nu_code, lengthscale, outputscale, heading_lengthscale,
                           noise, mean, chol, alpha)  # fmt: skip
    return ok


@njit(cache=True)
def _gp_fit_item(b, x, y, m, nu_code, lengthscale, outputscale, heading_lengthscale, noise,
                 mean, chol, alpha):  # fmt: skip
    """One item (b) of ``gp_fit``; False where its factorisation fails."""
    n = x.shape[1]
    kmat = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            k = _kernel(x[b, i], x[b, j], nu_code, lengthscale, outputscale,
                        heading_lengthscale) * m[b, i] * m[b, j]  # fmt: skip
            if i == j:  # observed samples: + noise; masked ones: an identity row
                k += noise * m[b, i] + (1.0 - m[b, i])
            kmat[i, j] = k
    jitter = 1e-6 * outputscale
    while not _cholesky(kmat, chol[b]):
        if jitter > outputscale:
            return False
        for i in range(n):
            kmat[i, i] += jitter
        jitter *= 10.0
    # alpha = K^-1 (y - mean) m by two triangular solves
    for i in range(n):
        s = (y[b, i] - mean) * m[b, i]
        for j in range(i):
            s -= chol[b, i, j] * alpha[b, j]
        alpha[b, i] = s / chol[b, i, i]
    for i in range(n - 1, -1, -1):
        s = alpha[b, i]
        for j in range(i + 1, n):
            s -= chol[b, j, i] * alpha[b, j]
        alpha[b, i] = s / chol[b, i, i]
    return True


@njit(cache=True)
def gp_space_values(*args):
    """The GP strategy's values over action spaces in one call (``regression_values``' with
    ``GPSurrogate``, bit for bit): the fit to samples ``x`` (`B x n x 2` positions, any float
    dtype), MI ``y`` (`B x n`, the output's dtype) and mask ``m`` (`B x n` bool) in float64,
    the posterior mean at the actions ``xs`` (`B x A x 2`) rounded to ``out``'s dtype, each
    sampled action ``index[b, i]`` (`B x n` int64) then given the sample's MI where it is
    not masked (in sample order, as ``scatter`` writes), and -inf where ``space_mask``
    (`B x A` bool) is False. Arguments ``(x, y, m, index, xs, space_mask, nu_code,
    lengthscale, outputscale, heading_lengthscale, noise, mean, out)``. Returns False where a
    factorisation fails even with jitter (``out`` then partly written)."""
    ok = True
    work = _gp_space_work(args[0], args[4])
    for b in range(args[0].shape[0]):
        ok &= _gp_space_item(b, *work, *args)
    return ok


@njit(cache=True, parallel=True)
def gp_space_values_parallel(*args):
    """``gp_space_values`` with its items in parallel (``prange``; large batches only)."""
    work = _gp_space_work(args[0], args[4])
    bf = args[0].shape[0]
    ok = np.zeros(bf, dtype=np.uint8)
    for b in prange(bf):
        ok[b] = _gp_space_item(b, *work, *args)
    return ok.all()


@njit(cache=True)
def _gp_space_work(x, xs):
    """``gp_space_values``' float64 workspaces: features, mask, MI, factor, weights, mean."""
    bf, n, na = x.shape[0], x.shape[1], xs.shape[1]
    return (np.empty((bf, n, 2)), np.empty((bf, n)), np.empty((bf, n)), np.zeros((bf, n, n)),
            np.zeros((bf, n)), np.empty((bf, na, 2)), np.empty((bf, na)))  # fmt: skip


@njit(cache=True)
def _gp_space_item(b, xf, mf, yf, chol, alpha, xsf, pred, x, y, m, index, xs, space_mask,
                   nu_code, lengthscale, outputscale, heading_lengthscale, noise, mean,
                   out):  # fmt: skip
    """One item (b) of ``gp_space_values``."""
    n, na = x.shape[1], xs.shape[1]
    for i in range(n):
        xf[b, i, 0], xf[b, i, 1] = np.float64(x[b, i, 0]), np.float64(x[b, i, 1])
        mf[b, i] = 1.0 if m[b, i] else 0.0
        yf[b, i] = np.float64(y[b, i])
    for a in range(na):
        xsf[b, a, 0], xsf[b, a, 1] = np.float64(xs[b, a, 0]), np.float64(xs[b, a, 1])
    if not _gp_fit_item(b, xf, yf, mf, nu_code, lengthscale, outputscale,
                        heading_lengthscale, noise, mean, chol, alpha):  # fmt: skip
        return False
    _gp_predict_item(b, xf, mf, chol, alpha, xsf, nu_code, lengthscale, outputscale,
                     heading_lengthscale, mean, False, pred, np.empty((0, 0)))  # fmt: skip
    for a in range(na):
        out[b, a] = pred[b, a]
    if na > 0:
        keep = np.empty(n, dtype=out.dtype)  # gathered before any is written
        for i in range(n):
            keep[i] = y[b, i] if m[b, i] else out[b, index[b, i]]
        for i in range(n):
            out[b, index[b, i]] = keep[i]
    for a in range(na):
        if not space_mask[b, a]:
            out[b, a] = -np.inf
    return True


@njit(cache=True)
def _cholesky(a, out):
    """Lower Cholesky factor of ``a`` into ``out``; False if ``a`` is not positive definite."""
    n = a.shape[0]
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= out[j, k] * out[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        out[j, j] = d
        for i in range(j + 1, n):
            t = a[i, j]
            for k in range(j):
                t -= out[i, k] * out[j, k]
            out[i, j] = t / d
        for i in range(j):
            out[i, j] = 0.0
    return True


@njit(cache=True)
def gp_predict(*args):
    """``GPSurrogate.predict`` of queries ``xs`` (`B x q x F`): the posterior mean into
    ``out_mean`` and, with ``variance``, the latent variance (clamped at 0) into ``out_var``."""
    for b in range(args[0].shape[0]):
        _gp_predict_item(b, *args)


@njit(cache=True, parallel=True)
def gp_predict_parallel(*args):
    """``gp_predict`` with its items in parallel (``prange``; large batches only)."""
    for b in prange(args[0].shape[0]):
        _gp_predict_item(b, *args)


@njit(cache=True)
def gp_fit_predict(x, y, m, xs, nu_code, lengthscale, outputscale, heading_lengthscale, noise,
                   mean, chol, alpha, out):  # fmt: skip
    """``gp_fit`` then ``gp_predict``'s posterior mean at ``xs`` (`B x q x F`) into ``out``
    (`B x q`), in one call: the values of the two calls. Returns ``gp_fit``'s flag (nothing
    predicted where it is False)."""
    ok = gp_fit(x, y, m, nu_code, lengthscale, outputscale, heading_lengthscale, noise, mean,
                chol, alpha)  # fmt: skip
    var = np.empty((0, 0))
    if ok:
        for b in range(x.shape[0]):
            _gp_predict_item(b, x, m, chol, alpha, xs, nu_code, lengthscale, outputscale,
                             heading_lengthscale, mean, False, out, var)  # fmt: skip
    return ok


@njit(cache=True, parallel=True)
def gp_fit_predict_parallel(x, y, m, xs, nu_code, lengthscale, outputscale,
                            heading_lengthscale, noise, mean, chol, alpha, out):  # fmt: skip
    """``gp_fit_predict`` with the predictions' items in parallel (``prange``)."""
    ok = gp_fit(x, y, m, nu_code, lengthscale, outputscale, heading_lengthscale, noise, mean,
                chol, alpha)  # fmt: skip
    var = np.empty((0, 0))
    if ok:
        for b in prange(x.shape[0]):
            _gp_predict_item(b, x, m, chol, alpha, xs, nu_code, lengthscale, outputscale,
                             heading_lengthscale, mean, False, out, var)  # fmt: skip
    return ok


#: ``exp``'s range reduction: 1 / ln 2, ln 2 in two parts (the high part's trailing zeros make
#: ``k * _LN2_HI`` exact), and 1.5 * 2^52, whose addition rounds to an integer in the low bits.
_INV_LN2 = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_ROUND = 6755399441055744.0


@njit(cache=True)
def _exp_nonpositive(x):
    """``exp(x)`` for ``x <= 0`` within 1 ulp of libm's (equal in ~90 % of inputs, tested),
    without a call or a branch, so that loops over it vectorise (libm's scalar ``exp`` was
    ~80 % of a GP prediction): ``2^k e^r``, ``|r| <= ln 2 / 2``, e^r by its Taylor series to
    degree 13 (truncation below 5e-18); 0 below -708 (where libm's result is subnormal)."""
    kd = x * _INV_LN2 + _ROUND
    k = kd - _ROUND
    r = (x - k * _LN2_HI) - k * _LN2_LO
    p = 1.0 + r * (1.0 + r * (1.0 / 2 + r * (1.0 / 6 + r * (1.0 / 24 + r * (1.0 / 120 + r * (
        1.0 / 720 + r * (1.0 / 5040 + r * (1.0 / 40320 + r * (1.0 / 362880 + r * (
        1.0 / 3628800 + r * (1.0 / 39916800 + r * (1.0 / 479001600 + r * (
        1.0 / 6227020800)))))))))))))  # fmt: skip
    scale = (np.float64(kd).view(np.int64) + np.int64(1023)) << np.int64(52)
    v = p * np.int64(scale).view(np.float64)
    return v if x >= -708.0 else (0.0 if x < -708.0 else x)  # (NaN stays NaN)


@njit(cache=True)
def _matern_row(d, nu_code, out):
    """``out[a] = matern(d[a])`` (``_matern``'s expressions with ``_exp_nonpositive``), one
    loop per ``nu`` so that each vectorises."""
    if nu_code == 0:
        for a in range(d.shape[0]):
            out[a] = _exp_nonpositive(-d[a])
    elif nu_code == 1:
        c = math.sqrt(3.0)
        for a in range(d.shape[0]):
            s = c * d[a]
            out[a] = (1.0 + s) * _exp_nonpositive(-s)
    else:
        c = math.sqrt(5.0)
        for a in range(d.shape[0]):
            s = c * d[a]
            out[a] = (1.0 + s + s * s / 3.0) * _exp_nonpositive(-s)


#: Queries a GP prediction item handles at once (its workspace is ``n`` kernel values per
#: query: bounded for any action space).
_QUERY_BLOCK = 512


@njit(cache=True)
def _gp_predict_item(b, x, m, chol, alpha, xs, nu_code, lengthscale, outputscale,
                     heading_lengthscale, mean, variance, out_mean, out_var):  # fmt: skip
    """One item (b) of ``gp_predict``: for each block of queries, the kernel values
    ``k(x_i, xs_a) m_i`` of each input ``i`` against the block's queries at once (loops over
    queries, which vectorise), the mean summed over the inputs in order, the variance by
    forward substitution per query."""
    n, q, f = x.shape[1], xs.shape[1], x.shape[2]
    nb = max(1, min(q, _QUERY_BLOCK))  # (no query: no block)
    ks = np.empty((n, nb))
    d, k, mu = np.empty(nb), np.empty(nb), np.empty(nb)
    # the queries' columns, contiguous (loads that vectorise)
    qx, qy = np.empty(nb), np.empty(nb)
    qc, qs = np.empty(nb if f == 4 else 0), np.empty(nb if f == 4 else 0)
    v = np.empty(n)
    for a0 in range(0, q, nb):
        na = min(nb, q - a0)
        for a in range(na):
            qx[a], qy[a] = xs[b, a0 + a, 0], xs[b, a0 + a, 1]
            if f == 4:
                qc[a], qs[a] = xs[b, a0 + a, 2], xs[b, a0 + a, 3]
            mu[a] = 0.0
        for i in range(n):
            x0, x1 = x[b, i, 0], x[b, i, 1]
            for a in range(na):
                d[a] = math.sqrt((x0 - qx[a]) ** 2 + (x1 - qy[a]) ** 2) / lengthscale
            _matern_row(d[:na], nu_code, k)
            for a in range(na):
                ks[i, a] = outputscale * k[a]
            if f == 4:
                x2, x3 = x[b, i, 2], x[b, i, 3]
                for a in range(na):
                    d[a] = (math.sqrt((x2 - qc[a]) ** 2 + (x3 - qs[a]) ** 2)
                            / heading_lengthscale)  # fmt: skip
                _matern_row(d[:na], nu_code, k)
                for a in range(na):
                    ks[i, a] *= k[a]
            mi, wi = m[b, i], alpha[b, i]
            for a in range(na):
                ks[i, a] *= mi
                mu[a] += ks[i, a] * wi
        for a in range(na):
            out_mean[b, a0 + a] = mean + mu[a]
        if variance:
            for a in range(na):
                # v = L^-1 ks[:, a]
                ss = 0.0
                for i in range(n):
                    s = ks[i, a]
                    for j in range(i):
                        s -= chol[b, i, j] * v[j]
                    v[i] = s / chol[b, i, i]
                    ss += v[i] * v[i]
                out_var[b, a0 + a] = max(outputscale - ss, 0.0)


@njit(cache=True)
def true_scans(*args):
    """Cell-centred scans of true maps integrated into beliefs in place (the values of
    ``observe_true_scans``; the belief update bit for bit).

    Along each beam of the pose's stencil (its cells in beam order, ``StencilTries``) the
    cells up to and including the first occupied one of ``occupied[maps[i]]`` are observed
    (free before it, occupied there), each once per scan; belief ``lo[trials[i]]`` gets the
    log-odds increment, clamped, in its own dtype (``hit``, ``miss`` and the clamps are given
    in it). ``drop[i]``: the entropy drop (the entropies of the dtype's values evaluated in
    float64, summed in float64); ``gained[i]``: cells of ``observable[observable_index[i]]``
    that left the unknown band ``|l| < known`` (no ``observable`` masks, `0 x H x W`: 0).
    With ``flag_rows`` (`n x q` int64 rows of the `F x H x W` bool ``flags``), each observable
    cell a scan observes is flagged in the scan's rows, ``flag_new[i]`` counting those it
    newly flags (the rows of different scans differ: the parallel variant writes them at
    once). The scans' cells are those of ``poses`` (`n x 2|3`, metres, as ``world_to_cell``
    rounds them in their dtype; ``geo``: the origin, ``1 / resolution`` and the centre
    tolerance). With a ``path`` (`B` float64; empty: none), trial ``trials[i]``'s bookkeeping
    follows its scan: ``entropy`` (`B` float64) less the drop, ``covered`` (`B` int64) plus
    the cells gained, ``path`` plus the step from ``pose_state`` (`B x D`) to the pose (its
    2-norm rounded as torch's), and the pose written into ``pose_state`` (the trials distinct).
    Returns False, writing nothing, where a pose is not at its cell's centre.
    """
    if not _all_centred(args[4], args[5]):
        return False
    for i in range(args[2].shape[0]):
        _true_scans_item(i, *args)
    return True


@njit(cache=True, parallel=True)
def true_scans_parallel(*args):
    """``true_scans`` with its items in parallel (``prange``; large batches only)."""
    if not _all_centred(args[4], args[5]):
        return False
    for i in prange(args[2].shape[0]):
        _true_scans_item(i, *args)
    return True


@njit(cache=True)
def _true_scans_item(i, lo, occupied, trials, maps, poses, geo, which, cell_row, cell_col,
                     cell_start, word_cell, word_mask, word_reset, word_start, cell_pair,
                     extra_cell, extra_entry, extra_start, half, word_window, hit, miss,
                     lo_min, lo_max, observable, observable_index, known, flags, flag_rows,
                     drop, gained, flag_new, pose_state, path, entropy, covered):  # fmt: skip
    """One item (i) of ``true_scans``: the pose's own cell (occupied, it ends every beam),
    then the beams' cells reached in the true map (``_beams_reached`` on the scan's window
    of it; past the map a cell is not observed and does not block), observed in beam order.
    (The update is written out in the loop: a helper called per cell, with arrays among its
    arguments, costs ~3x the update in reference counting.)"""
    h, w = lo.shape[1], lo.shape[2]
    ww = 2 * half + 1
    keys = np.full((2, _SLOTS), np.nan)
    gains = np.zeros((2, _SLOTS))
    t, mp, g, ob = trials[i], maps[i], which[i], observable_index[i]
    gx, gy = _grid_xy(poses, i, geo)
    row, col = np.int64(np.floor(gy)), np.int64(np.floor(gx))
    c0, c1 = cell_start[g], cell_start[g + 1]
    reached = np.empty(word_cell.shape[0], dtype=np.uint8)
    if occupied[mp, row, col]:
        c1 = c0  # the own cell only
    else:
        e0, e1 = word_start[g], word_start[g + 1]
        blocks = np.zeros(ww * ww, dtype=np.uint8)  # the scan's window; past the map: 0
        for y in range(max(0, half - row), min(ww, h - row + half)):
            for x in range(max(0, half - col), min(ww, w - col + half)):
                blocks[_u(y * ww + x)] = occupied[_u(mp), _u(row - half + y),
                                                   _u(col - half + x)]  # fmt: skip
        _beams_reached(e0, e1, extra_start[g], extra_start[g + 1], word_mask, word_reset,
                       word_window, cell_pair, extra_cell, extra_entry, blocks, 0,
                       reached)  # fmt: skip
    total = 0.0
    count = 0
    counting = observable.shape[0] > 0
    nq = flag_rows.shape[1]
    ut, ump, uob = _u(t), _u(mp), _u(ob)  # (unsigned indices: see _u)
    for c in range(c0 - 1, c1):  # the own cell first
        if c < c0:
            rr, cc = row, col
        else:
            uc = _u(c)
            if not (reached[_u(cell_pair[uc, 0])] | reached[_u(cell_pair[uc, 1])]):
                continue
            rr, cc = row + cell_row[uc], col + cell_col[uc]
            if not (0 <= rr < h and 0 <= cc < w):
                continue
        ur, ucc = _u(rr), _u(cc)
        stops = occupied[ump, ur, ucc]
        old = lo[ut, ur, ucc]
        new = min(max(old + (hit if stops else miss), lo_min), lo_max)
        lo[ut, ur, ucc] = new
        # the entropy drop depends on the old value and the code only: a small table of
        # those met spares most cells their transcendental functions
        v = np.float64(old)
        code = 1 if stops else 0
        slot = _slot(v)
        if keys[code, slot] != v:
            keys[code, slot] = v
            gains[code, slot] = _entropy(v) - _entropy(np.float64(new))
        total += gains[code, slot]
        if counting and observable[uob, ur, ucc]:
            count += (1 if abs(new) >= known else 0) - (1 if abs(old) >= known else 0)
            for q in range(nq):
                f = _u(flag_rows[i, q])
                if not flags[f, ur, ucc]:
                    flags[f, ur, ucc] = True
                    flag_new[i, q] += 1
    drop[i] = total
    gained[i] = count
    if path.shape[0] > 0:  # the trial's bookkeeping (TrialState.move's values bit for bit)
        entropy[t] = entropy[t] - total
        covered[t] += count
        dx = np.float64(poses[i, 0]) - np.float64(pose_state[t, 0])
        dy = np.float64(poses[i, 1]) - np.float64(pose_state[t, 1])
        path[t] += np.sqrt(_fma(dy, dy, dx * dx))  # torch's 2-norm of the step
        for k in range(pose_state.shape[1]):
            pose_state[t, k] = poses[i, k]


@njit(cache=True)
def pair_norms(xy, out):
    """``out[i] = sqrt(fma(y, y, x * x))`` of `n x 2` ``xy`` in its dtype: the rounding the
    kernels give torch's 2-norm over a last dimension of 2 (``torch_explore.fused`` checks
    once per process that torch rounds so, see ``norm_rounding_matches``)."""
    for i in range(xy.shape[0]):
        x, y = xy[i, 0], xy[i, 1]
        out[i] = np.sqrt(_fma(y, y, x * x))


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
def ray_march(poses, maps, layout, geo, clearance, beam_f, beam_i, need_table, need_value,
              max_range, jumps, out):  # fmt: skip
    """Ranges of ``RayCaster`` (see ``torch_explore.sensing.raycaster``): each beam jumps
    through the free rectangles of the clearance tables, every jump ending on a true boundary
    crossing computed with the eager lockstep's expressions in the poses' dtype, so the ranges
    equal the eager caster's (and ``cast_rays``'), bit for bit. Arguments as in
    ``_ray_march_item``."""
    centred = _all_centred(poses, geo)
    for p in range(poses.shape[0]):
        _ray_march_item(p, poses, maps, layout, geo, centred, clearance, beam_f, beam_i,
                        need_table, need_value, max_range, jumps, out)  # fmt: skip


@njit(cache=True, parallel=True)
def ray_march_parallel(poses, maps, layout, geo, clearance, beam_f, beam_i, need_table,
                       need_value, max_range, jumps, out):  # fmt: skip
    """``ray_march`` with its poses in parallel (``prange``; large batches only)."""
    centred = _all_centred(poses, geo)
    for p in prange(poses.shape[0]):
        _ray_march_item(p, poses, maps, layout, geo, centred, clearance, beam_f, beam_i,
                        need_table, need_value, max_range, jumps, out)  # fmt: skip


@njit(cache=True, inline="always")
def _grid_xy(poses, p, geo):
    """Pose ``p``'s grid coordinates, as ``grid_coordinates`` rounds them in its dtype."""
    dt = poses.dtype.type
    inv = dt(geo[2])
    return (poses[p, 0] - dt(geo[0])) * inv, (poses[p, 1] - dt(geo[1])) * inv


@njit(cache=True)
def _all_centred(poses, geo):
    """Whether every pose lies within ``geo[3]`` cells of its cell's centre on both axes
    (``torch_explore._geometry.is_centred``)."""
    half = poses.dtype.type(0.5)
    worst = 0.0
    for p in range(poses.shape[0]):
        gx, gy = _grid_xy(poses, p, geo)
        worst = max(worst, abs(gx - np.floor(gx) - half), abs(gy - np.floor(gy) - half))
    return poses.shape[0] > 0 and worst <= geo[3]


@njit(cache=True)
def _ray_march_item(p, poses, maps, layout, geo, centred, clearance, beam_f, beam_i,
                    need_table, need_value, max_range, jumps, out):  # fmt: skip
    """Pose ``p`` of ``ray_march``. ``poses`` (`P x 2`, metres) against map ``maps[p]``;
    ``layout``: the tables' padding ``K``, padded width, cells per map and tables per cell;
    ``geo``: the origin, ``1 / resolution`` and the centre tolerance; ``centred``: every pose
    is evaluated at its cell's exact centre (as every caster does when all of them are near
    it); ``clearance`` the flat cell-major tables (uint8),
    ``beam_f`` (`R x 6`: metres per cell on x and y and their reciprocals, the signs of the
    first boundary ahead on x and y; the float dtype of the poses) and ``beam_i`` (`R x 5`:
    flat steps of a column and a row, the beam's table, the rectangle's side per unit of
    clearance on x and y), at most ``jumps`` jumps; ``out[p]`` (`R`) gets the ranges. A sector
    of consecutive beams (`S x U` ``need_table`` / ``need_value``, as the eager caster's) whose
    pose's cell has at least the values that end all its beams in their first jump returns
    ``max_range`` without marching, as in the eager caster.

    The eager lockstep's crossing counts ``n``, sides ``max(mul (v - 1), 1) + n - 1`` and cell
    indices are small integers, exact in either dtype, so they are integers here; only the
    crossing distances ``(k + first) dl`` and the comparisons with them are floats, rounded as
    the eager caster rounds them. The count on the axis that does not make the jump is
    estimated from ``t`` (any estimate within half a crossing of the truth works) and
    settled by the exact comparison of crossing ``j`` with ``t``, as the eager caster does."""
    zero = out.dtype.type(0.0)
    limit = out.dtype.type(max_range)
    last = clearance.shape[0] - 1
    gx, gy = _grid_xy(poses, p, geo)
    c0, r0 = np.floor(gx), np.floor(gy)
    if centred:
        gx, gy = c0 + out.dtype.type(0.5), r0 + out.dtype.type(0.5)
    k = layout[0]
    b = (maps[p] * layout[2] + (np.int64(r0) + k) * layout[1] + np.int64(c0) + k) * layout[3]
    if clearance[b] == 0:  # a pose in a blocking cell sees 0 on every beam
        for r in range(out.shape[1]):
            out[p, r] = zero
        return
    fx, fy = gx - c0, gy - r0
    one = out.dtype.type(1.0)
    group = out.shape[1] // need_table.shape[0]
    for s in range(need_table.shape[0]):
        short = False  # some beam of the sector may stop before max_range
        for u in range(need_table.shape[1]):
            short = short or clearance[b + need_table[s, u]] < need_value[s, u]
        for r in range(s * group, (s + 1) * group):
            out[p, r] = _march(r, b, fx, fy, one, zero, limit, last, clearance, beam_f, beam_i,
                               jumps) if short else limit  # fmt: skip


@njit(cache=True, inline="always")
def _march(r, b, fx, fy, one, zero, limit, last, clearance, beam_f, beam_i, jumps):
    """The range of beam ``r`` from the pose in table cell ``b`` at offset ``(fx, fy)``."""
    dl_x, dl_y, inv_x, inv_y = beam_f[r, 0], beam_f[r, 1], beam_f[r, 2], beam_f[r, 3]
    # the first boundary ahead: 1 - f ahead of a positive direction, f of a negative one,
    # 1 along an axis the beam is parallel to (as the eager bias + sign * f rounds)
    sx, sy = beam_f[r, 4], beam_f[r, 5]
    first_x = one - fx if sx > zero else (fx if sx < zero else one)
    first_y = one - fy if sy > zero else (fy if sy < zero else one)
    step_x, step_y, mul_x, mul_y = beam_i[r, 0], beam_i[r, 1], beam_i[r, 3], beam_i[r, 4]
    start = b + beam_i[r, 2]
    v = np.int64(clearance[start])
    nx, ny = 0, 0
    for _ in range(jumps):
        # the crossing that leaves the free rectangle, as RayCaster._jump computes it
        kx = max(mul_x * (v - 1), 1) + nx - 1
        ky = max(mul_y * (v - 1), 1) + ny - 1
        tx = (beam_f.dtype.type(kx) + first_x) * dl_x
        ty = (beam_f.dtype.type(ky) + first_y) * dl_y
        t = min(tx, ty)
        if not t < limit:
            return limit
        if tx <= ty:
            nx = kx + 1
            if tx == ty:
                ny = ky + 1
            else:
                jy = max(np.int64(t * inv_y - first_y + 0.5), 0)
                ny = jy + (1 if (first_y + beam_f.dtype.type(jy)) * dl_y <= t else 0)
        else:
            ny = ky + 1
            jx = max(np.int64(t * inv_x - first_x + 0.5), 0)
            nx = jx + (1 if (first_x + beam_f.dtype.type(jx)) * dl_x <= t else 0)
        v = np.int64(clearance[min(max(start + step_x * nx + step_y * ny, 0), last)])
        if v == 0:  # it enters a blocking cell
            return t
    return limit


@njit(cache=True)
def sample_nearest(*args):
    """``sample_actions``' snapping of Sobol points to actions (2-D spaces): point ``i`` of
    item ``b`` lies at ``robot[b] + r[b, i] (cos_t, sin_t)[b, i]`` (`Bf x n`, the poses' dtype)
    and takes the nearest valid action of ``pos`` (`Bf x A x 2`, ``mask`` `Bf x A`) not taken
    by an earlier point (each its nearest when those are all distinct, the first minimum as
    ``argmin``); an item with ``n`` valid actions or fewer takes all of them in space order.
    Writes ``index`` and ``sample_mask`` (`Bf x n`), ``exhausted`` (`Bf`) and ``positions``
    (`Bf x n x 2`). The squared distances ``dx * dx + dy * dy`` are rounded in the dtype as
    the eager path rounds them, so the choices are the same. Arguments ``(r, cos_t, sin_t,
    robot, pos, mask, index, sample_mask, exhausted, positions)``."""
    for b in range(args[0].shape[0]):
        _sample_nearest_item(b, *args)


@njit(cache=True, parallel=True)
def sample_nearest_parallel(*args):
    """``sample_nearest`` with its items in parallel (``prange``; large batches only)."""
    for b in prange(args[0].shape[0]):
        _sample_nearest_item(b, *args)


@njit(cache=True)
def _sample_nearest_item(b, r, cos_t, sin_t, robot, pos, mask, index, sample_mask, exhausted,
                         positions):  # fmt: skip
    """One item (b) of ``sample_nearest``."""
    n = r.shape[1]
    na = pos.shape[1]
    k = min(n, na)
    taken = np.zeros(na, dtype=np.uint8)
    count = 0
    for j in range(na):
        count += 1 if mask[b, j] else 0
    exhausted[b] = count <= n
    if exhausted[b]:
        for i in range(k):
            index[b, i] = i
    else:
        clash = False
        for i in range(k):
            index[b, i] = _nearest(b, i, r, cos_t, sin_t, robot, pos, mask, taken, False)
            for e in range(i):
                clash = clash or index[b, e] == index[b, i]
        if clash:  # the sequential greedy, in draw order
            for i in range(k):
                index[b, i] = _nearest(b, i, r, cos_t, sin_t, robot, pos, mask, taken, True)
                taken[index[b, i]] = 1
    for i in range(n):
        sample_mask[b, i] = i < min(count, k)
        if not sample_mask[b, i]:
            index[b, i] = 0
        positions[b, i, 0] = pos[b, index[b, i], 0]
        positions[b, i, 1] = pos[b, index[b, i], 1]


@njit(cache=True, inline="always")
def _nearest(b, i, r, cos_t, sin_t, robot, pos, mask, taken, greedy):
    """The first valid (and, ``greedy``, not taken) action nearest to point ``i`` of item ``b``
    (0 where none is)."""
    tx = robot[b, 0] + r[b, i] * cos_t[b, i]
    ty = robot[b, 1] + r[b, i] * sin_t[b, i]
    best = np.inf
    at = 0
    for j in range(pos.shape[1]):
        if mask[b, j] and not (greedy and taken[j]):
            dx = tx - pos[b, j, 0]
            dy = ty - pos[b, j, 1]
            d2 = dx * dx + dy * dy
            if d2 < best:
                best, at = d2, j
    return at


#: MT19937's constants (the engine of torch's CPU generator).
_MT_N, _MT_M = 624, 397
_MT_MATRIX_A = np.uint64(0x9908B0DF)
_MT_UPPER = np.uint64(0x80000000)
_MT_LOWER = np.uint64(0x7FFFFFFF)
_U32 = np.uint64(0xFFFFFFFF)


@njit(cache=True, inline="always")
def _mt_twist(mt):
    """MT19937's next state, in place (``mt`` `624` uint64 holding 32-bit words)."""
    one, zero = np.uint64(1), np.uint64(0)
    for k in range(_MT_N - _MT_M):
        y = (mt[k] & _MT_UPPER) | (mt[k + 1] & _MT_LOWER)
        mt[k] = mt[k + _MT_M] ^ (y >> one) ^ (_MT_MATRIX_A if y & one else zero)
    for k in range(_MT_N - _MT_M, _MT_N - 1):
        y = (mt[k] & _MT_UPPER) | (mt[k + 1] & _MT_LOWER)
        mt[k] = mt[_u(k + _MT_M - _MT_N)] ^ (y >> one) ^ (_MT_MATRIX_A if y & one else zero)
    y = (mt[_MT_N - 1] & _MT_UPPER) | (mt[0] & _MT_LOWER)
    mt[_MT_N - 1] = mt[_MT_M - 1] ^ (y >> one) ^ (_MT_MATRIX_A if y & one else zero)


@njit(cache=True)
def sobol_random_bits(*args):
    """The random bits ``SobolEngine(2, scramble=True, seed)`` draws, per seed (`B` int64 in
    ``[0, 2^63)``): a CPU ``torch.Generator`` seeded with it is MT19937 from the seed's low
    32 bits, and ``torch.randint(2, ..., out=x)`` writes the low bit of one 32-bit output per
    element of ``x`` in memory order: the shift's `2 x 1 x J` bits into ``shift[b]``, then the
    scrambling matrices' `2 x J x J` into ``scramble[b]`` (float32, as the eager path draws
    them; ``actions`` checks once per process that torch's generator gives the same bits).
    Arguments ``(seeds, shift, scramble)``."""
    for b in range(args[0].shape[0]):
        _sobol_random_bits_item(b, *args)


@njit(cache=True)
def _sobol_random_bits_item(b, seeds, shift, scramble):
    """One item (b) of ``sobol_random_bits``."""
    mt = np.empty(_MT_N, dtype=np.uint64)
    nshift, nscr = shift[0].size, scramble[0].size
    mt[0] = np.uint64(seeds[b]) & _U32
    for j in range(1, _MT_N):
        prev = mt[j - 1]
        mt[j] = (np.uint64(1812433253) * (prev ^ (prev >> np.uint64(30)))
                 + np.uint64(j)) & _U32  # fmt: skip
    flat_shift = shift[b].reshape(nshift)
    flat_scr = scramble[b].reshape(nscr)
    bits = np.empty(nshift + nscr, dtype=np.float32)
    k = 0
    while k < bits.shape[0]:  # a state's outputs tempered at once (a loop that vectorises)
        _mt_twist(mt)
        m = min(_MT_N, bits.shape[0] - k)
        for j in range(m):
            y = mt[j]
            y ^= y >> np.uint64(11)
            y ^= (y << np.uint64(7)) & np.uint64(0x9D2C5680)
            y ^= (y << np.uint64(15)) & np.uint64(0xEFC60000)
            y ^= y >> np.uint64(18)
            bits[_u(k + j)] = np.float32(y & np.uint64(1))
        k += m
    for j in range(nshift):
        flat_shift[j] = bits[j]
    for j in range(nscr):
        flat_scr[j] = bits[nshift + j]


@njit(cache=True)
def sobol_points(shift, scramble, counts, first_single, out):
    """``SobolEngine(2, scramble=True, seed).draw(n)`` per item from the engine's random bits
    (``shift`` `B x 2 x 1 x J` and ``scramble`` `B x 2 x J x J`, drawn by torch's generator
    as the engine draws them) and ``counts`` (`2 x n x J`, the direction numbers' bits summed
    over the set bits of gray(i)): bit ``J-1-p`` of a coordinate is the parity of row ``p`` of
    the lower unitriangular scrambling matrix against the counts, plus the shift's bit; the
    coordinate is their sum over ``2^(-1-p)`` (exact in float64). The first point goes through
    float32 where ``first_single`` (as the engine's does at the default dtype). Into ``out``
    (`B x n x 2`, the caller's dtype), the values of ``actions._sobol_points``.

    The parities are bit masks: ``c_p = counts_p + shift + sum_{q<p} counts_q S_pq`` is odd
    where ``counts_p``, the shift's bit and the popcount of (the counts' odd bits AND row
    ``p``'s bits) have an odd sum; the coordinate adds distinct powers of 2 (exact in any
    order)."""
    nb, nbit = scramble.shape[0], scramble.shape[2]
    n = counts.shape[1]
    odd = np.zeros((2, n), dtype=np.int64)  # bit q: counts[d, i, q] is odd
    for d in range(2):
        for i in range(n):
            for q in range(nbit):
                if np.int64(counts[d, i, q]) % 2 == 1:
                    odd[d, i] |= np.int64(1) << q
    weight = np.empty(nbit)
    for p in range(nbit):
        weight[p] = 2.0 ** (-1 - p)
    rows = np.zeros(nbit, dtype=np.int64)  # bit q < p of row p of the scrambling matrix
    for b in range(nb):
        for d in range(2):
            for p in range(nbit):
                m = np.int64(0)
                for q in range(p):
                    if scramble[b, d, p, q] != 0:
                        m |= np.int64(1) << q
                rows[p] = m
            for i in range(n):
                val = 0.0
                o = odd[d, i]
                for p in range(nbit):
                    x = o & rows[p]
                    x ^= x >> 32
                    x ^= x >> 16
                    x ^= x >> 8
                    x ^= x >> 4
                    x ^= x >> 2
                    x ^= x >> 1
                    bit = (x + (o >> p) + np.int64(shift[b, d, 0, _u(nbit - 1 - p)])) & 1
                    if bit == 1:
                        val += weight[p]
                if i == 0 and first_single:
                    val = np.float64(np.float32(val))
                out[b, i, d] = val


@njit(cache=True)
def sobol_draw(seeds, counts, first_single, out):
    """``SobolEngine(2, scramble=True, seed).draw(n)`` per seed (`B` int64) in one call: the
    engine's random bits (``sobol_random_bits``), then its points (``sobol_points``, with
    ``counts`` and ``first_single`` as there) into ``out`` (`B x n x 2`, the caller's dtype)."""
    nbit = counts.shape[2]
    nb = seeds.shape[0]
    shift = np.empty((nb, 2, 1, nbit), dtype=np.float32)
    scramble = np.empty((nb, 2, nbit, nbit), dtype=np.float32)
    for b in range(nb):
        _sobol_random_bits_item(b, seeds, shift, scramble)
    sobol_points(shift, scramble, counts, first_single, out)


@njit(cache=True, parallel=True)
def sobol_draw_parallel(seeds, counts, first_single, out):
    """``sobol_draw`` with the seeds' random bits drawn in parallel (``prange``)."""
    nbit = counts.shape[2]
    nb = seeds.shape[0]
    shift = np.empty((nb, 2, 1, nbit), dtype=np.float32)
    scramble = np.empty((nb, 2, nbit, nbit), dtype=np.float32)
    for b in prange(nb):
        _sobol_random_bits_item(b, seeds, shift, scramble)
    sobol_points(shift, scramble, counts, first_single, out)


@njit(cache=True)
def sobol_polar(seeds, counts, first_single, two_pi, out):
    """``sobol_draw``'s points as ``sample_actions`` maps them onto a disc, in planes: into
    ``out`` (`2 x B x n`, the caller's dtype) the radial coordinate ``u0`` and the angle
    ``two_pi * u1`` (``two_pi`` a scalar of ``out``'s dtype: the product torch forms for
    ``2 pi * u1``). The square root and the cosines stay torch's (its vectorised ones round
    differently from libm's); contiguous planes spare them two strided slices."""
    nb, n = seeds.shape[0], counts.shape[1]
    points = np.empty((nb, n, 2), dtype=out.dtype)
    sobol_draw(seeds, counts, first_single, points)
    _polar_planes(points, two_pi, out)


@njit(cache=True)
def sobol_polar_parallel(seeds, counts, first_single, two_pi, out):
    """``sobol_polar`` with the seeds' random bits drawn in parallel (by
    ``sobol_draw_parallel``'s ``prange``; no loop of its own to parallelise)."""
    nb, n = seeds.shape[0], counts.shape[1]
    points = np.empty((nb, n, 2), dtype=out.dtype)
    sobol_draw_parallel(seeds, counts, first_single, points)
    _polar_planes(points, two_pi, out)


@njit(cache=True)
def _polar_planes(points, two_pi, out):
    """``out[0] = points[..., 0]``, ``out[1] = two_pi * points[..., 1]`` (in their dtype)."""
    for b in range(points.shape[0]):
        for i in range(points.shape[1]):
            out[0, b, i] = points[b, i, 0]
            out[1, b, i] = two_pi * points[b, i, 1]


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


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's ``fma``): the rounding of torch's vectorised
    2-norm over a last dimension of 2, ``sqrt(fma(y, y, x * x))``."""
    sig = a(a, b, c)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@njit(cache=True)
def centred_action_space(*args):
    """The action space of robots at their cells' centres (``actions.action_space_unchecked``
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
    if not _all_centred(args[1], args[2]):
        return -1
    most = 0
    for b in range(args[0].shape[0]):
        most = max(most, _centred_action_space_item(b, *args))
    return most


@njit(cache=True, parallel=True)
def centred_action_space_parallel(*args):
    """``centred_action_space`` with its items in parallel (``prange``; large batches only)."""
    if not _all_centred(args[1], args[2]):
        return -1
    nb = args[0].shape[0]
    counts = np.zeros(nb, dtype=np.int64)
    for b in prange(nb):
        counts[b] = _centred_action_space_item(b, *args)
    return counts.max() if nb else 0


@njit(cache=True, inline="always")
def _free(lo, b, r, c, free_below):
    """Cell ``(r, c)`` of map ``b`` lies in the map and is believed free."""
    return 0 <= r < lo.shape[1] and 0 <= c < lo.shape[2] and lo[_u(b), _u(r), _u(c)] < free_below


@njit(cache=True)
def _centred_action_space_item(b, lo, robot, geo, off, path, on_seg, m, free_below, bound, rc,
                               mask, cells, positions):  # fmt: skip
    """One item (b) of ``centred_action_space``; returns its number of actions."""
    dt = positions.dtype.type
    gx, gy = _grid_xy(robot, b, geo)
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
        if not np.sqrt(_fma(dy, dy, dx * dx)) <= lim or not _free(lo, b, r, c, below):
            continue
        clear = True
        p = 0
        while clear and p < path.shape[1]:
            if on_seg[a, p]:
                q = _u(path[a, p])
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


@njit(cache=True)
def svr_dual(*args):
    """``models.svr.solve_svr_dual``'s primal-dual interior-point method, item by item: the
    same scaling, Newton systems (solved by Gaussian elimination with partial pivoting), step
    rule and stopping test (checked every fifth iteration, per item: an item stops when it
    has converged, where the batched eager loop runs until all have), and the same guard (an
    item whose step is not finite keeps its iterate)."""
    for b in range(args[0].shape[0]):
        _svr_dual_item(b, *args)


@njit(cache=True, parallel=True)
def svr_dual_parallel(*args):
    """``svr_dual`` with its items in parallel (``prange``; large batches only)."""
    for b in prange(args[0].shape[0]):
        _svr_dual_item(b, *args)


@njit(cache=True)
def _max_step(v, dv):
    """The largest step ``s`` with ``v + s dv >= 0`` (inf where no component decreases)."""
    best = np.inf
    for i in range(v.shape[0]):
        if dv[i] < 0.0:
            best = min(best, -v[i] / dv[i])
    return best


@njit(cache=True)
def _svr_dual_item(b, kmat, y, m, C, epsilon, iterations, tol, beta, bias):
    """Item ``b`` of ``svr_dual``: ``kmat`` `B x n x n`, ``y`` and ``m`` (1.0 / 0.0) `B x n`
    float64; writes ``beta[b]`` (`n`) and ``bias[b]``."""
    n = y.shape[1]
    n2 = 2 * n
    scale = epsilon
    for i in range(n):
        scale = max(scale, abs(y[b, i]) * m[b, i])
    if not scale > 0.0:
        scale = 1.0
    eps = epsilon / scale
    cap = C / scale
    q = np.empty((n2, n2))
    diag = 1.0
    for i in range(n):
        diag = max(diag, kmat[b, i, i] * m[b, i] * m[b, i])
    big = 1e3 * (1.0 + eps + cap * diag)
    c = np.empty(n2)
    a = np.empty(n2)
    for i in range(n):
        for j in range(n):
            k = kmat[b, i, j] * (m[b, i] * m[b, j])
            q[i, j] = k
            q[i, j + n] = -k
            q[i + n, j] = -k
            q[i + n, j + n] = k
        ys = y[b, i] * m[b, i] / scale
        cost = 0.0 if m[b, i] != 0.0 else big
        c[i] = eps - ys + cost
        c[i + n] = eps + ys + cost
        a[i] = 1.0
        a[i + n] = -1.0
    z = np.full(n2, 0.5 * cap)
    lam = np.ones(n2)
    mu = np.ones(n2)
    nu = 0.0
    sigma = 0.1
    s_up = np.empty(n2)
    r_d = np.empty(n2)
    mat = np.empty((n2 + 1, n2 + 1))
    sol = np.empty(n2 + 1)
    dz = np.empty(n2)
    dlam = np.empty(n2)
    dmu = np.empty(n2)
    neg_dz = np.empty(n2)
    for it in range(iterations):
        gap = 0.0
        r_p = 0.0
        worst = 0.0
        for i in range(n2):
            s_up[i] = cap - z[i]
            gap += lam[i] * z[i] + mu[i] * s_up[i]
            acc = 0.0
            for j in range(n2):
                acc += q[i, j] * z[j]
            r_d[i] = acc + c[i] - a[i] * nu - lam[i] + mu[i]
            worst = max(worst, abs(r_d[i]))
            r_p += a[i] * z[i]
        gap /= 2 * n2
        if it % 5 == 4 and gap < tol and worst < tol and abs(r_p) < tol:
            break
        t = sigma * gap
        for i in range(n2):
            for j in range(n2):
                mat[i, j] = q[i, j]
            mat[i, i] += lam[i] / z[i] + mu[i] / s_up[i]
            mat[i, n2] = -a[i]
            mat[n2, i] = a[i]
            sol[i] = -r_d[i] + (t / z[i] - lam[i]) - (t / s_up[i] - mu[i])
        mat[n2, n2] = 0.0
        sol[n2] = -r_p
        _solve(mat, sol)
        for i in range(n2):
            dz[i] = sol[i]
            dlam[i] = (t - lam[i] * z[i] - lam[i] * dz[i]) / z[i]
            dmu[i] = (t - mu[i] * s_up[i] + mu[i] * dz[i]) / s_up[i]
            neg_dz[i] = -dz[i]
        step = min(_max_step(z, dz), _max_step(s_up, neg_dz), _max_step(lam, dlam),
                   _max_step(mu, dmu))  # fmt: skip
        step = min(0.99 * step, 1.0)
        finite = math.isfinite(step * sol[n2])
        for i in range(n2):
            finite = finite and math.isfinite(step * dz[i]) and math.isfinite(step * dlam[i])
            finite = finite and math.isfinite(step * dmu[i])
        if not finite:  # converged past the floating-point resolution: keep the iterate
            break
        for i in range(n2):
            z[i] += step * dz[i]
            lam[i] += step * dlam[i]
            mu[i] += step * dmu[i]
        nu += step * sol[n2]
    for i in range(n):
        beta[b, i] = (z[i] - z[i + n]) * m[b, i] * scale
    bias[b] = -nu * scale


@njit(cache=True)
def _solve(mat, rhs):
    """``mat x = rhs`` in place (``rhs`` becomes ``x``) by Gaussian elimination with partial
    pivoting (``mat`` is overwritten)."""
    n = rhs.shape[0]
    for col in range(n):
        piv = col
        for r in range(col + 1, n):
            if abs(mat[r, col]) > abs(mat[piv, col]):
                piv = r
        if piv != col:
            for j in range(n):
                mat[col, j], mat[piv, j] = mat[piv, j], mat[col, j]
            rhs[col], rhs[piv] = rhs[piv], rhs[col]
        d = mat[col, col]
        for r in range(col + 1, n):
            f = mat[r, col] / d
            if f != 0.0:
                for j in range(col + 1, n):
                    mat[r, j] -= f * mat[col, j]
                rhs[r] -= f * rhs[col]
    for r in range(n - 1, -1, -1):
        acc = rhs[r]
        for j in range(r + 1, n):
            acc -= mat[r, j] * rhs[j]
        rhs[r] = acc / mat[r, r]


@njit(cache=True)
def space_sample_mi(space, blocked, sample, mi):
    """A decision's first half in one call: ``centred_action_space(*space)``, its actions in
    ``blocked`` cells masked (`B x H x W` bool, ``ActionSpace.without_cells``; `0 x 1 x 1`:
    none), then ``sample_nearest`` of the Sobol points onto that space (its first ``most``
    slots, as the compacted space holds them) and ``stencil_mi`` of the samples with
    ``mi``'s arguments, the MI of a masked sample set to 0 (the planner's). ``sample``:
    ``(r, cos_t, sin_t, index, sample_mask, exhausted, positions)``; ``mi``: ``(beliefs,
    rows, which, *constants, out)`` (the beliefs the MI is computed on, the space's or
    another of their shape). Returns ``(most, stage)``: ``most`` as ``centred_action_space``
    returns it (-1: robots off their centres, nothing else written), ``stage`` 2 with
    everything written, 1 with the space and the sample only (the samples' cells not all in
    the map), 0 with the space only (no action anywhere: ``sample_actions``' eager path)."""
    most = centred_action_space(*space)
    if most <= 0:
        return most, 0
    for b in range(sample[0].shape[0]):
        _snap_item(b, space, blocked, sample, most)
    status, at = _centred_cells(sample[6], space[2], mi[0].shape[1], mi[0].shape[2])
    if status != 1:
        return most, 1
    for b in range(at.shape[0]):
        _stencil_mi_item(b, mi[0], mi[1], at, *mi[2:])
    _zero_masked(mi[-1], sample[4])
    return most, 2


@njit(cache=True, parallel=True)
def space_sample_mi_parallel(space, blocked, sample, mi):
    """``space_sample_mi`` with each stage's items in parallel (``prange``; large batches)."""
    most = centred_action_space_parallel(*space)
    if most <= 0:
        return most, 0
    for b in prange(sample[0].shape[0]):
        _snap_item(b, space, blocked, sample, most)
    status, at = _centred_cells(sample[6], space[2], mi[0].shape[1], mi[0].shape[2])
    if status != 1:
        return most, 1
    for b in prange(at.shape[0]):
        _stencil_mi_item(b, mi[0], mi[1], at, *mi[2:])
    _zero_masked(mi[-1], sample[4])
    return most, 2


@njit(cache=True)
def _snap_item(b, space, blocked, sample, most):
    """Item ``b`` of ``space_sample_mi``'s second stage: its actions in blocked cells masked,
    then its Sobol points snapped to the first ``most`` slots of its space."""
    robot, mask, cells, pos = space[1], space[10], space[11], space[12]
    r, cos_t, sin_t, index, sample_mask, exhausted, positions = sample
    _mask_blocked(b, blocked, cells, mask, most)
    _sample_nearest_item(b, r, cos_t, sin_t, robot, pos[:, :most], mask[:, :most], index,
                         sample_mask, exhausted, positions)  # fmt: skip


@njit(cache=True, inline="always")
def _mask_blocked(b, blocked, cells, mask, most):
    """Item ``b``'s actions (the first ``most`` slots) in ``blocked[b]`` cells masked."""
    if blocked.shape[0] > 0:
        for a in range(most):
            if mask[b, a] and blocked[b, cells[b, a, 0], cells[b, a, 1]]:
                mask[b, a] = False


@njit(cache=True)
def _zero_masked(out, mask):
    """``out[b, i] = 0`` where ``mask[b, i]`` is False (``torch.where(mask, out, 0)``)."""
    for b in range(out.shape[0]):
        for i in range(out.shape[1]):
            if not mask[b, i]:
                out[b, i] = 0.0


@njit(cache=True)
def cells_blocked(blocked, xy, geo, out):
    """``out[i]``: the cell of pose ``xy[i]`` (`n x 2|3`, ``world_to_cell``'s rounding in its
    dtype) lies in the map and is set in ``blocked[i]`` (`n x H x W` bool). Returns False,
    writing nothing, where a pose is not finite."""
    dt = xy.dtype.type
    ox, oy, inv = dt(geo[0]), dt(geo[1]), dt(geo[2])
    for i in range(xy.shape[0]):
        if _blocked_at(blocked, i, xy[i, 0], xy[i, 1], ox, oy, inv) < 0:
            return False
    for i in range(xy.shape[0]):
        out[i] = _blocked_at(blocked, i, xy[i, 0], xy[i, 1], ox, oy, inv) == 1
    return True


@njit(cache=True)
def choose_best(v, positions, index, threshold, best, at, target, ok, frontier):
    """The planner's choice among candidates (``Planner.decide``'s values bit for bit): per
    row of values ``v`` (`B x C`, C > 0) the maximum into ``best`` and its first index into
    ``at`` (as ``torch.max`` over the last dimension), the candidate's position
    (``positions`` `B x C x d`) into ``target``, ``ok`` where the best exceeds ``threshold``
    (given in ``v``'s dtype, as torch compares a tensor with a Python number), and
    ``frontier`` where it is ok and its ``index`` (`B x C` int64; `0 x 0`: none) is
    negative (a waypoint outside the action space). Returns False, writing nothing, where a
    value is NaN (torch's maximum would be NaN: the caller takes torch's path)."""
    bf, c = v.shape
    for b in range(bf):
        for a in range(c):
            if np.isnan(v[b, a]):
                return False
    for b in range(bf):
        k = 0
        m = v[b, 0]
        for a in range(1, c):
            if v[b, a] > m:
                m = v[b, a]
                k = a
        best[b] = m
        at[b] = k
        for e in range(positions.shape[2]):
            target[b, e] = positions[b, k, e]
        ok[b] = m > threshold
        frontier[b] = ok[b] and index.shape[0] > 0 and index[b, k] < 0
    return True


@njit(cache=True)
def history_previous(poses, length, rows, out, can):
    """``ActionHistory.previous``: the pose before the last of each history ``rows[k]``
    (``out[k]``; the first slot where there is none) and whether it has one (``can[k]``)."""
    for k in range(rows.shape[0]):
        hl = length[rows[k]]
        can[k] = hl >= 2
        for d in range(poses.shape[2]):
            out[k, d] = poses[rows[k], max(hl - 2, 0), d]


@njit(cache=True)
def sample_target_mi(positions, mask, target, go, sample_mi, computed, missed):
    """The MI of each informative target among its decision's samples: for rows ``b`` with
    ``go[b]``, the MI (``sample_mi`` `B x s`, as float64 into ``computed[b]``) of the first
    unmasked sample whose coordinates (`B x s x d` ``positions``) all equal ``target[b]``;
    ``missed[b]`` True where an informative target is no sample (``computed[b]`` left).
    Returns how many are missed."""
    count = 0
    for b in range(positions.shape[0]):
        missed[b] = False
        if not go[b]:
            continue
        found = -1
        for i in range(positions.shape[1]):
            if mask[b, i]:
                same = True
                for d in range(positions.shape[2]):
                    if positions[b, i, d] != target[b, d]:
                        same = False
                        break
                if same:
                    found = i
                    break
        if found >= 0:
            computed[b] = np.float64(sample_mi[b, found])
        else:
            missed[b] = True
            count += 1
    return count


@njit(cache=True)
def history_decide(poses, length, rows, starts, targets, go, backtracks, blocked, geo, new,
                   moved, back, stuck):  # fmt: skip
    """``ActionHistory.decide``: for ``rows`` (distinct) at ``starts``, the move to
    ``targets[k]`` where ``go[k]`` (``moved[k]``), else back to the pose before the last where
    the history has one and ``backtracks`` (``back[k]``), else staying (``stuck[k]``), into
    ``new``; with a team's ``blocked`` cells (`k x H x W` bool; `0 x 1 x 1`: none; ``geo`` as
    ``fused.kernel_geometry``, ``world_to_cell``'s rounding) a target or a previous pose in a
    blocked cell is not taken: the robot waits (none of the three). Then ``history_commit``'s
    record of the moves. Returns 1; 0, writing nothing but the outputs, where a push finds
    the slots full (``history_commit``'s rule; the caller grows them and calls again); -1,
    likewise, where a target or previous pose to test against the blocked cells is not
    finite (the caller's eager path)."""
    team = blocked.shape[0] > 0
    dt = poses.dtype.type
    ox, oy, inv = dt(geo[0]), dt(geo[1]), dt(geo[2])
    for k in range(rows.shape[0]):
        r = rows[k]
        hl = length[r]
        can = backtracks and hl >= 2
        g, wait = go[k], False
        if team:
            inside = _blocked_at(blocked, k, targets[k, 0], targets[k, 1], ox, oy, inv)
            if inside < 0:
                return -1
            if g and inside == 1:
                g, wait = False, True
            if not g and not wait and can:
                prev = hl - 2
                inside = _blocked_at(blocked, k, poses[r, prev, 0], poses[r, prev, 1], ox, oy,
                                     inv)  # fmt: skip
                if inside < 0:
                    return -1
                if inside == 1:
                    wait, can = True, False
        moved[k] = g
        back[k] = can and not g and not wait
        stuck[k] = not (g or can or wait)
    for k in range(rows.shape[0]):  # the moves, each previous pose read before any record
        r = rows[k]
        prev = max(length[r] - 2, 0)
        for d in range(poses.shape[2]):
            if moved[k]:
                new[k, d] = targets[k, d]
            elif back[k]:
                new[k, d] = poses[r, prev, d]
            else:
                new[k, d] = starts[k, d]
    return 1 if history_commit(poses, length, rows, starts, new, moved, back) else 0


@njit(cache=True, inline="always")
def _blocked_at(blocked, i, x, y, ox, oy, inv):
    """1 where the point ``(x, y)`` (metres; grid coordinates as ``grid_coordinates`` rounds
    them in its dtype, from ``ox, oy, inv`` in that dtype) lies in a cell set in
    ``blocked[i]``, 0 where not (or off the map), -1 where it is not finite."""
    gx, gy = (x - ox) * inv, (y - oy) * inv
    if not (np.isfinite(gx) and np.isfinite(gy)):
        return -1
    r, c = np.floor(gy), np.floor(gx)
    if 0 <= r < blocked.shape[1] and 0 <= c < blocked.shape[2]:
        return 1 if blocked[i, np.int64(r), np.int64(c)] else 0
    return 0


@njit(cache=True)
def history_commit(poses, length, rows, starts, targets, push, back):
    """``ActionHistory.begin`` then ``update`` of ``rows`` (distinct): an empty history starts
    at ``starts[k]``; where ``back[k]`` the last pose is forgotten, where ``push[k]``
    ``targets[k]`` joins the history. Returns False, writing nothing, where a push finds the
    slots full (the eager rule: some row pushes and the longest history, after backtracking,
    fills the slots); the caller grows them and calls again."""
    longest, pushes = 0, False
    for k in range(rows.shape[0]):
        hl = max(length[rows[k]], 1) - (1 if back[k] else 0)
        longest = max(longest, hl)
        pushes = pushes or push[k]
    if pushes and longest + 1 > poses.shape[1]:
        return False
    for k in range(rows.shape[0]):
        r = rows[k]
        if length[r] == 0:
            for d in range(poses.shape[2]):
                poses[r, 0, d] = starts[k, d]
            length[r] = 1
        hl = length[r] - (1 if back[k] else 0)
        if push[k]:
            for d in range(poses.shape[2]):
                poses[r, hl, d] = targets[k, d]
            hl += 1
        length[r] = hl
    return True
