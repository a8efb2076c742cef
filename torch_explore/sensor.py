"""The range sensor: inverse sensor model, exact batched grid traversal and ray casting.

A beam from position ``p`` with direction ``d`` visits exactly the grid cells its segment
``[0, max_range]`` passes through (Amanatides-Woo). In tensor form no loop is needed: the
distances at which the beam crosses vertical cell boundaries form an arithmetic sequence
``tx_k``, those of horizontal boundaries another, ``ty_l``. Crossing ``tx_k`` enters column
``c0 + sx (k + 1)`` in the row reached after the ``#{l : ty_l <= tx_k}`` horizontal crossings
that come no later, and symmetrically for ``ty_l`` (``#{k : tx_k <= ty_l}``). Both counts are
one ``torch.searchsorted`` each, so every cell a beam enters, with the distance at which it
enters, comes out of a handful of batched tensor operations over ``*B x N x R x K``.

At an exact grid corner (``tx_k == ty_l``) the beam passes from a cell straight into the
diagonal one: both crossings enter the diagonal cell (a repeated entry), and neither side cell,
which the segment only touches at a point, is visited. The slow reference in the tests does the
same. A visited cell is one the beam enters at a distance ``< max_range``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

from torch_explore._caching import tensor_cache
from torch_explore._checks import (
    check_finite,
    check_origin,
    check_poses,
    check_positive,
    check_tensor,
    shape_str,
)
from torch_explore._geometry import CENTRE_TOLERANCE as CENTRE_TOLERANCE  # re-exported
from torch_explore._geometry import cells_and_centred, grid_coordinates
from torch_explore.exceptions import ConfigurationError, InvalidShapeError, OutOfMapError

__all__ = [
    "RangeSensor",
    "turned",
    "by_heading",
    "BeamTraversal",
    "traverse_beams",
    "cast_rays",
    "check_coordinates_in_map",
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
    """A planar range sensor (360 degrees by default) and its inverse sensor model.

    Beam ``j`` points at angle ``2 pi j / num_beams`` from the pose's heading (+x for poses
    ``(x, y)``), counter-clockwise. A sensor with a field of view ``fov < 2 pi`` spreads its
    beams evenly over ``fov`` centred on the heading, at ``-fov / 2 + fov (j + 1/2) /
    num_beams`` (a 90-degree depth camera: ``RangeSensor(num_beams=90, fov=math.pi / 2)``, one
    beam per degree, none on the edges of the span). The inverse
    sensor model is given as probabilities and applied in log-odds: a cell observed occupied adds
    ``logit(prob_hit)``, a cell observed free adds ``logit(prob_miss)``, and the result is clamped
    to ``[logit(clamp_min), logit(clamp_max)]``. The defaults 0.7 / 0.4 / 0.12 / 0.97 are
    OctoMap's (Hornung et al., 2013), the field's common choice; beams and range are the paper's
    (Section 5.1: 360 beams at 1 degree, 1 m).

    Args:
        num_beams: number of beams ``R``, evenly spread over the field of view.
        max_range: the maximum range in metres; a beam that hits nothing returns it.
        prob_hit: occupancy probability of a cell observed occupied, in (0.5, 1).
        prob_miss: occupancy probability of a cell observed free, in (0, 0.5).
        clamp_min: lower clamp of a cell's occupancy probability, in (0, 0.5).
        clamp_max: upper clamp of a cell's occupancy probability, in (0.5, 1).
        occupied_threshold: a belief cell blocks a *predicted* beam when its occupancy
            probability is above this value (0.5: unknown cells do not block).
        fov: the field of view in radians, in ``(0, 2 pi]`` (default ``2 pi``: all around).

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
    fov: float = 2.0 * math.pi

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
        if not (isinstance(self.fov, int | float) and 0.0 < self.fov <= 2.0 * math.pi):
            raise ConfigurationError(f"fov must lie in (0, 2 pi] radians, got {self.fov!r}")

    @property
    def full_circle(self) -> bool:
        """The beams cover the whole circle (``fov == 2 pi``)."""
        return self.fov >= 2.0 * math.pi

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
        """The beam directions relative to the heading.

        Returns:
            `R` tensor of angles in radians, ``2 pi j / R`` (full circle) or
            ``-fov / 2 + fov (j + 1/2) / R``.
        """
        if not self.full_circle:
            angles = _partial_angles(self.num_beams, self.fov)
            return torch.tensor(angles, dtype=torch.float64, device=device).to(dtype)
        j = torch.arange(self.num_beams, dtype=torch.float64, device=device)
        return (2.0 * math.pi / self.num_beams * j).to(dtype)

    def beam_directions(
        self, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
    ) -> torch.Tensor:
        """Unit direction vectors of the beams.

        When ``num_beams`` is a multiple of 8 the directions are built from the first octant
        by exact reflections, so the axis beams are exactly ``(±1, 0)`` / ``(0, ±1)`` and the
        diagonal ones have ``|cos| == |sin|`` in every dtype: a beam from a cell centre at 45
        degrees then meets each grid corner as an exact tie, resolved the same way (straight
        into the diagonal cell) in float32 and float64.

        Returns:
            `R x 2` tensor ``(cos, sin)``, computed in float64 and cast to ``dtype``; cached
            and shared between calls, so do not modify it in place.
        """
        dev = torch.device("cpu") if device is None else torch.device(device)
        if not self.full_circle:
            return _turned_directions(self.num_beams, float(self.fov), 0.0, dtype, dev)
        return _beam_directions(self.num_beams, dtype, dev)

    def max_crossings(self, resolution: float) -> int:
        """How many boundary crossings per axis a beam of ``max_range`` can make (``K``)."""
        return math.ceil(self.max_range / resolution) + 1


