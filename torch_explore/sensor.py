"""The range sensor: inverse sensor model, exact batched grid traversal and ray casting.

A beam from position ``p`` with direction ``d`` visits exactly the grid cells its segment
``[0, max_range]`` passes through (Amanatides-Woo). In tensor form no loop is needed: the
distances at which the beam crosses vertical cell boundaries form an arithmetic sequence
``tx_k``, those of horizontal boundaries another, ``ty_l``. Crossing ``tx_k`` enters column
``c0 + sx (k + 1)`` in the row reached after the ``#{l : ty_l < tx_k}`` horizontal crossings that
come before it, and symmetrically for ``ty_l`` (``#{k : tx_k <= ty_l}``). Both counts are one
``torch.searchsorted`` each, so every cell a beam enters, with the distance at which it enters,
comes out of a handful of batched tensor operations over ``*B x N x R x S``.

At an exact grid corner (``tx_k == ty_l``) the traversal steps in x first, so it visits the
x-neighbour for a length of zero before the diagonal cell; the slow reference in the tests does
the same. A visited cell is one the beam enters at a distance ``< max_range``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from torch_explore._checks import (
    check_finite,
    check_origin,
    check_positive,
    check_tensor,
    shape_str,
)
from torch_explore.exceptions import ConfigurationError, InvalidShapeError, OutOfMapError

__all__ = [
    "RangeSensor",
    "BeamTraversal",
    "traverse_beams",
    "cast_rays",
    "check_poses_in_map",
    "RAY_CHUNK_ELEMENTS",
]

#: Upper bound on the number of (pose, beam, crossing) elements ``cast_rays`` holds at once.
#: Large pose sets are processed in chunks of poses that stay below it (262,144 elements, about
#: 10 MB of temporaries), so memory stays bounded for any ``N``. Chunks this small also let the
#: allocator reuse its buffers: on the 2-core benchmark machine 2^18 was faster than 2^16, 2^20
#: and 2^22 (fresh large buffers cost page faults).
RAY_CHUNK_ELEMENTS = 1 << 18


def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


@dataclass(frozen=True)
class RangeSensor:
    """A 360-degree planar range sensor and its inverse sensor model.

    Beam ``j`` points at angle ``2 pi j / num_beams`` from +x, counter-clockwise. The inverse
    sensor model is given as probabilities and applied in log-odds: a cell observed occupied adds
    ``logit(prob_hit)``, a cell observed free adds ``logit(prob_miss)``, and the result is clamped
    to ``[logit(clamp_min), logit(clamp_max)]``. The defaults 0.7 / 0.4 / 0.12 / 0.97 are
    OctoMap's (Hornung et al., 2013), the field's common choice; beams and range are the paper's
    (Section 5.1: 360 beams at 1 degree, 1 m).

    Args:
        num_beams: number of beams ``R``, evenly spread over the full circle.
        max_range: the maximum range in metres; a beam that hits nothing returns it.
        prob_hit: occupancy probability of a cell observed occupied, in (0.5, 1).
        prob_miss: occupancy probability of a cell observed free, in (0, 0.5).
        clamp_min: lower clamp of a cell's occupancy probability, in (0, 0.5).
        clamp_max: upper clamp of a cell's occupancy probability, in (0.5, 1).
        occupied_threshold: a belief cell blocks a *predicted* beam when its occupancy
            probability is above this value (0.5: unknown cells do not block).

    Example:
        >>> sensor = RangeSensor(num_beams=360, max_range=1.0)
        >>> round(sensor.logodds_hit, 4)
        0.8473
    """

    num_beams: int = 360
    max_range: float = 1.0
    prob_hit: float = 0.7
    prob_miss: float = 0.4
    clamp_min: float = 0.12
    clamp_max: float = 0.97
    occupied_threshold: float = 0.5

    def __post_init__(self) -> None:
        if isinstance(self.num_beams, bool) or not isinstance(self.num_beams, int):
            raise ConfigurationError(f"num_beams must be an int >= 1, got {self.num_beams!r}")
        if self.num_beams < 1:
            raise ConfigurationError(f"num_beams must be >= 1, got {self.num_beams}")
        if not (math.isfinite(self.max_range) and self.max_range > 0):
            raise ConfigurationError(
                f"max_range must be a positive finite number of metres, got {self.max_range!r}"
            )
        for name, lo, hi in (
            ("prob_hit", 0.5, 1.0),
            ("prob_miss", 0.0, 0.5),
            ("clamp_min", 0.0, 0.5),
            ("clamp_max", 0.5, 1.0),
        ):
            v = getattr(self, name)
            if not (lo < v < hi):
                raise ConfigurationError(f"{name} must lie in ({lo}, {hi}), got {v!r}")
        if not (self.clamp_min <= self.prob_miss and self.prob_hit <= self.clamp_max):
            raise ConfigurationError(
                "the clamp must contain one observation: need clamp_min <= prob_miss and "
                f"prob_hit <= clamp_max, got clamp_min={self.clamp_min}, prob_miss="
                f"{self.prob_miss}, prob_hit={self.prob_hit}, clamp_max={self.clamp_max}"
            )
        if not (0.0 <= self.occupied_threshold < 1.0):
            raise ConfigurationError(
                f"occupied_threshold must lie in [0, 1), got {self.occupied_threshold!r}"
            )

    @property
    def logodds_hit(self) -> float:
        """Log-odds increment of a cell observed occupied (``logit(prob_hit)`` > 0)."""
        return _logit(self.prob_hit)

    @property
    def logodds_miss(self) -> float:
        """Log-odds increment of a cell observed free (``logit(prob_miss)`` < 0)."""
        return _logit(self.prob_miss)

    @property
    def logodds_min(self) -> float:
        """Lower log-odds clamp (``logit(clamp_min)``)."""
        return _logit(self.clamp_min)

    @property
    def logodds_max(self) -> float:
        """Upper log-odds clamp (``logit(clamp_max)``)."""
        return _logit(self.clamp_max)

    @property
    def logodds_threshold(self) -> float:
        """``logit(occupied_threshold)``: a belief cell blocks when its log-odds exceed this."""
        if self.occupied_threshold == 0.0:
            return -math.inf
        return _logit(self.occupied_threshold)

    def beam_angles(
        self, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
    ) -> torch.Tensor:
        """The beam directions.

        Returns:
            `R` tensor of angles in radians, ``2 pi j / R``.
        """
        j = torch.arange(self.num_beams, dtype=torch.float64, device=device)
        return (2.0 * math.pi / self.num_beams * j).to(dtype)

    def beam_directions(
        self, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
    ) -> torch.Tensor:
        """Unit direction vectors of the beams.

        Returns:
            `R x 2` tensor ``(cos, sin)``, computed in float64 and cast to ``dtype``.
        """
        a = self.beam_angles(torch.float64, device)
        return torch.stack((a.cos(), a.sin()), dim=-1).to(dtype)

    def max_crossings(self, resolution: float) -> int:
        """How many boundary crossings per axis a beam of ``max_range`` can make (``K``)."""
        return math.ceil(self.max_range / resolution) + 1


@dataclass(frozen=True, eq=False)
class BeamTraversal:
    """Every cell each beam enters, with the distance at which it enters.

    Cells are given as flat indices into the *padded* grid: the ``H x W`` grid surrounded by
    ``pad`` cells on every side (``pad = K``, at least ``max_range`` in cells), so every cell a
    beam from a pose inside the map can enter within range has a valid index and no bounds
    check is needed in the hot path. Use :meth:`pad_grid` to build a padded map (pad cells
    neither block nor hold information) and :meth:`crop` to drop the pad again.

    Crossing ``k`` of vertical boundaries enters cell ``idx_x[..., k]`` at distance
    ``tx[..., k]`` (ascending in ``k``); likewise ``idx_y``/``ty`` for horizontal boundaries.
    Crossings at a distance ``>= max_range`` (possibly huge for near-axis beams) are not
    visited.

    Attributes:
        tx: `*B x N x R x K` distances in metres of the vertical-boundary crossings.
        ty: `*B x N x R x K` distances in metres of the horizontal-boundary crossings.
        idx_x: `*B x N x R x K` int64 padded flat index of the cell each ``tx`` crossing enters.
        idx_y: `*B x N x R x K` int64 padded flat index of the cell each ``ty`` crossing enters.
        idx_start: `*B x N` int64 padded flat index of the cell containing each pose.
        step_x: `R` int64 column step of each beam (-1, 0 or +1).
        step_y: `R` int64 row step of each beam (-1, 0 or +1).
        shape: ``(H, W)`` of the unpadded grid.
        pad: width of the pad in cells (``K``).
    """

    tx: torch.Tensor
    ty: torch.Tensor
    idx_x: torch.Tensor
    idx_y: torch.Tensor
    idx_start: torch.Tensor
    step_x: torch.Tensor
    step_y: torch.Tensor
    shape: tuple[int, int]
    pad: int

    @property
    def padded_shape(self) -> tuple[int, int]:
        """``(H + 2 pad, W + 2 pad)``."""
        return (self.shape[0] + 2 * self.pad, self.shape[1] + 2 * self.pad)

    def pad_grid(self, grid: torch.Tensor, value: float | bool = 0) -> torch.Tensor:
        """`*B x (H+2p) x (W+2p)`: ``grid`` (`*B x H x W`) surrounded by ``value``."""
        p = self.pad
        return torch.nn.functional.pad(grid, (p, p, p, p), value=value)

    def crop(self, padded: torch.Tensor) -> torch.Tensor:
        """`*B x H x W`: the inner part of a `*B x (H+2p) x (W+2p)` tensor."""
        p = self.pad
        return padded[..., p : p + self.shape[0], p : p + self.shape[1]]

    def unravel(self, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(rows, cols)`` in the unpadded grid (may lie outside it) of padded flat indices."""
        wp = self.padded_shape[1]
        return idx // wp - self.pad, idx % wp - self.pad

    def entries(self) -> tuple[torch.Tensor, torch.Tensor]:
        """All entered cells of each beam with their entry distances, for inspection.

        Returns:
            ``(idx, entry)``, each `*B x N x R x S` with ``S = 2K + 1``: slot 0 the start cell
            (entry 0), then the x crossings, then the y crossings (not sorted by distance).
        """
        lead = self.tx.shape[:-1]
        start = self.idx_start.unsqueeze(-1).unsqueeze(-1).expand(*lead, 1)
        zero = torch.zeros((*lead, 1), dtype=self.tx.dtype, device=self.tx.device)
        return (
            torch.cat((start, self.idx_x, self.idx_y), dim=-1),
            torch.cat((zero, self.tx, self.ty), dim=-1),
        )

    def endpoint_index(self, ranges: torch.Tensor) -> torch.Tensor:
        """Padded flat index of the cell containing the point at ``ranges`` along each beam.

        Args:
            ranges: `*B x N x R` distances in metres (``<= max_range``).

        Returns:
            `*B x N x R` int64. A range equal to a crossing distance falls in the cell that
            crossing enters.
        """
        r = ranges.unsqueeze(-1).to(self.tx.dtype).contiguous()
        nx = torch.searchsorted(self.tx, r, right=True).squeeze(-1)
        ny = torch.searchsorted(self.ty, r, right=True).squeeze(-1)
        wp = self.padded_shape[1]
        return self.idx_start.unsqueeze(-1) + (self.step_y * wp) * ny + self.step_x * nx


