"""A decision's candidates: the action space, its Sobol sample and the samples' MI (the first
half of Algorithm 1's step), in one call."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

from torch_explore.decision.information import (
    predict_information_unchecked,
    stencil_mi_constants,
)
from torch_explore.decision.sampling import polar_sobol_points, sample_actions
from torch_explore.decision.space import (
    ActionSample,
    ActionSpace,
    action_space_unchecked,
    cell_centred_space_call,
    check_action_space_size,
)
from torch_explore.fused.actions import (
    compacted,
)
from torch_explore.fused.decision import space_sample_mi
from torch_explore.sensing.model import RangeSensor
from torch_explore.world.grid import OccupancyGrid

__all__ = [
    "sampled_space_information",
]


def sampled_space_information(
    grid: OccupancyGrid,
    robot: torch.Tensor,
    sensor: RangeSensor,
    radius: float,
    free_threshold: float,
    samples: int,
    seeds: Sequence[int],
    model: str,
    known: OccupancyGrid | None = None,
    blocked: torch.Tensor | None = None,
) -> tuple[ActionSpace, ActionSample, torch.Tensor]:
    """A decision's first half: the action space (no footprint), its Sobol sample and the
    samples' MI, 0 where a sample is masked; the values of
    ``space = action_space_unchecked(known or grid, robot, sensor, radius, free_threshold)``
    (``.without_cells(blocked)`` with ``blocked``), ``sample = sample_actions(space, samples,
    seeds)`` and ``predict_information_unchecked(grid, sample.positions, sensor, model)``, bit
    for bit. On CPU, for cell-centred robots, the three run as one kernel call
    (``space_sample_mi``) after the Sobol points; elsewhere, or where the kernel stops at a
    stage, those calls.

    Args:
        grid: flattened beliefs `n x H x W` (the MI's).
        robot: `n x 2` positions in the beliefs' dtype.
        sensor, radius, free_threshold: as for :func:`action_space`.
        samples: the samples per robot (>= 1); seeds: one per robot (unchecked).
        model: the beam model of the MI.
        known: the beliefs the space is built on, when not ``grid`` (same shape and dtype).
        blocked: `n x H x W` bool cells no action may lie in, or None.
    """
    base = grid if known is None else known
    res, origin = grid.resolution, grid.origin
    lo = base.logodds
    bf, h, w = lo.shape
    reach = min(radius, sensor.max_range)
    m = min(math.ceil(reach / res) + 1, max(h, w))
    call = None
    fits = lo.dtype in (torch.float32, torch.float64) and grid.logodds.dtype == lo.dtype
    if bf and fits and (blocked is None or blocked.dtype == torch.bool):
        check_action_space_size(m, bf, radius, res)
        call = cell_centred_space_call(lo, robot, res, origin, m, reach, free_threshold)
    if call is not None:
        dtype, n = lo.dtype, samples
        r, cos_t, sin_t = polar_sobol_points(n, seeds, dtype, radius)
        index = torch.empty(bf, n, dtype=torch.long)
        sample_mask = torch.empty(bf, n, dtype=torch.bool)
        exhausted = torch.empty(bf, dtype=torch.bool)
        positions = torch.empty(bf, n, 2, dtype=dtype)
        mi = torch.empty(bf, n, dtype=dtype)
        constants = stencil_mi_constants(sensor, float(res), dtype, (0.0,), model)
        which = np.zeros((bf, n), dtype=np.int32)  # heading 0
        outputs = (r, cos_t, sin_t, index, sample_mask, exhausted, positions)
        got = space_sample_mi(call[0], blocked, outputs, grid.logodds, which, constants, mi)
        if got is not None and got[0] >= 0:
            pos, cells, mask = compacted(call[1], got[0])
            space = ActionSpace(positions=pos, cells=cells, mask=mask, robot=robot, radius=radius)
            if got[1] == 0:
                if blocked is not None:
                    space = space.without_cells(blocked)
                sample_set = sample_actions(space, samples, seeds)
            else:  # (the kernel masked the blocked actions)
                sample_set = ActionSample(index=index, positions=positions, mask=sample_mask,
                                          exhausted=exhausted)  # fmt: skip
            if got[1] == 2:
                return space, sample_set, mi
            return space, sample_set, _masked_information(grid, sample_set, sensor, model)
    space = action_space_unchecked(base, robot, sensor, radius, free_threshold)
    if blocked is not None:
        space = space.without_cells(blocked)
    sample_set = sample_actions(space, samples, seeds)
    return space, sample_set, _masked_information(grid, sample_set, sensor, model)


def _masked_information(
    grid: OccupancyGrid, sample: ActionSample, sensor: RangeSensor, model: str
) -> torch.Tensor:
    """The samples' MI, 0 where a sample is masked."""
    mi = predict_information_unchecked(grid, sample.positions, sensor, model)
    return torch.where(sample.mask, mi, torch.zeros_like(mi))
