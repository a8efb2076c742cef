"""The fused scan operations, typed wrappers of the ``scans`` kernels: the simulation's
cell-centred true scans integrated in place (for :mod:`torch_explore.world.scans`) and the
RayCaster's marches through its clearance tables (for :mod:`torch_explore.sensing.raycaster`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from torch_explore.fused.registry import (
    array,
    fused_operation,
    kernel_geometry,
    launch,
    runs_fused,
)

__all__ = ["TrueScans", "marches", "ray_march"]

#: No masks (`0 x 1 x 1` bool; never written): nothing counts, nothing is flagged.
_NO_MASKS = np.zeros((0, 1, 1), dtype=np.bool_)
#: No marks' rows (`0 x 0` int64).
_NO_ROWS = np.zeros((0, 0), dtype=np.int64)
#: No per-trial records for the kernel to update (empty pose, path, entropy, covered).
_NO_RECORDS = (np.zeros((0, 2), dtype=np.float32), np.zeros(0), np.zeros(0),
               np.zeros(0, dtype=np.int64))  # fmt: skip


def _int64(t: torch.Tensor) -> torch.Tensor:
    """``t`` as int64 (itself when it is)."""
    return t if t.dtype == torch.int64 else t.to(torch.int64)


@fused_operation("true_scans", reference="torch_explore.world.scans:centred_scans",
                 owner="torch_explore.world.scans", exact=True)  # fmt: skip
class TrueScans:
    """The ``true_scans`` kernel bound to its persistent arguments: the beliefs, true maps,
    observable masks and per-trial records (their memory read once, here), so that a call
    passes only what changes between scans (the rows, maps, poses and marks). The beliefs
    come out bit for bit as ``centred_scans(...).write``.

    Args:
        logodds: `B x H x W` beliefs, updated in place.
        occupied: `Bm x H x W` bool true maps.
        resolution, origin: the grid's geometry.
        observable: `Bo x H x W` bool cells that count (coverage, marks), or None.
        known: cells with ``|log-odds| >= known`` are out of the unknown band.
        records: the trials' ``(entropy, covered, path, pose)`` updated in place, or None.
        constants: the stencil tries' beam arrays, word window and the log-odds increments
            in the beliefs' dtype for the ascending headings given
            (``world.scans.scan_constants``).
        groups: the distinct headings of `n` headings, ascending, and each one's index
            (``sensing.heading_groups``).
    """

    def __init__(
        self,
        logodds: torch.Tensor,
        occupied: torch.Tensor,
        resolution: float,
        origin: tuple[float, float],
        observable: torch.Tensor | None,
        known: float,
        records: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor] | None,
        constants: Callable[[tuple[float, ...]], tuple],
        groups: Callable[[torch.Tensor], tuple[tuple[float, ...], torch.Tensor]],
    ) -> None:
        self.sources = (logodds, occupied, observable, records)
        self.constants, self.groups = constants, groups
        written = (logodds, *(() if records is None else records))
        #: whether the kernel can run on these tensors (CPU, those it writes contiguous, the
        #: fused path on)
        self.runs = runs_fused(occupied, *written) and all(t.is_contiguous() for t in written)
        if not self.runs:
            return
        book = _NO_RECORDS
        if records is not None:
            entropy, covered, path, pose = records
            book = (pose.numpy(), path.numpy(), entropy.numpy(), covered.numpy())
        self._head = (array(logodds), array(occupied))
        self._geo = kernel_geometry(float(resolution), (float(origin[0]), float(origin[1])))
        self._observable = _NO_MASKS if observable is None else array(observable)
        self._known = float(known)
        self._book = book
        #: the stencil's arrays for poses without headings (looked up once)
        self._level = constants((0.0,))

    def binds(
        self,
        logodds: torch.Tensor,
        occupied: torch.Tensor,
        observable: torch.Tensor | None,
        records: tuple[torch.Tensor, ...] | None,
    ) -> bool:
        """Whether this call is bound to exactly these tensors (the same objects)."""
        lo, occ, obs, rec = self.sources
        if not (lo is logodds and occ is occupied and obs is observable):
            return False
        if rec is None or records is None:
            return rec is records
        return all(a is b for a, b in zip(rec, records, strict=True))

    def __call__(
        self,
        trials: torch.Tensor,
        maps: torch.Tensor,
        poses: torch.Tensor,
        observable_index: torch.Tensor | None = None,
        marks: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None:
        """The scans of rows ``trials`` (`n`) in maps ``maps`` at `n x 2|3` cell-centred
        ``poses``, integrated in place.

        Args:
            trials, maps: `n` int rows of the beliefs and of the true maps.
            poses: `n x 2|3` poses in the beliefs' dtype.
            observable_index: `n` int64 mask of each scan (default ``trials``).
            marks: ``(flags, rows)``: `F x H x W` bool contiguous flags and `n x q` int64
                rows of them, flagged in place.

        Returns:
            ``(drop, gained, new)``: `n` float64 entropy drops, `n` int64 observable cells
            that left the unknown band, `n x q` int64 cells newly flagged; or None where the
            kernel cannot run or a pose is off its cell's centre (nothing written).
        """
        if not self.runs:
            return None
        flags, rows = (None, None) if marks is None else marks
        if flags is not None and not (flags.is_contiguous() and runs_fused(flags)):
            return None
        n = trials.numel()
        if poses.shape[-1] == 3:
            values, inv = self.groups(poses[:, 2])
            which, constants = inv.to(torch.int64).numpy(), None
        else:
            which, constants = np.zeros(n, dtype=np.int64), self._level
        trials = array(_int64(trials))
        drop = np.zeros(n, dtype=np.float64)
        gained = np.zeros(n, dtype=np.int64)
        new = np.zeros((n, 0 if rows is None else rows.shape[1]), dtype=np.int64)
        args = (
            *self._head,
            trials,
            array(_int64(maps)),
            array(poses),
            self._geo,
            which,
            *(constants or self.constants(values)),
            self._observable,
            trials if observable_index is None else array(_int64(observable_index)),
            self._known,
            _NO_MASKS if flags is None else array(flags),
            _NO_ROWS if rows is None else array(_int64(rows)),
            drop,
            gained,
            new,
            *self._book,
        )
        ran, centred = launch("true_scans", args, batch=n)
        if not (ran and centred):
            return None
        return torch.from_numpy(drop), torch.from_numpy(gained), torch.from_numpy(new)


def marches(poses: torch.Tensor) -> bool:
    """Whether :func:`ray_march` runs on these poses (the scanner picks its caster by it)."""
    return runs_fused(poses)


@fused_operation("ray_march", reference="torch_explore.sensing.raycaster:RayCaster.cast",
                 owner="torch_explore.sensing.raycaster", exact=True)  # fmt: skip
def ray_march(
    poses: torch.Tensor,
    maps: torch.Tensor,
    clearance: torch.Tensor,
    layout: tuple[int, int, int, int],
    resolution: float,
    origin: tuple[float, float],
    beams: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor],
    max_range: float,
    span: int,
    num_beams: int,
) -> torch.Tensor | None:
    """The RayCaster's ranges of `P x 2|3` ``poses``, each against map ``maps[p]``, every
    beam marched through the clearance tables in one compiled loop (the eager caster's
    expressions in the poses' dtype: the ranges bit for bit).

    Args:
        poses: `P x 2|3` poses; ``maps`` `P` int rows of the maps.
        clearance: the caster's flat clearance tables.
        layout: ``(pad, padded width, cells per map, tables)``.
        resolution, origin: the maps' geometry.
        beams: the beams' float constants, int constants, need tables and need values.
        max_range: the sensor's range; ``span`` ``2 pad + 1``; ``num_beams`` ``R``.

    Returns:
        `P x R` ranges in the poses' dtype, or None where the kernel cannot run.
    """
    if not runs_fused(poses, clearance):
        return None
    ranges = poses.new_empty(poses.shape[0], num_beams)
    geo = kernel_geometry(float(resolution), tuple(origin))
    args = (array(poses), array(maps), np.array(layout, dtype=np.int64), geo, array(clearance),
            *(array(b) for b in beams), float(max_range), span, ranges.numpy())  # fmt: skip
    return ranges if launch("ray_march", args, batch=poses.shape[0])[0] else None
