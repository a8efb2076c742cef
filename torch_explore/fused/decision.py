"""The fused operations that span stages of one decision, typed wrappers of the ``decision``
kernels: a decision's action space, Sobol sample and MI in one call, the GP strategy's values
over the space, the planner's choice, the history's look-up, record and move, a team's
blocked-cell test, and the simulation's MI at targets that are samples."""

from __future__ import annotations

import numpy as np
import torch

from torch_explore.fused.registry import (
    array,
    fused_operation,
    kernel_geometry,
    launch,
    runs_fused,
)

__all__ = [
    "cells_blocked",
    "choose_best",
    "gp_space_values",
    "history_commit",
    "history_decide",
    "history_previous",
    "sample_target_mi",
    "space_sample_mi",
]

_FLOATS = (torch.float32, torch.float64)
#: No candidate index (`0 x 0` int64): the candidates are the action space itself.
_NO_INDEX = np.zeros((0, 0), dtype=np.int64)
#: No blocked cells (`0 x 1 x 1` bool).
_NO_CELLS = np.zeros((0, 1, 1), dtype=np.bool_)
#: No grid geometry (a history without a team's blocked cells).
_NO_GEOMETRY = np.zeros(5)


@fused_operation("space_sample_mi",
                 reference="torch_explore.decision.candidates:sampled_space_information",
                 owner="torch_explore.decision.candidates", exact=True)  # fmt: skip
def space_sample_mi(
    space_args: tuple,
    blocked: torch.Tensor | None,
    sample: tuple[torch.Tensor, ...],
    logodds: torch.Tensor,
    which: np.ndarray,
    constants: tuple,
    mi: torch.Tensor,
) -> tuple[int, int] | None:
    """A decision's action space, its Sobol sample and the samples' MI in one kernel call.

    Args:
        space_args: the ``centred_action_space`` call's arguments
            (:func:`torch_explore.fused.actions.centred_space_call`).
        blocked: `Bf x H x W` bool cells no action may lie in, or None.
        sample: the polar Sobol points ``(r, cos, sin)`` `Bf x n` each and the outputs
            ``(index, mask, exhausted, positions)`` (`Bf x n`, `Bf x n`, `Bf`, `Bf x n x 2`).
        logodds: `Bf x H x W` beliefs of the MI; ``which`` `Bf x n` int32 heading slots;
            ``constants`` the stencil's constants (``information.stencil_mi_constants``).
        mi: `Bf x n` output.

    Returns:
        The kernel's ``(most, stage)``: the most actions of an item (negative: a robot off
        its cell's centre, nothing written) and how far it went (0: the space only; 1: the
        sample too; 2: the MI too); None where it cannot run.
    """
    if blocked is not None and not (blocked.dtype == torch.bool and runs_fused(blocked)):
        return None
    bf = logodds.shape[0]
    arrays = tuple(array(t) for t in sample)
    mi_args = (array(logodds), np.arange(bf, dtype=np.int64), which, *constants, array(mi))
    cut = _NO_CELLS if blocked is None else array(blocked)
    ran, got = launch("space_sample_mi", (space_args, cut, arrays, mi_args), batch=bf)
    return (int(got[0]), int(got[1])) if ran else None


@fused_operation("gp_space_values",
                 reference="torch_explore.strategies.acquisition:regression_values",
                 owner="torch_explore.models.gp", exact=True)  # fmt: skip
