"""True scans of the simulation: a cell-centred scan of the ground truth, integrated in a
window of the belief."""

from __future__ import annotations

import numpy as np
import torch

from torch_explore.fused import array, launch, runs_fused
from torch_explore.sensing.model import RangeSensor
from torch_explore.sensing.stencils import heading_groups, stencil_tries
from torch_explore.simulation.termination import KNOWN_LOGODDS
from torch_explore.world.grid import binary_entropy, world_to_cell
from torch_explore.world.scans import centred_scans

__all__ = [
    "observe_true_scans",
]


def _fused_true_scans(
    logodds: torch.Tensor,
    occupied: torch.Tensor,
    trials: torch.Tensor,
    maps: torch.Tensor,
    poses: torch.Tensor,
    sensor: RangeSensor,
    resolution: float,
    origin: tuple[float, float],
    observable: torch.Tensor,
    observable_index: torch.Tensor | None,
) -> tuple[torch.Tensor, torch.Tensor] | None:
    """:func:`observe_true_scans` by the fused kernel (the beliefs updated in place, bit for
    bit; the entropy drops' cell entropies in float64), or None where it cannot run."""
    if not logodds.is_contiguous():
        return None
    n = trials.numel()
    heading = poses[:, 2] if poses.shape[-1] == 3 else None
    values, inv = heading_groups(heading)
    which = np.zeros(n, dtype=np.int64) if inv is None else inv.to(torch.int64).numpy()
    tr = stencil_tries(sensor, float(resolution), logodds.dtype, values)
    cells = world_to_cell(poses[:, :2], resolution, origin).flip(-1)  # (column, row)
    np_dtype = np.float32 if logodds.dtype == torch.float32 else np.float64
    drop = np.zeros(n, dtype=np.float64)
    gained = np.zeros(n, dtype=np.int64)
    args = (
        array(logodds),
        array(occupied),
        array(trials.to(torch.int64)),
        array(maps.to(torch.int64)),
        array(cells.to(torch.int64)),
        which,
        *tr.beam_arrays,
        tr.word_window,
        np_dtype(sensor.logodds_hit),
        np_dtype(sensor.logodds_miss),
        np_dtype(sensor.logodds_min),
        np_dtype(sensor.logodds_max),
        array(observable),
        array((trials if observable_index is None else observable_index).to(torch.int64)),
        KNOWN_LOGODDS,
        drop,
        gained,
    )
    if not launch("true_scans", args, batch=n)[0]:
        return None
    return torch.from_numpy(drop), torch.from_numpy(gained)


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
    if not return_windows and observable is not None and runs_fused(logodds, occupied):
        out = _fused_true_scans(logodds, occupied, trials, maps, poses, sensor, resolution,
                                origin, observable, observable_index)  # fmt: skip
        if out is not None:
            return out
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
