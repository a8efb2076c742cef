"""Batched exploration trials in lockstep against ground-truth maps (Algorithm 1).

Each iteration, for every trial still running (paper Section 3, Algorithm 1):

1. ``C_action`` is built at the robot's pose (:func:`~torch_explore.decision.action_space`) and
   ``samples`` Sobol actions are drawn; their MI is computed (Algorithm 2, the MI set).
2. Every sample whose MI exceeds ``info_threshold`` joins the ActionSet. With ``gp`` / ``svr``
   the surrogate fitted to the samples predicts MI over the whole ``C_action`` and every action
   predicted above the threshold joins too (a sample keeps its computed value). ``da`` uses the
   samples only; ``dense`` (an upper reference, beyond the paper) computes every action's MI.
3. If the ActionSet is not empty the robot moves to its best action and appends it to the
   ActionHistory; otherwise it steps back to the previous pose of the history and removes the
   current one. With no action and no history left the trial stops (``"exhausted"``).
4. MapUpdate: the robot scans the ground truth at its new pose and integrates the scan.

A trial also stops when its map entropy falls to the entropy threshold (``"entropy"``,
:mod:`~torch_explore.simulation.termination`) or after ``max_steps`` iterations
(``"max_steps"``).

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

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Sequence

import torch

from torch_explore._checks import check_seed
from torch_explore.decision import dense_information
from torch_explore.decision.information import predict_information_unchecked
from torch_explore.exceptions import InvalidDtypeError, InvalidShapeError, InvalidValueError
from torch_explore.fused import PARALLEL_MIN_BATCH, fused_available, fused_enabled
from torch_explore.fused.decision import sample_target_mi
from torch_explore.planning.config import ExplorationConfig
from torch_explore.planning.planner import Decision, Planner
from torch_explore.simulation.records import StepRecord, TrialResult
from torch_explore.simulation.state import TrialState
from torch_explore.world.grid import OccupancyGrid
from torch_explore.world.maps import GridMap

__all__ = ["run_trial", "run_trials", "warm_up"]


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
    on_progress: Callable[[float], None] | None = None,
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
        on_progress: called after every iteration with the batch's progress towards the
            entropy threshold in [0, 1]: the mean over trials of the share of the attainable
            entropy reduction achieved so far (1 for a trial at its threshold).

    Returns:
        One :class:`TrialResult` per trial, in order.

    Raises:
        InvalidShapeError: ``starts`` is not `B x 2` with one row per world and seed.
        OutOfMapError: a start lies outside its map or in an obstacle.
    """
    b = len(worlds)
    _check_batch(worlds, starts, seeds, config.pose_dims)
    if b == 0:
        return []
    state = TrialState(worlds, starts, config.sensor, config.entropy_fraction, config.pose_dims)
    if starts.shape[1] < config.pose_dims:  # positions as poses: heading 0
        starts = torch.cat((starts, starts.new_zeros(b, 1)), dim=1)
    planner = Planner(config, (b,), [int(v) for v in seeds], config.max_steps + 2)
    # a normal tensor (not an inference tensor), updated in place in inference mode
    planner.action_history.allocate(torch.float32, state.pose.device)
    roster = _Roster(state, worlds, starts, seeds, on_finish)
    roster.retire(roster.done_at_start())
    for step in range(1, config.max_steps + 1):
        if roster.active == 0:
            break
        done = _step(state, planner, roster, config, step, oracle, record_computed_mi)
        roster.retire(done)
        if progress is not None:
            progress(len(done))
        if on_step is not None:
            on_step(1)
        if on_progress is not None:
            on_progress(roster.reduction())
    roster.finish_running(progress)
    return roster.results()


def _check_batch(
    worlds: Sequence[GridMap], starts: torch.Tensor, seeds: Sequence[int], dims: int
) -> None:
    """Raise unless there is one floating start and one int seed per world."""
    b = len(worlds)
    if not isinstance(starts, torch.Tensor) or not starts.is_floating_point():
        raise InvalidDtypeError(
            f"starts must be a floating-point tensor of positions in metres, got "
            f"{getattr(starts, 'dtype', type(starts).__name__)}"
        )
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
    for s in seeds:
        check_seed("seeds", s)


