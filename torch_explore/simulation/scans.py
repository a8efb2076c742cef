"""True scans of the simulation: a cell-centred scan of the ground truth, integrated in a
window of the belief."""

from __future__ import annotations

import torch

from torch_explore.sensing.model import RangeSensor
from torch_explore.sensing.stencils import beam_windows
from torch_explore.simulation.termination import (
    KNOWN_LOGODDS,
)
from torch_explore.world.grid import OccupancyGrid, binary_entropy, world_to_cell
from torch_explore.world.windows import cell_windows

__all__ = [
    "observe_true_scans",
]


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
        (:data:`~torch_explore.simulation.KNOWN_LOGODDS`).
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
    code = torch.cumsum(eb, dim=-1, dtype=torch.uint8).sub_(eb).eq_(0).mul_(eb + 1)
    codes = torch.zeros_like(blocked_w)
    codes.scatter_reduce_(1, index, code.reshape(n, -1), "amax")  # occupied wins
    codes = codes[:, :-1].mul_(inside)
    window = OccupancyGrid.unchecked(crop.reshape(n, ww, ww), resolution, origin)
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
    if win.within_map():  # the window lies in the map: write it whole
        logodds.view(-1).index_copy_(0, at.view(-1), new.view(-1))
    else:  # clamped indices repeat border cells: write only the observed ones
        touched = codes > 0
        logodds.view(-1)[at[touched]] = new[touched]
    return drop.sum(dim=1) if gained is None else (drop.sum(dim=1), gained)
