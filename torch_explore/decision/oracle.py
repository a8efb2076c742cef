"""The dense oracle: the predicted MI of every action of the space (what the surrogates
approximate from a few samples; beyond the paper, a diagnostic and a strategy)."""

from __future__ import annotations

from typing import Literal

import torch

from torch_explore._checks import check_instance
from torch_explore.decision.information import (
    MODELS,
    predict_information_unchecked,
)
from torch_explore.decision.space import ActionSpace
from torch_explore.exceptions import InvalidValueError
from torch_explore.sensing.model import RangeSensor
from torch_explore.world.grid import OccupancyGrid

__all__ = [
    "dense_information",
]


def dense_information(
    grid: OccupancyGrid,
    space: ActionSpace,
    sensor: RangeSensor,
    model: Literal["deterministic", "expected"] = "deterministic",
) -> torch.Tensor:
    """The dense oracle: predicted MI of every action of the space.

    Args:
        grid: the belief the space was built from, `*B x H x W`.
        space: the :class:`ActionSpace`.
        sensor: the sensor.
        model: the beam model of :func:`predict_information`.

    Returns:
        `*B x A` MI in bits, 0 at masked slots (use ``space.mask``).
    """
    if model not in MODELS:
        raise InvalidValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    check_instance("grid", grid, OccupancyGrid)
    check_instance("space", space, ActionSpace)
    check_instance("sensor", sensor, RangeSensor)
    mi = predict_information_unchecked(grid, space.positions.to(grid.logodds.dtype), sensor, model)
    return torch.where(space.mask, mi, torch.zeros_like(mi))
