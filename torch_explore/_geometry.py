"""World <-> grid coordinates, written once so every module rounds the same way (private)."""

from __future__ import annotations

import numpy as np
import torch

__all__ = [
    "CENTRE_TOLERANCE",
    "all_last",
    "cells_and_centred",
    "floor_coordinates",
    "floor_coordinates_numpy",
    "grid_coordinates",
    "is_centred",
]

#: Poses within this many cells of their cell's centre (on both axes) count as centred: 50 um
#: at 0.05 m cells, well above float32 rounding of positions of tens of metres.
CENTRE_TOLERANCE = 1e-3


def grid_coordinates(
    points: torch.Tensor, resolution: float, origin: tuple[float, float]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Continuous grid coordinates ``(gx, gy)`` (column, row units) of world points `... x 2`.

    Computed as ``(p - origin) * (1 / resolution)``, one correctly rounded multiplication, so
    that the cell a point falls in is the same for the traversal, the map lookups and the
    tests' references (torch may divide by a scalar through its reciprocal; this makes that
    explicit and identical everywhere).
    """
    inv = 1.0 / float(resolution)
    return (points[..., 0] - origin[0]) * inv, (points[..., 1] - origin[1]) * inv


def floor_coordinates(
    points: torch.Tensor, resolution: float, origin: tuple[float, float]
) -> tuple[torch.Tensor, torch.Tensor]:
    """`... x 2` grid coordinates ``(gx, gy)`` of world points, both axes in one pass (the
    values of :func:`grid_coordinates`), and their floors (the cell's column and row)."""
    g = (points - points.new_tensor(origin)).mul_(1.0 / float(resolution))
    return g, torch.floor(g)


def floor_coordinates_numpy(
    points: np.ndarray, resolution: float, origin: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`floor_coordinates` of a NumPy array `... x 2`, bit for bit: the origin and ``1 /
    resolution`` rounded to the points' dtype, one subtraction and one multiplication in it
    (as torch computes them), and the floors as int64 ``(column, row)``."""
    dt = points.dtype.type
    g = (points - np.array(origin, dtype=points.dtype)) * dt(1.0 / float(resolution))
    return g, np.floor(g).astype(np.int64)


def cells_and_centred(
    points: torch.Tensor, resolution: float, origin: tuple[float, float]
) -> tuple[torch.Tensor, bool]:
    """The cells of world points and whether all of them sit at their cells' centres.

    One pass over both axes with the values of :func:`grid_coordinates`, for the hot paths
    that need both (a few tensor ops instead of a dozen).

    Returns:
        ``(cells, centred)``: `... x 2` int64 ``(row, col)`` (as
        :func:`~torch_explore.world.grid.world_to_cell`), and True when every point lies within
        :data:`CENTRE_TOLERANCE` cells of its cell's centre on both axes (as
        :func:`~torch_explore.sensing.centred_offset`; False for no points).
    """
    g, low = floor_coordinates(points, resolution, origin)
    return low.flip(-1).to(torch.int64), is_centred(g, low)


def is_centred(g: torch.Tensor, low: torch.Tensor) -> bool:
    """Whether every point of grid coordinates ``g`` (`... x 2`, with ``low = floor(g)``, as
    :func:`floor_coordinates` returns them) lies within :data:`CENTRE_TOLERANCE` of its cell's
    centre on both axes (False for no points)."""
    return g.numel() > 0 and float((g - low).detach().sub_(0.5).abs_().amax()) <= CENTRE_TOLERANCE


def all_last(x: torch.Tensor) -> torch.Tensor:
    """``x.all(dim=-1)`` for a bool tensor, as the minimum of its bytes: the same result,
    3-4x faster on CPU for the short last dimensions of line-of-sight checks."""
    if x.shape[-1] == 0:
        return torch.ones(x.shape[:-1], dtype=torch.bool, device=x.device)
    return x.view(torch.uint8).amin(dim=-1).bool()
