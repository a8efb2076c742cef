"""Cell-centred scans of occupancy maps, integrated in a window of the beliefs.

For a pose at a cell centre, a scan of an occupancy map needs no ray casting: along each beam of
the cached cell-centred stencil (the cells every caster traverses from a centre, in order),
the cells before the first occupied one are observed free and that one occupied, which is what
``integrate_scan(pose, cast_rays(...))`` does (tested equal). Only the window the stencil
covers is read and written. The simulation's true scans (the ground truth's cells occupied) and
a team's predicted scans (Algorithm 2: the belief's cells above the occupied threshold) are
both this operation. On CPU, :func:`fused_centred_scans` integrates them in one kernel
(:mod:`torch_explore.fused`), the beliefs bit for bit as ``centred_scans(...).write``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import torch

from torch_explore.fused.scans import TrueScans
from torch_explore.sensing.model import RangeSensor
from torch_explore.sensing.stencils import beam_windows, heading_groups, stencil_tries
from torch_explore.world.grid import OccupancyGrid, world_to_cell
from torch_explore.world.windows import CellWindows, cell_windows

__all__ = [
    "FusedScans",
    "ScanWindows",
    "centred_scans",
    "fused_centred_scans",
    "scan_constants",
]


@dataclass(frozen=True, eq=False)
class ScanWindows:
    """`n` cell-centred scans, each in the window of cells its stencil covers (`M` cells).

    Attributes:
        windows: the :class:`~torch_explore.world.CellWindows` (clamped to the map).
        at: `n x M` int64 flat indices of the window cells into the `B x H x W` beliefs.
        codes: `n x M` uint8 observation codes (0 unobserved or outside the map,
            :data:`~torch_explore.world.CELL_FREE`, :data:`~torch_explore.world.CELL_OCCUPIED`).
        before: `n x M` the beliefs' log-odds in the windows before the scans.
        after: `n x M` the log-odds after integrating them.
    """

    windows: CellWindows
    at: torch.Tensor
    codes: torch.Tensor
    before: torch.Tensor
    after: torch.Tensor

    @property
    def cells(self) -> torch.Tensor:
        """`n x M` int64 flat indices ``row * W + col`` of the window cells into one map."""
        return self.windows.index.reshape(self.at.shape)

    @property
    def observed(self) -> torch.Tensor:
        """`n x M` bool, the cell was observed (it lies in the map: no cell twice)."""
        return self.codes > 0

    def write(self, logodds: torch.Tensor) -> None:
        """Write the scans' windows into the `B x H x W` contiguous ``logodds``, in place."""
        if self.windows.within_map():  # the window lies in the map: write it whole
            logodds.view(-1).index_copy_(0, self.at.view(-1), self.after.view(-1))
        else:  # clamped indices repeat border cells: write only the observed ones
            touched = self.codes > 0
            logodds.view(-1)[self.at[touched]] = self.after[touched]


def centred_scans(
    logodds: torch.Tensor,
    occupied: torch.Tensor,
    trials: torch.Tensor,
    maps: torch.Tensor,
    poses: torch.Tensor,
    sensor: RangeSensor,
    resolution: float,
    origin: tuple[float, float],
) -> ScanWindows:
    """Scan occupancy maps from cell-centred poses and integrate each scan in its window
    (nothing is written: :meth:`ScanWindows.write` does).

    Args:
        logodds: `B x H x W` contiguous beliefs.
        occupied: `Bm x H x W` bool occupancy maps the beams stop at.
        trials: `n` int64 beliefs to scan into.
        maps: `n` int64 map of each of them.
        poses: `n x 2` sensor positions at cell centres, metres (or `n x 3` poses
            ``(x, y, theta)``: the beams turn with the heading).
        sensor: the sensor.
        resolution: cell size in metres.
        origin: the grids' origin.

    Returns:
        The :class:`ScanWindows`.
    """
    n = trials.numel()
    _, h, w = logodds.shape
    heading = poses[:, 2] if poses.shape[-1] == 3 else None
    half, index, beams = beam_windows(sensor, resolution, logodds.dtype, logodds.device,
                                       heading, n)  # fmt: skip
    ww = 2 * half + 1
    off = torch.arange(-half, half + 1, device=logodds.device)
    cells = world_to_cell(poses[:, :2], resolution, origin)  # n x 2 (row, col)
    win = cell_windows(cells[:, 0:1], cells[:, 1:2], off, off, (h, w))  # n x Ww x Ww
    inside = win.inside.reshape(n, -1)
    local = win.index.reshape(n, -1)  # n x Ww^2
    at = win.batch_index(trials)
    crop = torch.take(logodds, at)  # n x Ww^2 (take: a plain gather, faster than indexing)
    truth = torch.take(occupied, maps.unsqueeze(1) * (h * w) + local) & inside
    blocked_w = torch.nn.functional.pad(truth.view(torch.uint8), (0, 1))  # + a slot past
    eb = torch.gather(blocked_w, 1, index).reshape(n, *beams)  # along each beam
    # reached (no occupied cell before it): free, or occupied if it is the stopping cell
    count = torch.uint8 if eb.shape[-1] < 255 else torch.int32  # (uint8: exact while S < 255)
    code = torch.cumsum(eb, dim=-1, dtype=count).sub_(eb).eq_(0).to(torch.uint8).mul_(eb + 1)
    codes = torch.zeros_like(blocked_w)
    codes.scatter_reduce_(1, index, code.reshape(n, -1), "amax")  # occupied wins
    codes = codes[:, :-1].mul_(inside)
    window = OccupancyGrid.unchecked(crop.reshape(n, ww, ww), resolution, origin)
    new = window.apply_codes(codes.reshape(n, ww, ww), sensor).reshape(n, -1)
    return ScanWindows(win, at, codes, crop, new)


