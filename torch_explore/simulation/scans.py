"""True scans of the simulation: a cell-centred scan of the ground truth, integrated in a
window of the belief."""

from __future__ import annotations

import torch

from torch_explore.exceptions import InvalidValueError
from torch_explore.sensing.model import RangeSensor
from torch_explore.simulation.termination import KNOWN_LOGODDS
from torch_explore.world.grid import binary_entropy
from torch_explore.world.scans import centred_scans, fused_centred_scans

__all__ = [
    "mark_observed",
    "observe_true_scans",
]


def mark_observed(
    flags: torch.Tensor, rows: torch.Tensor, cells: torch.Tensor, seen: torch.Tensor
) -> torch.Tensor:
    """Flag cells in place and count the new ones (a team's record of what each robot, and
    the team, has observed).

    Args:
        flags: `F x H x W` bool flags (contiguous).
        rows: `n x q` int64 rows of ``flags`` for each of `n` scans.
        cells: `n x M` int64 flat indices ``row * W + col`` into one map.
        seen: `n x M` bool, the scan observed the cell (no cell twice in a scan where seen).

    Returns:
        `n x q` int64 the cells each row newly flagged.
    """
    flat = flags.view(flags.shape[0], -1)
    counts = []
    for q in range(rows.shape[1]):
        at = rows[:, q].unsqueeze(1)
        new = seen & ~flat[at, cells]
        counts.append(new.sum(dim=1))
        flat[at.expand_as(cells)[new], cells[new]] = True
    if not counts:
        return torch.zeros(rows.shape, dtype=torch.int64)
    return torch.stack(counts, dim=1)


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
    marks: tuple[torch.Tensor, torch.Tensor] | None = None,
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
        marks: with ``observable``, ``(flags, rows)``: `F x H x W` bool contiguous flags and
            `n x q` int64 rows of them (distinct between scans): the observable cells each
            scan observes are flagged in its rows (:func:`mark_observed`).

    Returns:
        `n` float64 entropy drop of each updated belief, in bits; with ``observable``, also
        `n` int64 the change in observable cells out of the unknown band
        (:data:`~torch_explore.simulation.KNOWN_LOGODDS`); with ``marks``, also `n x q` int64
        the cells newly flagged in each row.

    On CPU, with ``observable``, the fused kernel integrates the scans
    (:func:`~torch_explore.world.scans.fused_centred_scans`): the beliefs, counts and flags
    bit for bit; the drops with float64 cell entropies, equal to rounding.

    Raises:
        InvalidValueError: ``marks`` without ``observable``.
    """
    if marks is not None and observable is None:
        raise InvalidValueError("marks flag observable cells: pass observable with them")
    if observable is not None:
        out = fused_centred_scans(logodds, occupied, trials, maps, poses, sensor, resolution,
                                  origin, observable, observable_index, KNOWN_LOGODDS,
                                  marks)  # fmt: skip
        if out is not None:
            return out if marks is not None else out[:2]
    win = centred_scans(logodds, occupied, trials, maps, poses, sensor, resolution, origin)
    crop, new = win.before, win.after
    # unobserved cells (and those outside the map) keep their value: their terms cancel
    if float64_entropy:
        drop = binary_entropy(crop.double()) - binary_entropy(new.double())
    else:
        drop = binary_entropy(crop).double() - binary_entropy(new).double()
    gained = flagged = None
    if observable is not None:
        _, h, w = logodds.shape
        which_obs = trials if observable_index is None else observable_index
        obs = torch.take(observable, which_obs.unsqueeze(1) * (h * w) + win.cells)
        obs &= win.windows.inside.reshape(obs.shape)
        known = (new.abs() >= KNOWN_LOGODDS).to(torch.int64) - (crop.abs() >= KNOWN_LOGODDS).long()
        gained = (known * obs).sum(dim=1)
        if marks is not None:
            flagged = mark_observed(marks[0], marks[1], win.cells, win.observed & obs)
    win.write(logodds)
    if gained is None:
        return drop.sum(dim=1)
    return (drop.sum(dim=1), gained) if flagged is None else (drop.sum(dim=1), gained, flagged)
