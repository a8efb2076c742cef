"""The decision kernels (:mod:`torch_explore.fused.decision`), which span stages of one
decision: a decision's action space, Sobol sample and MI in one call (``space_sample_mi``),
the GP strategy's values over the space (``gp_space_values``), the planner's choice
(``choose_best``), the history's look-up, record and move (``history_previous``,
``history_commit``, ``history_decide``) and the simulation's MI at targets that are samples
(``sample_target_mi``)."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from torch_explore.fused.kernels.actions import centred_action_space, centred_action_space_parallel
from torch_explore.fused.kernels.common import blocked_at
from torch_explore.fused.kernels.mi import centred_cells, stencil_mi_item
from torch_explore.fused.kernels.regression import gp_fit_item, gp_predict_item
from torch_explore.fused.kernels.sampling import sample_nearest_item

__all__ = [
    "choose_best",
    "gp_space_values",
    "gp_space_values_parallel",
    "history_commit",
    "history_decide",
    "history_previous",
    "sample_target_mi",
    "space_sample_mi",
    "space_sample_mi_parallel",
]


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
    if not gp_fit_item(b, xf, yf, mf, nu_code, lengthscale, outputscale,
                        heading_lengthscale, noise, mean, chol, alpha):  # fmt: skip
        return False
    gp_predict_item(b, xf, mf, chol, alpha, xsf, nu_code, lengthscale, outputscale,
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
    status, at = centred_cells(sample[6], space[2], mi[0].shape[1], mi[0].shape[2])
    if status != 1:
        return most, 1
    for b in range(at.shape[0]):
        stencil_mi_item(b, mi[0], mi[1], at, *mi[2:])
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
    status, at = centred_cells(sample[6], space[2], mi[0].shape[1], mi[0].shape[2])
    if status != 1:
        return most, 1
    for b in prange(at.shape[0]):
        stencil_mi_item(b, mi[0], mi[1], at, *mi[2:])
    _zero_masked(mi[-1], sample[4])
    return most, 2


@njit(cache=True)
def _snap_item(b, space, blocked, sample, most):
    """Item ``b`` of ``space_sample_mi``'s second stage: its actions in blocked cells masked,
    then its Sobol points snapped to the first ``most`` slots of its space."""
    robot, mask, cells, pos = space[1], space[10], space[11], space[12]
    r, cos_t, sin_t, index, sample_mask, exhausted, positions = sample
    _mask_blocked(b, blocked, cells, mask, most)
    sample_nearest_item(b, r, cos_t, sin_t, robot, pos[:, :most], mask[:, :most], index,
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
    """``ActionHistory.move``: for ``rows`` (distinct) at ``starts``, the move to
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
            inside = blocked_at(blocked, k, targets[k, 0], targets[k, 1], ox, oy, inv)
            if inside < 0:
                return -1
            if g and inside == 1:
                g, wait = False, True
            if not g and not wait and can:
                prev = hl - 2
                inside = blocked_at(blocked, k, poses[r, prev, 0], poses[r, prev, 1], ox, oy,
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
