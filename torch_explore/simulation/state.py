"""The public trial state: beliefs, poses, entropy and coverage of trials against their ground
truths, and MapUpdate at new poses."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from torch_explore.fused import norm_rounding_matches
from torch_explore.sensing.model import RangeSensor
from torch_explore.sensing.scanner import MapScanner
from torch_explore.sensing.traversal import centred_offset
from torch_explore.simulation.scans import mark_observed, observe_true_scans
from torch_explore.simulation.termination import (
    KNOWN_LOGODDS,
    component_cells,
    entropy_threshold,
    free_components,
)
from torch_explore.world.grid import OccupancyGrid, binary_entropy, world_to_cell
from torch_explore.world.maps import GridMap
from torch_explore.world.scans import FusedScans

__all__ = [
    "TrialState",
]


class TrialState:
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
        slot: dict[int, int] = {}  # each distinct world once (trials of a case share theirs)
        for w in worlds:
            slot.setdefault(id(w), len(slot))
        distinct = {id(w): w for w in worlds}
        #: `B` int64: each trial's world, a row of ``occ`` (`Bm x H x W` bool)
        self.which = torch.tensor([slot[id(w)] for w in worlds], dtype=torch.long)
        self.occ = GridMap.stack(list(distinct.values()))
        self.scanner = MapScanner(self.occ, sensor, self.resolution, self.origin)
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
        self._scans: FusedScans | None = None  # MapUpdate's kernel bound to this state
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
        r = self.scanner(self.which[ids], poses)
        for k, i in enumerate(ids.tolist()):
            sub = OccupancyGrid.unchecked(self.logodds[i : i + 1], self.resolution, self.origin)
            sub = sub.integrate_scan_unchecked(poses[k : k + 1], r[k : k + 1], self.sensor)
            self.logodds[i] = sub.logodds[0]
            self.entropy[i] = binary_entropy(sub.logodds[0].double()).sum()
            known = (sub.logodds[0].abs() >= KNOWN_LOGODDS) & self.masks[self.mask_of[i]]
            self.covered[i] = known.sum()

    def coverage(self, ids: torch.Tensor | slice = slice(None)) -> torch.Tensor:
        """`n` float64 share of the observable cells of rows ``ids`` out of the unknown band."""
        return self.covered[ids].double() / self.n_obs[ids].double()

    def move(
        self,
        ids: torch.Tensor,
        targets: torch.Tensor,
        marks: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> torch.Tensor | None:
        """MapUpdate: rows ``ids`` (`n` int64, distinct) move to `n x 2` ``targets``, scan
        their true worlds there and integrate the scans; entropy, coverage, path and pose
        follow.

        Args:
            ids: the rows that move.
            targets: their targets (`n x 3` poses when the state has headings).
            marks: ``(flags, rows)``: `F x H x W` bool contiguous flags and `n x q` int64 rows
                of them (distinct between moves): the observable cells each scan observes
                are flagged in its rows (a team's record of what each robot has observed).

        Returns:
            With ``marks``, the `n x q` int64 cells newly flagged in each row; None otherwise.
        """
        if ids.numel() == 0:
            return None if marks is None else torch.zeros(marks[1].shape, dtype=torch.int64)
        res, origin, sensor = self.resolution, self.origin, self.sensor
        flagged = None
        which, mask_of = self.which[ids], self.mask_of[ids]
        # the fused kernel first, the records updated in it too (None: it cannot run here,
        # or a pose is off its centre)
        records = None
        if targets.shape[-1] == self.pose.shape[-1] and norm_rounding_matches():
            records = (self.entropy, self.covered, self.path, self.pose)
        scans = self._scans
        if scans is None or not scans.binds(self.logodds, self.occ, self.masks, records):
            scans = self._scans = FusedScans(self.logodds, self.occ, sensor, res, origin,
                                             self.masks, KNOWN_LOGODDS, records)  # fmt: skip
        out = scans(ids, which, targets, mask_of, marks)
        if out is not None and records is not None:
            return out[2] if marks is not None else None
        if out is None and centred_offset(targets[:, :2], res, origin) is not None:
            out = observe_true_scans(self.logodds, self.occ, ids, which, targets, sensor, res,
                                     origin, self.masks, mask_of, marks=marks)  # fmt: skip
        if out is not None:  # only the scan's window was read and written
            # index_add_ (distinct rows): the values of ``x[ids] += v``, in one operation
            self.entropy.index_add_(0, ids, out[0].neg())
            self.covered.index_add_(0, ids, out[1])
            flagged = out[2] if marks is not None else None
        else:  # a continuous pose (a start given by the user): the whole-map update
            self._integrate_whole(ids, targets)
            if marks is not None:
                flagged = self.mark_scans(ids, targets, marks)
        step = torch.linalg.vector_norm(targets[:, :2].double() - self.pose[ids, :2].double(),
                                        dim=1)  # fmt: skip
        self.path.index_add_(0, ids, step)
        self.pose.index_copy_(0, ids, targets.to(self.pose.dtype))
        return flagged

    def mark_scans(
        self, ids: torch.Tensor, poses: torch.Tensor, marks: tuple[torch.Tensor, torch.Tensor]
    ) -> torch.Tensor:
        """Flag the observable cells that rows ``ids``' true scans at `n x 2|3` ``poses``
        observe, on the whole map (any pose; nothing is integrated), as :meth:`move`'s
        ``marks``; returns the `n x q` int64 cells newly flagged in each row."""
        h, w = self.logodds.shape[1:]
        grid = OccupancyGrid.unchecked(self.logodds[ids], self.resolution, self.origin)
        ranges = self.scanner(self.which[ids], poses)
        codes = grid.observe(poses.unsqueeze(1), ranges.unsqueeze(1), self.sensor)[:, 0]
        seen = (codes.flatten(1) != 0) & self.masks[self.mask_of[ids]].flatten(1)
        cells = torch.arange(h * w).expand(len(ids), -1)
        return mark_observed(marks[0], marks[1], cells, seen)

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
