"""World <-> grid coordinates, written once so every module rounds the same way (private)."""

from __future__ import annotations

import torch

__all__ = ["grid_coordinates"]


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
