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
from dataclasses import dataclass

import numpy as np
import torch

from torch_explore.actions import dense_information
from torch_explore.exceptions import ConfigurationError, InvalidShapeError, InvalidValueError
from torch_explore.explorer import (
    KNOWN_LOGODDS,
    ExplorationConfig,
    StepRecord,
    component_cells,
    entropy_threshold,
    free_components,
)
from torch_explore.grid import OccupancyGrid, binary_entropy, world_to_cell
from torch_explore.information import _beam_windows, _predict
from torch_explore.maps import GridMap
from torch_explore.planner import Planner
from torch_explore.raycaster import RayCaster
from torch_explore.sensor import RangeSensor, by_heading, cast_rays_unchecked, centred_offset

__all__ = ["TrialResult", "run_trial", "run_trials"]


@dataclass(frozen=True, eq=False)
class TrialResult:
    """The outcome of one exploration trial.

    Attributes:
        seed: the trial's seed.
        start: the start position ``(x, y)`` in metres (a pose ``(x, y, theta)`` over
            headings).
        steps: the :class:`StepRecord` of every iteration.
        terminated: ``"entropy"``, ``"max_steps"`` or ``"exhausted"``.
        initial_entropy: entropy after the first scan, bits.
        entropy_threshold: the trial's entropy threshold, bits.
        belief: the final belief, `H x W` log-odds: a view of the batch's one `B x H x W`
            belief tensor (no copy, so 64 trials on a 100 m map hold 1 GiB, not 2); ``clone()``
            it to keep (or pickle) one belief without the others' storage.
        map_name: the ground truth's name.
        initial_coverage: coverage after the first scan (see ``StepRecord.coverage``).
        observable_cells: the number of cells the trial can observe (coverage's denominator).
    """

    seed: int
    start: tuple[float, float]
    steps: tuple[StepRecord, ...]
    terminated: str
    initial_entropy: float
    entropy_threshold: float
    belief: torch.Tensor
    map_name: str
    initial_coverage: float = math.nan
    observable_cells: int = 0

    @property
    def final_entropy(self) -> float:
        """Entropy at the end, bits."""
        return self.steps[-1].entropy if self.steps else self.initial_entropy

    @property
    def path_length(self) -> float:
        """Distance travelled, metres."""
        return self.steps[-1].path_length if self.steps else 0.0

    @property
    def final_coverage(self) -> float:
        """Coverage at the end (share of observable cells out of the unknown band)."""
        return self.steps[-1].coverage if self.steps else self.initial_coverage

    @property
    def scans(self) -> int:
        """Scans integrated: the first, and one after every move."""
        return 1 + len(self.steps)

    @property
    def decisions(self) -> int:
        """Decisions made: one per move, and the last one of an exhausted trial."""
        return len(self.steps) + (self.terminated == "exhausted")

    @property
    def mean_decision_seconds(self) -> float:
        """Mean compute time of a decision (MI and strategy, not the map update), seconds."""
        if not self.steps:
            return 0.0
        return sum(s.decision_seconds for s in self.steps) / len(self.steps)

    def coverages(self) -> list[float]:
        """Coverage after the first scan and after every step."""
        return [self.initial_coverage] + [s.coverage for s in self.steps]

    @property
    def mean_step_seconds(self) -> float:
        """Mean decision + map-update time per step (MI, regression, update), seconds."""
        if not self.steps:
            return 0.0
        total = sum(s.mi_seconds + s.regression_seconds + s.update_seconds for s in self.steps)
        return total / len(self.steps)

    @property
    def trajectory(self) -> torch.Tensor:
        """`(K + 1) x 2` positions visited, from the start (`(K + 1) x 3` poses over
        headings)."""
        pts = [self.start] + [s.action for s in self.steps]
        return torch.tensor(pts, dtype=torch.float64)

    def entropies(self) -> list[float]:
        """Entropy after the first scan and after every step, bits."""
        return [self.initial_entropy] + [s.entropy for s in self.steps]


