"""Dense exact ray casting: every boundary crossing of every beam, the first blocked one wins."""

from __future__ import annotations

import math

import torch

from torch_explore._checks import (
    check_finite,
    check_instance,
    check_origin,
    check_poses,
    check_positive,
    check_tensor,
    shape_str,
)
from torch_explore.exceptions import InvalidShapeError
from torch_explore.sensing.bounds import check_poses_in_map
from torch_explore.sensing.model import RangeSensor, by_heading
from torch_explore.sensing.traversal import centred_offset, traverse_beams

__all__ = [
    "RAY_CHUNK_ELEMENTS",
    "cast_rays",
    "cast_rays_unchecked",
    "ranges_from_blocked",
]


#: Upper bound on the number of (pose, beam, crossing) elements ``cast_rays`` holds at once.
#: Large pose sets are processed in chunks of poses that stay below it (262,144 elements, about
#: 10 MB of temporaries), so memory stays bounded for any ``N``. Chunks this small also let the
#: allocator reuse its buffers: on the 2-core benchmark machine 2^18 was faster than 2^16, 2^20
#: and 2^22 (fresh large buffers cost page faults).
RAY_CHUNK_ELEMENTS = 1 << 18


def _cast_chunk(
    occ_flat: torch.Tensor,
    poses: torch.Tensor,
    sensor: RangeSensor,
    resolution: float,
    origin: tuple[float, float],
    width: int,
) -> torch.Tensor:
    """Ranges for `Bf x n x 2` poses against `Bf x (H+2K)(W+2K)` padded flat maps."""
    offset = centred_offset(poses, resolution, origin)
    tr = traverse_beams(poses, sensor, resolution, origin, shared_offset=offset)
    start, idx_x, idx_y = tr.flat_index(width + 2 * tr.num_crossings)
    return ranges_from_blocked(occ_flat, start, ((tr.tx, idx_x), (tr.ty, idx_y)), sensor)


def ranges_from_blocked(
    blocked_flat: torch.Tensor,
    start: torch.Tensor,
    halves: tuple[tuple[torch.Tensor, torch.Tensor], ...],
    sensor: RangeSensor,
) -> torch.Tensor:
    """The range of each beam: the entry distance of its first blocking cell.

    Args:
        blocked_flat: `Bf x M` bool padded flat maps.
        start: `Bf x n` flat index of each pose's cell (a pose in a blocking cell sees 0).
        halves: ``(t, idx)`` pairs of `Bf x n x R x K` crossing distances (or broadcastable)
            and flat indices.
        sensor: gives ``max_range``.

    Returns:
        `Bf x n x R` ranges in metres, in ``[0, max_range]``.
    """
    bf = blocked_flat.shape[0]
    dtype = halves[0][0].dtype
    max_range = torch.tensor(sensor.max_range, dtype=dtype, device=blocked_flat.device)
    in_obstacle = torch.gather(blocked_flat, 1, start.reshape(bf, -1)).reshape(start.shape)
    best = torch.where(in_obstacle, 0.0, max_range).to(dtype).unsqueeze(-1)
    for t, idx in halves:
        blocked = torch.gather(blocked_flat, 1, idx.reshape(bf, -1)).reshape(idx.shape)
        best = torch.minimum(best, torch.where(blocked, t, max_range).amin(dim=-1))
    return best


