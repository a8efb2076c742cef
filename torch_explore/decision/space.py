"""The local action space ``C_action`` of Algorithm 1, and its variants over headings and with a
robot's footprint.

``C_action`` (paper Section 2.1, Algorithm 1) is the set of cell centres within the action
radius (0.5 m by default, paper Section 5.1) of the robot that are *believed free* (occupancy
probability below 0.5: observed free, not unknown) and *visible* from it: the straight segment
from the robot to the cell centre crosses only believed-free cells, and is no longer than the
sensor range. The robot's own cell is not an action (moving there is not a move). Batch items
have different numbers of actions, so positions come padded, `*B x A x 2`, with a validity
mask; padded slots hold the centre of the robot's cell.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import torch

from torch_explore._caching import tensor_cache
from torch_explore._checks import (
    check_batch_shape,
    check_finite,
    check_instance,
    check_poses,
    check_positive_int,
    check_real,
)
from torch_explore._geometry import all_last, cells_and_centred
from torch_explore.exceptions import InvalidDtypeError, InvalidValueError
from torch_explore.fused import array, kernel_geometry, norm_rounding_matches
from torch_explore.fused.actions import (
    CentredSpaceCall,
    centred_action_space,
    centred_space_call,
    compact_actions,
    line_of_sight,
    stencil_centres,
)
from torch_explore.sensing.bounds import check_poses_in_map
from torch_explore.sensing.model import RangeSensor
from torch_explore.sensing.traversal import traverse_grid, traverse_segments
from torch_explore.world.grid import OccupancyGrid, cell_to_world
from torch_explore.world.windows import cell_windows

__all__ = [
    "ACTION_SPACE_ELEMENTS",
    "SIGHT_CHUNK_ELEMENTS",
    "SIGHT_STENCIL_ELEMENTS",
    "ActionSample",
    "ActionSpace",
    "action_space",
    "action_space_unchecked",
    "cell_centred_space_call",
    "check_action_space_size",
    "clearance_mask",
    "heading_values",
    "with_headings",
]


@dataclass(frozen=True, eq=False)
class ActionSpace:
    """The actions available to each robot of a batch.

    Attributes:
        positions: `*B x A x 2` cell centres ``(x, y)`` in metres; padded slots hold the
            centre of the robot's cell. Over headings (``headings > 1``) `*B x A x 3` poses
            ``(x, y, theta)``: each cell with each of the ``headings`` evenly spaced headings.
        cells: `*B x A x 2` int64 ``(row, col)`` of the actions.
        mask: `*B x A` bool, True for real actions.
        robot: `*B x 2` robot positions in metres (`*B x 3` poses over headings).
        radius: the action radius in metres.
        headings: the number of headings per cell (1: positions only).
    """

    positions: torch.Tensor
    cells: torch.Tensor
    mask: torch.Tensor
    robot: torch.Tensor
    radius: float
    headings: int = 1

    @property
    def counts(self) -> torch.Tensor:
        """`*B` int64 number of actions of each batch item."""
        return self.mask.sum(dim=-1)

    @property
    def empty(self) -> torch.Tensor:
        """`*B` bool: the robot has no action (for example, it is enclosed)."""
        return ~self.mask.any(dim=-1)

    def select(self, index: torch.Tensor) -> ActionSpace:
        """The spaces of the batch items ``index`` (a 1-D batch)."""
        return ActionSpace(self.positions[index], self.cells[index], self.mask[index],
                           self.robot[index], self.radius, self.headings)  # fmt: skip

    def without_cells(self, blocked: torch.Tensor) -> ActionSpace:
        """The spaces without the actions whose cells are ``blocked`` (`*B x H x W` bool, for
        example a team's cells and targets)."""
        h, w = blocked.shape[-2:]
        a = self.mask.shape[-1]
        flat = blocked.reshape(-1, h * w)
        cells = self.cells.reshape(flat.shape[0], a, 2)
        hit = torch.gather(flat, 1, cells[..., 0] * w + cells[..., 1]).reshape(self.mask.shape)
        return ActionSpace(self.positions, self.cells, self.mask & ~hit, self.robot,
                           self.radius, self.headings)  # fmt: skip


@dataclass(frozen=True, eq=False)
class ActionSample:
    """Actions drawn from an :class:`ActionSpace`.

    Attributes:
        index: `*B x n` int64 index of each sample into the space's ``A`` actions (0 where
            masked).
        positions: `*B x n x 2` positions in metres (the robot cell's centre where masked).
        mask: `*B x n` bool, True for real samples.
        exhausted: `*B` bool, True where fewer valid actions than requested existed, so every
            valid action was returned.
    """

    index: torch.Tensor
    positions: torch.Tensor
    mask: torch.Tensor
    exhausted: torch.Tensor

    @property
    def counts(self) -> torch.Tensor:
        """`*B` int64 number of real samples."""
        return self.mask.sum(dim=-1)

    def select(self, index: torch.Tensor) -> ActionSample:
        """The samples of the batch items ``index`` (a 1-D batch)."""
        return ActionSample(self.index[index], self.positions[index], self.mask[index],
                            self.exhausted[index])  # fmt: skip


def _check_robot(grid: OccupancyGrid, robot: torch.Tensor) -> None:
    check_poses("robot", robot, lead="*B")
    check_batch_shape("robot", robot, grid.batch_shape, 1, "*B x 2 (or 3)")
    check_finite("robot", robot)
    check_poses_in_map("robot", robot, grid.shape, grid.resolution, grid.origin)


def action_space(
    grid: OccupancyGrid,
    robot: torch.Tensor,
    sensor: RangeSensor,
    radius: float = 0.5,
    free_threshold: float = 0.5,
    headings: int = 1,
    robot_radius: float = 0.0,
) -> ActionSpace:
    """Every cell centre within ``radius`` of the robot that is believed free and visible.

    Over ``headings > 1`` headings (the action space over ``(x, y, theta)``, for sensors with
    a limited field of view), every such cell, and the robot's own cell (rotating in place),
    with each heading ``2 pi h / headings``, except the robot's own cell at its own heading
    (see :func:`with_headings`).

    Args:
        grid: the belief, `*B x H x W` log-odds.
        robot: `*B x 2` robot positions in metres, inside the grid (or `*B x 3` poses).
        sensor: the sensor; visibility is limited to its ``max_range``.
        radius: the action radius in metres (paper: 0.5 m).
        free_threshold: a cell is believed free when its occupancy probability is below this.
        headings: headings per cell (1: positions only, as the paper).
        robot_radius: the robot's footprint in metres (0: a point, as the paper): an action's
            cell, and every cell the segment to it crosses outside the robot's current
            footprint, has no believed-occupied cell (occupancy above 0.5, or beyond the map)
            within this distance (:func:`clearance_mask`).

    Returns:
        The :class:`ActionSpace`; an enclosed robot has an empty one (``empty`` is True).

    Raises:
        InvalidShapeError, InvalidDtypeError, InvalidValueError, OutOfMapError: bad ``robot``
            (wrong shape or dtype, NaN/inf, off the map) or a non-positive radius.
    """
    if not isinstance(grid, OccupancyGrid):
        raise InvalidDtypeError(f"grid must be an OccupancyGrid, got {type(grid).__name__}")
    if not (isinstance(radius, int | float) and math.isfinite(radius) and radius > 0):
        raise InvalidValueError(f"radius must be a positive number of metres, got {radius!r}")
    if not 0.0 < free_threshold <= 1.0:
        raise InvalidValueError(f"free_threshold must lie in (0, 1], got {free_threshold!r}")
    check_positive_int("headings", headings)
    check_instance("sensor", sensor, RangeSensor)
    _check_robot(grid, robot)
    robot = robot.to(grid.logodds.dtype)
    check_real("robot_radius", robot_radius, minimum=0.0, unit="metres")
    space = action_space_unchecked(grid, robot[..., :2], sensor, float(radius), free_threshold,
                                   float(robot_radius))  # fmt: skip
    return space if headings == 1 else with_headings(space, headings, robot, grid)


def heading_values(
    headings: int, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
) -> torch.Tensor:
    """`headings` evenly spaced headings ``2 pi h / headings`` in ``[0, 2 pi)``, radians."""
    h = torch.arange(headings, dtype=torch.float64, device=device)
    return (2.0 * math.pi / headings * h).to(dtype)


def with_headings(
    space: ActionSpace, headings: int, robot: torch.Tensor, grid: OccupancyGrid
) -> ActionSpace:
    """The action space over ``(x, y, theta)`` of a space over positions.

    Each action's cell, and the robot's own cell (rotating in place is an action), with each
    of the ``headings`` values of :func:`heading_values`; the robot's own cell at the robot's
    own heading (exactly one of the values; heading 0 for a robot ``(x, y)``) is not an action.
    Real actions come first, cell by cell in the space's order (the own cell last), headings
    in increasing order.

    Args:
        space: an :class:`ActionSpace` over positions (`*B x A`).
        headings: headings per cell (>= 1).
        robot: `*B x 2` positions or `*B x 3` poses of the robots.
        grid: the belief the space was built from (its geometry).

    Returns:
        The :class:`ActionSpace` with `*B x A' x 3` positions and ``headings`` set.
    """
    batch = space.mask.shape[:-1]
    bf, a = math.prod(batch), space.mask.shape[-1]
    dtype, device = space.positions.dtype, space.positions.device
    rob = robot.reshape(bf, -1).to(dtype)
    own_heading = rob[:, 2] if rob.shape[1] == 3 else torch.zeros(bf, dtype=dtype, device=device)
    res, origin = grid.resolution, grid.origin
    own_cell, _ = cells_and_centred(rob[:, :2], res, origin)
    own_pos = cell_to_world(own_cell, res, origin, dtype)
    cells = torch.cat((space.cells.reshape(bf, a, 2), own_cell.unsqueeze(1)), dim=1)
    pos = torch.cat((space.positions.reshape(bf, a, 2), own_pos.unsqueeze(1)), dim=1)
    valid = torch.cat((space.mask.reshape(bf, a), torch.ones(bf, 1, dtype=torch.bool,
                                                            device=device)), dim=1)  # fmt: skip
    th = heading_values(headings, dtype, device)
    k = headings
    pos3 = torch.cat((pos.unsqueeze(2).expand(bf, a + 1, k, 2),
                      th.view(1, 1, k, 1).expand(bf, a + 1, k, 1)), dim=-1)  # fmt: skip
    mask = valid.unsqueeze(2).expand(bf, a + 1, k).clone()
    mask[:, a] &= th.unsqueeze(0) != own_heading.unsqueeze(1)  # not staying as it is
    pos3, mask = pos3.reshape(bf, -1, 3), mask.reshape(bf, -1)
    cells = cells.unsqueeze(2).expand(bf, a + 1, k, 2).reshape(bf, -1, 2)
    order = torch.argsort((~mask).to(torch.int8), dim=1, stable=True)
    n_max = int(mask.sum(dim=1).max()) if bf else 0
    order = order[:, :n_max]
    mask = torch.gather(mask, 1, order)
    pos3 = torch.gather(pos3, 1, order.unsqueeze(-1).expand(-1, -1, 3))
    cells = torch.gather(cells, 1, order.unsqueeze(-1).expand(-1, -1, 2))
    own3 = torch.cat((own_pos, own_heading.unsqueeze(1)), dim=1)
    pos3 = torch.where(mask.unsqueeze(-1), pos3, own3.unsqueeze(1))  # padding: the robot
    cells = torch.where(mask.unsqueeze(-1), cells, own_cell.unsqueeze(1))
    return ActionSpace(pos3.reshape(*batch, n_max, 3), cells.reshape(*batch, n_max, 2),
                       mask.reshape(*batch, n_max), robot.reshape(*batch, -1).to(dtype),
                       space.radius, headings)  # fmt: skip


def action_space_unchecked(
    grid: OccupancyGrid,
    robot: torch.Tensor,
    sensor: RangeSensor,
    radius: float,
    free_threshold: float,
    robot_radius: float = 0.0,
) -> ActionSpace:
    """:func:`action_space` without the checks."""
    res, origin = grid.resolution, grid.origin
    h, w = grid.shape
    batch = grid.batch_shape
    bf = math.prod(batch)
    dtype, device = grid.logodds.dtype, grid.logodds.device
    lo = grid.logodds.reshape(bf, h, w)
    rob = robot.reshape(bf, 2)
    clear = None
    if robot_radius > 0:  # the footprint: cells and paths keep clear of believed obstacles
        clear = clearance_mask(lo, res, robot_radius)  # Bf x H x W
        near = _near_robot(rob, (h, w), res, origin, robot_radius)  # the robot may leave
        lo = torch.where(clear | near, lo, torch.full_like(lo, math.inf))
    reach = min(radius, sensor.max_range)
    # no cell farther than the grid's size from the robot lies in the grid: the candidate box
    # is clipped to it, so a large radius on a small grid costs the grid, not the radius
    m = min(math.ceil(reach / res) + 1, max(h, w))
    check_action_space_size(m, bf, radius, res)
    # robots at their cells' centres: the whole space in one kernel (the same values)
    call = None if clear is not None else cell_centred_space_call(lo, rob, res, origin, m, reach,
                                                              free_threshold)  # fmt: skip
    space = None if call is None else centred_action_space(call)
    if space is not None:
        return ActionSpace(
            positions=space[0].reshape(*batch, -1, 2), cells=space[1].reshape(*batch, -1, 2),
            mask=space[2].reshape(*batch, -1), robot=robot, radius=radius,
        )  # fmt: skip
    rc, centred = cells_and_centred(rob, res, origin)  # Bf x 2
    if centred:
        # one stencil for every robot (segments from a centre to the centres), read in a
        # (2m + 1)^2 window of the belief around each robot, which holds every cell it names
        span = torch.arange(-m, m + 1, device=device)
        win = cell_windows(rc[:, 0:1], rc[:, 1:2], span, span, (h, w))  # Bf x Ww x Ww
        crop = win.gather(lo)
        free_w = (torch.sigmoid(crop) < free_threshold) & win.inside.reshape(bf, -1)  # outside: not
        off_cpu = _sight_offsets(m, reach / res)
        small = off_cpu.shape[0] * 2 * (2 * m + 2) <= SIGHT_STENCIL_ELEMENTS
        st = _sight_stencil(m, reach / res, device) if small else None  # cached when small
        off = st.offsets if small else off_cpu.to(device)
        # the cells and their centres in one pass on CPU (the same values)
        got = stencil_centres(rc, off, res, origin, dtype, free_w) if small else None
        fused = got is not None
        if fused:
            cells, centres = got
        else:
            cells = rc.unsqueeze(1) + off  # Bf x A0 x 2
            centres = cell_to_world(cells, res, origin, dtype)  # Bf x A0 x 2
        dist = (centres - rob.unsqueeze(1)).norm(dim=-1)
        ww = 2 * m + 1
        target = st.target if small else (off[:, 0] + m) * ww + (off[:, 1] + m)
        if fused:  # the same test, in one pass over the stencil
            ok = (dist <= reach + 1e-9 * res).contiguous()
            fused = line_of_sight(free_w, st.target, st.path, st.on_seg, ok)
        if not fused:
            ok = (dist <= reach + 1e-9 * res) & free_w[:, target]
            if small:
                seen = free_w[:, st.path.reshape(-1)].reshape(bf, *st.path.shape)
                ok &= all_last(seen | st.off_seg)  # line of sight
            else:  # a large reach: the same line of sight in chunks of candidates
                ok &= _sight_in_chunks(free_w, off_cpu, m)
    else:
        a = torch.arange(-m, m + 1, device=device)
        off = torch.stack(torch.meshgrid(a, a, indexing="ij"), dim=-1).reshape(-1, 2)  # A0 x 2
        off = off[(off != 0).any(dim=-1)]  # not the robot's own cell
        cells = rc.unsqueeze(1) + off  # Bf x A0 x 2
        centres = cell_to_world(cells, res, origin, dtype)  # Bf x A0 x 2
        dist = (centres - rob.unsqueeze(1)).norm(dim=-1)
        r, c = cells[..., 0], cells[..., 1]
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        # believed-free cells in a grid padded by the traversal's reach (pad: not free)
        free = torch.sigmoid(lo) < free_threshold
        pad = 2 * m + 2  # > the longest segment in the box (m sqrt 2 cells) plus its crossings
        wp = w + 2 * pad
        free_flat = torch.nn.functional.pad(free, (pad, pad, pad, pad), value=False)
        free_flat = free_flat.reshape(bf, -1)
        flat = (r + pad) * wp + (c + pad)  # Bf x A0, within the pad
        ok = inside & (dist <= reach + 1e-9 * res) & torch.gather(free_flat, 1, flat)
        # line of sight: every cell the segment robot -> centre enters before its end is free
        # (in chunks of candidates for a large reach: each segment's crossings are its own)
        chunk = max(1, SIGHT_CHUNK_ELEMENTS // max(1, bf * 2 * (2 * m + 2)))
        for i in range(0, cells.shape[1], chunk):
            tr, lengths = traverse_segments(rob, centres[:, i : i + chunk], res, origin)
            _, idx_x, idx_y = tr.flat_index(wp, pad)  # Bf x 1 x a x K
            for t, idx in ((tr.tx, idx_x), (tr.ty, idx_y)):
                on_seg = t.squeeze(1) < lengths.unsqueeze(-1)  # Bf x a x K
                seen = torch.gather(free_flat, 1, idx.reshape(bf, -1)).reshape(on_seg.shape)
                ok[:, i : i + chunk] &= all_last(seen | ~on_seg)
    if clear is not None:  # a target itself keeps the clearance, even next to the robot
        at = cells[..., 0].clamp(0, h - 1) * w + cells[..., 1].clamp(0, w - 1)
        ok = ok & torch.gather(clear.reshape(bf, -1), 1, at)
    # compact: valid actions first, in stencil (row-major offset) order
    compact = compact_actions(ok, cells, rc, res, origin, dtype)  # one pass on CPU
    if compact is not None:
        positions, slots, mask = compact
        n_max = mask.shape[1]
        return ActionSpace(
            positions=positions.reshape(*batch, n_max, 2),
            cells=slots.reshape(*batch, n_max, 2),
            mask=mask.reshape(*batch, n_max),
            robot=robot,
            radius=radius,
        )
    order = torch.argsort((~ok).to(torch.int8), dim=1, stable=True)
    n_max = int(ok.sum(dim=1).max()) if bf else 0
    order = order[:, :n_max]
    mask = torch.gather(ok, 1, order)
    cells = torch.gather(cells, 1, order.unsqueeze(-1).expand(-1, -1, 2))
    cells = torch.where(mask.unsqueeze(-1), cells, rc.unsqueeze(1))  # padding: the robot's cell
    positions = cell_to_world(cells, res, origin, dtype)
    return ActionSpace(
        positions=positions.reshape(*batch, n_max, 2),
        cells=cells.reshape(*batch, n_max, 2),
        mask=mask.reshape(*batch, n_max),
        robot=robot,
        radius=radius,
    )


def cell_centred_space_call(
    lo: torch.Tensor,
    rob: torch.Tensor,
    res: float,
    origin: tuple[float, float],
    m: int,
    reach: float,
    free_threshold: float,
) -> CentredSpaceCall | None:
    """The ``centred_action_space`` kernel's call (:func:`~torch_explore.fused.actions.
    centred_space_call`): the cell-centred action space, the values of the eager path bit for
    bit, or None where it cannot run (no fused path, a stencil too large to cache, no exact
    free boundary, torch's norm not rounded as the kernel's); the kernel itself declines
    where a robot is off its cell's centre."""
    geometry = (m, float(reach), float(res), (float(origin[0]), float(origin[1])),
                float(free_threshold), lo.dtype)  # fmt: skip
    return centred_space_call(lo, rob, lambda: _centred_space_constants(*geometry))


@functools.lru_cache(maxsize=16)
def _centred_space_constants(
    m: int,
    reach: float,
    res: float,
    origin: tuple[float, float],
    free_threshold: float,
    dtype: torch.dtype,
) -> tuple | None:
    """The ``centred_action_space`` kernel's arguments fixed by the stencil, the grid's
    geometry, the free threshold and the beliefs' dtype, ``(geometry, offsets, paths,
    on-segment flags, m, free boundary, reach)`` (cached: never written), or None where the
    kernel cannot run: a stencil too large to cache, no exact free boundary in the dtype,
    torch's norm not rounded as the kernel's."""
    if _sight_offsets(m, reach / res).shape[0] * 2 * (2 * m + 2) > SIGHT_STENCIL_ELEMENTS:
        return None
    if not norm_rounding_matches():  # the reach test reproduces torch's norm
        return None
    below = _free_below(free_threshold, dtype)
    if below is None:
        return None
    return (kernel_geometry(res, origin), *_sight_arrays(m, reach / res), m, below,
            reach + 1e-9 * res)  # fmt: skip


@functools.lru_cache(maxsize=16)
def _sight_arrays(m: int, reach_cells: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CPU sight stencil's offsets, paths and on-segment flags as the kernels read them
    (views of the cached stencil's memory; never written)."""
    st = _sight_stencil(m, reach_cells, torch.device("cpu"))
    return array(st.offsets), array(st.path), array(st.on_seg)


@functools.lru_cache(maxsize=16)
def _free_below(threshold: float, dtype: torch.dtype) -> float | None:
    """The smallest value ``t`` of ``dtype`` with ``torch.sigmoid(t) >= threshold``, so that a
    belief is free (``torch.sigmoid(x) < threshold``) exactly where ``x < t``: found by
    bisection over the dtype's ordered bit patterns and checked on torch's vectorised and
    scalar sigmoid at ``t`` and the value just below it. None where they disagree (the caller
    then tests with ``torch.sigmoid``)."""
    if dtype not in (torch.float32, torch.float64):
        return None
    np_float, np_int = (np.float32, np.int32) if dtype == torch.float32 else (np.float64, np.int64)
    sign = np_int(np.iinfo(np_int).min)

    def value(key: int) -> np.floating:  # the float of an ordered key (monotone)
        bits = np_int(key) if key >= 0 else np_int(-key) | sign
        return np.array(bits, dtype=np_int).view(np_float)[()]

    def freed(key: int, lanes: int) -> bool:
        x = torch.full((lanes,), float(value(key)), dtype=dtype)
        return bool((torch.sigmoid(x) < threshold).all())

    def key_of(x: float) -> int:
        bits = int(np.array(x, dtype=np_float).view(np_int))
        return bits if bits >= 0 else -(bits & int(np.iinfo(np_int).max))

    lo, hi = key_of(-1e4), key_of(1e4)  # freed(lo), not freed(hi)
    if not (freed(lo, 64) and not freed(hi, 64)):
        return None
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if freed(mid, 64) else (lo, mid)
    if not (freed(lo, 1) and not freed(hi, 1)):
        return None
    return float(value(hi))


def clearance_mask(logodds: torch.Tensor, resolution: float, robot_radius: float) -> torch.Tensor:
    """`B x H x W` bool: no believed-occupied cell (occupancy above 0.5; cells beyond the map
    count as occupied) has its centre within ``robot_radius`` metres of the cell's centre."""
    e = int(robot_radius / resolution)
    j = torch.arange(-e, e + 1, dtype=torch.float64)
    disc = ((j.view(-1, 1) ** 2 + j**2) * resolution**2 <= robot_radius**2 + 1e-12).to(
        logodds.dtype
    )
    occ = (logodds > 0).to(logodds.dtype).unsqueeze(1)  # B x 1 x H x W
    occ = torch.nn.functional.pad(occ, (e, e, e, e), value=1.0)
    hits = torch.nn.functional.conv2d(occ, disc.view(1, 1, 2 * e + 1, 2 * e + 1).to(occ))
    return hits[:, 0] < 0.5


def _near_robot(
    robot: torch.Tensor,
    shape: tuple[int, int],
    resolution: float,
    origin: tuple[float, float],
    robot_radius: float,
) -> torch.Tensor:
    """`B x H x W` bool: the cells whose centres lie within ``robot_radius`` of the robot
    (``B x 2`` positions): its own footprint, which it may leave through."""
    h, w = shape
    ys = origin[1] + (torch.arange(h, dtype=torch.float64) + 0.5) * resolution
    xs = origin[0] + (torch.arange(w, dtype=torch.float64) + 0.5) * resolution
    dx = xs.view(1, 1, w) - robot[:, 0].double().view(-1, 1, 1)
    dy = ys.view(1, h, 1) - robot[:, 1].double().view(-1, 1, 1)
    return (dx**2 + dy**2 <= robot_radius**2).to(robot.device)


#: The most candidate cells (over the robots of a batch) one action space may hold: 2^25,
#: about 1.6 GB at the ~50 bytes each candidate takes (its cell, centre, distance, validity
#: and order). A reach of ``m`` cells (the action radius, capped by the sensor's range and the
#: grid's size) has ``(2m + 1)^2`` candidates per robot: the paper's 0.5 m at 0.05 m cells 529,
#: one robot's 5 m reach at 1 mm cells 10^8 (refused). Line of sight is computed in chunks
#: (:data:`SIGHT_CHUNK_ELEMENTS`), so memory stays proportional to the candidates.
ACTION_SPACE_ELEMENTS = 1 << 25


#: Segment crossings (candidates x crossings x robots) one chunk of the line-of-sight test
#: holds (2^22: ~250 MB of temporaries at ~60 bytes each).
SIGHT_CHUNK_ELEMENTS = 1 << 22


#: Reaches whose whole cell-centred stencil (candidates x crossings) is at most this are
#: cached and read at once (the paper's 0.5 m at 0.05 m cells: ~2 * 10^4); larger ones are
#: traversed in chunks at every call.
SIGHT_STENCIL_ELEMENTS = 1 << 22


def check_action_space_size(m: int, robots: int, radius: float, resolution: float) -> None:
    """Raise :class:`InvalidValueError` when an action space of half-width ``m`` cells for
    ``robots`` robots would exceed :data:`ACTION_SPACE_ELEMENTS` candidates, naming the size."""
    cells = (2 * m + 1) ** 2
    need = robots * cells
    if need > ACTION_SPACE_ELEMENTS:
        raise InvalidValueError(
            f"an action space of radius {radius:g} m at {resolution:g} m cells ({m} cells, "
            f"{cells} candidate cells x {robots} robot(s) = {need / 1e6:.0f} million, "
            f"~{need * 50 / 2**30:.1f} GiB) exceeds the budget of "
            f"{ACTION_SPACE_ELEMENTS / 1e6:.0f} million candidates (ACTION_SPACE_ELEMENTS); "
            "use a smaller radius or coarser cells"
        )


@dataclass(frozen=True, eq=False)
class _SightStencil:
    """Segments from a cell centre to the nearby cell centres, in a ``(2m+1)^2`` window.

    Attributes:
        offsets: `A x 2` int64 ``(row, col)`` offsets of the candidate cells (row-major,
            without the centre).
        target: `A` flat window index of each candidate cell.
        path: `A x 2K` flat window index of every crossing of each segment (the centre cell
            where not on the segment).
        on_seg: `A x 2K` bool: the crossing lies on the segment, before its end.
        off_seg: `A x 2K` bool, ``~on_seg``.
    """

    offsets: torch.Tensor
    target: torch.Tensor
    path: torch.Tensor
    on_seg: torch.Tensor
    off_seg: torch.Tensor


@tensor_cache(maxsize=16)
def _sight_stencil(m: int, reach_cells: float, device: torch.device) -> _SightStencil:
    """The cells each segment from a cell centre to a nearby cell centre enters.

    The candidates are the offsets of the ``(2m + 1)^2`` box within ``reach_cells`` (plus a
    margin for robots up to :data:`CENTRE_TOLERANCE` off the centre; the caller applies the
    exact distance test). The traversal is computed once, exactly, in cell units (the start at
    ``(0.5, 0.5)``, directions from the integer offsets), so it is the same for every robot
    position: a segment through an exact grid corner (the diagonals) goes straight into the
    diagonal cell, as every traversal does. A segment stays within the box of its end points,
    so every cell lies in the window.
    """
    off = _sight_offsets(m, reach_cells)
    path, on_seg = _sight_paths(off, m)
    ww = 2 * m + 1
    target = (off[:, 0] + m) * ww + (off[:, 1] + m)
    return _SightStencil(
        off.to(device), target.to(device), path.to(device), on_seg.to(device), ~on_seg.to(device)
    )


@tensor_cache(maxsize=16)
def _sight_offsets(m: int, reach_cells: float) -> torch.Tensor:
    """`A x 2` int64 ``(row, col)`` offsets of the candidate cells of the ``(2m + 1)^2`` box
    within ``reach_cells`` (row-major, without the centre), on the CPU."""
    a = torch.arange(-m, m + 1)
    off = torch.stack(torch.meshgrid(a, a, indexing="ij"), dim=-1).reshape(-1, 2)
    off = off[(off != 0).any(dim=-1)]
    return off[off.double().norm(dim=-1) <= reach_cells + 0.01]


def _sight_paths(off: torch.Tensor, m: int) -> tuple[torch.Tensor, torch.Tensor]:
    """`A x 2K` window indices of the cells the segments from a centre to the centres at
    ``off`` (`A x 2`) enter (the centre's own index where a crossing is not on the segment),
    and `A x 2K` bool, the crossing is on the segment. Each segment's crossings are its own:
    any subset of ``off`` gives the same rows (with ``K`` the subset's longest)."""
    delta = off.flip(-1).double()  # (x, y) in cells
    length = delta.norm(dim=-1)
    u = delta / length.unsqueeze(-1)
    num_k = math.ceil(float(length.max())) + 1 if off.shape[0] else 1
    half = torch.tensor([0.5], dtype=torch.float64)
    tr = traverse_grid(half, half, u[:, 0].unsqueeze(0), u[:, 1].unsqueeze(0), 1.0, num_k, None)
    drow = torch.cat((tr.drow_x, tr.drow_y), dim=-1)[0]  # A x 2K
    dcol = torch.cat((tr.dcol_x, tr.dcol_y), dim=-1)[0]
    on_seg = torch.cat((tr.tx, tr.ty), dim=-1)[0] < length.unsqueeze(-1)
    ww = 2 * m + 1
    return torch.where(on_seg, (drow + m) * ww + (dcol + m), m * ww + m), on_seg


def _sight_in_chunks(free_w: torch.Tensor, off: torch.Tensor, m: int) -> torch.Tensor:
    """`Bf x A` line of sight from cell-centred robots to the centres at ``off`` (`A x 2`, CPU)
    through their `Bf x (2m+1)^2` windows of free cells, in chunks of candidates whose segment
    crossings hold at most :data:`SIGHT_CHUNK_ELEMENTS` elements: the same values as the whole
    stencil's, in memory proportional to the cells."""
    bf, device = free_w.shape[0], free_w.device
    per = bf * 2 * (2 * m + 2)  # a candidate's crossings over the robots, at most
    chunk = max(1, SIGHT_CHUNK_ELEMENTS // per)
    out = []
    for i in range(0, off.shape[0], chunk):
        path, on_seg = _sight_paths(off[i : i + chunk], m)
        path, off_seg = path.to(device), ~on_seg.to(device)
        seen = free_w[:, path.reshape(-1)].reshape(bf, *path.shape)
        out.append(all_last(seen | off_seg))
    return torch.cat(out, dim=1) if out else free_w.new_zeros(bf, 0)