def observe_true_scans(
    logodds: torch.Tensor,
    occupied: torch.Tensor,
    trials: torch.Tensor,
    maps: torch.Tensor,
    poses: torch.Tensor,
    sensor: RangeSensor,
    resolution: float,
    origin: tuple[float, float],
    observable: torch.Tensor | None = None,
    observable_index: torch.Tensor | None = None,
    float64_entropy: bool = False,
) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
    """Scan the true worlds from cell-centred poses and integrate the scans, in place.

    For a pose at a cell centre, the true scan needs no ray casting: along each beam of the
    cached cell-centred stencil (the cells every caster traverses from a centre, in order),
    the cells before the first occupied one are observed free and that one occupied, which is
    what ``integrate_scan(pose, cast_rays(...))`` does (tested equal). Only the window the
    stencil covers is read and written.

    Args:
        logodds: `B x H x W` contiguous beliefs of every trial, updated in place.
        occupied: `Bm x H x W` bool true worlds.
        trials: `n` int64 trials to update.
        maps: `n` int64 world of each of them.
        poses: `n x 2` sensor positions at cell centres, metres (or `n x 3` poses
            ``(x, y, theta)``: the beams turn with the heading).
        sensor: the sensor.
        resolution: cell size in metres.
        origin: the grids' origin.
        observable: `B x H x W` bool cells each trial can observe, to count coverage (or
            `Bo x H x W` masks shared by trials, with ``observable_index``).
        observable_index: `n` int64 the mask of each updated trial (default ``trials``).
        float64_entropy: evaluate the cells' entropies in float64 (default: in the beliefs'
            dtype, then summed in float64).

    Returns:
        `n` float64 entropy drop of each updated belief, in bits; with ``observable``, also
        `n` int64 the change in observable cells out of the unknown band
        (:data:`~torch_explore.explorer.KNOWN_LOGODDS`).
    """
    n = trials.numel()
    _, h, w = logodds.shape
    heading = poses[:, 2] if poses.shape[-1] == 3 else None
    half, index, beams = _beam_windows(sensor, resolution, logodds.dtype, logodds.device,
                                       heading, n)  # fmt: skip
    ww = 2 * half + 1
    off = torch.arange(-half, half + 1, device=logodds.device)
    cells = world_to_cell(poses[:, :2], resolution, origin)  # n x 2 (row, col)
    rows, cols = cells[:, 0:1] + off, cells[:, 1:2] + off  # n x Ww
    rows_in, cols_in = rows.clamp(0, h - 1), cols.clamp(0, w - 1)
    row_ok, col_ok = rows_in == rows, cols_in == cols
    inside = (row_ok.unsqueeze(2) & col_ok.unsqueeze(1)).reshape(n, -1)
    local = (rows_in.unsqueeze(2) * w + cols_in.unsqueeze(1)).reshape(n, -1)  # n x Ww^2
    at = trials.unsqueeze(1) * (h * w) + local
    crop = torch.take(logodds, at)  # n x Ww^2 (take: a plain gather, faster than indexing)
    truth = torch.take(occupied, maps.unsqueeze(1) * (h * w) + local) & inside
    blocked_w = torch.nn.functional.pad(truth.view(torch.uint8), (0, 1))  # + a slot past
    eb = torch.gather(blocked_w, 1, index).reshape(n, *beams)  # along each beam
    # reached (no occupied cell before it): free, or occupied if it is the stopping cell
    code = torch.cumsum(eb, dim=-1, dtype=torch.uint8).sub_(eb).eq_(0).mul_(eb + 1)
    codes = torch.zeros_like(blocked_w)
    codes.scatter_reduce_(1, index, code.reshape(n, -1), "amax")  # occupied wins
    codes = codes[:, :-1].mul_(inside)
    window = OccupancyGrid.trusted(crop.reshape(n, ww, ww), resolution, origin)
    new = window.apply_codes(codes.reshape(n, ww, ww), sensor).reshape(n, -1)
    # unobserved cells (and those outside the map) keep their value: their terms cancel
    if float64_entropy:
        drop = binary_entropy(crop.double()) - binary_entropy(new.double())
    else:
        drop = binary_entropy(crop).double() - binary_entropy(new).double()
    gained = None
    if observable is not None:
        which_obs = trials if observable_index is None else observable_index
        obs = torch.take(observable, which_obs.unsqueeze(1) * (h * w) + local) & inside
        known = (new.abs() >= KNOWN_LOGODDS).to(torch.int64) - (crop.abs() >= KNOWN_LOGODDS).long()
        gained = (known * obs).sum(dim=1)
    if bool(row_ok.all()) and bool(col_ok.all()):  # the window lies in the map: write it whole
        logodds.view(-1).index_copy_(0, at.view(-1), new.view(-1))
    else:  # clamped indices repeat border cells: write only the observed ones
        touched = codes > 0
        logodds.view(-1)[at[touched]] = new[touched]
    return drop.sum(dim=1) if gained is None else (drop.sum(dim=1), gained)


