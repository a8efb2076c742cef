"""True scans of the simulation: a cell-centred scan of the ground truth, integrated in a
window of the belief."""

from __future__ import annotations

import torch

from torch_explore.sensing.model import RangeSensor
from torch_explore.simulation.termination import KNOWN_LOGODDS
from torch_explore.world.grid import binary_entropy
from torch_explore.world.scans import centred_scans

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
    return_windows: bool = False,
) -> torch.Tensor | tuple:
    """Scan the true worlds from cell-centred poses and integrate the scans, in place.

    The scans are :func:`~torch_explore.world.scans.centred_scans` of the true worlds (no ray
    casting; only the window each stencil covers is read and written).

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
        return_windows: also return the :class:`~torch_explore.world.scans.ScanWindows`
            (which cells each scan observed), last.

    Returns:
        `n` float64 entropy drop of each updated belief, in bits; with ``observable``, also
        `n` int64 the change in observable cells out of the unknown band
        (:data:`~torch_explore.simulation.KNOWN_LOGODDS`).
    """
    win = centred_scans(logodds, occupied, trials, maps, poses, sensor, resolution, origin)
    crop, new = win.before, win.after
    # unobserved cells (and those outside the map) keep their value: their terms cancel
    if float64_entropy:
        drop = binary_entropy(crop.double()) - binary_entropy(new.double())
    else:
        drop = binary_entropy(crop).double() - binary_entropy(new).double()
    gained = None
    if observable is not None:
        _, h, w = logodds.shape
        which_obs = trials if observable_index is None else observable_index
        obs = torch.take(observable, which_obs.unsqueeze(1) * (h * w) + win.cells)
        obs &= win.windows.inside.reshape(obs.shape)
        known = (new.abs() >= KNOWN_LOGODDS).to(torch.int64) - (crop.abs() >= KNOWN_LOGODDS).long()
        gained = (known * obs).sum(dim=1)
    win.write(logodds)
    out = (drop.sum(dim=1),) if gained is None else (drop.sum(dim=1), gained)
    return (*out, win) if return_windows else (out[0] if gained is None else out)
