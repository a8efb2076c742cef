"""Exact batched grid traversal of beams and segments (Amanatides-Woo in tensor form).

A beam from position ``p`` with direction ``d`` visits exactly the grid cells its segment
``[0, max_range]`` passes through. In tensor form no loop is needed: the distances at which the
beam crosses vertical cell boundaries form an arithmetic sequence ``tx_k``, those of horizontal
boundaries another, ``ty_l``. Crossing ``tx_k`` enters column ``c0 + sx (k + 1)`` in the row
reached after the ``#{l : ty_l <= tx_k}`` horizontal crossings that come no later, and
symmetrically for ``ty_l`` (``#{k : tx_k <= ty_l}``). Both counts are one ``torch.searchsorted``
each, so every cell a beam enters, with the distance at which it enters, comes out of a handful
of batched tensor operations over ``*B x N x R x K``.

At an exact grid corner (``tx_k == ty_l``) the beam passes from a cell straight into the
diagonal one: both crossings enter the diagonal cell (a repeated entry), and neither side cell,
which the segment only touches at a point, is visited. The slow reference in the tests does the
same. A visited cell is one the beam enters at a distance ``< max_range``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from torch_explore._geometry import CENTRE_TOLERANCE as CENTRE_TOLERANCE  # re-exported
from torch_explore._geometry import cells_and_centred, grid_coordinates
from torch_explore.sensing.model import RangeSensor

__all__ = [
    "CENTRE_TOLERANCE",
    "RANGE_SNAP_CELLS",
    "BeamTraversal",
    "traverse_beams",
    "traverse_grid",
    "traverse_segments",
    "centred_offset",
    "endpoint_offsets",
    "snap_ranges",
]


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


def traverse_grid(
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
    return traverse_grid(gx, gy, d[:, 0], d[:, 1], res, sensor.max_crossings(res), shared_offset)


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
    tr = traverse_grid(gx, gy, u[..., 0].unsqueeze(-2), u[..., 1].unsqueeze(-2), res, num_k, None)
    return tr, lengths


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