#: Below this many poses per step the true scans use ``cast_rays`` (fewer, larger tensor ops
#: than the caster's lockstep jumps); measured crossover on the maze: ~16 poses.
SCAN_CASTER_POSES = 16


def _world_scanner(
    worlds: Sequence[GridMap], sensor: RangeSensor
) -> tuple[Callable[[torch.Tensor, torch.Tensor], torch.Tensor], torch.Tensor, torch.Tensor]:
    """``(scan, occupied, which)``: the distinct worlds `Bm x H x W`, each trial's world `B`,
    and ``scan(trials, poses)``, the `n x R` true ranges of trials ``trials`` at `n x 2` poses.

    One :class:`~torch_explore.raycaster.RayCaster` holds each distinct world once (trials of a
    case share their map); small batches, and sensors reaching beyond its tables, use
    ``cast_rays`` (both give identical ranges).
    """
    ref = worlds[0]
    res, origin = ref.resolution, ref.origin
    slot: dict[int, int] = {}
    for w in worlds:
        slot.setdefault(id(w), len(slot))
    distinct = {id(w): w for w in worlds}
    which = torch.tensor([slot[id(w)] for w in worlds], dtype=torch.long)
    occ = GridMap.stack(list(distinct.values()))
    caster: list[RayCaster | None] = []  # built at the first large batch (its tables cost ~1 s
    # per 2000 x 2000 map; lockstep runs from cell centres never need it)

    def scan(trials: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
        maps = which[trials]
        if poses.shape[0] >= SCAN_CASTER_POSES and not caster:
            try:
                caster.append(RayCaster(occ, sensor, res, origin))
            except ConfigurationError:
                caster.append(None)
        p = poses.unsqueeze(1)  # n x 1 x 2, or n x 1 x 3 with headings (the beams turned)
        if not caster or caster[0] is None or poses.shape[0] < SCAN_CASTER_POSES:
            one = occ[maps]

            def cast(q: torch.Tensor, s: RangeSensor) -> torch.Tensor:
                return cast_rays_unchecked(one, q, s, res, origin)

            return by_heading(p, sensor, cast)[:, 0]
        return by_heading(p, sensor, lambda q, s: caster[0].cast_unchecked(q, maps, s))[:, 0]

    return scan, occ, which


class _Trials:
    """The state of ``B`` trials against their ground truths, stepped in lockstep.

    Holds the beliefs ``logodds`` `B x H x W` (one tensor, the only per-trial map), poses
    `B x 2`, entropies and coverage counts, and applies MapUpdate (a true scan at new poses,
    integrated) to any subset of rows. The observable cells are kept once per free component of
    each distinct world (`M x H x W` ``masks``, row ``mask_of[i]`` for trial ``i``), so memory
    is the beliefs' plus a few maps. Shared by :func:`run_trials` and the Gymnasium environments
    (:mod:`torch_explore.envs`), so both compute the same beliefs bit for bit.

    Args:
        worlds: one ground-truth map per trial (same shape, resolution and origin).
        starts: `B x 2` start positions in metres, in free cells (checked), or `B x 3` poses.
        sensor: the range sensor.
        entropy_fraction: the share of the attainable entropy reduction that ends a trial.
        dims: 2 for positions, 3 for poses ``(x, y, theta)`` (starts `B x 2` get heading 0).
    """

    def __init__(
        self,
        worlds: Sequence[GridMap],
        starts: torch.Tensor,
        sensor: RangeSensor,
        entropy_fraction: float,
        dims: int = 2,
    ) -> None:
        b = len(worlds)
        ref = worlds[0]
        self.worlds = list(worlds)
        self.sensor = sensor
        self.entropy_fraction = entropy_fraction
        self.resolution, self.origin = ref.resolution, ref.origin
        self.scan, self.occ, self.which = _world_scanner(worlds, sensor)
        dtype = torch.float32
        self.pose = torch.zeros(b, dims, dtype=dtype)
        self.logodds = torch.zeros(b, *ref.shape, dtype=dtype)
        self.entropy = torch.zeros(b, dtype=torch.float64)
        self.thresholds = torch.zeros(b, dtype=torch.float64)
        self.n_obs = torch.ones(b, dtype=torch.long)
        self.covered = torch.zeros(b, dtype=torch.long)
        self.path = torch.zeros(b, dtype=torch.float64)
        self.mask_of = torch.zeros(b, dtype=torch.long)
        self.masks = torch.zeros(0, *ref.shape, dtype=torch.bool)
        self._labels: dict[int, np.ndarray] = {}  # free components of each distinct world
        self._mask_slot: dict[tuple[int, int], int] = {}  # (world, component) -> mask row
        self._mask_stats: list[tuple[float, int]] = []  # (entropy threshold, cells) per mask
        self.restart(torch.arange(b), starts)

    def _mask(self, trial: int, start: torch.Tensor) -> int:
        """The mask row of trial ``trial``'s observable cells from ``start``, made if new."""
        world_slot = int(self.which[trial])
        world = self.worlds[trial]
        labels = self._labels.get(world_slot)
        if labels is None:
            labels = self._labels[world_slot] = free_components(world)
        row, col = (int(v) for v in world_to_cell(start, self.resolution, self.origin))
        key = (world_slot, int(labels[row, col]))
        if key not in self._mask_slot:
            seen = component_cells(world, labels, key[1])
            thr = entropy_threshold(world, start, self.sensor, self.entropy_fraction, seen)
            self._mask_slot[key] = len(self._mask_stats)
            self._mask_stats.append((thr, max(1, int(seen.sum()))))
            self.masks = torch.cat((self.masks, seen.unsqueeze(0)))
        return self._mask_slot[key]

    def restart(self, ids: torch.Tensor, starts: torch.Tensor) -> None:
        """Start trials ``ids`` (`n` int64 rows) anew at `n x 2` ``starts``: an unknown belief,
        the first scan integrated, the path at 0.

        Raises:
            OutOfMapError: a start lies outside its map or in an obstacle.
        """
        for k, i in enumerate(ids.tolist()):
            self.worlds[i].check_free(f"starts[{i}]", starts[k, :2])
        res, origin, sensor = self.resolution, self.origin, self.sensor
        pose = starts.to(self.pose.dtype)
        if pose.shape[-1] < self.pose.shape[-1]:  # positions for poses: heading 0
            pose = torch.cat((pose, pose.new_zeros(pose.shape[0], 1)), dim=1)
        masks = [self._mask(i, starts[k, :2]) for k, i in enumerate(ids.tolist())]
        self.mask_of[ids] = torch.tensor(masks, dtype=torch.long)
        self.thresholds[ids] = torch.tensor([self._mask_stats[m][0] for m in masks],
                                            dtype=torch.float64)  # fmt: skip
        self.n_obs[ids] = torch.tensor([self._mask_stats[m][1] for m in masks])
        self.pose[ids] = pose
        self.path[ids] = 0.0
        for i in ids.tolist():  # row by row: no batch-sized temporaries
            self.logodds[i].zero_()
        h, w = self.logodds.shape[1:]
        self.entropy[ids] = float(h * w)  # an unknown cell holds exactly 1 bit
        self.covered[ids] = 0
        centred = torch.tensor(
            [centred_offset(p[:2], res, origin) is not None for p in pose], dtype=torch.bool
        )
        at = ids[centred]
        if at.numel():  # the first scan's window only (observe_true_scans), its entropy
            # evaluated in float64 as a whole-map recount would
            drop, gained = observe_true_scans(
                self.logodds, self.occ, at, self.which[at], pose[centred], sensor, res, origin,
                self.masks, self.mask_of[at], float64_entropy=True,
            )  # fmt: skip
            self.entropy[at] -= drop
            self.covered[at] += gained
        off = ids[~centred]
        if off.numel():  # continuous starts: the whole-map update
            self._integrate_whole(off, pose[~centred])

    def _integrate_whole(self, ids: torch.Tensor, poses: torch.Tensor) -> None:
        """MapUpdate of rows ``ids`` at continuous `n x 2` poses on the whole map (recounting
        their entropy and coverage), one row at a time."""
        r = self.scan(ids, poses)
        for k, i in enumerate(ids.tolist()):
            sub = OccupancyGrid.trusted(self.logodds[i : i + 1], self.resolution, self.origin)
            sub = sub.integrate_scan_unchecked(poses[k : k + 1], r[k : k + 1], self.sensor)
            self.logodds[i] = sub.logodds[0]
            self.entropy[i] = binary_entropy(sub.logodds[0].double()).sum()
            known = (sub.logodds[0].abs() >= KNOWN_LOGODDS) & self.masks[self.mask_of[i]]
            self.covered[i] = known.sum()

    def coverage(self, ids: torch.Tensor | slice = slice(None)) -> torch.Tensor:
        """`n` float64 share of the observable cells of rows ``ids`` out of the unknown band."""
        return self.covered[ids].double() / self.n_obs[ids].double()

    def move(self, ids: torch.Tensor, targets: torch.Tensor) -> None:
        """MapUpdate: rows ``ids`` (`n` int64, distinct) move to `n x 2` ``targets``, scan
        their true worlds there and integrate the scans; entropy, coverage, path and pose
        follow."""
        if ids.numel() == 0:
            return
        res, origin, sensor = self.resolution, self.origin, self.sensor
        if centred_offset(targets[:, :2], res, origin) is not None:  # only the scan's window
            drop, gained = observe_true_scans(
                self.logodds, self.occ, ids, self.which[ids], targets, sensor, res, origin,
                self.masks, self.mask_of[ids],
            )  # fmt: skip
            self.entropy[ids] -= drop
            self.covered[ids] += gained
        else:  # a continuous pose (a start given by the user): the whole-map update
            self._integrate_whole(ids, targets)
        step = (targets[:, :2].double() - self.pose[ids, :2].double()).norm(dim=1)
        self.path[ids] += step
        self.pose[ids] = targets.to(self.pose.dtype)

    def retire(self, rows: list[int], active: int) -> list[int]:
        """Move rows ``rows`` (among the first ``active``, the rows in use) behind the others:
        afterwards the rows in use are the first ``active - len(rows)`` in their old order, and
        the retired ones follow in ascending order of their old rows (their new rows returned,
        in the order given). In place, by following the permutation's cycles with one row of
        temporary memory; the per-trial vectors and worlds move alike."""
        gone = set(rows)
        order = [r for r in range(active) if r not in gone] + sorted(gone)
        done = [False] * active
        for j in range(active):
            if done[j] or order[j] == j:
                done[j] = True
                continue
            temp = self.logodds[j].clone()
            k = j
            while True:
                done[k] = True
                src = order[k]
                if src == j:
                    self.logodds[k] = temp
                    break
                self.logodds[k] = self.logodds[src]
                k = src
        perm = torch.tensor(order, dtype=torch.long)
        for t in (self.pose, self.entropy, self.thresholds, self.n_obs, self.covered, self.path,
                  self.mask_of, self.which):  # fmt: skip
            t[:active] = t[:active][perm]
        self.worlds[:active] = [self.worlds[r] for r in order]
        where = {r: j for j, r in enumerate(order)}
        return [where[r] for r in rows]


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
    state = _Trials(worlds, starts, sensor, config.entropy_fraction, dims)
    if starts.shape[1] < dims:  # positions as poses: heading 0
        starts = torch.cat((starts, starts.new_zeros(b, 1)), dim=1)
    res, origin = state.resolution, state.origin
    dtype = torch.float32
    pose, logodds, entropy, path = state.pose, state.logodds, state.entropy, state.path
    planner = Planner(config, (b,), [int(v) for v in seeds], config.max_steps + 2)
    planner._ensure_history(dtype, pose.device)  # a normal tensor, updated in inference mode
    values_predicted = not planner._exact  # the surrogate error applies to predictions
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
            g = OccupancyGrid.trusted(logodds[:active], res, origin)  # a view: no copy
            p = pose[:active].clone()
            dec = planner._decide(g, p, act)  # Algorithm 1's decision step
            space, new, best = dec.space, dec.target, dec.value
            ok, back, stuck = dec.informative, dec.backtracked, dec.exhausted
            t_mi, t_reg = dec.mi_seconds, dec.strategy_seconds
            oracle_best = torch.full((n_act,), math.nan, dtype=torch.float64)
            rmse = torch.full((n_act,), math.nan, dtype=torch.float64)
            watch = torch.tensor([bool(oracle[i]) for i in act.tolist()]) if oracle else None
            if watch is not None and bool(watch.any()):
                idx = torch.nonzero(watch).squeeze(1)
                sub_g = OccupancyGrid.trusted(g.logodds[idx], res, origin)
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
                    mi = _predict(g, new[idx].unsqueeze(1), sensor, config.model, rows=idx)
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