def _partial_angles(n: int, fov: float) -> list[float]:
    """The beam angles of a partial field of view, as Python floats."""
    return [-fov / 2.0 + fov * (j + 0.5) / n for j in range(n)]


@dataclass(frozen=True)
class _TurnedSensor(RangeSensor):
    """A :class:`RangeSensor` turned by ``heading`` radians: the sensor of a pose
    ``(x, y, theta)`` cast as ``(x, y)`` (internal; see :func:`turned`)."""

    heading: float = 0.0

    def beam_angles(
        self, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
    ) -> torch.Tensor:
        angles = [a + self.heading for a in _relative_angles(self)]
        return torch.tensor(angles, dtype=torch.float64, device=device).to(dtype)

    def beam_directions(
        self, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
    ) -> torch.Tensor:
        dev = torch.device("cpu") if device is None else torch.device(device)
        return _turned_directions(self.num_beams, float(self.fov), self.heading, dtype, dev)


def _relative_angles(sensor: RangeSensor) -> list[float]:
    """The beam angles relative to the heading, as Python floats (:meth:`beam_angles`)."""
    n = sensor.num_beams
    if sensor.full_circle:
        return [2.0 * math.pi / n * j for j in range(n)]
    return _partial_angles(n, float(sensor.fov))


def turned(sensor: RangeSensor, heading: float) -> RangeSensor:
    """The sensor at heading ``heading`` (radians): ``sensor`` itself at 0, else the same
    sensor with every beam turned (directions ``cos / sin`` of the angle plus the heading,
    correctly rounded, built once per heading)."""
    heading = float(heading)
    if heading == 0.0:
        return sensor
    base = {f.name: getattr(sensor, f.name) for f in dataclasses.fields(RangeSensor)}
    return _TurnedSensor(**base, heading=heading)


@tensor_cache(maxsize=256)
def _turned_directions(
    n: int, fov: float, heading: float, dtype: torch.dtype, device: torch.device
) -> torch.Tensor:
    """The beam directions of ``n`` beams over ``fov`` turned by ``heading``: the correctly
    rounded ``math.cos`` / ``math.sin`` of each angle (a table built once), cast."""
    rel = RangeSensor(num_beams=n, fov=fov)
    dirs = [(math.cos(a + heading), math.sin(a + heading)) for a in _relative_angles(rel)]
    return torch.tensor(dirs, dtype=torch.float64, device=device).to(dtype)


