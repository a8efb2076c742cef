"""Helpers every kernel family shares: the unsigned index cast, the per-call table of log-odds
values and their gains, the beams' word walk, the crops' box, grid coordinates, the centring
test, the fused multiply-add of torch's 2-norm, and a team's blocked-cell test."""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.core.extending import intrinsic

__all__ = [
    "all_centred",
    "beams_reached",
    "blocked_at",
    "cells_blocked",
    "crop_box",
    "entropy_bits",
    "fill_crop",
    "fused_multiply_add",
    "grid_xy",
    "lookup",
    "pair_norms",
    "SLOTS",
    "table_slot",
    "u64",
]


#: Inner loops index with ``u64(i)``, the index cast to unsigned: Numba wraps a signed index
#: past negative values on every access (a shift, an and and an add), which more than
#: doubled a walk's inner loop; the indices so given are never negative. (A cast, not an
#: inlined helper: each inlined call is typed again at its call site, which costs compile
#: time.)
u64 = np.uint64


_LN2 = math.log(2.0)


#: Slots of the per-call table of log-odds values met and their gains (a power of 2).
SLOTS = 256


_MIX = np.uint64(0x9E3779B97F4A7C15)  # Fibonacci hashing of the value's bits


_SHIFT = np.uint64(56)  # 64 - log2(SLOTS)


@njit(cache=True)
def entropy_bits(lo):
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
    h0 = entropy_bits(x)
    if deterministic:
        blocks = x > threshold
        occupied = h0 - entropy_bits(_clamped(x, hit, lo_min, lo_max))
        table[slot, 0] = (
            occupied if blocks else h0 - entropy_bits(_clamped(x, miss, lo_min, lo_max))
        )
        table[slot, 1] = 1.0 if blocks else 0.0
        table[slot, 2] = occupied
    else:
        table[slot, 0] = 1.0 / (1.0 + math.exp(-x))
        table[slot, 1] = h0 - entropy_bits(_clamped(x, miss, lo_min, lo_max))
        table[slot, 2] = h0 - entropy_bits(_clamped(x, hit, lo_min, lo_max))


@njit(cache=True)
def crop_box(cells, b, half):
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
def fill_crop(lo, t, c0, r0, wc, hc, value, keys, table, deterministic, hit, miss, lo_min,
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
            j = u64(y * wc + x)
            v = lo[u64(t), u64(r0 + y), u64(c0 + x)]
            if v != last:
                u = np.float64(v)
                slot = table_slot(u)
                if keys[slot] != u:
                    keys[slot] = u
                    _fill(u, deterministic, hit, miss, lo_min, lo_max, threshold, table, slot)
                v0, v1, v2 = table[slot, 0], table[slot, 1], table[slot, 2]
                last = v
            value[0, j] = v0
            value[1, j] = v1
            value[2, j] = v2


@njit(cache=True, inline="always")
def beams_reached(e0, e1, x0, x1, word_mask, word_reset, entry_offset, pair, extra_cell,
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
        u = u64(e)
        going |= word_reset[u]
        m = word_mask[u]
        reached[u] = (m & going) != zero
        stop = zero - np.uint64(blocks[u64(base + entry_offset[u])])
        going &= ~(m & stop)
    for x in range(x0, x1):
        reached[u64(pair[u64(extra_cell[u64(x)]), 0])] |= reached[u64(extra_entry[u64(x)])]


@njit(cache=True, inline="always")
def lookup(x, value, j, keys, table, deterministic, hit, miss, lo_min, lo_max, threshold):
    """Cell values at log-odds ``x`` (any float dtype; computed in float64) into ``value[j]``:
    beliefs hold few distinct log-odds (unknown cells, free cells seen k times...), so a
    small table of the values met spares most cells their transcendental functions (the same
    numbers either way). For rarer calls; ``fill_crop`` writes it out."""
    v = np.float64(x)
    slot = table_slot(v)
    if keys[slot] != v:
        keys[slot] = v
        _fill(v, deterministic, hit, miss, lo_min, lo_max, threshold, table, slot)
    value[0, j] = table[slot, 0]
    value[1, j] = table[slot, 1]
    value[2, j] = table[slot, 2]


@njit(cache=True, inline="always")
def table_slot(v):
    """The table slot of log-odds ``v`` (float64): Fibonacci hashing of its bits."""
    return (v.view(np.uint64) * _MIX) >> _SHIFT


@njit(cache=True)
def pair_norms(xy, out):
    """``out[i] = sqrt(fma(y, y, x * x))`` of `n x 2` ``xy`` in its dtype: the rounding the
    kernels give torch's 2-norm over a last dimension of 2 (``torch_explore.fused`` checks
    once per process that torch rounds so, see ``norm_rounding_matches``)."""
    for i in range(xy.shape[0]):
        x, y = xy[i, 0], xy[i, 1]
        out[i] = np.sqrt(fused_multiply_add(y, y, x * x))


@njit(cache=True, inline="always")
def grid_xy(poses, p, geo):
    """Pose ``p``'s grid coordinates, as ``grid_coordinates`` rounds them in its dtype."""
    dt = poses.dtype.type
    inv = dt(geo[2])
    return (poses[p, 0] - dt(geo[0])) * inv, (poses[p, 1] - dt(geo[1])) * inv


@njit(cache=True)
def all_centred(poses, geo):
    """Whether every pose lies within ``geo[3]`` cells of its cell's centre on both axes
    (``torch_explore._geometry.is_centred``)."""
    half = poses.dtype.type(0.5)
    worst = 0.0
    for p in range(poses.shape[0]):
        gx, gy = grid_xy(poses, p, geo)
        worst = max(worst, abs(gx - np.floor(gx) - half), abs(gy - np.floor(gy) - half))
    return poses.shape[0] > 0 and worst <= geo[3]


@intrinsic
def fused_multiply_add(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's ``fma``): the rounding of torch's vectorised
    2-norm over a last dimension of 2, ``sqrt(fma(y, y, x * x))``."""
    sig = a(a, b, c)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@njit(cache=True)
def cells_blocked(blocked, xy, geo, out):
    """``out[i]``: the cell of pose ``xy[i]`` (`n x 2|3`, ``world_to_cell``'s rounding in its
    dtype) lies in the map and is set in ``blocked[i]`` (`n x H x W` bool). Returns False,
    writing nothing, where a pose is not finite."""
    dt = xy.dtype.type
    ox, oy, inv = dt(geo[0]), dt(geo[1]), dt(geo[2])
    for i in range(xy.shape[0]):
        if blocked_at(blocked, i, xy[i, 0], xy[i, 1], ox, oy, inv) < 0:
            return False
    for i in range(xy.shape[0]):
        out[i] = blocked_at(blocked, i, xy[i, 0], xy[i, 1], ox, oy, inv) == 1
    return True


@njit(cache=True, inline="always")
def blocked_at(blocked, i, x, y, ox, oy, inv):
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
