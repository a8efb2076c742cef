"""Checks that positions lie inside a map (the public boundary of every caster and model)."""

from __future__ import annotations

import numpy as np
import torch

from torch_explore._checks import (
    check_finite,
    cpu_values,
)
from torch_explore._geometry import grid_coordinates
from torch_explore.exceptions import OutOfMapError

__all__ = [
    "check_coordinates_in_map",
    "check_poses_in_map",
]


def check_poses_in_map(
    name: str,
    poses: torch.Tensor,
    shape: tuple[int, int],
    resolution: float,
    origin: tuple[float, float],
) -> None:
    """Raise :class:`OutOfMapError` unless every position lies inside the map.

    Args:
        name: the argument's name for the message.
        poses: `... x 2` positions in metres.
        shape: ``(H, W)`` of the map.
        resolution: cell size in metres.
        origin: world ``(x, y)`` of the map's outer corner.
    """
    h, w = shape
    a = cpu_values(poses)
    if a is not None and a.ndim and a.shape[-1] >= 2:  # grid_coordinates' values, in NumPy
        dt = a.dtype.type
        inv = dt(1.0 / float(resolution))
        with np.errstate(all="ignore"):  # (inf and huge positions: torch does not warn)
            gx = (a[..., 0] - dt(float(origin[0]))) * inv
            gy = (a[..., 1] - dt(float(origin[1]))) * inv
        if bool(((gx >= 0) & (gx < w) & (gy >= 0) & (gy < h)).all()):
            return
    gx, gy = grid_coordinates(poses, resolution, origin)
    inside = (gx >= 0) & (gx < w) & (gy >= 0) & (gy < h)
    x1, y1 = origin[0] + w * resolution, origin[1] + h * resolution
    if not bool(inside.all()):
        first = poses[..., :2].reshape(-1, 2)[~inside.reshape(-1)][0].tolist()
        raise OutOfMapError(
            f"{name} must lie inside the map x in [{origin[0]:g}, {x1:g}), y in "
            f"[{origin[1]:g}, {y1:g}) metres; got {int((~inside).sum())} outside, first "
            f"({first[0]:g}, {first[1]:g})"
        )


def check_coordinates_in_map(
    name: str,
    poses: torch.Tensor,
    g: torch.Tensor,
    shape: tuple[int, int],
    resolution: float,
    origin: tuple[float, float],
) -> None:
    """:func:`~torch_explore._checks.check_finite` and :func:`check_poses_in_map` of `... x 2`
    or `... x 3` ``poses`` in one reduction, from the grid coordinates ``g`` (`... x 2`, as
    :func:`~torch_explore._geometry.floor_coordinates` computes them) of the positions in the
    dtype they are used in: NaN and inf fail the range test too, and on failure the two
    checks, run on ``poses`` as given, say which it was."""
    h, w = shape
    ok = ((g >= 0) & (g < g.new_tensor((w, h)))).all()
    if poses.shape[-1] == 3:
        ok &= torch.isfinite(poses[..., 2]).all()
    if not bool(ok):
        check_finite(name, poses)
        check_poses_in_map(name, poses, shape, resolution, origin)
        # both pass only when a position lies in the map as given but rounds out of it in
        # the dtype it is used in (the grid's)
        raise OutOfMapError(f"{name} must lie inside the map in the grid's dtype")