class _Roster:
    """Which trial each row of the state holds, the records, and the finished results.

    The running trials hold the first ``active`` rows of the state, in trial order (so each
    step's batch is the same as gathering them); a finished trial's row is retired behind
    them, where its final belief stays (``TrialResult.belief`` is a view of it, no copy).
    """

    def __init__(
        self,
        state: TrialState,
        worlds: Sequence[GridMap],
        starts: torch.Tensor,
        seeds: Sequence[int],
        on_finish: Callable[[int, TrialResult], None] | None,
    ) -> None:
        b = len(worlds)
        self.state, self.worlds, self.starts, self.seeds = state, list(worlds), starts, seeds
        self.on_finish = on_finish
        self.trial_of = list(range(b))  # the trial in each row of the state
        self.active = b
        #: the rows' indices (the running ones are a prefix), on the beliefs' device
        self.rows = torch.arange(b, device=state.logodds.device)
        self.records: list[list[StepRecord]] = [[] for _ in range(b)]
        self.termination = ["" for _ in range(b)]
        self.initial = state.entropy.double().clone()
        self.initial_cover = state.coverage().tolist()
        self.finished: dict[int, TrialResult] = {}

    def done_at_start(self) -> list[tuple[int, int]]:
        """``(trial, row)`` of the trials whose first scan reached the entropy threshold."""
        st = self.state
        done = [(i, i) for i in range(len(self.worlds))
                if float(st.entropy[i]) <= float(st.thresholds[i])]  # fmt: skip
        for i, _ in done:
            self.termination[i] = "entropy"
        return done

    def reduction(self) -> float:
        """The mean over trials of the share of the attainable entropy reduction achieved."""
        st, a = self.state, self.active
        trials = torch.tensor(self.trial_of[:a], dtype=torch.long)
        initial = self.initial[trials]
        share = (initial - st.entropy[:a]) / (initial - st.thresholds[:a]).clamp_min(1e-12)
        done = sum(min(1.0, max(0.0, (r.initial_entropy - r.final_entropy)
                                / max(r.initial_entropy - r.entropy_threshold, 1e-12)))
                   for r in self.finished.values())  # fmt: skip
        return (float(share.clamp(0.0, 1.0).sum()) + done) / len(self.worlds)

    def finish(self, i: int, row: int) -> None:
        """Trial ``i``, in row ``row``, is done: its :class:`TrialResult`."""
        st = self.state
        self.finished[i] = TrialResult(
            seed=int(self.seeds[i]),
            start=tuple(float(v) for v in self.starts[i].tolist()),
            steps=tuple(self.records[i]),
            termination=self.termination[i],
            initial_entropy=float(self.initial[i]),
            entropy_threshold=float(st.thresholds[row]),
            belief=st.logodds[row],
            map_name=self.worlds[i].name,
            initial_coverage=float(self.initial_cover[i]),
            observable_cells=int(st.n_obs[row]),
        )
        if self.on_finish is not None:
            self.on_finish(i, self.finished[i])

    def retire(self, done: list[tuple[int, int]]) -> None:
        """Retire the rows of finished trials ``(trial, row)`` behind the running ones."""
        if not done:
            return
        active, trial_of = self.active, self.trial_of
        rows = self.state.retire([r for _, r in done], active)
        old = trial_of[:active]
        for r_old, r_new in zip((r for _, r in done), rows, strict=True):
            trial_of[r_new] = old[r_old]
        gone = {r for _, r in done}
        trial_of[: active - len(done)] = [t for r, t in enumerate(old) if r not in gone]
        for (i, _), r in zip(done, rows, strict=True):
            self.finish(i, r)
        self.active = active - len(done)

    def record(self, step: int, rows: Iterable[tuple], seconds: tuple[float, ...]) -> list:
        """Append the step's :class:`StepRecord` of every running trial; the ``(trial, row)``
        of those that finished (exhausted, or at the entropy threshold).

        ``rows``: per running row, ``(trial, pose, target, value, computed MI, entropy, path,
        backtracked, exhausted, informative, oracle MI, RMSE, coverage, frontier, threshold)``;
        ``seconds``: the step's MI, strategy and update times, shared by the rows.
        """
        share = 1.0 / self.active
        t_mi, t_reg, t_up = (t * share for t in seconds)
        done: list[tuple[int, int]] = []
        for row, (i, p0, p1, val, comp, ent, pl, bk, st, good, orc, err, cov, fr, thr) in (
            enumerate(rows)
        ):  # fmt: skip
            if st:
                self.termination[i] = "exhausted"
                done.append((i, row))
                continue
            self.records[i].append(StepRecord(
                step=step, pose=tuple(p0), action=tuple(p1),
                predicted_mi=val if good and not fr else math.nan,
                computed_mi=comp if good else math.nan, entropy=ent, path_length=pl,
                backtrack=bk, mi_seconds=t_mi, regression_seconds=t_reg, update_seconds=t_up,
                oracle_mi=orc, surrogate_rmse=err, coverage=cov, frontier=fr,
            ))  # fmt: skip
            if ent <= thr:
                self.termination[i] = "entropy"
                done.append((i, row))
        return done

    def finish_running(self, progress: Callable[[int], None] | None) -> None:
        """The trials still running reached ``max_steps``."""
        for row in range(self.active):
            i = self.trial_of[row]
            self.termination[i] = "max_steps"
            self.finish(i, row)
            if progress is not None:
                progress(1)

    def results(self) -> list[TrialResult]:
        """Every trial's result, in trial order."""
        return [self.finished[i] for i in range(len(self.worlds))]


