"""The sampling kernels (:mod:`torch_explore.fused.sampling`): torch's MT19937 and scrambled
Sobol engine reproduced bit for bit (``sobol_random_bits``, ``sobol_points``, ``sobol_draw``,
``sobol_polar``) and the samples snapped to actions (``sample_nearest``)."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from torch_explore.fused.kernels.common import u64

__all__ = [
    "sample_nearest",
    "sample_nearest_item",
    "sample_nearest_parallel",
    "sobol_draw",
    "sobol_draw_parallel",
    "sobol_points",
    "sobol_polar",
    "sobol_polar_parallel",
    "sobol_random_bits",
]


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
        sample_nearest_item(b, *args)


@njit(cache=True, parallel=True)
def sample_nearest_parallel(*args):
    """``sample_nearest`` with its items in parallel (``prange``; large batches only)."""
    for b in prange(args[0].shape[0]):
        sample_nearest_item(b, *args)


@njit(cache=True)
def sample_nearest_item(b, r, cos_t, sin_t, robot, pos, mask, index, sample_mask, exhausted,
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
        mt[k] = mt[u64(k + _MT_M - _MT_N)] ^ (y >> one) ^ (_MT_MATRIX_A if y & one else zero)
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
            bits[u64(k + j)] = np.float32(y & np.uint64(1))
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
    (`B x n x 2`, the caller's dtype), the values of ``decision.sampling``'s Sobol points.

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
                    bit = (x + (o >> p) + np.int64(shift[b, d, 0, u64(nbit - 1 - p)])) & 1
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