def cast_rays(
    occupied: torch.Tensor,
    poses: torch.Tensor,
    sensor: RangeSensor,
    resolution: float,
    origin: tuple[float, float] = (0.0, 0.0),
) -> torch.Tensor:
    """Cast every beam of ``sensor`` from every pose against occupancy maps.

    Exact grid traversal: the range is the distance at which the beam enters the first blocking
    cell, ``max_range`` when nothing blocks within range or the beam leaves the map first. A pose
    inside a blocking cell returns 0 on every beam. When every pose of a chunk sits at a cell
    centre (to :data:`CENTRE_TOLERANCE` cells), the poses are evaluated at the exact centres
    with one shared traversal stencil (see :func:`centred_offset`). Poses are processed in
    chunks that keep at most :data:`RAY_CHUNK_ELEMENTS` (pose, beam, crossing) elements alive.

    Args:
        occupied: `*B x H x W` bool tensor, True where a cell blocks beams. Its batch shape
            broadcasts against that of ``poses`` (one map can serve many pose sets).
        poses: `*B x N x 2` floating tensor of sensor positions ``(x, y)`` in metres, anywhere
            inside the map (continuous, not only cell centres), or `*B x N x 3` poses
            ``(x, y, theta)``: the beams turn with the heading ``theta`` (radians; ``(x, y)``
            means heading 0).
        sensor: the :class:`RangeSensor` (``num_beams`` R, ``max_range``).
        resolution: cell size in metres (> 0).
        origin: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.

    Returns:
        `*B x N x R` tensor of ranges in metres, dtype of ``poses``, in ``[0, max_range]``.

    Raises:
        InvalidDtypeError: ``occupied`` is not bool or ``poses`` not floating point.
        InvalidShapeError: the shapes do not match the above or the batch shapes don't broadcast.
        InvalidValueError: NaN or inf poses, or a non-positive resolution.
        OutOfMapError: a pose lies outside the map.

    Example:
        >>> occ = torch.zeros(40, 40, dtype=torch.bool); occ[:, 30] = True
        >>> ranges = cast_rays(occ, torch.tensor([[1.0, 1.0]]), RangeSensor(), 0.05)
        >>> round(float(ranges[0, 0]), 6)  # beam 0 points at +x; the wall starts at x = 1.5
        0.5
    """
    check_tensor("occupied", occupied, trailing=(None, None), expected="*B x H x W", kind="bool")
    check_instance("sensor", sensor, RangeSensor)
    check_poses("poses", poses)
    check_finite("poses", poses)
    res = check_positive("resolution", resolution)
    org = check_origin("origin", origin)
    h, w = occupied.shape[-2:]
    try:
        batch = torch.broadcast_shapes(occupied.shape[:-2], poses.shape[:-2])
    except RuntimeError:
        raise InvalidShapeError(
            f"the batch shapes of occupied ({shape_str(occupied.shape[:-2])}) and poses "
            f"({shape_str(poses.shape[:-2])}) must broadcast"
        ) from None
    check_poses_in_map("poses", poses, (h, w), res, org)
    if poses.shape[-1] == 2:
        return cast_rays_unchecked(occupied, poses, sensor, res, org, batch)
    return by_heading(poses, sensor, lambda p, s: cast_rays_unchecked(occupied, p, s, res, org))


def cast_rays_unchecked(
    occupied: torch.Tensor,
    poses: torch.Tensor,
    sensor: RangeSensor,
    res: float,
    org: tuple[float, float],
    batch: torch.Size | None = None,
) -> torch.Tensor:
    """:func:`cast_rays` without the argument checks (for callers that validated already)."""
    h, w = occupied.shape[-2:]
    if batch is None:
        batch = torch.broadcast_shapes(occupied.shape[:-2], poses.shape[:-2])
    n = poses.shape[-2]
    bf = math.prod(batch)
    k = sensor.max_crossings(res)
    occ = occupied.to(poses.device).reshape(-1, h, w)
    occ_flat = torch.nn.functional.pad(occ, (k, k, k, k), value=False).reshape(occ.shape[0], -1)
    occ_flat = occ_flat.expand(bf, -1) if occ_flat.shape[0] == 1 else occ_flat
    if occ_flat.shape[0] != bf:  # a batch of maps broadcast against a larger pose batch
        occ_flat = occupied.to(poses.device).expand(*batch, h, w).reshape(bf, h, w)
        occ_flat = torch.nn.functional.pad(occ_flat, (k, k, k, k), value=False).reshape(bf, -1)
    p = poses.expand(*batch, n, 2).reshape(bf, n, 2)
    per_pose = sensor.num_beams * 2 * k * bf
    chunk = max(1, RAY_CHUNK_ELEMENTS // max(per_pose, 1))
    out = [
        _cast_chunk(occ_flat, p[:, i : i + chunk], sensor, res, org, w) for i in range(0, n, chunk)
    ] or [p.new_zeros(bf, 0, sensor.num_beams)]
    return torch.cat(out, dim=1).reshape(*batch, n, sensor.num_beams)