def _step(
    state: TrialState,
    planner: Planner,
    roster: _Roster,
    config: ExplorationConfig,
    step: int,
    oracle: Sequence[bool] | None,
    record_computed_mi: bool,
) -> list[tuple[int, int]]:
    """One iteration of the running trials: the planner's decision, the diagnostics (outside
    the timed step), MapUpdate at the targets, the records; the finished ``(trial, row)``."""
    active = roster.active
    act = torch.tensor(roster.trial_of[:active], dtype=torch.long)
    # the step itself needs no autograd: inference mode drops its bookkeeping (~15 % of a
    # decision step); the persistent state stays normal tensors, updated in place
    with torch.inference_mode():
        g = OccupancyGrid.unchecked(state.logodds[:active], state.resolution, state.origin)
        p = state.pose[:active].clone()
        dec = planner.decide_unchecked(g, p, act)  # Algorithm 1's decision step
        watch = [bool(oracle[i]) for i in act.tolist()] if oracle else None
        oracle_best, rmse = _oracle_diagnostics(g, dec, config, watch, not planner.exact)
        computed = torch.full((active,), math.nan, dtype=torch.float64)
        if record_computed_mi and bool(dec.informative.any()):
            computed = _computed_mi(g, dec, config, computed)
        # --- MapUpdate at the new pose
        t0 = time.perf_counter()
        if bool(dec.exhausted.any()):
            moving = torch.nonzero(~dec.exhausted).squeeze(1)
            state.move(moving, dec.target[moving])
        else:  # every row moves (the same rows and targets, without the gathers)
            state.move(roster.rows[:active], dec.target)
        t_up = time.perf_counter() - t0
        rows = zip(
            act.tolist(), p.tolist(), dec.target.tolist(), dec.value.double().tolist(),
            computed.tolist(), state.entropy[:active].tolist(), state.path[:active].tolist(),
            dec.backtracked.tolist(), dec.exhausted.tolist(), dec.informative.tolist(),
            oracle_best.tolist(), rmse.tolist(), state.coverage(slice(0, active)).tolist(),
            dec.frontier.tolist(), state.thresholds[:active].tolist(), strict=True,
        )  # fmt: skip
        return roster.record(step, rows, (dec.mi_seconds, dec.strategy_seconds, t_up))


