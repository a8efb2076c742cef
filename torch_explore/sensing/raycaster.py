"""Exact ray casting that skips free space: precomputed free-rectangle clearance tables.

:func:`~torch_explore.sensing.cast_rays` materialises every boundary crossing a beam could make
(``2K`` per beam) and takes the first blocked one. Most of that work is wasted: in open space a
beam crosses twenty free cells to return ``max_range``. :class:`RayCaster` precomputes, for each
cell, each of the four quadrants of directions and each rectangle shape of
:data:`CLEARANCE_SHAPES` (squares, and 4:1 rectangles along x and along y), the *clearance*
``E``: the size of the largest free rectangle of that shape that has this cell as its corner and
extends towards that quadrant (stored as ``1 + E``, 0 in a blocking cell). A beam cannot leave
the rectangle before it crosses ``aspect * E - 1`` further boundaries along the rectangle's
long axis or ``E - 1`` along its short one, so it jumps straight to the first crossing that
leaves the rectangle, looks up the clearance of the cell it enters there, and repeats; it stops
when it enters a blocking cell or passes ``max_range``.

This is ray marching on a distance transform (range_libc's method) made exact: every jump
ends on a true boundary crossing, computed with the same floating-point expressions as
:func:`~torch_explore.sensing.traverse_beams`, and only cells proven free are skipped. The ranges
are bit-identical to :func:`~torch_explore.sensing.cast_rays` (tested on random maps and poses,
float32 and float64). Before any beam moves, each pose's sectors of consecutive beams whose
first rectangles already reach past ``max_range`` are answered from the pose's own cell (most
of them, in open space); the other beams advance in lockstep as tensor operations, and beams
that stop are dropped from the working set as it thins out.

On CPU the fused path (:mod:`torch_explore.fused`, ``ray_march``) marches each beam the same
way in one compiled loop, with the same floating-point expressions in the poses' dtype and
the same sector test: the same ranges, bit for bit (tested), at about 0.5x range_libc's ray
marching on the same rays (``benchmarks/BENCHMARKS.md``). The lockstep tensor program below
is its reference and the path for CUDA tensors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from torch_explore._caching import tensor_cache
from torch_explore._checks import (
    check_finite,
    check_instance,
    check_origin,
    check_poses,
    check_positive,
    check_tensor,
)
from torch_explore._geometry import grid_coordinates
from torch_explore.exceptions import ConfigurationError, InvalidShapeError
from torch_explore.fused.scans import ray_march
from torch_explore.sensing.bounds import check_poses_in_map
from torch_explore.sensing.model import RangeSensor, by_heading
from torch_explore.sensing.traversal import centred_offset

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

#: Beams are cut into at most this many sectors of equal size (consecutive beams); a sector
#: whose beams all reach ``max_range`` in their first jump from a pose is not marched.
SECTORS = 16

#: Added per unit of table value to a beam's distance: only entering a blocking cell (value 0)
#: can lower its hit distance (finite in float32 for values up to 255).
_BIG = 1e30

#: Rows of the floating marching state (see RayCaster._jump).
_STATE_F = 10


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
    :func:`~torch_explore.sensing.cast_rays`, with its conventions (grid corners, a pose inside
    a blocking cell sees 0 on every beam, beams leaving the map return ``max_range``, poses
    within :data:`~torch_explore.sensing.CENTRE_TOLERANCE` of their cell's centre are evaluated
    at the exact centre).

    Args:
        occupied: `*Bm x H x W` bool tensor, True where a cell blocks beams.
        sensor: the :class:`~torch_explore.sensing.RangeSensor`.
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
        check_instance("sensor", sensor, RangeSensor)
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
                map, or `*B x N x 3` poses ``(x, y, theta)`` (the beams turn with the heading);
                ``*B`` broadcasts against the maps' ``*Bm``.

        Returns:
            `*B x N x R` ranges in metres, dtype of ``poses``, in ``[0, max_range]``.

        Raises:
            InvalidDtypeError: ``poses`` is not floating point.
            InvalidShapeError: ``poses`` is not `*B x N x 2` or its batch shape does not
                broadcast against the maps'.
            InvalidValueError: NaN or inf poses.
            OutOfMapError: a pose lies outside the map.
        """
        check_poses("poses", poses)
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
        d = poses.shape[-1]
        p = poses.to(self.device).expand(*batch, n, d).reshape(bf, n, d)
        out = by_heading(p, self.sensor, lambda q, s: self.cast_unchecked(q, maps, s))
        return out.reshape(*batch, n, self.sensor.num_beams)

    def cast_unchecked(
        self, poses: torch.Tensor, maps: torch.Tensor, sensor: RangeSensor | None = None
    ) -> torch.Tensor:
        """:meth:`cast` without checks, for `Bf x N x 2` poses against maps ``maps`` (`Bf`).

        Args:
            poses: `Bf x N x 2` positions inside the map, on the caster's device.
            maps: `Bf` int64 index of the map (in the flattened ``*Bm``) each row casts against.
            sensor: the caster's sensor turned to a heading (:func:`~torch_explore.sensing.
                turned`); default the caster's own.

        Returns:
            `Bf x N x R` ranges.
        """
        sensor = self.sensor if sensor is None else sensor
        bf, n = poses.shape[:2]
        r = sensor.num_beams
        if bf * n == 0:
            return poses.new_zeros(bf, n, r)
        flat = poses.reshape(-1, 2)
        owner = maps.repeat_interleave(n)
        step = max(1, CAST_CHUNK_RAYS // r)
        out = [
            self._cast_poses(flat[i : i + step], owner[i : i + step], sensor)
            for i in range(0, flat.shape[0], step)
        ]
        return torch.cat(out).reshape(bf, n, r)

    def _cast_poses(
        self, poses: torch.Tensor, maps: torch.Tensor, sensor: RangeSensor
    ) -> torch.Tensor:
        """`P x R` ranges for `P x 2` poses, each against map ``maps[p]``."""
        dtype, device, itype = poses.dtype, poses.device, self._itype
        res, k, wp, cells = self.resolution, self._pad, self._width, self._cells
        max_range, nt = sensor.max_range, self._tables
        beams = _beam_constants(sensor, res, wp, nt, dtype, device, itype)
        ranges = ray_march(poses, maps, self._clearance, (k, wp, cells, nt), res, self.origin,
                           (beams.fused_f, beams.fused_i, beams.fused_need[0],
                            beams.fused_need[1]), max_range, 2 * k + 1,
                           sensor.num_beams)  # fmt: skip
        if ranges is not None:  # every beam marched in one compiled loop
            return ranges
        gx, gy = grid_coordinates(poses, res, self.origin)  # P
        c0, r0 = torch.floor(gx), torch.floor(gy)
        if centred_offset(poses, res, self.origin) is not None:  # as every caster does
            gx, gy = c0 + 0.5, r0 + 0.5
        local = (r0.to(torch.int64) + k) * wp + (c0.to(torch.int64) + k)  # P, in a padded map
        frac = torch.stack((gx - c0, gy - r0))  # 2 x P, offset within the cell
        base = ((maps * cells + local) * nt).to(itype)  # each pose's cell in the tables
        # a sector whose beams all leave the pose's cell through free rectangles that reach
        # past max_range returns max_range, a pose in a blocking cell 0: only the other
        # (pose, sector) rows are marched
        value = self._clearance.index_select(0, (base.unsqueeze(1) + beams.within_tables).view(-1))
        value = value.view(-1, nt).t().contiguous()  # T x P, the pose's cell in every table
        far = value.index_select(0, beams.need_table.view(-1)).view(*beams.need_table.shape, -1)
        short = (far < beams.need_value.unsqueeze(-1)).any(1)  # S x P
        inside = value[0] > 0  # P, the pose's cell is free
        s, g = beams.need_table.shape[0], sensor.num_beams // beams.need_table.shape[0]
        ranges = inside.to(dtype).mul_(max_range).unsqueeze(1).expand(-1, s * g).contiguous()
        sector, pose = short.logical_and_(inside).nonzero().unbind(1)  # L rows
        if sector.numel() == 0:
            return ranges
        rows = pose * s + sector
        lg = (rows.shape[0], g)
        # the marching state of every beam of these rows, floats (F) and integers (I); see
        # _jump. Beams stay in lockstep; the working set is compacted as they stop.
        state_f = torch.empty(_STATE_F, *lg, dtype=dtype, device=device)
        torch.addcmul(
            beams.first_bias.index_select(1, sector),
            frac.index_select(1, pose).unsqueeze(-1),
            beams.first_sign.index_select(1, sector),
            out=state_f[0:2],
        )
        torch.index_select(beams.sector_f, 1, sector, out=state_f[2:6])
        state_f[6:8].zero_()
        state_f[9].fill_(max_range)
        state_i = torch.empty(4, *lg, dtype=itype, device=device)
        torch.index_select(beams.sector_i, 1, sector, out=state_i[:3])
        state_i[2].add_(base.index_select(0, pose).unsqueeze(1))
        torch.add(rows.to(itype).unsqueeze(1) * g, beams.within, out=state_i[3])
        state_f, state_i = state_f.view(_STATE_F, -1), state_i.view(4, -1)
        state_f[8].copy_(self._clearance.index_select(0, state_i[2]))
        self._march(state_f, state_i, ranges.view(-1))
        return ranges

    def _jump(self, state_f: torch.Tensor, state_i: torch.Tensor) -> torch.Tensor:
        """One jump of every beam out of its free rectangle, updating its state in place.

        Args:
            state_f: `10 x M` floats: the first boundary ahead on x and y (cells), metres per
                cell on x and y, the rectangle's side per unit of ``E`` along x and y, the x
                and y crossings passed so far (integral), the table value of the current
                cell (``1 + E``; 0 only at blocking cells), and the hit distance so far
                (updated by :meth:`_march`). The crossings and the table value are updated.
            state_i: `4 x M` integers: flat steps of a column and a row in the tables, the
                beam's start in the tables, and its index into the ranges.

        Returns:
            `M` distance ``t`` of the crossing that enters the new cell. For beams whose
            ``t`` is at or beyond ``max_range``, the new table value is meaningless.
        """
        first, dl, mul, n, v = state_f[0:2], state_f[2:4], state_f[4:6], state_f[6:8], state_f[8]
        # the rectangle's sides (at least the cell itself) and the crossing that leaves it:
        # the (n + side - 1)-th on either axis, summed exactly before adding first (as
        # traverse_beams computes (first + k) * dl with one rounding)
        kk = (mul * (v - 1)).clamp_(min=1).add_(n).sub_(1)
        both = kk.add_(first).mul_(dl)
        t = torch.minimum(both[0], both[1])
        # crossings passed by distance t on each axis: the estimate j = round(t / dl - first)
        # can only be wrong about crossing j itself, which is compared exactly:
        # n = j + [(first + j) dl <= t], as sign arithmetic (bool tensors are slow here)
        j = (t / dl).sub_(first).round_().clamp_(min=0)
        passed = (first + j).mul_(dl).neg_().add_(t).sign_().add_(1).clamp_(max=1)
        torch.add(passed, j, out=n)
        ni = n.to(state_i.dtype)
        cell = torch.addcmul(state_i[2], state_i[0], ni[0]).addcmul_(state_i[1], ni[1])
        # a beam past max_range may point outside its map: any valid index does, it stops
        cell.clamp_(0, self._clearance.numel() - 1)
        v.copy_(self._clearance.index_select(0, cell))
        return t

    def _march(self, state_f: torch.Tensor, state_i: torch.Tensor, ranges: torch.Tensor) -> None:
        """Jump beams through free rectangles until each stops; write ``ranges`` in place.

        ``state_f`` and ``state_i`` are as in :meth:`_jump`, with the hit distance
        (``state_f[9]``) at ``max_range``.
        """
        # every jump passes at least one crossing: 2K + 1 jumps end every beam. A beam's t
        # only grows, so its hit distance is the least t at which it enters a blocking cell
        # (v = 0), min(hit, t + BIG v), or max_range; it marches on while t < hit.
        for _ in range(2 * self._pad + 1):
            t = self._jump(state_f, state_i)
            hit = state_f[9]
            torch.minimum(hit, torch.add(t, state_f[8], alpha=_BIG), out=hit)
            alive = t < hit
            left = int(alive.sum())
            if left == 0 or COMPACT * left < alive.numel():
                ranges.scatter_(0, state_i[3].to(torch.int64), hit)  # (index_put is slower)
                if left == 0:
                    return
                keep = alive.nonzero().squeeze(1)
                state_f = state_f.index_select(1, keep)
                state_i = _select_columns(state_i, keep)
        raise AssertionError("ray marching did not finish within 2K + 1 jumps")  # unreachable


def _select_columns(state: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
    """``state.index_select(1, keep)`` for a 2-D integer tensor, through a float view.

    The copy is the same bit for bit (a gather moves values, it does no arithmetic), and
    ATen's column gather is several times faster for float32 / float64 than for int32 / int64.
    """
    as_float = {torch.int32: torch.float32, torch.int64: torch.float64}[state.dtype]
    return state.view(as_float).index_select(1, keep).view(state.dtype)


@dataclass(frozen=True)
class _BeamConstants:
    """Per-beam constants of the marching loop, by sector: `S` sectors of `G` beams each."""

    within_tables: torch.Tensor  # T: 0, 1, ..., T - 1 (the tables of one cell)
    need_table: torch.Tensor  # S x U: tables the beams of a sector start in (padded with 0)
    need_value: torch.Tensor  # S x U: least value there that ends all of them in one jump
    sector_f: torch.Tensor  # 4 x S x G: dl_x, dl_y, mul_x, mul_y
    first_sign: torch.Tensor  # 2 x S x G: first boundary = bias + sign * (offset in the cell)
    first_bias: torch.Tensor  # 2 x S x G
    sector_i: torch.Tensor  # 3 x S x G: step_x, step_y, table offset
    within: torch.Tensor  # G: position within the sector
    fused_f: torch.Tensor  # R x 6: dl_x, dl_y, 1 / dl_x, 1 / dl_y, sign dx, sign dy (fused)
    fused_i: torch.Tensor  # R x 5 int64: step_x, step_y, table offset, mul_x, mul_y (fused)
    fused_need: torch.Tensor  # 2 x S x U int64: need_table and need_value (fused)


def _sectors(num_beams: int) -> int:
    """How many sectors of equal size the beams are cut into (the largest divisor <= 16)."""
    return max(d for d in range(1, SECTORS + 1) if num_beams % d == 0)


@tensor_cache(maxsize=64)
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
    offset = (4 * shape + quadrant).to(itype)
    # first boundary ahead: 1 - f ahead of a positive direction, f of a negative one, 1 when
    # the beam is parallel to the axis (bias + sign * f is exact for signs in {-1, 0, 1})
    sign = torch.stack((-torch.sign(dx), -torch.sign(dy)))
    bias = torch.where(sign == 0, 1.0, (sign < 0).to(dtype)).to(dtype)
    s = _sectors(d.shape[0])
    g = d.shape[0] // s
    per_beam = torch.stack((dl_x, dl_y, mul_x, mul_y))
    need_table, need_value = _first_jump_needs(sensor, res, offset, aspects, per_beam, s)
    return _BeamConstants(
        within_tables=torch.arange(tables, device=device, dtype=itype),
        need_table=need_table,
        need_value=need_value,
        sector_f=per_beam.view(4, s, g).contiguous(),
        first_sign=sign.view(2, s, g).contiguous(),
        first_bias=bias.view(2, s, g).contiguous(),
        sector_i=torch.stack((step_x, step_y, offset)).view(3, s, g).contiguous(),
        within=torch.arange(g, device=device, dtype=itype),
        fused_f=torch.stack((dl_x, dl_y, 1 / dl_x, 1 / dl_y, -sign[0], -sign[1])).t().contiguous(),
        fused_i=torch.stack((step_x, step_y, offset, mul_x.to(itype), mul_y.to(itype)))
        .t()
        .to(torch.int64)
        .contiguous(),
        fused_need=torch.stack((need_table.to(torch.int64), need_value.to(torch.int64))),
    )


def _first_jump_needs(
    sensor: RangeSensor,
    res: float,
    table: torch.Tensor,
    aspects: torch.Tensor,
    per_beam: torch.Tensor,
    sectors: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per sector, the table values at a pose's cell that end all its beams in the first jump.

    A beam starting in a cell of value ``1 + E`` in its table jumps to distance
    ``t = min_axis (first + max(mul E, 1) - 1) dl`` with ``first >= 0``; rounding is monotone,
    so ``t >= max_range`` (the beam returns ``max_range``) whenever ``(max(mul E, 1) - 1) dl``,
    rounded as the jump rounds it, reaches ``max_range`` on both axes. ``E_need`` is the least
    such ``E`` (within the table's cap).

    Returns:
        ``(need_table, need_value)``, `S x U` each: for the ``U`` tables a sector's beams
        start in (padded with table 0 and value 0), the largest ``1 + E_need`` among them
        (256 where some beam cannot be ended in one jump).
    """
    dtype, device = per_beam.dtype, per_beam.device
    dl, mul = per_beam[0:2], per_beam[2:4]  # 2 x R
    cap = sensor.max_crossings(res) + 1
    es = torch.arange(cap + 1, dtype=dtype, device=device)  # candidate E: R x C below
    kk = (mul.unsqueeze(-1) * es).clamp_(min=1).sub_(1)  # 2 x R x C
    reach = (kk * dl.unsqueeze(-1) >= torch.tensor(sensor.max_range, dtype=dtype)).all(0)
    reach &= es <= torch.ceil(cap / aspects.double()).to(dtype).unsqueeze(-1)  # table caps
    e_need = torch.where(reach.any(-1), reach.to(torch.int64).argmax(-1), 255)
    value = e_need + 1  # R
    r = table.shape[0]
    g = r // sectors
    tables = int(table.max()) + 1
    need = torch.zeros(sectors, tables, dtype=torch.int64, device=device)
    sector = torch.arange(r, device=device) // g
    flat = sector * tables + table.to(torch.int64)
    need = need.view(-1).scatter_reduce(0, flat, value, "amax").view(sectors, tables)
    used = need > 0
    u = int(used.sum(-1).max())
    order = used.to(torch.int64).argsort(dim=-1, descending=True, stable=True)[:, :u]  # S x U
    need_value = need.gather(1, order)
    need_table = torch.where(need_value > 0, order, 0)
    return need_table.to(table.dtype), need_value.to(torch.int16)


def _aspect_of(shape: torch.Tensor) -> torch.Tensor:
    """The aspect of each index into :data:`CLEARANCE_SHAPES`."""
    table = torch.tensor([a for a, _ in CLEARANCE_SHAPES], device=shape.device)
    return table[shape]