def traverse_beams(
    poses: torch.Tensor,
    sensor: RangeSensor,
    resolution: float,
    origin: tuple[float, float],
    shape: tuple[int, int],
) -> BeamTraversal:
    """Exact grid traversal of every beam from every pose, as one tensor program.

    No checks are made here (this is the hot path behind :func:`cast_rays` and scan
    integration); the public callers validate their arguments. Poses must lie inside the
    ``H x W`` grid.

    Args:
        poses: `*B x N x 2` tensor of sensor positions ``(x, y)`` in metres.
        sensor: the sensor; its ``num_beams`` and ``max_range`` are used.
        resolution: cell size in metres.
        origin: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.
        shape: ``(H, W)`` of the grid the indices refer to.

    Returns:
        The :class:`BeamTraversal` with `*B x N x R x K` crossings.
    """
    dtype, device = poses.dtype, poses.device
    res = float(resolution)
    num_k = sensor.max_crossings(res)
    h, w = shape
    wp = w + 2 * num_k
    d = sensor.beam_directions(dtype, device)  # R x 2
    dx, dy = d[:, 0], d[:, 1]
    sx = torch.sign(dx).to(torch.int64)  # R
    sy = torch.sign(dy).to(torch.int64)
    gx = (poses[..., 0] - origin[0]) / res  # *B x N, grid units
    gy = (poses[..., 1] - origin[1]) / res
    c0 = torch.floor(gx)
    r0 = torch.floor(gy)
    k = torch.arange(num_k, dtype=dtype, device=device)  # K
    tiny = torch.finfo(dtype).tiny

    def crossings(g: torch.Tensor, g0: torch.Tensor, dcomp: torch.Tensor) -> torch.Tensor:
        # cells from the pose to the first boundary ahead, *B x N x R (1 for beams parallel to
        # the axis, whose crossings then lie ~1/tiny metres away: never visited)
        ahead = (g0 + 1.0 - g).unsqueeze(-1)
        behind = (g - g0).unsqueeze(-1)
        first = torch.where(dcomp > 0, ahead, torch.where(dcomp < 0, behind, 1.0))
        delta = res / dcomp.abs().clamp_min(tiny)  # R, metres per cell along the beam
        return (first.unsqueeze(-1) + k) * delta.unsqueeze(-1)  # *B x N x R x K

    tx = crossings(gx, c0, dx)
    ty = crossings(gy, r0, dy)
    # rows/cols reached before each crossing: x first at exact ties
    ny_at_x = torch.searchsorted(ty, tx, right=False)  # #{ty < tx_k}
    nx_at_y = torch.searchsorted(tx, ty, right=True)  # #{tx <= ty_l}
    start = (r0.to(torch.int64) + num_k) * wp + (c0.to(torch.int64) + num_k)  # *B x N
    ki = torch.arange(1, num_k + 1, device=device)  # K
    base = start.unsqueeze(-1).unsqueeze(-1)  # *B x N x 1 x 1
    idx_x = (base + (sx.unsqueeze(-1) * ki)) + (sy * wp).unsqueeze(-1) * ny_at_x
    idx_y = (base + ((sy * wp).unsqueeze(-1) * ki)) + sx.unsqueeze(-1) * nx_at_y
    return BeamTraversal(tx, ty, idx_x, idx_y, start, sx, sy, (h, w), num_k)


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
    x, y = poses[..., 0], poses[..., 1]
    x1, y1 = origin[0] + w * resolution, origin[1] + h * resolution
    inside = (x >= origin[0]) & (x < x1) & (y >= origin[1]) & (y < y1)
    if not bool(inside.all()):
        first = poses.reshape(-1, 2)[~inside.reshape(-1)][0].tolist()
        raise OutOfMapError(
            f"{name} must lie inside the map x in [{origin[0]:g}, {x1:g}), y in "
            f"[{origin[1]:g}, {y1:g}) metres; got {int((~inside).sum())} outside, first "
            f"({first[0]:g}, {first[1]:g})"
        )