def _oracle_diagnostics(
    g: OccupancyGrid,
    dec: Decision,
    config: ExplorationConfig,
    watch: list[bool] | None,
    values_predicted: bool,
) -> tuple[torch.Tensor, torch.Tensor]:
    """`n` float64 best dense MI of the action space and, where the values are predictions
    over it, their RMSE against the dense MI, for the rows ``watch`` (NaN elsewhere)."""
    n = dec.value.shape[0]
    oracle_best = torch.full((n,), math.nan, dtype=torch.float64)
    rmse = torch.full((n,), math.nan, dtype=torch.float64)
    if watch is None or not any(watch):
        return oracle_best, rmse
    idx = torch.nonzero(torch.tensor(watch)).squeeze(1)
    sub_g = OccupancyGrid.unchecked(g.logodds[idx], g.resolution, g.origin)
    sub_space = dec.space.select(idx)
    dense = dense_information(sub_g, sub_space, config.sensor, config.model).double()
    neg = torch.tensor(-math.inf, dtype=torch.float64)
    oracle_best[idx] = torch.where(sub_space.mask, dense, neg).amax(dim=1)
    if values_predicted and dec.values.index is None and dense.shape[1]:
        values = dec.values.values[idx].double()
        err = torch.where(sub_space.mask, values - dense, 0.0).pow(2)
        rmse[idx] = (err.sum(1) / sub_space.mask.sum(1).clamp_min(1)).sqrt()
    return oracle_best, rmse


def _computed_mi(
    g: OccupancyGrid, dec: Decision, config: ExplorationConfig, computed: torch.Tensor
) -> torch.Tensor:
    """`n` float64 Algorithm 2's MI at each informative target (``computed`` elsewhere): a
    target that is one of the step's samples has its MI already, the others are computed."""
    smp, new, ok = dec.sample, dec.target, dec.informative
    pos, mi = smp.positions, dec.sample_mi
    looked_up = sample_target_mi(pos, smp.mask, new, ok, mi, computed)  # one pass on CPU
    if looked_up is not None:
        count, missed = looked_up
        if count:
            idx = torch.nonzero(missed).squeeze(1)
            mi = predict_information_unchecked(g, new[idx].unsqueeze(1), config.sensor,
                                               config.model, rows=idx)  # fmt: skip
            computed[idx] = mi.squeeze(1).double()
        return computed
    hit = (smp.positions == new.unsqueeze(1)).all(dim=-1) & smp.mask  # n x s
    known = ok & hit.any(dim=1)
    if bool(known.any()):
        j = hit.to(torch.uint8).argmax(dim=1, keepdim=True)
        got = torch.gather(dec.sample_mi, 1, j).squeeze(1).double()
        computed = torch.where(known, got, computed)
    idx = torch.nonzero(ok & ~known).squeeze(1)
    if idx.numel():
        mi = predict_information_unchecked(g, new[idx].unsqueeze(1), config.sensor, config.model,
                                           rows=idx)  # fmt: skip
        computed[idx] = mi.squeeze(1).double()
    return computed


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


def warm_up(
    world: GridMap, start: torch.Tensor, config: ExplorationConfig, trials: int = 1
) -> None:
    """Compile (or load from the disk cache) the fused kernels trials of ``config`` use, so that
    no timed step includes it: one step of one trial, and of ``trials`` in lockstep when that
    batch takes the kernels' parallel variants (Numba compiles each kernel on first use, a few
    seconds each on a fresh install; ~0.5 s to load them once cached). Nothing when the fused
    path is off.

    Args:
        world: a map the trials explore.
        start: `2` (or `3`) a start in it.
        config: the trials' configuration (its strategy picks the kernels).
        trials: the lockstep batch the trials will run in.
    """
    if not (fused_enabled() and fused_available()):
        return
    one = dataclasses.replace(config, max_steps=1)
    pose = start.reshape(1, -1)
    run_trials([world], pose, one, [0], record_computed_mi=False)
    if trials >= PARALLEL_MIN_BATCH and torch.get_num_threads() > 1:
        n = PARALLEL_MIN_BATCH
        run_trials([world] * n, pose.expand(n, -1), one, list(range(n)), record_computed_mi=False)