def gp_space_values(
    X: torch.Tensor,
    y: torch.Tensor,
    mask: torch.Tensor,
    index: torch.Tensor,
    Xs: torch.Tensor,
    space_mask: torch.Tensor,
    nu_code: int,
    lengthscale: float,
    outputscale: float,
    heading_lengthscale: float,
    noise: float,
    mean: float,
) -> tuple[torch.Tensor, bool] | None:
    """The GP strategy's values over an action space in one kernel call: the posterior mean
    at `B x A x 2` ``Xs`` after the fit to `B x n x 2` ``X``, MI ``y`` and ``mask``, each
    sample's action ``index`` (`B x n` int64) valued by its MI where it is not masked, -inf
    where ``space_mask`` (`B x A` bool) is False.

    Returns:
        ``(values, ok)``: `B x A` in ``y``'s dtype, and False where the kernel matrix is not
        positive definite even with jitter; None where it cannot run on these inputs.
    """
    if not (X.shape[-1] == 2 == Xs.shape[-1] and X.ndim == 3 and X.dtype in _FLOATS
            and Xs.dtype in _FLOATS and y.dtype in _FLOATS and mask.dtype == torch.bool
            and index.dtype == torch.int64
            and runs_fused(X, y, Xs, mask, index)):  # fmt: skip
        return None
    out = torch.empty(Xs.shape[:2], dtype=y.dtype)
    args = (array(X.detach()), array(y.detach()), array(mask), array(index),
            array(Xs.detach()), array(space_mask), nu_code, float(lengthscale),
            float(outputscale), float(heading_lengthscale), float(noise), float(mean),
            out.numpy())  # fmt: skip
    ran, ok = launch("gp_space_values", args, batch=X.shape[0])
    return (out, bool(ok)) if ran else None


@fused_operation("choose_best", reference="torch_explore.planning.planner:Planner.decide",
                 owner="torch_explore.planning.planner", exact=True)  # fmt: skip
def choose_best(
    v: torch.Tensor, positions: torch.Tensor, index: torch.Tensor | None, threshold: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor] | None:
    """``(best, target, ok, frontier)`` of `B x C` values (C > 0) at `B x C x d` positions:
    torch's ``max`` value and first index, the target there, ``best > threshold`` and
    whether the candidate is a waypoint outside the action space (``index < 0``), bit for
    bit; None where the kernel cannot run or a value is NaN."""
    if not (v.ndim == 2 and v.dtype in _FLOATS and positions.dtype in _FLOATS
            and runs_fused(v, positions)):  # fmt: skip
        return None
    if index is not None and not (index.dtype == torch.int64 and runs_fused(index)):
        return None
    bf = v.shape[0]
    best = torch.empty(bf, dtype=v.dtype)
    target = torch.empty(bf, positions.shape[-1], dtype=positions.dtype)
    ok = torch.empty(bf, dtype=torch.bool)
    frontier = torch.empty(bf, dtype=torch.bool)
    thr = np.float32(threshold) if v.dtype == torch.float32 else np.float64(threshold)
    args = (array(v), array(positions), _NO_INDEX if index is None else array(index), thr,
            best.numpy(), np.empty(bf, dtype=np.int64), target.numpy(), ok.numpy(),
            frontier.numpy())  # fmt: skip
    ran, done = launch("choose_best", args)
    return (best, target, ok, frontier) if ran and done else None


@fused_operation("history_previous",
                 reference="torch_explore.planning.history:ActionHistory.previous",
                 owner="torch_explore.planning.history", exact=True)  # fmt: skip
def history_previous(
    poses: torch.Tensor | None, length: torch.Tensor, rows: torch.Tensor, like: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor] | None:
    """The previous pose of each history ``rows`` (`k x d`) and whether it has one (`k`
    bool), from the history's `R x L x d` ``poses`` and `R` ``length``; None where the kernel
    cannot run (no history allocated yet included)."""
    if poses is None or not runs_fused(poses, like):
        return None
    out = torch.empty(rows.shape[0], poses.shape[-1], dtype=poses.dtype)
    can = torch.empty(rows.shape[0], dtype=torch.bool)
    args = (poses.numpy(), length.numpy(), array(rows), out.numpy(), can.numpy())
    return (out, can) if launch("history_previous", args)[0] else None


@fused_operation("history_commit",
                 reference="torch_explore.planning.history:ActionHistory.commit",
                 owner="torch_explore.planning.history", exact=True)  # fmt: skip
def history_commit(
    history: torch.Tensor,
    length: torch.Tensor,
    rows: torch.Tensor,
    poses: torch.Tensor,
    targets: torch.Tensor,
    push: torch.Tensor,
    back: torch.Tensor,
) -> bool | None:
    """A decision's record (begin at ``poses``, then the pushes and steps back) written into
    the `R x L x d` ``history`` and `R` ``length`` in place: True when it fitted, False
    where a history is full (nothing written: grow it and call again), None where the kernel
    cannot run."""
    if not runs_fused(history, poses, targets):
        return None
    args = (history.numpy(), length.numpy(), array(rows), array(poses), array(targets),
            array(push), array(back))  # fmt: skip
    ran, done = launch("history_commit", args)
    return bool(done) if ran else None


