"""The scan kernels (:mod:`torch_explore.fused.scans`): the simulation's cell-centred true
scans integrated in place (``true_scans``) and the RayCaster's marches through its clearance
tables (``ray_march``)."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from torch_explore.fused.kernels.common import (
    SLOTS,
    all_centred,
    beams_reached,
    entropy_bits,
    fused_multiply_add,
    grid_xy,
    table_slot,
    u64,
)

__all__ = [
    "ray_march",
    "ray_march_parallel",
    "true_scans",
    "true_scans_parallel",
]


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
    if not all_centred(args[4], args[5]):
        return False
    for i in range(args[2].shape[0]):
        _true_scans_item(i, *args)
    return True


@njit(cache=True, parallel=True)
def true_scans_parallel(*args):
    """``true_scans`` with its items in parallel (``prange``; large batches only)."""
    if not all_centred(args[4], args[5]):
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
    then the beams' cells reached in the true map (``beams_reached`` on the scan's window
    of it; past the map a cell is not observed and does not block), observed in beam order.
    (The update is written out in the loop: a helper called per cell, with arrays among its
    arguments, costs ~3x the update in reference counting.)"""
    h, w = lo.shape[1], lo.shape[2]
    ww = 2 * half + 1
    keys = np.full((2, SLOTS), np.nan)
    gains = np.zeros((2, SLOTS))
    t, mp, g, ob = trials[i], maps[i], which[i], observable_index[i]
    gx, gy = grid_xy(poses, i, geo)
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
                blocks[u64(y * ww + x)] = occupied[u64(mp), u64(row - half + y),
                                                   u64(col - half + x)]  # fmt: skip
        beams_reached(e0, e1, extra_start[g], extra_start[g + 1], word_mask, word_reset,
                       word_window, cell_pair, extra_cell, extra_entry, blocks, 0,
                       reached)  # fmt: skip
    total = 0.0
    count = 0
    counting = observable.shape[0] > 0
    nq = flag_rows.shape[1]
    ut, ump, uob = u64(t), u64(mp), u64(ob)  # (unsigned indices: see u64)
    for c in range(c0 - 1, c1):  # the own cell first
        if c < c0:
            rr, cc = row, col
        else:
            uc = u64(c)
            if not (reached[u64(cell_pair[uc, 0])] | reached[u64(cell_pair[uc, 1])]):
                continue
            rr, cc = row + cell_row[uc], col + cell_col[uc]
            if not (0 <= rr < h and 0 <= cc < w):
                continue
        ur, ucc = u64(rr), u64(cc)
        stops = occupied[ump, ur, ucc]
        old = lo[ut, ur, ucc]
        new = min(max(old + (hit if stops else miss), lo_min), lo_max)
        lo[ut, ur, ucc] = new
        # the entropy drop depends on the old value and the code only: a small table of
        # those met spares most cells their transcendental functions
        v = np.float64(old)
        code = 1 if stops else 0
        slot = table_slot(v)
        if keys[code, slot] != v:
            keys[code, slot] = v
            gains[code, slot] = entropy_bits(v) - entropy_bits(np.float64(new))
        total += gains[code, slot]
        if counting and observable[uob, ur, ucc]:
            count += (1 if abs(new) >= known else 0) - (1 if abs(old) >= known else 0)
            for q in range(nq):
                f = u64(flag_rows[i, q])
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
        path[t] += np.sqrt(fused_multiply_add(dy, dy, dx * dx))  # torch's 2-norm of the step
        for k in range(pose_state.shape[1]):
            pose_state[t, k] = poses[i, k]


@njit(cache=True)
def ray_march(poses, maps, layout, geo, clearance, beam_f, beam_i, need_table, need_value,
              max_range, jumps, out):  # fmt: skip
    """Ranges of ``RayCaster`` (see ``torch_explore.sensing.raycaster``): each beam jumps
    through the free rectangles of the clearance tables, every jump ending on a true boundary
    crossing computed with the eager lockstep's expressions in the poses' dtype, so the ranges
    equal the eager caster's (and ``cast_rays``'), bit for bit. Arguments as in
    ``_ray_march_item``."""
    centred = all_centred(poses, geo)
    for p in range(poses.shape[0]):
        _ray_march_item(p, poses, maps, layout, geo, centred, clearance, beam_f, beam_i,
                        need_table, need_value, max_range, jumps, out)  # fmt: skip


@njit(cache=True, parallel=True)
def ray_march_parallel(poses, maps, layout, geo, clearance, beam_f, beam_i, need_table,
                       need_value, max_range, jumps, out):  # fmt: skip
    """``ray_march`` with its poses in parallel (``prange``; large batches only)."""
    centred = all_centred(poses, geo)
    for p in prange(poses.shape[0]):
        _ray_march_item(p, poses, maps, layout, geo, centred, clearance, beam_f, beam_i,
                        need_table, need_value, max_range, jumps, out)  # fmt: skip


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
    gx, gy = grid_xy(poses, p, geo)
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
