"""Batched occupancy grids in log-odds: probability, entropy (eq. 1), transforms, MapUpdate.

Coordinates follow DESIGN.md: a grid has ``resolution`` (metres per cell) and ``origin`` (world
``x, y`` of the outer corner of cell row 0, column 0). Cell ``(row i, col j)`` covers
``x in [ox + j res, ox + (j+1) res)`` and ``y in [oy + i res, oy + (i+1) res)``. Points are
``(x, y)``; cell indices are ``(row, col)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from torch_explore._caching import tensor_cache
from torch_explore._checks import (
    check_batch_shape,
    check_finite,
    check_instance,
    check_origin,
    check_poses,
    check_positive,
    check_positive_int,
    check_tensor,
)
from torch_explore._geometry import floor_coordinates
from torch_explore.exceptions import InvalidShapeError, InvalidValueError
from torch_explore.fused.decision import cells_blocked
from torch_explore.sensing.bounds import check_poses_in_map
from torch_explore.sensing.laserscan import check_ranges, prepare_ranges
from torch_explore.sensing.model import RangeSensor, by_heading
from torch_explore.sensing.traversal import (
    RANGE_SNAP_CELLS,
    BeamTraversal,
    centred_offset,
    endpoint_offsets,
    snap_ranges,
    traverse_beams,
)
from torch_explore.world.windows import cell_windows

__all__ = [
    "SCAN_WINDOW_SHARE",
    "OccupancyGrid",
    "RosOccupancyGrid",
    "world_to_cell",
    "cell_to_world",
    "cells_set",
    "binary_entropy",
    "CELL_FREE",
    "CELL_OCCUPIED",
]

#: A scan is integrated in the window of its beams' reach alone when that window holds at
#: most this share of the map's cells (:meth:`OccupancyGrid.integrate_scan_unchecked`):
#: every other cell is unchanged, and the window costs its cells, not the map's.
SCAN_WINDOW_SHARE = 0.25

#: Observation code of a cell observed free in one scan (see :meth:`OccupancyGrid.observe`).
CELL_FREE = 1
#: Observation code of a cell observed occupied in one scan; it wins over :data:`CELL_FREE`.
CELL_OCCUPIED = 2

_LN2 = math.log(2.0)


@tensor_cache(maxsize=32)
def _code_increments(sensor: RangeSensor, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """`3` log-odds increment of each observation code: 0, ``logit(miss)``, ``logit(hit)``."""
    inc = torch.zeros(3, dtype=dtype, device=device)
    inc[CELL_FREE] = sensor.logodds_miss
    inc[CELL_OCCUPIED] = sensor.logodds_hit
    return inc


def world_to_cell(
    points: torch.Tensor, resolution: float, origin: tuple[float, float] = (0.0, 0.0)
) -> torch.Tensor:
    """Cell indices of world points.

    Args:
        points: `... x 2` tensor of ``(x, y)`` in metres.
        resolution: cell size in metres.
        origin: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.

    Returns:
        `... x 2` int64 tensor of ``(row, col)``; not clipped to any map.
    """
    return floor_coordinates(points, resolution, origin)[1].flip(-1).to(torch.int64)


def cells_set(
    mask: torch.Tensor,
    xy: torch.Tensor,
    resolution: float,
    origin: tuple[float, float] = (0.0, 0.0),
) -> torch.Tensor:
    """Whether each point's cell is set in its own row of a mask.

    Args:
        mask: `n x H x W` bool cells (a team's blocked cells, one row per robot).
        xy: `n x 2` (or `n x 3` poses) points in metres, ``xy[i]`` tested against ``mask[i]``.
        resolution: cell size in metres.
        origin: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.

    Returns:
        `n` bool: the point's cell (:func:`world_to_cell`) lies in the grid and is set; a
        point off the grid's cells is not. On CPU one kernel (the same values).
    """
    out = cells_blocked(mask, xy, resolution, origin)  # one pass on CPU
    if out is not None:
        return out
    h, w = mask.shape[-2:]
    rc = world_to_cell(xy[:, :2], resolution, origin)
    inside = (rc[:, 0] >= 0) & (rc[:, 0] < h) & (rc[:, 1] >= 0) & (rc[:, 1] < w)
    rows, cols = rc[:, 0].clamp(0, h - 1), rc[:, 1].clamp(0, w - 1)
    return inside & mask[torch.arange(mask.shape[0], device=mask.device), rows, cols]


def cell_to_world(
    cells: torch.Tensor,
    resolution: float,
    origin: tuple[float, float] = (0.0, 0.0),
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """World coordinates of cell centres.

    Args:
        cells: `... x 2` integer tensor of ``(row, col)``.
        resolution: cell size in metres.
        origin: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.
        dtype: floating dtype of the result.

    Returns:
        `... x 2` tensor of ``(x, y)`` cell centres in metres.
    """
    # both axes at once: origin + (cell + 0.5) * resolution in float64, (col, row) order
    c = cells.flip(-1).to(torch.float64).add_(0.5).mul_(resolution)
    return c.add_(c.new_tensor(origin)).to(dtype)


def binary_entropy(logodds: torch.Tensor) -> torch.Tensor:
    """Entropy in bits of Bernoulli cells given by their log-odds, elementwise.

    With ``a = |l|`` the entropy is ``(softplus(-a) + a sigmoid(-a)) / ln 2``, stable for any
    log-odds: a cell at log-odds 0 has exactly 1 bit, one at ``±inf`` (certain) has 0.
    """
    a = logodds.abs()
    neg = -a
    # the same values as (softplus(-a) + a * sigmoid(-a)) / ln 2, in fewer passes
    h = F.softplus(neg).add_(a * torch.sigmoid(neg)).div_(_LN2)
    return h.masked_fill_(torch.isinf(a), 0.0)


def scan_codes(
    start: torch.Tensor,
    halves: tuple[tuple[torch.Tensor, torch.Tensor], ...],
    traversal: BeamTraversal,
    ranges: torch.Tensor,
    width: int,
    size: int,
    sensor: RangeSensor,
    dump: int = 0,
    valid: torch.Tensor | None = None,
) -> torch.Tensor:
    """Per-cell observation codes of scans, in some flat layout (no checks).

    A cell a beam enters at a distance below its range is observed free; the cell containing
    the end point is observed occupied when the range is below ``max_range``; one code per cell
    and scan, occupied winning. Entries that are not observed are written to the slot ``dump``,
    which must be out of every beam's reach (slot 0 of a grid padded by ``K`` is) or an extra
    slot the caller drops.

    Args:
        start: `*B x N` flat index of each pose's cell.
        halves: ``(t, idx)`` pairs: crossing distances `... x R x K` (broadcasting) and
            `*B x N x R x K` flat indices.
        traversal: the traversal (for the end point's offsets).
        ranges: `*B x N x R` ranges in metres.
        width: row stride of the flat layout.
        size: number of flat slots.
        sensor: the sensor.
        dump: the slot that receives unobserved entries.
        valid: `*B x N x R` bool, the beams that observe (a skipped reading observes
            nothing; :func:`~torch_explore.sensing.laserscan.prepare_ranges`), or None: all.

    Returns:
        `prod(*B x N) x size` uint8 codes.
    """
    m = start.numel()
    codes = torch.zeros((m, size), dtype=torch.uint8, device=start.device)
    r = ranges.unsqueeze(-1)
    for t, idx in halves:
        free = t < r if valid is None else (t < r) & valid.unsqueeze(-1)
        codes.scatter_(1, torch.where(free, idx, dump).reshape(m, -1), CELL_FREE)
    reached = ranges > 0 if valid is None else (ranges > 0) & valid
    seen = reached.any(dim=-1)  # the start cell is entered at distance 0
    codes.scatter_(1, torch.where(seen, start, dump).reshape(m, 1), CELL_FREE)
    drow, dcol = endpoint_offsets(traversal.tx, traversal.ty, ranges, sensor)
    idx_hit = start.unsqueeze(-1) + drow * width + dcol
    hit = ranges < sensor.max_range if valid is None else (ranges < sensor.max_range) & valid
    idx_hit = torch.where(hit, idx_hit, dump)
    codes.scatter_(1, idx_hit.reshape(m, -1), CELL_OCCUPIED)  # occupied wins
    return codes


@dataclass(frozen=True, eq=False)
class RosOccupancyGrid:
    """A map in the layout of ``nav_msgs/OccupancyGrid`` (what :meth:`OccupancyGrid.to_ros`
    returns and :meth:`OccupancyGrid.from_ros` reads).

    Attributes:
        data: `H * W` int8, row-major with row 0 at the origin; -1 unknown, 0..100 percent.
        width: columns (``info.width``).
        height: rows (``info.height``).
        resolution: metres per cell (``info.resolution``).
        origin: ``(x, y)`` of cell ``(0, 0)``'s outer corner (``info.origin.position``).
    """

    data: torch.Tensor
    width: int
    height: int
    resolution: float
    origin: tuple[float, float]


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A batch of occupancy grids stored as log-odds; operations return new grids.

    Args:
        logodds: `*B x H x W` floating tensor of log-odds ``log(p / (1 - p))``; 0 is unknown.
        resolution: cell size in metres (> 0).
        origin: world ``(x, y)`` in metres of the outer corner of cell ``(0, 0)``, shared by
            the whole batch.

    Raises:
        InvalidDtypeError: ``logodds`` is not a floating tensor.
        InvalidShapeError: ``logodds`` has fewer than 2 dimensions.
        InvalidValueError: ``logodds`` holds NaN (``±inf`` are allowed: certain cells), or the
            resolution is not positive.

    Example:
        >>> grid = OccupancyGrid.unknown((120, 180), resolution=0.05)
        >>> float(grid.entropy())  # an unknown H x W grid holds H * W bits
        21600.0
    """

    logodds: torch.Tensor
    resolution: float = 0.05
    origin: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        check_tensor(
            "logodds", self.logodds, trailing=(None, None), expected="*B x H x W", kind="float"
        )
        if bool(torch.isnan(self.logodds).any()):
            raise InvalidValueError("logodds must not contain NaN")
        object.__setattr__(self, "resolution", check_positive("resolution", self.resolution))
        object.__setattr__(self, "origin", check_origin("origin", self.origin))

    def __setstate__(self, state: dict) -> None:
        """Unpickling (``torch.load``, ``weights_only`` or not) runs the constructor's checks
        (a floating `*B x H x W` tensor without NaN, a positive resolution, a finite origin):
        a crafted file is refused when it is loaded, not met later."""
        for name, value in state.items():
            object.__setattr__(self, name, value)
        self.__post_init__()

    # ------------------------------------------------------------------ construction
    @classmethod
    def unknown(
        cls,
        shape: tuple[int, ...],
        resolution: float = 0.05,
        origin: tuple[float, float] = (0.0, 0.0),
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
    ) -> OccupancyGrid:
        """A grid of unknown cells (log-odds 0, probability 0.5).

        Args:
            shape: ``(*B, H, W)``.
            resolution: cell size in metres.
            origin: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.
            dtype: floating dtype of the log-odds.
            device: device of the log-odds.
        """
        return cls(torch.zeros(shape, dtype=dtype, device=device), resolution, origin)

    @classmethod
    def from_probability(
        cls,
        probability: torch.Tensor,
        resolution: float = 0.05,
        origin: tuple[float, float] = (0.0, 0.0),
    ) -> OccupancyGrid:
        """A grid from occupancy probabilities `*B x H x W` in ``[0, 1]`` (0 and 1 map to ∓inf)."""
        check_tensor(
            "probability", probability, trailing=(None, None), expected="*B x H x W", kind="float"
        )
        check_finite("probability", probability)
        if bool(((probability < 0) | (probability > 1)).any()):
            raise InvalidValueError("probability must lie in [0, 1]")
        return cls(torch.logit(probability), resolution, origin)

    @classmethod
    def from_ros(
        cls,
        data: Sequence[int] | np.ndarray | torch.Tensor,
        width: int,
        height: int,
        resolution: float,
        origin: Sequence[float] = (0.0, 0.0),
        clamp: tuple[float, float] | None = (0.12, 0.97),
        dtype: torch.dtype = torch.float32,
    ) -> OccupancyGrid:
        """A belief from ``nav_msgs/OccupancyGrid``-style data (a robot's own map).

        The message's convention: ``data`` is row-major int8 with row 0 at the origin (the
        lowest ``y``; no flip, unlike map_server images), ``-1`` unknown and ``0..100`` the
        occupancy probability in percent. A value ``v`` becomes the log-odds of ``v / 100``,
        clamped to ``clamp`` (default OctoMap's 0.12 / 0.97, the :class:`RangeSensor`
        defaults), so that a SLAM map's certain 0 and 100 stay updatable by later scans the way
        the library's own beliefs are; ``-1`` becomes log-odds 0 (probability 0.5). A value
        of 50 is the same belief as unknown (1 bit) and reads back as ``-1``.
        ``clamp=None`` keeps 0 and 100 certain (log-odds -inf and +inf).

        Args:
            data: ``height * width`` values in ``{-1, 0, ..., 100}`` (a flat sequence, or
                `H x W`).
            width: columns (``info.width``).
            height: rows (``info.height``).
            resolution: metres per cell (``info.resolution``).
            origin: ``(x, y)`` or ``(x, y, yaw)`` of cell ``(0, 0)``'s outer corner
                (``info.origin``); yaw must be 0.
            clamp: ``(p_min, p_max)`` probabilities to clamp to, or None.
            dtype: floating dtype of the log-odds.

        Returns:
            An unbatched `H x W` grid.

        Raises:
            InvalidShapeError: ``data`` does not hold ``height * width`` values.
            InvalidValueError: a value outside ``{-1, ..., 100}``, a rotated origin, or bad
                sizes or clamps.

        Example:
            >>> g = OccupancyGrid.from_ros([-1, 0, 100, 70, -1, 0], 3, 2, 0.05, (1.0, 2.0, 0.0))
            >>> g.shape, g.origin
            ((2, 3), (1.0, 2.0))
            >>> g.to_ros().data.tolist()  # 0 and 100 at the clamps
            [-1, 12, 97, 70, -1, 12]
        """
        for name, v in (("width", width), ("height", height)):
            check_positive_int(name, v)
        if len(origin) not in (2, 3):
            raise InvalidValueError(f"origin must be (x, y) or (x, y, yaw), got {origin!r}")
        if len(origin) == 3 and float(origin[2]) != 0.0:
            raise InvalidValueError(f"rotated origins are not supported (yaw = {origin[2]})")
        try:
            raw = np.asarray(data)
            if raw.dtype.kind not in "iub":
                raise TypeError(f"dtype {raw.dtype}")
            values = torch.as_tensor(raw, dtype=torch.int64).reshape(-1)
        except (TypeError, ValueError) as err:
            raise InvalidValueError(
                f"data must be integers (-1 or 0..100 percent), got {type(data).__name__} ({err})"
            ) from None
        if values.numel() != width * height:
            raise InvalidShapeError(
                f"data must hold height * width = {height} * {width} = {height * width} "
                f"values, got {values.numel()}"
            )
        if bool(((values < -1) | (values > 100)).any()):
            bad = values[(values < -1) | (values > 100)][0]
            raise InvalidValueError(
                f"data values must be -1 (unknown) or 0..100 percent, got {int(bad)}"
            )
        p = values.to(torch.float64) / 100.0
        if clamp is not None:
            try:
                lo, hi = (float(v) for v in clamp)
            except (TypeError, ValueError):
                raise InvalidValueError(
                    f"clamp must be a pair (p_min, p_max) of probabilities or None, got {clamp!r}"
                ) from None
            if not 0.0 < lo < 0.5 < hi < 1.0:
                raise InvalidValueError(
                    f"clamp must satisfy 0 < p_min < 0.5 < p_max < 1, got {clamp}"
                )
            p = p.clamp(lo, hi)
        logodds = torch.where(values < 0, 0.0, torch.logit(p)).to(dtype)
        return cls(logodds.reshape(height, width), resolution, (float(origin[0]), float(origin[1])))

    def to_ros(self) -> RosOccupancyGrid:
        """This grid as ``nav_msgs/OccupancyGrid``-style data: the inverse of :meth:`from_ros`.

        A cell at log-odds exactly 0 (never observed) becomes ``-1``; every other cell the
        occupancy probability in percent, rounded (``round(100 sigmoid(l))``, so a cell the
        evidence left at exactly 0.5 also reads unknown). Row 0 stays at the origin.

        Returns:
            The :class:`RosOccupancyGrid` of an unbatched grid.

        Raises:
            InvalidShapeError: the grid is batched (convert ``grid[i]`` one at a time).
        """
        if self.logodds.ndim != 2:
            raise InvalidShapeError(
                f"to_ros converts an unbatched H x W grid, got batch shape "
                f"{tuple(self.batch_shape)}: use grid[i]"
            )
        lo = self.logodds.detach().double()
        percent = torch.round(100.0 * torch.sigmoid(lo)).to(torch.int8)
        data = torch.where(lo == 0, torch.tensor(-1, dtype=torch.int8), percent).reshape(-1)
        h, w = self.shape
        return RosOccupancyGrid(data.cpu(), w, h, self.resolution, self.origin)

    def __repr__(self) -> str:
        """A summary, not the tensor: batch, size, geometry, dtype, the share of known cells."""
        h, w = self.logodds.shape[-2:]
        known = float((self.logodds != 0).float().mean()) if self.logodds.numel() else 0.0
        batch = f"batch {tuple(self.batch_shape)}, " if self.logodds.ndim > 2 else ""
        return (f"OccupancyGrid({batch}{h} x {w} cells, resolution={self.resolution:g}, "
                f"origin={self.origin}, {str(self.logodds.dtype).removeprefix('torch.')}, "
                f"{self.logodds.device.type}, known {100 * known:.1f} %)")  # fmt: skip

    # ------------------------------------------------------------------ views
    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``."""
        return (int(self.logodds.shape[-2]), int(self.logodds.shape[-1]))

    @property
    def batch_shape(self) -> torch.Size:
        """``*B``."""
        return self.logodds.shape[:-2]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the grid in metres."""
        h, w = self.shape
        ox, oy = self.origin
        return (ox, ox + w * self.resolution, oy, oy + h * self.resolution)

    def probability(self) -> torch.Tensor:
        """`*B x H x W` occupancy probabilities ``sigmoid(logodds)``."""
        return torch.sigmoid(self.logodds)

    def cell_entropy(self) -> torch.Tensor:
        """`*B x H x W` entropy of each cell in bits."""
        return binary_entropy(self.logodds)

    def entropy(self) -> torch.Tensor:
        """`*B` map entropy in bits, eq. (1): the sum of the cells' binary entropies."""
        return self.cell_entropy().sum(dim=(-2, -1))

    def occupied(self, threshold: float = 0.5) -> torch.Tensor:
        """`*B x H x W` bool: cells whose probability is above ``threshold``."""
        if threshold <= 0.0:
            return torch.ones_like(self.logodds, dtype=torch.bool)
        return self.logodds > math.log(threshold / (1.0 - threshold))

    def world_to_cell(self, points: torch.Tensor) -> torch.Tensor:
        """`... x 2` ``(row, col)`` of the cells containing `... x 2` world points."""
        return world_to_cell(points, self.resolution, self.origin)

    def cell_to_world(self, cells: torch.Tensor) -> torch.Tensor:
        """`... x 2` world ``(x, y)`` centres of `... x 2` ``(row, col)`` cells."""
        return cell_to_world(cells, self.resolution, self.origin, self.logodds.dtype)

    def contains(self, points: torch.Tensor) -> torch.Tensor:
        """`...` bool: the world points `... x 2` lie inside the grid."""
        x0, x1, y0, y1 = self.extent
        x, y = points[..., 0], points[..., 1]
        return (x >= x0) & (x < x1) & (y >= y0) & (y < y1)

    def replace(self, logodds: torch.Tensor) -> OccupancyGrid:
        """A grid with the same geometry and new log-odds (checked like the constructor)."""
        return OccupancyGrid(logodds, self.resolution, self.origin)

    @classmethod
    def unchecked(
        cls, logodds: torch.Tensor, resolution: float, origin: tuple[float, float]
    ) -> OccupancyGrid:
        """A grid built without the constructor's checks, for hot loops whose log-odds come
        from the library's own operations (a NaN check reads the whole map)."""
        grid = object.__new__(cls)
        object.__setattr__(grid, "logodds", logodds)
        object.__setattr__(grid, "resolution", float(resolution))
        object.__setattr__(grid, "origin", (float(origin[0]), float(origin[1])))
        return grid

    def __getitem__(self, index: int | slice | tuple) -> OccupancyGrid:
        """Index the batch dimensions: ``grid[2]`` is the third grid of a batch."""
        sub = self.logodds[index]
        if sub.ndim < 2 or sub.shape[-2:] != self.logodds.shape[-2:]:
            raise InvalidValueError("an OccupancyGrid index may select batch items only")
        return self.replace(sub)

    # ------------------------------------------------------------------ MapUpdate
    def observe(
        self, poses: torch.Tensor, ranges: torch.Tensor, sensor: RangeSensor
    ) -> torch.Tensor:
        """What one scan per batch item observes, as codes per cell (no checks).

        A cell a beam enters at a distance below its range is observed free; the cell containing
        the beam's end point is observed occupied when the range is below ``max_range``. Each
        cell gets one code per scan, occupied winning over free. A hit's range within
        :data:`~torch_explore.sensing.RANGE_SNAP_CELLS` cells of a boundary crossing counts as
        that crossing (:func:`~torch_explore.sensing.snap_ranges`), so ranges from any source,
        rounded or with micrometre noise, put the hit in the cell the beam enters at (or just
        beyond) the range; the library's own ranges are unchanged by it.

        Args:
            poses: `*B x N x 2` sensor positions in metres (inside the grid), or `*B x N x 3`
                poses ``(x, y, theta)`` (the beams turn with the heading).
            ranges: `*B x N x R` measured ranges in metres, in ``[0, max_range]``.
            sensor: the sensor that produced ``ranges``.

        Returns:
            `*B x N x H x W` uint8 codes: 0 unobserved, :data:`CELL_FREE`,
            :data:`CELL_OCCUPIED`. Each of the ``N`` scans is separate (they are not merged).
        """
        if poses.shape[-1] == 3:
            return by_heading(poses, sensor, lambda p, s, r: self.observe(p, r, s), ranges)
        offset = centred_offset(poses, self.resolution, self.origin)
        tr = traverse_beams(poses, sensor, self.resolution, self.origin, shared_offset=offset)
        k = tr.num_crossings
        h, w = self.shape
        hp, wp = h + 2 * k, w + 2 * k
        start = (tr.start_row + k) * wp + (tr.start_col + k)  # in the grid padded by K
        codes = self._traversal_codes(tr, ranges, sensor, start, wp, hp * wp, 0)
        lead = poses.shape[:-1]  # *B x N
        return codes.reshape(*lead, hp, wp)[..., k : k + h, k : k + w]

    def _traversal_codes(
        self,
        tr: BeamTraversal,
        ranges: torch.Tensor,
        sensor: RangeSensor,
        start: torch.Tensor,
        width: int,
        size: int,
        dump: int,
    ) -> torch.Tensor:
        """:func:`scan_codes` of the traversed beams at ``ranges`` (REP 117's and the
        message's rules, then snapped to the crossings) in a row-major layout of ``width``
        columns and ``size`` slots, each pose's cell at its flat ``start``."""
        used, valid = prepare_ranges(ranges, sensor)
        r = snap_ranges(tr.tx, tr.ty, used.to(tr.tx.dtype), sensor,
                        RANGE_SNAP_CELLS * self.resolution)  # fmt: skip
        off_x, off_y = tr.offsets(width)
        base = start.unsqueeze(-1).unsqueeze(-1)
        return scan_codes(start, ((tr.tx, base + off_x), (tr.ty, base + off_y)), tr, r, width,
                          size, sensor, dump=dump, valid=valid)  # fmt: skip

    def apply_codes(self, codes: torch.Tensor, sensor: RangeSensor) -> torch.Tensor:
        """Log-odds after applying per-cell observation codes once (no checks).

        Args:
            codes: `*B x H x W` uint8 codes from :meth:`observe` (broadcasting against the
                grid's batch shape, e.g. `*B x N x H x W` for ``N`` hypothetical scans).
            sensor: supplies the log-odds increments and clamps.

        Returns:
            Log-odds with observed cells updated and clamped; unobserved cells unchanged.
        """
        lo = self.logodds
        if codes.ndim > lo.ndim:
            lo = lo.unsqueeze(-3)
        delta = _code_increments(sensor, lo.dtype, lo.device)[codes.long()]
        updated = (lo + delta).clamp_(sensor.logodds_min, sensor.logodds_max)
        return torch.where(codes > 0, updated, lo)

    def integrate_scan(
        self, poses: torch.Tensor, ranges: torch.Tensor, sensor: RangeSensor
    ) -> OccupancyGrid:
        """MapUpdate: integrate one scan per batch item and return the new grid.

        Cells a beam passes before it stops are observed free (log-odds + ``logit(prob_miss)``),
        the cell it stops in is observed occupied (+ ``logit(prob_hit)``) unless the range is
        ``max_range``; each cell is updated at most once per scan, occupied winning; updated
        cells are clamped to ``[logit(clamp_min), logit(clamp_max)]``.

        Args:
            poses: `*B x 2` sensor positions in metres, inside the grid, or `*B x 3` poses
                ``(x, y, theta)``: the beams turn with the heading ``theta`` (radians).
            ranges: `*B x R` readings in metres (``R = sensor.num_beams``), beam ``j`` at its
                angle from the heading (:meth:`RangeSensor.beam_angles`), with REP 117's
                meanings: ``+inf`` and readings at or past ``max_range`` (up to
                ``sensor.max_reading``) observe free cells up to ``max_range`` and no hit;
                NaN, ``-inf``, readings below ``sensor.min_range`` and finite readings above
                ``sensor.max_reading`` (default ``max_range``; ``sensor_msgs/LaserScan``'s
                ``range_max``) are skipped (the beam observes nothing). A robot's
                ``sensor_msgs/LaserScan`` maps onto a sensor and pose with
                :class:`~torch_explore.LaserScan`.
            sensor: the :class:`RangeSensor` that took the scan.

        Returns:
            A new :class:`OccupancyGrid`; ``self`` is unchanged.

        Raises:
            InvalidShapeError: shapes do not match the grid's batch shape or ``R``.
            InvalidValueError: NaN/inf poses, or a negative finite reading (the message names
                the beam and its value).
            OutOfMapError: a pose lies outside the grid.
        """
        check_instance("sensor", sensor, RangeSensor)
        check_poses("poses", poses, lead="*B")
        check_batch_shape("poses", poses, self.batch_shape, 1, "*B x 2 (or 3)")
        check_tensor(
            "ranges",
            ranges,
            trailing=(sensor.num_beams,),
            expected=f"*B x R with R = num_beams = {sensor.num_beams}",
            kind="float",
        )
        check_batch_shape("ranges", ranges, self.batch_shape, 1, "*B x R")
        check_finite("poses", poses)
        check_ranges("ranges", ranges)
        check_poses_in_map("poses", poses, self.shape, self.resolution, self.origin)
        return self.integrate_scan_unchecked(poses, ranges, sensor)

    def integrate_scan_unchecked(
        self, poses: torch.Tensor, ranges: torch.Tensor, sensor: RangeSensor
    ) -> OccupancyGrid:
        """:meth:`integrate_scan` without the argument checks (for validated callers).

        Where the beams' reach (``2 K + 1`` cells square, ``K`` their crossings per axis) is
        well below the map (:data:`SCAN_WINDOW_SHARE`), each scan is observed and applied in
        its window alone: the same codes of the same cells and the same updates, bit for bit
        (tested), at the window's cost rather than the map's."""
        k = sensor.max_crossings(self.resolution)
        h, w = self.shape
        if (2 * k + 1) ** 2 <= SCAN_WINDOW_SHARE * h * w:
            return OccupancyGrid.unchecked(self._windowed_scan(poses, ranges, sensor, k),
                                           self.resolution, self.origin)  # fmt: skip
        codes = self.observe(poses.unsqueeze(-2), ranges.unsqueeze(-2), sensor).squeeze(-3)
        return OccupancyGrid.unchecked(
            self.apply_codes(codes, sensor), self.resolution, self.origin
        )

    def _windowed_scan(
        self, poses: torch.Tensor, ranges: torch.Tensor, sensor: RangeSensor, k: int
    ) -> torch.Tensor:
        """The log-odds after one scan per belief (`*B x 2|3` poses, `*B x R` ranges), each
        observed in the `(2K+1) x (2K+1)` window of cells around its pose's cell (codes as
        :meth:`observe` makes them, in the window's layout) and applied there."""
        res, origin = self.resolution, self.origin
        ww = 2 * k + 1

        def window_codes(p: torch.Tensor, s: RangeSensor, r: torch.Tensor) -> torch.Tensor:
            # `*B x 1 x (ww^2 + 2)` int64: the window's codes, then the pose's row and column
            offset = centred_offset(p, res, origin)
            tr = traverse_beams(p, s, res, origin, shared_offset=offset)
            start = torch.full_like(tr.start_row, k * ww + k)  # the pose's cell, centred
            codes = self._traversal_codes(tr, r, s, start, ww, ww * ww + 1, ww * ww)
            cells = torch.stack((tr.start_row, tr.start_col), dim=-1).reshape(-1, 2)
            out = torch.cat((codes[:, : ww * ww].to(torch.int64), cells), dim=1)
            return out.reshape(*p.shape[:-1], ww * ww + 2)

        got = by_heading(poses.unsqueeze(-2), sensor, window_codes, ranges.unsqueeze(-2))
        got = got.reshape(-1, ww * ww + 2)
        n, (h, w) = got.shape[0], self.shape
        span = torch.arange(-k, k + 1, device=got.device)
        win = cell_windows(got[:, -2:-1], got[:, -1:], span, span, (h, w))
        codes = got[:, : ww * ww].to(torch.uint8)
        lo = self.logodds.reshape(n, h * w)
        before = OccupancyGrid.unchecked(win.gather(lo.view(n, h, w)).view(n, ww, ww), res,
                                         origin)  # fmt: skip
        after = before.apply_codes(codes.view(n, ww, ww), sensor).view(n, -1)
        inside = win.inside.view(n, -1)  # (clamped window cells alias the edge: not written)
        out = lo.clone()
        rows = torch.arange(n, device=lo.device).unsqueeze(1).expand(n, ww * ww)
        out[rows[inside], win.index.view(n, -1)[inside]] = after[inside]
        return out.reshape(self.logodds.shape)


# beliefs load under torch.load's default (weights_only=True): their fields are tensors,
# numbers and tuples
if hasattr(torch.serialization, "add_safe_globals"):
    torch.serialization.add_safe_globals([OccupancyGrid, RosOccupancyGrid])