def _cast_chunk(
    occ_flat: torch.Tensor,
    poses: torch.Tensor,
    sensor: RangeSensor,
    resolution: float,
    origin: tuple[float, float],
    shape: tuple[int, int],
) -> torch.Tensor:
    """Ranges for `Bf x n x 2` poses against `Bf x (H+2K)(W+2K)` padded flat maps."""
    tr = traverse_beams(poses, sensor, resolution, origin, shape)
    bf = occ_flat.shape[0]
    max_range = torch.tensor(sensor.max_range, dtype=poses.dtype, device=poses.device)
    best = torch.where(
        torch.gather(occ_flat, 1, tr.idx_start.reshape(bf, -1)).reshape(tr.idx_start.shape),
        0.0,
        max_range,
    ).unsqueeze(-1)  # Bf x n x 1: a pose inside an obstacle sees 0 on every beam
    for t, idx in ((tr.tx, tr.idx_x), (tr.ty, tr.idx_y)):
        blocked = torch.gather(occ_flat, 1, idx.reshape(bf, -1)).reshape(idx.shape)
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
    inside a blocking cell returns 0 on every beam. Poses are processed in chunks that keep at
    most :data:`RAY_CHUNK_ELEMENTS` (pose, beam, cell) elements alive.

    Args:
        occupied: `*B x H x W` bool tensor, True where a cell blocks beams. Its batch shape
            broadcasts against that of ``poses`` (one map can serve many pose sets).
        poses: `*B x N x 2` floating tensor of sensor positions ``(x, y)`` in metres, anywhere
            inside the map (continuous, not only cell centres).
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
    check_tensor("poses", poses, trailing=(None, 2), expected="*B x N x 2", kind="float")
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
        _cast_chunk(occ_flat, p[:, i : i + chunk], sensor, res, org, (h, w))
        for i in range(0, n, chunk)
    ] or [p.new_zeros(bf, 0, sensor.num_beams)]
    return torch.cat(out, dim=1).reshape(*batch, n, sensor.num_beams)
