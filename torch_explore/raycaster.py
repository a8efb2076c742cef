"""Exact ray casting that skips free space: a precomputed quadrant clearance map.

:func:`~torch_explore.sensor.cast_rays` materialises every boundary crossing a beam could make
(``2K`` per beam) and takes the first blocked one. Most of that work is wasted: in open space a
beam crosses twenty free cells to return ``max_range``. :class:`RayCaster` precomputes, for each
cell and each of the four quadrants of directions, the *clearance* ``D``: the side of the
largest square of free cells that has this cell as its corner and extends towards that quadrant
(``D = 0`` in a blocking cell). A beam heading into that quadrant cannot leave the square before
it crosses ``D - 1`` further cell boundaries on some axis, so it jumps straight to the first
crossing that leaves the square, looks up the clearance of the cell it enters there, and repeats;
it stops when it enters a blocking cell (``D = 0``) or passes ``max_range``.

This is ray marching on a distance transform (range_libc's method) made exact: every jump
ends on a true boundary crossing, computed with the same floating-point expressions as
:func:`~torch_explore.sensor.traverse_beams`, and only cells proven free are skipped. The ranges
are bit-identical to :func:`~torch_explore.sensor.cast_rays` (tested on random maps and poses,
float32 and float64). All beams advance in lockstep as tensor operations; beams that finish are
dropped from the working set, and the last few (beams grazing walls, which advance one cell per
jump) are finished with the full traversal in one shot.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import torch

from torch_explore._checks import check_finite, check_origin, check_positive, check_tensor
from torch_explore._geometry import grid_coordinates
from torch_explore.exceptions import ConfigurationError, InvalidShapeError
from torch_explore.sensor import RangeSensor, centred_offset, check_poses_in_map

__all__ = ["RayCaster", "clearance_tables", "CLEARANCE_SHAPES"]

#: The free rectangles whose clearance is tabulated, as ``(aspect, x_major)``: a rectangle of
#: ``aspect * E`` cells along its major axis by ``E`` along the other. A beam uses the most
#: elongated one its slope allows (``slope * aspect <= 1``), so a beam grazing a wall still
#: jumps far along it. On the 640 x 480 dungeon benchmark (1 m range, 0.05 m cells) the
#: slowest beam needs 9 jumps with these shapes and 21 with squares alone; seven shapes
#: (aspects 2, 4, 8) needed 9 as well, at twice the tables.
CLEARANCE_SHAPES: tuple[tuple[int, bool], ...] = ((1, True), (4, True), (4, False))

#: Upper bound on the beams one lockstep pass holds (about 60 bytes of state each).
CAST_CHUNK_RAYS = 1 << 18

#: The working set of marching beams is compacted when fewer than 1 / COMPACT of it are left
#: (gathers cost ~10x an elementwise op here; 4 beat 2 and 8 on the benchmark).
COMPACT = 4


def _rectangle_clearance(blocked: torch.Tensor, cap: int, aspect: int) -> torch.Tensor:
    """`Bq x H x W` clearance ``E`` of ``aspect * E`` (along +x) by ``E`` (along +y) rectangles.

    ``E`` is the largest ``e <= cap`` such that the cells ``(r + i, c + j)``, ``i < e``,
    ``j < aspect * e``, are all free (cells beyond the grid are free); 0 where even
    ``aspect`` cells along x are not free. With ``run`` the free run along x starting at a cell,
    ``E(r) = min(cap, min_{i < cap} max(i, floor(run(r + i) / aspect)))``.
    """
    _, h, w = blocked.shape
    col = torch.arange(w, device=blocked.device, dtype=torch.int32)
    big = w + aspect * cap  # "no blocked cell ahead"
    nxt = torch.where(blocked, col, big).flip(-1).cummin(dim=-1).values.flip(-1)
    run = torch.div(nxt - col, aspect, rounding_mode="floor").clamp_(max=cap)
    padded = torch.nn.functional.pad(run, (0, 0, 0, cap), value=cap)  # free beyond the grid
    e = torch.full_like(run, cap)
    for i in range(cap):
        e = torch.minimum(e, padded[:, i : i + h].clamp(min=i))
    return e


def clearance_tables(blocked: torch.Tensor, cap: int) -> torch.Tensor:
    """Free-rectangle clearance of every cell, per direction quadrant and rectangle shape.

    Table ``4 s + q`` holds, for shape ``s`` of :data:`CLEARANCE_SHAPES` and quadrant
    ``q = 2 [dy < 0] + [dx < 0]`` (0 is ``+x +y``, 1 ``-x +y``, 2 ``+x -y``, 3 ``-x -y``),
    ``1 + E`` at free cells and 0 at blocking ones, where ``E`` is the largest ``e`` such that
    the rectangle of ``aspect * e`` cells along the major axis by ``e`` along the other,
    with this cell as its corner and extending towards the quadrant, is free (cells outside
    the grid count as free). ``E`` is capped at ``ceil(cap / aspect)``, beyond which the
    rectangle's major side is at least ``cap``.

    Args:
        blocked: `*B x H x W` bool tensor, True where a cell blocks beams.
        cap: the longest side worth knowing, in cells (``>= 1``, at most 254).

    Returns:
        `*B x T x H x W` uint8 tensor, ``T = 4 len(CLEARANCE_SHAPES)``.
    """
    if not 1 <= cap <= 254:
        raise ValueError(f"cap must lie in [1, 254], got {cap}")
    h, w = blocked.shape[-2:]
    lead = blocked.shape[:-2]
    b = blocked.reshape(-1, h, w)
    nb = b.shape[0]
    # the four quadrants as flips of the map, batched: 4 Bf x H x W, quadrant-major
    quads = torch.cat(
        [b.flip([d for d, neg in ((-1, q & 1), (-2, q & 2)) if neg]) for q in range(4)]
    )
    tables = []
    for aspect, x_major in CLEARANCE_SHAPES:
        src = quads if x_major else quads.transpose(-1, -2)
        e = _rectangle_clearance(src, -(-cap // aspect), aspect)
        e = e if x_major else e.transpose(-1, -2)
        v = torch.where(quads, 0, e + 1).to(torch.uint8).reshape(4, nb, h, w)
        for q in range(4):  # undo the flips
            flip = [d for d, neg in ((-1, q & 1), (-2, q & 2)) if neg]
            tables.append(v[q].flip(flip) if flip else v[q])
    return torch.stack(tables, dim=1).reshape(*lead, len(tables), h, w)


class RayCaster:
    """Exact batched ray casting against fixed maps, with precomputed clearance tables.

    Build it once per map (or batch of maps) and cast as often as needed: construction computes
    :func:`clearance_tables` (some tens of milliseconds and ``4 len(CLEARANCE_SHAPES)`` bytes
    per padded cell for a 640 x 480 map), each cast then costs a few lockstep jumps per beam
    instead of a traversal of every cell in range. The ranges are exactly those of
    :func:`~torch_explore.sensor.cast_rays`, with its conventions (grid corners, a pose inside
    a blocking cell sees 0 on every beam, beams leaving the map return ``max_range``, poses
    within :data:`~torch_explore.sensor.CENTRE_TOLERANCE` of their cell's centre are evaluated
    at the exact centre).

    Args:
        occupied: `*Bm x H x W` bool tensor, True where a cell blocks beams.
        sensor: the :class:`~torch_explore.sensor.RangeSensor`.
        resolution: cell size in metres (> 0).
        origin: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.

    Raises:
        InvalidDtypeError: ``occupied`` is not bool.
        InvalidShapeError: ``occupied`` is not `*Bm x H x W`.
        InvalidValueError: a non-positive resolution.
        ConfigurationError: ``max_range`` spans more than 253 cells (the tables are uint8).

    Example:
        >>> occ = torch.zeros(40, 40, dtype=torch.bool); occ[:, 30] = True
        >>> caster = RayCaster(occ, RangeSensor(), 0.05)
        >>> round(float(caster.cast(torch.tensor([[1.0, 1.0]]))[0, 0]), 6)
        0.5
    """

    def __init__(
        self,
        occupied: torch.Tensor,
        sensor: RangeSensor,
        resolution: float,
        origin: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        check_tensor(
            "occupied", occupied, trailing=(None, None), expected="*Bm x H x W", kind="bool"
        )
        self.sensor = sensor
        self.resolution = check_positive("resolution", resolution)
        self.origin = check_origin("origin", origin)
        self.shape = (int(occupied.shape[-2]), int(occupied.shape[-1]))
        self.batch_shape = occupied.shape[:-2]
        k = sensor.max_crossings(self.resolution)
        if k + 1 > 254:
            raise ConfigurationError(
                f"RayCaster supports a max_range of at most 253 cells, got {k - 1} "
                f"(max_range {sensor.max_range:g} m at {self.resolution:g} m cells); use cast_rays"
            )
        self._pad = k
        h, w = self.shape
        occ = occupied.reshape(-1, h, w)
        padded = torch.nn.functional.pad(occ, (k, k, k, k), value=False)
        self._width = w + 2 * k
        self._cells = (h + 2 * k) * self._width
        self._maps = occ.shape[0]
        # K + 1 cells along an axis passes max_range (crossing K lies beyond it, see _jump)
        tables = clearance_tables(padded, k + 1)  # Bm x T x Hp x Wp
        self._tables = tables.shape[1]
        # cell-major (the T values of a cell share a cache line): Bm x Hp x Wp x T, flat
        self._clearance = tables.permute(0, 2, 3, 1).contiguous().reshape(-1)
        big = self._clearance.numel() >= 2**31 - 1
        self._itype = torch.int64 if big else torch.int32

    @property
    def table_bytes(self) -> int:
        """Memory held by the clearance tables, in bytes."""
        return self._clearance.numel() * self._clearance.element_size()

    @property
    def device(self) -> torch.device:
        """Where the tables (and the casts) live."""
        return self._clearance.device

    def cast(self, poses: torch.Tensor) -> torch.Tensor:
        """Ranges of every beam from every pose.

        Args:
            poses: `*B x N x 2` floating tensor of positions ``(x, y)`` in metres inside the
                map; ``*B`` broadcasts against the maps' ``*Bm``.

        Returns:
            `*B x N x R` ranges in metres, dtype of ``poses``, in ``[0, max_range]``.

        Raises:
            InvalidDtypeError: ``poses`` is not floating point.
            InvalidShapeError: ``poses`` is not `*B x N x 2` or its batch shape does not
                broadcast against the maps'.
            InvalidValueError: NaN or inf poses.
            OutOfMapError: a pose lies outside the map.
        """
        check_tensor("poses", poses, trailing=(None, 2), expected="*B x N x 2", kind="float")
        check_finite("poses", poses)
        try:
            batch = torch.broadcast_shapes(self.batch_shape, poses.shape[:-2])
        except RuntimeError:
            raise InvalidShapeError(
                f"the batch shape of poses ({tuple(poses.shape[:-2])}) must broadcast against "
                f"the caster's maps ({tuple(self.batch_shape)})"
            ) from None
        check_poses_in_map("poses", poses, self.shape, self.resolution, self.origin)
        n = poses.shape[-2]
        bf = math.prod(batch)
        maps = torch.arange(self._maps, device=self.device)
        maps = maps.reshape(self.batch_shape).expand(batch).reshape(bf)
        p = poses.to(self.device).expand(*batch, n, 2).reshape(bf, n, 2)
        return self.cast_unchecked(p, maps).reshape(*batch, n, self.sensor.num_beams)

    def cast_unchecked(self, poses: torch.Tensor, maps: torch.Tensor) -> torch.Tensor:
        """:meth:`cast` without checks, for `Bf x N x 2` poses against maps ``maps`` (`Bf`).

        Args:
            poses: `Bf x N x 2` positions inside the map, on the caster's device.
            maps: `Bf` int64 index of the map (in the flattened ``*Bm``) each row casts against.

        Returns:
            `Bf x N x R` ranges.
        """
        bf, n = poses.shape[:2]
        r = self.sensor.num_beams
        if bf * n == 0:
            return poses.new_zeros(bf, n, r)
        flat = poses.reshape(-1, 2)
        owner = maps.repeat_interleave(n)
        step = max(1, CAST_CHUNK_RAYS // r)
        out = [
            self._cast_poses(flat[i : i + step], owner[i : i + step])
            for i in range(0, flat.shape[0], step)
        ]
        return torch.cat(out).reshape(bf, n, r)

    def _cast_poses(self, poses: torch.Tensor, maps: torch.Tensor) -> torch.Tensor:
        """`P x R` ranges for `P x 2` poses, each against map ``maps[p]``."""
        dtype, device, itype = poses.dtype, poses.device, self._itype
        res, k, wp, cells = self.resolution, self._pad, self._width, self._cells
        max_range = self.sensor.max_range
        gx, gy = grid_coordinates(poses, res, self.origin)  # P
        c0, r0 = torch.floor(gx), torch.floor(gy)
        if centred_offset(poses, res, self.origin) is not None:  # as every caster does
            gx, gy = c0 + 0.5, r0 + 0.5
        fx, fy = (gx - c0).unsqueeze(1), (gy - r0).unsqueeze(1)  # P x 1
        local = (r0.to(torch.int64) + k) * wp + (c0.to(torch.int64) + k)  # P, in a padded map
        beams = _beam_constants(self.sensor, res, wp, self._tables, dtype, device, itype)
        dx, dy = beams.dx, beams.dy
        # every beam's start in the clearance tables (map, table, cell): P x R
        base = ((maps * cells + local) * self._tables).to(itype)
        start = base.unsqueeze(1) + beams.table_offset
        # the first boundary ahead on each axis, in cells, as traverse_beams computes it
        first_x = torch.where(dx > 0, 1.0 - fx, torch.where(dx < 0, fx, 1.0))  # P x R
        first_y = torch.where(dy > 0, 1.0 - fy, torch.where(dy < 0, fy, 1.0))
        v0 = self._clearance.index_select(0, start.view(-1)).view(start.shape).to(dtype)
        # the first jump of every beam at once (broadcasting, no gathers)
        state = (first_x, first_y, *beams.per_beam, start)
        zero = torch.zeros_like(v0)
        nx, ny, v, t = self._jump(state, zero, zero, v0)
        go = (t < max_range).logical_and_(v0 > 0)
        blocked = v == 0
        ranges = torch.where(v0 == 0, 0.0, torch.where(blocked & go, t, max_range)).to(dtype)
        ids = (go & ~blocked).view(-1).nonzero().squeeze(1)
        if ids.numel():  # the beams still marching, compacted
            beam = ids % dx.shape[0]
            state_f = torch.stack(
                [u.reshape(-1).index_select(0, ids) for u in (first_x, first_y)]
                + [u.index_select(0, beam) for u in beams.per_beam[:6]]
            )
            state_i = torch.stack(
                (
                    beams.step_x.index_select(0, beam),
                    beams.step_y.index_select(0, beam),
                    start.view(-1).index_select(0, ids),
                    ids.to(itype),
                )
            )
            counts = (u.view(-1).index_select(0, ids) for u in (nx, ny, v))
            self._march(state_f, state_i, *counts, ranges.view(-1))
        return ranges

    def _jump(
        self,
        state: tuple[torch.Tensor, ...],
        nx: torch.Tensor,
        ny: torch.Tensor,
        v: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """One jump of every beam out of its free rectangle.

        Args:
            state: ``(first_x, first_y, dl_x, dl_y, inv_x, inv_y, mul_x, mul_y, step_x,
                step_y, start)``, broadcasting: the first boundary ahead (cells), metres per
                cell, cells per metre, the rectangle's side per unit of ``E`` along each axis,
                the flat steps of a column and a row, the beam's start in the tables.
            nx: x crossings passed so far (float, integral).
            ny: y crossings passed so far.
            v: the table value of the current cell (``1 + E``; 0 only at blocking cells).

        Returns:
            ``(nx, ny, v, t)``: the counts after the jump, the table value of the cell it
            enters, and the distance ``t`` of the crossing that enters it. For beams whose
            ``t`` is at or beyond ``max_range``, ``v`` is meaningless.
        """
        first_x, first_y, dl_x, dl_y, inv_x, inv_y, mul_x, mul_y, step_x, step_y, start = state
        # the rectangle's sides (at least the cell itself) and the crossing that leaves it:
        # the (n + side - 1)-th on either axis, summed exactly before adding first (as
        # traverse_beams computes (first + k) * dl with one rounding)
        e = v - 1
        kx = (e * mul_x).clamp_(min=1).add_(nx).sub_(1)
        ky = (e * mul_y).clamp_(min=1).add_(ny).sub_(1)
        t = torch.minimum((first_x + kx).mul_(dl_x), (first_y + ky).mul_(dl_y))
        # crossings passed by distance t on each axis: the estimate j = round(t / dl - first)
        # can only be wrong about crossing j itself, which is compared exactly
        jx = (t * inv_x).sub_(first_x).round_().clamp_(min=0)
        nx = jx.add_((first_x + jx).mul_(dl_x) <= t)
        jy = (t * inv_y).sub_(first_y).round_().clamp_(min=0)
        ny = jy.add_((first_y + jy).mul_(dl_y) <= t)
        cell = (step_x * nx.to(start.dtype)).add_(step_y * ny.to(start.dtype)).add_(start)
        # a beam past max_range may point outside its map: any valid index does, it stops
        cell.clamp_(0, self._clearance.numel() - 1)
        v = self._clearance.index_select(0, cell.view(-1)).view(cell.shape).to(t.dtype)
        return nx, ny, v, t

    def _march(
        self,
        state_f: torch.Tensor,
        state_i: torch.Tensor,
        nx: torch.Tensor,
        ny: torch.Tensor,
        v: torch.Tensor,
        ranges: torch.Tensor,
    ) -> None:
        """Jump beams through free rectangles until each stops; write ``ranges`` in place.

        ``state_f`` is `8 x M` (first x / y boundary, metres per cell, cells per metre, side
        multipliers), ``state_i`` `4 x M` (x step, y step, start in the tables, index into
        ``ranges``); ``nx``, ``ny``, ``v`` as in :meth:`_jump`.
        """
        max_range = self.sensor.max_range
        hit_t = torch.full_like(v, max_range)
        active = torch.ones_like(v, dtype=torch.bool)
        # every jump passes at least one crossing: 2K + 1 more jumps end every beam
        for _ in range(2 * self._pad + 1):
            nx, ny, v, t = self._jump((*state_f, *state_i[:3]), nx, ny, v)
            go = (t < max_range).logical_and_(active)
            blocked = v == 0
            active = go & ~blocked
            hit_t = torch.where(blocked.logical_and_(go), t, hit_t)
            left = int(active.sum())
            if left == 0 or COMPACT * left < active.numel():
                ranges[state_i[3].to(torch.int64)] = hit_t
                if left == 0:
                    return
                keep = active.nonzero().squeeze(1)
                state_f = state_f.index_select(1, keep)
                state_i = state_i.index_select(1, keep)
                nx, ny, v, hit_t = (u.index_select(0, keep) for u in (nx, ny, v, hit_t))
                active = torch.ones_like(v, dtype=torch.bool)
        raise AssertionError("ray marching did not finish within 2K + 1 jumps")  # unreachable


@dataclass(frozen=True)
class _BeamConstants:
    """Per-beam constants of the marching loop (all `R`)."""

    dx: torch.Tensor
    dy: torch.Tensor
    per_beam: tuple[torch.Tensor, ...]  # dl_x, dl_y, inv_x, inv_y, mul_x, mul_y, step_x, step_y
    step_x: torch.Tensor
    step_y: torch.Tensor
    table_offset: torch.Tensor


@functools.lru_cache(maxsize=64)
def _beam_constants(
    sensor: RangeSensor,
    res: float,
    width: int,
    tables: int,
    dtype: torch.dtype,
    device: torch.device,
    itype: torch.dtype,
) -> _BeamConstants:
    """Directions, metres per cell, rectangle shape and table of every beam (cached)."""
    d = sensor.beam_directions(dtype, device)
    dx, dy = d[:, 0], d[:, 1]
    tiny = torch.finfo(dtype).tiny
    # as traverse_beams computes them (tensor / tensor, see _crossings)
    dl_x = torch.full_like(dx, res) / dx.abs().clamp_min(tiny)
    dl_y = torch.full_like(dy, res) / dy.abs().clamp_min(tiny)
    ax, ay = dx.abs().double(), dy.abs().double()
    x_major = ax >= ay
    slope = torch.where(x_major, ay / ax.clamp_min(1e-300), ax / ay.clamp_min(1e-300))
    shape = torch.zeros(d.shape[0], dtype=torch.int64, device=device)
    mul_x = torch.ones(d.shape[0], dtype=dtype, device=device)
    mul_y = torch.ones_like(mul_x)
    for s, (aspect, major) in enumerate(CLEARANCE_SHAPES):  # the most elongated that fits
        fits = (x_major == major) & (slope * aspect <= 1.0)
        if aspect > 1 and bool(fits.any()):
            shape = torch.where(fits & (aspect >= _aspect_of(shape)), s, shape)
    aspects = _aspect_of(shape).to(dtype)
    majors = torch.tensor([m for _, m in CLEARANCE_SHAPES], device=device)[shape]
    mul_x = torch.where(majors, aspects, mul_x)
    mul_y = torch.where(majors, mul_y, aspects)
    quadrant = (dy < 0).to(torch.int64) * 2 + (dx < 0).to(torch.int64)
    # flat steps in the cell-major tables (``tables`` values per cell)
    step_x = torch.sign(dx).to(itype) * tables
    step_y = torch.sign(dy).to(itype) * (width * tables)
    per_beam = (dl_x, dl_y, dx.abs() / res, dy.abs() / res, mul_x, mul_y, step_x, step_y)
    offset = (4 * shape + quadrant).to(itype)
    return _BeamConstants(dx, dy, per_beam, step_x, step_y, offset)


def _aspect_of(shape: torch.Tensor) -> torch.Tensor:
    """The aspect of each index into :data:`CLEARANCE_SHAPES`."""
    table = torch.tensor([a for a, _ in CLEARANCE_SHAPES], device=shape.device)
    return table[shape]
