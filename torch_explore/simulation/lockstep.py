"""Batched exploration trials in lockstep against ground-truth maps (Algorithm 1).

:func:`run_trials` runs ``B`` trials as one tensor program: beliefs ``B x H x W``, poses
``B x 2``, MI for ``B x N`` candidates, the surrogate batched over trials. Trials may differ
in map (of one size), start and seed. A finished trial stops changing and is dropped from the
batch, so it costs no more work. Each trial's randomness depends on its own seed only, so a
trial follows the same trajectory alone as in any batch (tested).

The decision step is the :class:`~torch_explore.Planner`'s (one planner for the batch); this
module only drives it: it scans the ground truth at the planner's targets, integrates the
scans, tracks entropy and coverage, and keeps the records.

A step's cost does not grow with the map: every step reads and writes windows around the
poses only (the decision's crops, the true scan's stencil), the running trials' beliefs are
handed to the planner as a view (finished trials' rows are moved behind the running ones, in
place), the observable cells are stored once per free component of each world, and the first
scan from a cell centre updates its window only. 64 trials on a 100 x 100 m map (2000 x 2000
cells) hold their beliefs (1 GiB) and little more (``benchmarks/bench_scale.py``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import torch

from torch_explore.actions import dense_information
from torch_explore.exceptions import InvalidShapeError, InvalidValueError
from torch_explore.information import predict_information_unchecked
from torch_explore.planning.config import ExplorationConfig
from torch_explore.planning.planner import Planner
from torch_explore.simulation.records import StepRecord, TrialResult
from torch_explore.simulation.state import TrialState
from torch_explore.world.grid import OccupancyGrid
from torch_explore.world.maps import GridMap

__all__ = ["TrialResult", "run_trial", "run_trials"]


def run_trials(
    worlds: Sequence[GridMap],
    starts: torch.Tensor,
    config: ExplorationConfig,
    seeds: Sequence[int],
    progress: Callable[[int], None] | None = None,
    record_computed_mi: bool = True,
    on_step: Callable[[int], None] | None = None,
    oracle: Sequence[bool] | None = None,
    on_finish: Callable[[int, TrialResult], None] | None = None,
) -> list[TrialResult]:
    """Run trials in lockstep.

    Args:
        worlds: one ground-truth map per trial (same shape, resolution and origin).
        starts: `B x 2` start positions in metres, in free cells.
        config: the :class:`ExplorationConfig`.
        seeds: one seed per trial.
        progress: called with the number of trials that finished after each iteration.
        record_computed_mi: also compute Algorithm 2's MI at the chosen action (a diagnostic,
            outside the timed step).
        on_step: called with 1 after every iteration of the batch.
        oracle: per trial, also compute the dense MI of the whole action space at every step
            (outside the timed step) and record the oracle's best MI and, for gp / svr, the
            RMSE of the candidates' values against it (beyond the paper).
        on_finish: called with ``(index, result)`` as soon as a trial terminates.

    Returns:
        One :class:`TrialResult` per trial, in order.

    Raises:
        InvalidShapeError: ``starts`` is not `B x 2` with one row per world and seed.
        OutOfMapError: a start lies outside its map or in an obstacle.
    """
    b = len(worlds)
    dims = config.pose_dims
    if (
        starts.ndim != 2
        or starts.shape[0] != b
        or starts.shape[1] not in ((2,) if dims == 2 else (2, 3))
        or len(seeds) != b
    ):
        raise InvalidShapeError(
            f"starts must be B x 2 (or B x 3 poses over headings) and seeds B long with B = "
            f"{b} worlds, got starts {tuple(starts.shape)} and {len(seeds)} seeds"
        )
    if b == 0:
        return []
    sensor = config.sensor
    state = TrialState(worlds, starts, sensor, config.entropy_fraction, dims)
    if starts.shape[1] < dims:  # positions as poses: heading 0
        starts = torch.cat((starts, starts.new_zeros(b, 1)), dim=1)
    res, origin = state.resolution, state.origin
    dtype = torch.float32
    pose, logodds, entropy, path = state.pose, state.logodds, state.entropy, state.path
    planner = Planner(config, (b,), [int(v) for v in seeds], config.max_steps + 2)
    planner.action_history.allocate(
        dtype, pose.device
    )  # a normal tensor, updated in inference mode
    values_predicted = not planner.exact  # the surrogate error applies to predictions
    records: list[list[StepRecord]] = [[] for _ in range(b)]
    terminated = ["" for _ in range(b)]
    initial = entropy.double().clone()
    initial_cover = state.coverage().tolist()
    results: dict[int, TrialResult] = {}
    # The running trials hold the first `active` rows of the state, in trial order (so each
    # step's batch is the same as gathering them); a finished trial's row is retired behind
    # them, where its final belief stays (TrialResult.belief is a view of it, no copy).
    trial_of = list(range(b))
    active = b

    def _finish(i: int, row: int) -> None:
        results[i] = TrialResult(
            seed=int(seeds[i]),
            start=tuple(float(v) for v in starts[i].tolist()),
            steps=tuple(records[i]),
            terminated=terminated[i],
            initial_entropy=float(initial[i]),
            entropy_threshold=float(state.thresholds[row]),
            belief=logodds[row],
            map_name=worlds[i].name,
            initial_coverage=float(initial_cover[i]),
            observable_cells=int(state.n_obs[row]),
        )
        if on_finish is not None:
            on_finish(i, results[i])

    def _retire(done: list[tuple[int, int]]) -> int:
        """Retire the rows of finished trials ``(trial, row)``; the new number of rows in use."""
        if not done:
            return active
        rows = state.retire([r for _, r in done], active)
        old = trial_of[:active]
        for r_old, r_new in zip((r for _, r in done), rows, strict=True):
            trial_of[r_new] = old[r_old]
        gone = {r for _, r in done}
        trial_of[: active - len(done)] = [t for r, t in enumerate(old) if r not in gone]
        for (i, _), r in zip(done, rows, strict=True):
            _finish(i, r)
        return active - len(done)

    start_done = [(i, i) for i in range(b) if float(entropy[i]) <= float(state.thresholds[i])]
    for i, _ in start_done:
        terminated[i] = "entropy"
    active = _retire(start_done)
    for step in range(1, config.max_steps + 1):
        if active == 0:
            break
        n_act = active
        act = torch.tensor(trial_of[:active], dtype=torch.long)
        # the step itself needs no autograd: inference mode drops its bookkeeping (~15 %
        # of a decision step); the persistent state stays normal tensors, updated in place
        with torch.inference_mode():
            g = OccupancyGrid.unchecked(logodds[:active], res, origin)  # a view: no copy
            p = pose[:active].clone()
            dec = planner.decide_unchecked(g, p, act)  # Algorithm 1's decision step
            space, new, best = dec.space, dec.target, dec.value
            ok, back, stuck = dec.informative, dec.backtracked, dec.exhausted
            t_mi, t_reg = dec.mi_seconds, dec.strategy_seconds
            oracle_best = torch.full((n_act,), math.nan, dtype=torch.float64)
            rmse = torch.full((n_act,), math.nan, dtype=torch.float64)
            watch = torch.tensor([bool(oracle[i]) for i in act.tolist()]) if oracle else None
            if watch is not None and bool(watch.any()):
                idx = torch.nonzero(watch).squeeze(1)
                sub_g = OccupancyGrid.unchecked(g.logodds[idx], res, origin)
                sub_space = space.select(idx)
                dense = dense_information(sub_g, sub_space, sensor, config.model).double()
                neg = torch.tensor(-math.inf, dtype=torch.float64)
                oracle_best[idx] = torch.where(sub_space.mask, dense, neg).amax(dim=1)
                if values_predicted and dec.values.index is None and dense.shape[1]:
                    values = dec.values.values[idx].double()
                    diff = torch.where(sub_space.mask, values - dense, 0.0)
                    err = diff.pow(2)
                    rmse[idx] = (err.sum(1) / sub_space.mask.sum(1).clamp_min(1)).sqrt()
            computed = torch.full((n_act,), math.nan, dtype=torch.float64)
            if record_computed_mi and bool(ok.any()):
                # a target that is one of the step's samples has its MI (Algorithm 2 on this
                # belief) already; the others are computed
                smp = dec.sample
                hit = (smp.positions == new.unsqueeze(1)).all(dim=-1) & smp.mask  # n x s
                known = ok & hit.any(dim=1)
                if bool(known.any()):
                    j = hit.to(torch.uint8).argmax(dim=1, keepdim=True)
                    got = torch.gather(dec.sample_mi, 1, j).squeeze(1).double()
                    computed = torch.where(known, got, computed)
                idx = torch.nonzero(ok & ~known).squeeze(1)
                if idx.numel():
                    mi = predict_information_unchecked(
                        g, new[idx].unsqueeze(1), sensor, config.model, rows=idx
                    )
                    computed[idx] = mi.squeeze(1).double()
            # --- MapUpdate at the new pose
            t0 = time.perf_counter()
            moving = torch.nonzero(~stuck).squeeze(1)
            state.move(moving, new[moving])
            t_up = time.perf_counter() - t0
            cover = state.coverage(slice(0, active)).tolist()
            went = dec.frontier
            rows = zip(
                act.tolist(), p.tolist(), new.tolist(), best.double().tolist(), computed.tolist(),
                entropy[:active].tolist(), path[:active].tolist(), back.tolist(), stuck.tolist(),
                ok.tolist(), oracle_best.tolist(), rmse.tolist(), cover, went.tolist(),
                state.thresholds[:active].tolist(), strict=True,
            )  # fmt: skip
        share = 1.0 / n_act
        done: list[tuple[int, int]] = []
        for row, (i, p0, p1, val, comp, ent, pl, bk, st, good, orc, err, cov, fr, thr) in enumerate(
            rows
        ):
            if st:
                terminated[i] = "exhausted"
                done.append((i, row))
                continue
            records[i].append(
                StepRecord(step, tuple(p0), tuple(p1), val if good and not fr else math.nan,
                           comp if good else math.nan, ent, pl, bk, t_mi * share,
                           t_reg * share, t_up * share, orc, err, cov, fr)
            )  # fmt: skip
            if ent <= thr:
                terminated[i] = "entropy"
                done.append((i, row))
        active = _retire(done)
        if progress is not None:
            progress(len(done))
        if on_step is not None:
            on_step(1)
    for row in range(active):
        i = trial_of[row]
        terminated[i] = "max_steps"
        _finish(i, row)
        if progress is not None:
            progress(1)
    return [results[i] for i in range(b)]


def run_trial(
    world: GridMap, start: torch.Tensor, config: ExplorationConfig, seed: int = 0, **kwargs
) -> TrialResult:
    """One exploration trial: :func:`run_trials` with a batch of one."""
    if not isinstance(start, torch.Tensor) or start.shape not in ((2,), (3,)):
        raise InvalidShapeError(
            f"start must be a tensor of shape 2 (or 3, a pose), got "
            f"{getattr(start, 'shape', start)}"
        )
    if not bool(torch.isfinite(start).all()):
        raise InvalidValueError("start must be finite")
    return run_trials([world], start.view(1, -1), config, [seed], **kwargs)[0]