def by_heading(
    poses: torch.Tensor,
    sensor: RangeSensor,
    fn: Callable[..., torch.Tensor],
    *extras: torch.Tensor,
) -> torch.Tensor:
    """``fn(positions, sensor)`` for poses `*B x N x 3` ``(x, y, theta)``, one call per
    distinct heading (no checks).

    The poses of each heading are gathered to the front of every batch row (rows with fewer
    are padded with other poses of the row, whose results are dropped), ``fn`` gets them as
    `*B x m x 2` positions with the sensor :func:`turned` to that heading, and its results
    `*B x m x ...` go back to their poses' places: `*B x N x ...`. ``extras`` (`*B x N x ...`
    tensors, such as the ranges of each pose) are gathered alike and passed after the sensor.
    Poses `*B x N x 2` are passed through with the sensor as it is (heading 0).
    """
    if poses.shape[-1] == 2:
        return fn(poses, sensor, *extras)
    batch, n = poses.shape[:-2], poses.shape[-2]
    bf = math.prod(batch)
    flat = poses.reshape(bf, n, 3)
    heads = flat[..., 2]
    values = torch.unique(heads).tolist() if heads.numel() else [0.0]
    if len(values) == 1:
        return fn(poses[..., :2], turned(sensor, values[0]), *extras)
    xs = [e.reshape(bf, n, *e.shape[len(batch) + 1 :]) for e in extras]
    out = None
    for v in values:
        sel = heads == v
        m = int(sel.sum(dim=1).max())
        order = torch.argsort((~sel).to(torch.int8), dim=1, stable=True)[:, :m]  # bf x m

        sub = _pick(flat[..., :2], order).reshape(*batch, m, 2)
        more = (_pick(x, order).reshape(*batch, m, *x.shape[2:]) for x in xs)
        res = fn(sub, turned(sensor, v), *more)
        res = res.reshape(bf, m, *res.shape[len(batch) + 1 :])
        if out is None:
            out = res.new_zeros((bf, n, *res.shape[2:]))
        rows, slots = torch.gather(sel, 1, order).nonzero(as_tuple=True)
        out[rows, order[rows, slots]] = res[rows, slots]
    return out.reshape(*batch, n, *out.shape[2:])


def _pick(t: torch.Tensor, order: torch.Tensor) -> torch.Tensor:
    """`Bf x m x ...` rows ``order`` (`Bf x m`) of `Bf x N x ...` ``t`` along dimension 1."""
    bf, m = order.shape
    idx = order.reshape(bf, m, *([1] * (t.ndim - 2))).expand(bf, m, *t.shape[2:])
    return torch.gather(t, 1, idx)