def fused_centred_scans(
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
    known: float = 0.0,
    marks: tuple[torch.Tensor, torch.Tensor] | None = None,
    records: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor] | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None:
    """:func:`centred_scans` integrated into ``logodds`` in place by the fused kernel
    (``fused.kernels.true_scans``): the beliefs bit for bit as ``centred_scans(...).write``.

    Args:
        logodds, occupied, trials, maps, poses, sensor, resolution, origin: as for
            :func:`centred_scans` (``logodds`` updated in place).
        observable: `Bo x H x W` bool cells that count (coverage, marks), mask
            ``observable_index[i]`` (`n` int64; default ``trials``) for scan ``i``; None: no
            cell counts, none is flagged.
        known: cells with ``|log-odds| >= known`` are out of the unknown band.
        marks: ``(flags, rows)``: `F x H x W` bool contiguous flags and `n x q` int64 rows of
            them (the rows of different scans distinct); each observable cell scan ``i``
            observes is flagged in its rows ``rows[i]``, in place.

    Returns:
        ``(drop, gained, new)``: `n` float64 entropy drops in bits (cell entropies in float64,
        summed in the kernel's order), `n` int64 observable cells that left the unknown band,
        `n x q` int64 cells newly flagged in each row; or None where the fused path cannot run
        or a pose is off its cell's centre (nothing written: the caller takes another path).
    """
    scans = FusedScans(logodds, occupied, sensor, resolution, origin, observable, known, records)
    return scans(trials, maps, poses, observable_index, marks)


class FusedScans(TrueScans):
    """:func:`fused_centred_scans` bound to its persistent arguments: the beliefs, true maps,
    observable masks and per-trial records (their memory read once), so that a call passes
    only what changes between scans (the rows, maps, poses and marks): what a simulation's
    MapUpdate does at every step (:class:`~torch_explore.simulation.TrialState`). The seam's
    :class:`~torch_explore.fused.scans.TrueScans` with this sensor's stencil constants.

    Args:
        logodds, occupied, sensor, resolution, origin, observable, known, records: as for
            :func:`fused_centred_scans` (the tensors kept, and updated in place by calls).
    """

    def __init__(
        self,
        logodds: torch.Tensor,
        occupied: torch.Tensor,
        sensor: RangeSensor,
        resolution: float,
        origin: tuple[float, float],
        observable: torch.Tensor | None = None,
        known: float = 0.0,
        records: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor] | None = None,
    ) -> None:
        self.sensor, self.resolution, self.dtype = sensor, float(resolution), logodds.dtype
        constants = functools.partial(scan_constants, sensor, self.resolution, logodds.dtype)
        super().__init__(logodds, occupied, resolution, origin, observable, known, records,
                         constants, heading_groups)  # fmt: skip


@functools.lru_cache(maxsize=32)
def scan_constants(
    sensor: RangeSensor, resolution: float, dtype: torch.dtype, headings: tuple[float, ...]
) -> tuple:
    """The ``true_scans`` kernel's arguments fixed by the sensor, resolution, belief dtype and
    headings: the stencil tries' beam arrays and word window, then the log-odds hit, miss
    and clamps in the beliefs' dtype (cached: never written)."""
    tr = stencil_tries(sensor, resolution, dtype, headings)
    np_dtype = np.float32 if dtype == torch.float32 else np.float64
    inc = (sensor.logodds_hit, sensor.logodds_miss, sensor.logodds_min, sensor.logodds_max)
    return (*tr.beam_arrays, tr.word_window, *(np_dtype(v) for v in inc))