@fused_operation("history_decide",
                 reference="torch_explore.planning.history:ActionHistory.move",
                 owner="torch_explore.planning.history", exact=True)  # fmt: skip
def history_decide(
    history: torch.Tensor,
    length: torch.Tensor,
    rows: torch.Tensor,
    poses: torch.Tensor,
    targets: torch.Tensor,
    go: torch.Tensor,
    backtracks: bool,
    blocked: torch.Tensor | None,
    resolution: float,
    origin: tuple[float, float],
    out: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor],
) -> int | None:
    """Algorithm 1's move of robots ``rows`` and its record in one pass, in place: the `k x
    d` new poses and `k` bool moved, back, stuck written to ``out``.

    Returns:
        The kernel's status (1: done; 0: a history is full, nothing written: grow it and call
        again; negative: it cannot decide here), or None where the kernel cannot run.
    """
    team = blocked is not None
    same = poses.dtype == targets.dtype == history.dtype
    fits = go.dtype == torch.bool and (not team or blocked.dtype == torch.bool)
    if not (same and fits and runs_fused(history, poses, targets, go, *(blocked,) * team)):
        return None
    cut, geo = _NO_CELLS, _NO_GEOMETRY
    if team:
        cut = array(blocked)
        geo = kernel_geometry(float(resolution), (float(origin[0]), float(origin[1])))
    args = (history.numpy(), length.numpy(), array(rows), array(poses), array(targets),
            array(go), bool(backtracks), cut, geo, *(t.numpy() for t in out))  # fmt: skip
    ran, status = launch("history_decide", args)
    return int(status) if ran else None


@fused_operation("cells_blocked", reference="torch_explore.world.grid:cells_set",
                 owner="torch_explore.world.grid", exact=True)  # fmt: skip
def cells_blocked(
    mask: torch.Tensor, xy: torch.Tensor, resolution: float, origin: tuple[float, float]
) -> torch.Tensor | None:
    """Whether each point ``xy[i]`` (`n x 2|3`) lies in a set cell of ``mask[i]`` (`n x H x
    W` bool), in one pass; None where the kernel cannot run."""
    fits = mask.dtype == torch.bool and xy.dtype in _FLOATS
    if not (fits and runs_fused(mask, xy)):
        return None
    out = torch.empty(xy.shape[0], dtype=torch.bool)
    geo = kernel_geometry(float(resolution), (float(origin[0]), float(origin[1])))
    ran, done = launch("cells_blocked", (array(mask), array(xy), geo, out.numpy()))
    return out if ran and done else None


@fused_operation("sample_target_mi",
                 reference="torch_explore.simulation.lockstep:run_trials",
                 owner="torch_explore.simulation.lockstep", exact=True)  # fmt: skip
def sample_target_mi(
    positions: torch.Tensor,
    mask: torch.Tensor,
    target: torch.Tensor,
    go: torch.Tensor,
    sample_mi: torch.Tensor,
    computed: torch.Tensor,
) -> tuple[int, torch.Tensor] | None:
    """The MI of targets that are samples of their decision, looked up into ``computed``
    (`n` float64, in place).

    Returns:
        ``(missed, which)``: how many informative targets are not samples, and `n` bool which
        (their MI is to be computed); None where the kernel cannot run.
    """
    if not (positions.dtype == target.dtype and positions.dtype in _FLOATS
            and sample_mi.dtype in _FLOATS and mask.dtype == go.dtype == torch.bool
            and computed.dtype == torch.float64
            and runs_fused(positions, target, sample_mi, mask, go, computed)):  # fmt: skip
        return None
    missed = torch.empty(go.shape, dtype=torch.bool)
    args = (array(positions), array(mask), array(target), array(go), array(sample_mi),
            computed.numpy(), missed.numpy())  # fmt: skip
    ran, count = launch("sample_target_mi", args)
    return (int(count), missed) if ran else None