@tensor_cache(maxsize=64)
def _beam_directions(n: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """:meth:`RangeSensor.beam_directions`, computed once per (beams, dtype, device)."""
    if n % 8:
        a = 2.0 * math.pi / n * torch.arange(n, dtype=torch.float64, device=device)
        return torch.stack((a.cos(), a.sin()), dim=-1).to(dtype)
    j = torch.arange(n, device=device)
    quarter = n // 4
    q, m = j // quarter, j % quarter  # quadrant, index within it
    low = m <= quarter // 2  # first half of the quadrant: angle m, else 90 deg - (q - m)
    step = 2.0 * math.pi / n
    ang = torch.where(low, m, quarter - m).to(torch.float64) * step
    c = torch.cos(ang)
    s = torch.where(2 * m == quarter, c, torch.sin(ang))  # the diagonal: exactly cos == sin
    u, v = torch.where(low, c, s), torch.where(low, s, c)  # direction within quadrant 0
    # rotate by q quarter turns: (u, v) -> (-v, u) each turn
    x = torch.stack((u, -v, -u, v))[q, j]
    y = torch.stack((v, u, -v, -u))[q, j]
    return torch.stack((x, y), dim=-1).to(dtype)


@dataclass(frozen=True, eq=False)
class BeamTraversal:
    """Every cell each beam enters, as offsets from the start cell, with entry distances.

    Crossing ``k`` of vertical cell boundaries (distance ``tx[..., k]``, ascending in ``k``)
    enters the cell ``(start_row + drow_x, start_col + dcol_x)[..., k]``; likewise for the
    horizontal boundaries with ``ty``, ``drow_y``, ``dcol_y``. Crossings at a distance
    ``>= max_range`` (possibly huge, for beams parallel to an axis) are not visited. The offsets
    lie in ``[-K, K]``, so a grid padded by ``K`` cells on every side holds every cell a beam
    from a pose inside the grid can reach: see :meth:`flat_index`.

    At an exact corner both crossings enter the diagonal cell, so a cell can appear twice
    (with the same entry distance): harmless for minima and scatters; :meth:`ordered` puts the
    two entries next to each other so that sequence models can drop the repeat.

    When ``shared`` is True, the crossing tensors have no pose dimensions (`R x K`): every
    pose sits at the same place within its cell (for example at its centre), so all share one
    traversal stencil, broadcasting against `*B x N`.

    Attributes:
        tx: `*B x N x R x K` (or `R x K`) distances in metres of vertical-boundary crossings.
        ty: `*B x N x R x K` (or `R x K`) distances of horizontal-boundary crossings.
        drow_x: int64 row offset of the cell each ``tx`` crossing enters.
        dcol_x: int64 column offset of the cell each ``tx`` crossing enters.
        drow_y: int64 row offset of the cell each ``ty`` crossing enters.
        dcol_y: int64 column offset of the cell each ``ty`` crossing enters.
        start_row: `*B x N` int64 row of the cell containing each pose.
        start_col: `*B x N` int64 column of the cell containing each pose.
        num_crossings: ``K``, crossings per axis (also the pad width that suffices).
        shared: the crossing tensors are one stencil shared by all poses.
    """

    tx: torch.Tensor
    ty: torch.Tensor
    drow_x: torch.Tensor
    dcol_x: torch.Tensor
    drow_y: torch.Tensor
    dcol_y: torch.Tensor
    start_row: torch.Tensor
    start_col: torch.Tensor
    num_crossings: int
    shared: bool = False

    def _lift(self, t: torch.Tensor) -> torch.Tensor:
        """Give a per-crossing tensor the pose dimensions (a view when shared)."""
        return t.expand(*self.start_row.shape, *t.shape) if self.shared else t

    def flat_index(self, width: int, pad: int | None = None) -> tuple[torch.Tensor, ...]:
        """Flat indices of the entered cells in a row-major grid of ``width`` columns.

        Args:
            width: number of columns of the (padded) grid the indices refer to.
            pad: cells of padding around the original grid (default ``K``); the start cell
                ``(r, c)`` is at padded ``(r + pad, c + pad)``.

        Returns:
            ``(start, idx_x, idx_y)``: `*B x N` and two `*B x N x R x K` int64 tensors.
        """
        p = self.num_crossings if pad is None else pad
        start = (self.start_row + p) * width + (self.start_col + p)
        base = start.unsqueeze(-1).unsqueeze(-1)
        off_x, off_y = self.offsets(width)
        return start, base + off_x, base + off_y

    def offsets(self, width: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Flat offsets of the entered cells from the start cell, in a grid of ``width`` columns.

        Returns:
            ``(off_x, off_y)``, int64 with the crossing tensors' shape (`R x K` when shared).
        """
        return self.drow_x * width + self.dcol_x, self.drow_y * width + self.dcol_y

    def entries(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """All entered cells of each beam with their entry distances, for inspection.

        Returns:
            ``(rows, cols, entry)``, each `*B x N x R x (2K+1)`: slot 0 the start cell
            (entry 0), then the x crossings, then the y crossings (not sorted by distance).
        """
        tx, ty = self._lift(self.tx), self._lift(self.ty)
        lead = tx.shape[:-1]
        r0 = self.start_row.unsqueeze(-1).unsqueeze(-1)
        c0 = self.start_col.unsqueeze(-1).unsqueeze(-1)
        rows = torch.cat((r0.expand(*lead, 1), r0 + self.drow_x, r0 + self.drow_y), dim=-1)
        cols = torch.cat((c0.expand(*lead, 1), c0 + self.dcol_x, c0 + self.dcol_y), dim=-1)
        zero = torch.zeros((*lead, 1), dtype=tx.dtype, device=tx.device)
        return rows, cols, torch.cat((zero, tx, ty), dim=-1)

    def ordered(self, *values: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """Merge per-crossing values into distance order along each beam.

        Args:
            values: pairs ``(v_x, v_y)`` flattened, each broadcastable to the crossing shape,
                e.g. ``ordered(tx, ty, idx_x, idx_y)``.

        Returns:
            One tensor `... x R x 2K` per pair, its last dimension in crossing order (at an
            exact corner the x crossing first, the y crossing right after it).
        """
        ki = torch.arange(self.num_crossings, device=self.tx.device)
        rank_x = ki + torch.searchsorted(self.ty, self.tx, right=False)  # #{ty < tx_k}
        rank_y = ki + torch.searchsorted(self.tx, self.ty, right=True)  # #{tx <= ty_l}
        out = []
        for vx, vy in zip(values[0::2], values[1::2], strict=True):
            shape = torch.broadcast_shapes(vx.shape, vy.shape, rank_x.shape)
            merged = vx.new_empty((*shape[:-1], 2 * self.num_crossings))
            pos_x = rank_x.expand(shape)
            pos_y = rank_y.expand(shape)
            merged.scatter_(-1, pos_x, vx.expand(shape))
            merged.scatter_(-1, pos_y, vy.expand(shape))
            out.append(merged)
        return tuple(out)


def _crossings(
    frac: torch.Tensor, dcomp: torch.Tensor, res: float, k: torch.Tensor
) -> torch.Tensor:
    """`... x R x K` crossing distances along one axis.

    Args:
        frac: `... x 1` position within the cell along the axis, in cells, in ``[0, 1)``.
        dcomp: `R` direction component along the axis.
        res: cell size in metres.
        k: `K` crossing numbers ``0 .. K-1``.
    """
    tiny = torch.finfo(dcomp.dtype).tiny
    # cells to the first boundary ahead; 1 for beams parallel to the axis, whose crossings then
    # lie ~1/tiny metres away and are never visited
    first = torch.where(dcomp > 0, 1.0 - frac, torch.where(dcomp < 0, frac, 1.0))  # ... x R
    # R, metres per cell along the beam (tensor / tensor: torch computes scalar / tensor
    # through the reciprocal, one rounding more)
    delta = torch.full_like(dcomp, res) / dcomp.abs().clamp_min(tiny)
    return (first.unsqueeze(-1) + k) * delta.unsqueeze(-1)


def _traverse(
    gx: torch.Tensor,
    gy: torch.Tensor,
    dx: torch.Tensor,
    dy: torch.Tensor,
    res: float,
    num_k: int,
    shared_offset: tuple[float, float] | None,
) -> BeamTraversal:
    """The traversal core: grid coordinates `*B x N`, directions `R` or `*B x N x R`."""
    dtype, device = gx.dtype, gx.device
    sx = torch.sign(dx).to(torch.int64).unsqueeze(-1)  # ... x R x 1
    sy = torch.sign(dy).to(torch.int64).unsqueeze(-1)
    c0 = torch.floor(gx)
    r0 = torch.floor(gy)
    if shared_offset is None:
        fx, fy = (gx - c0).unsqueeze(-1), (gy - r0).unsqueeze(-1)  # *B x N x 1
    else:
        fx = torch.tensor([float(shared_offset[0])], dtype=dtype, device=device)
        fy = torch.tensor([float(shared_offset[1])], dtype=dtype, device=device)
    k = torch.arange(num_k, dtype=dtype, device=device)  # K
    tx = _crossings(fx, dx, res, k)  # *B x N x R x K, or R x K when shared
    ty = _crossings(fy, dy, res, k)
    # rows/cols reached by each crossing; at an exact corner both enter the diagonal cell
    ny_at_x = torch.searchsorted(ty, tx, right=True)  # #{ty <= tx_k}
    nx_at_y = torch.searchsorted(tx, ty, right=True)  # #{tx <= ty_l}
    ki = torch.arange(num_k, device=device)  # K
    return BeamTraversal(
        tx=tx,
        ty=ty,
        drow_x=sy * ny_at_x,
        dcol_x=sx * (ki + 1),
        drow_y=sy * (ki + 1),
        dcol_y=sx * nx_at_y,
        start_row=r0.to(torch.int64),
        start_col=c0.to(torch.int64),
        num_crossings=num_k,
        shared=shared_offset is not None,
    )


def traverse_beams(
    poses: torch.Tensor,
    sensor: RangeSensor,
    resolution: float,
    origin: tuple[float, float] = (0.0, 0.0),
    shared_offset: tuple[float, float] | None = None,
) -> BeamTraversal:
    """Exact grid traversal of every beam from every pose, as one tensor program.

    No checks are made here (this is the hot path behind :func:`cast_rays`, scan integration
    and mutual information); the public callers validate their arguments.

    Args:
        poses: `*B x N x 2` tensor of sensor positions ``(x, y)`` in metres.
        sensor: the sensor; its ``num_beams`` and ``max_range`` are used.
        resolution: cell size in metres.
        origin: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.
        shared_offset: when given, every pose is taken to sit at this ``(x, y)`` position
            within its cell, in cells (``(0.5, 0.5)`` is the centre): one stencil of `R x K`
            crossings is computed and shared by all poses (``shared=True``).

    Returns:
        The :class:`BeamTraversal`.
    """
    res = float(resolution)
    d = sensor.beam_directions(poses.dtype, poses.device)  # R x 2
    gx, gy = grid_coordinates(poses, res, origin)  # *B x N, grid units
    return _traverse(gx, gy, d[:, 0], d[:, 1], res, sensor.max_crossings(res), shared_offset)


def traverse_segments(
    starts: torch.Tensor,
    ends: torch.Tensor,
    resolution: float,
    origin: tuple[float, float] = (0.0, 0.0),
) -> tuple[BeamTraversal, torch.Tensor]:
    """Exact grid traversal of straight segments from ``starts`` to each of ``ends``.

    Args:
        starts: `*B x 2` segment starts ``(x, y)`` in metres.
        ends: `*B x A x 2` segment ends in metres.
        resolution: cell size in metres.
        origin: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.

    Starts that all sit at cell centres are taken at the exact centres, as in
    :func:`centred_offset`.

    Returns:
        ``(traversal, lengths)``: a :class:`BeamTraversal` with one "pose" per start and one
        "beam" per segment (crossings `*B x 1 x A x K`), and the `*B x A` segment lengths; a
        crossing lies on segment ``a`` when its distance is below ``lengths[..., a]``.
    """
    res = float(resolution)
    gx, gy = grid_coordinates(starts.unsqueeze(-2), res, origin)  # *B x 1
    if centred_offset(starts, res, origin) is not None:  # as every caster: exact centres
        gx, gy = torch.floor(gx) + 0.5, torch.floor(gy) + 0.5
        starts = torch.stack((origin[0] + gx * res, origin[1] + gy * res), dim=-1).squeeze(-2)
    delta = ends - starts.unsqueeze(-2)  # *B x A x 2
    lengths = delta.norm(dim=-1)
    u = delta / lengths.clamp_min(torch.finfo(delta.dtype).tiny).unsqueeze(-1)
    max_len = float(lengths.max()) if lengths.numel() else 0.0
    num_k = math.ceil(max_len / res) + 1
    tr = _traverse(gx, gy, u[..., 0].unsqueeze(-2), u[..., 1].unsqueeze(-2), res, num_k, None)
    return tr, lengths


# CENTRE_TOLERANCE (defined in _geometry, re-exported here) sets which poses count as centred.


def centred_offset(
    poses: torch.Tensor, resolution: float, origin: tuple[float, float]
) -> tuple[float, float] | None:
    """``(0.5, 0.5)`` when every pose sits at its cell's centre (to :data:`CENTRE_TOLERANCE`).

    Centred poses share one traversal stencil (``traverse_beams(..., shared_offset=...)``) and
    are evaluated at the exact centre. Every caster in the library uses this rule, so a
    prediction and the scan it predicts traverse the same cells even at exact grid corners
    (which a beam from a cell centre at 45 degrees passes through).

    Args:
        poses: `... x 2` positions in metres.
        resolution: cell size in metres.
        origin: world ``(x, y)`` of the grid's outer corner.

    Returns:
        The shared offset, or ``None`` when some pose is off-centre (or there are none).
    """
    return (0.5, 0.5) if cells_and_centred(poses, resolution, origin)[1] else None


def endpoint_offsets(
    tx: torch.Tensor, ty: torch.Tensor, ranges: torch.Tensor, sensor: RangeSensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Row and column offsets of the cell containing each beam's end point.

    A range equal to a crossing distance falls in the cell that crossing enters (the counts
    use ``<=``, as :func:`traverse_beams` does; at an exact corner that is the diagonal cell).

    Args:
        tx: `... x R x K` vertical-boundary crossing distances (broadcasting against ranges).
        ty: `... x R x K` horizontal-boundary crossing distances.
        ranges: `... x R` distances in metres.
        sensor: gives the beam directions' signs.

    Returns:
        ``(drow, dcol)``, each `... x R` int64.
    """
    d = sensor.beam_directions(tx.dtype, tx.device)
    r = ranges.unsqueeze(-1)
    nx = (tx <= r).sum(dim=-1)
    ny = (ty <= r).sum(dim=-1)
    return torch.sign(d[:, 1]).to(torch.int64) * ny, torch.sign(d[:, 0]).to(torch.int64) * nx


#: Ranges of hits within this many cells of a cell-boundary crossing are taken to end at it
#: (see :func:`snap_ranges`): ranges from other sources (another caster, a float64 or float32
#: computation, micrometre noise) then put the hit in the cell the beam enters there.
RANGE_SNAP_CELLS = 1e-3


def snap_ranges(
    tx: torch.Tensor, ty: torch.Tensor, ranges: torch.Tensor, sensor: RangeSensor, tolerance: float
) -> torch.Tensor:
    """Ranges of hits moved onto the nearest cell-boundary crossing within ``tolerance``.

    A range below ``max_range`` is the distance at which the beam enters the blocking cell,
    which is a crossing distance; computed elsewhere it can fall a few ulps (or a micrometre)
    short of it, and the hit would land in the cell before. A hit's range within
    ``tolerance`` of a crossing becomes that crossing (the nearest; on a tie the nearer one),
    so the hit is the cell entered there. The library's own ranges *are* crossing distances
    and come back unchanged, bit for bit; max-range readings are never moved.

    Args:
        tx: `... x R x K` vertical-boundary crossing distances (broadcasting against ranges).
        ty: `... x R x K` horizontal-boundary crossing distances.
        ranges: `... x R` ranges in metres.
        sensor: gives ``max_range``.
        tolerance: the largest move in metres.

    Returns:
        `... x R` ranges.
    """
    r = ranges.unsqueeze(-1)
    best_d = best_t = None
    for t in (tx, ty):
        d = (t - r).abs()  # ... x R x K
        dmin = d.amin(dim=-1, keepdim=True)
        cand = torch.where(d == dmin, t, math.inf).amin(dim=-1)  # the nearer of tied ones
        dmin = dmin.squeeze(-1)
        if best_d is None:
            best_d, best_t = dmin, cand
        else:
            take = (dmin < best_d) | ((dmin == best_d) & (cand < best_t))
            best_d, best_t = torch.where(take, dmin, best_d), torch.where(take, cand, best_t)
    move = (ranges < sensor.max_range) & (best_d <= tolerance)
    return torch.where(move, best_t.to(ranges.dtype), ranges)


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
