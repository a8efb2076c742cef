"""Predicted mutual information of sensing poses (Algorithm 2), batched.

Two beam models, both a single tensor program over trials x poses x beams x cells that reads
only the cells each pose can see (a window of ``(2K+1) x (2K+1)`` cells around it, ``K`` the
crossings per axis of a beam), never the whole map:

``"deterministic"``: the paper's Algorithm 2. Every beam is cast in the current belief (a cell
blocks when its probability is above ``sensor.occupied_threshold``; unknown cells do not
block); the predicted scan is integrated into a copy of the belief by the rule of
:meth:`OccupancyGrid.integrate_scan` (each cell once per scan, occupied winning, clamped), and
``MI = H(m) - H(m')`` in bits. When the true world is the belief with every cell above the
threshold occupied and every other free, this equals the entropy drop of integrating the real
scan taken there.

``"expected"``: independent beams (Julian et al. 2014; FSMI, Zhang et al. 2019, noise-free
form). Along a beam the cells ``1..n`` it enters within range (the cell holding the sensor is
not part of any beam), ordered by distance, each occupied with probability ``o_k``; the beam
stops in cell ``k`` with probability ``P(e_k) = o_k prod_{l<k} (1 - o_l)`` and reaches its
maximum range with ``prod_l (1 - o_l)``. The beam's information is the expected entropy
reduction of its outcome under the same inverse sensor model and clamping,
``sum_k P(e_k) (dH_occ(k) + sum_{i<k} dH_free(i)) + P(e_max) sum_i dH_free(i)``, which is FSMI's
``sum_k P(e_k) C_k`` with clamping; the pose's MI is the sum over its beams. Unlike a Bayesian
mutual information this expected change of the log-odds update can be negative where the
belief is confident: a confident free cell the beam might hit would become less certain (on a
fully known, clamped map every outcome does that or nothing, so the value is <= 0 there). The
deterministic model is >= 0 at the default threshold of 0.5 for beliefs within the sensor's
clamp (every belief the library builds; a cell more certain than the clamp loses bits when
observed), and exactly 0 on such a map.

Poses that all sit at cell centres (to 1e-3 of a cell), such as the action space's, share one
precomputed traversal stencil and are evaluated at the exact centres, as :func:`cast_rays` and
:meth:`OccupancyGrid.integrate_scan` do; other poses are traversed one by one (still exactly).
Poses are processed in chunks that hold at most :data:`MI_CHUNK_ELEMENTS` (trial, pose, beam,
crossing) elements.

On CPU both models run as fused kernels by default (:mod:`torch_explore.fused`: cell-centred
poses walk their stencil's cells in beam order by 64-beam words (deterministic) or its beam
trie (expected), other poses are traversed beam by beam in the kernel);
the tensor program here is the eager reference they are tested against (within 1e-5
relative) and the path for CUDA tensors and gradients.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import torch

from torch_explore._caching import tensor_cache
from torch_explore._checks import check_batch_shape, check_instance, check_poses
from torch_explore._geometry import floor_coordinates, is_centred
from torch_explore.exceptions import InvalidDtypeError, InvalidValueError
from torch_explore.fused import sensor_constants
from torch_explore.fused.mi import centred_information, general_information
from torch_explore.sensing.bounds import check_coordinates_in_map, check_poses_in_map
from torch_explore.sensing.casting import cast_rays_unchecked, ranges_from_blocked
from torch_explore.sensing.model import RangeSensor, by_heading, turned
from torch_explore.sensing.stencils import (
    Stencil,
    heading_groups,
    stacked_stencils,
    stencil,
    stencil_tries,
)
from torch_explore.sensing.traversal import BeamTraversal, centred_offset, traverse_beams
from torch_explore.world.grid import (
    CELL_FREE,
    CELL_OCCUPIED,
    OccupancyGrid,
    binary_entropy,
    scan_codes,
)
from torch_explore.world.scans import centred_scans, fused_centred_scans
from torch_explore.world.windows import cell_windows

__all__ = [
    "MI_CHUNK_ELEMENTS",
    "MODELS",
    "integrate_predicted_scans",
    "observation_gains",
    "predict_information",
    "predict_information_unchecked",
    "stencil_mi_constants",
]

#: Most (trial, pose, beam, crossing) elements one chunk of :func:`predict_information` holds
#: (2^18: with 360 beams and K = 21, about 17 poses per chunk and trial, ~10 MB of temporaries).
MI_CHUNK_ELEMENTS = 1 << 18

#: The beam models :func:`predict_information` accepts.
MODELS = ("deterministic", "expected")


def observation_gains(
    grid: OccupancyGrid, sensor: RangeSensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Entropy reduction of each cell if observed free, and if observed occupied, in bits.

    Returns:
        ``(gain_free, gain_occupied)``, each `*B x H x W`: ``H(l) - H(clamp(l + logit(miss)))``
        and ``H(l) - H(clamp(l + logit(hit)))``.
    """
    lo = grid.logodds
    h0 = binary_entropy(lo)
    lo_min, lo_max = sensor.logodds_min, sensor.logodds_max
    free = h0 - binary_entropy((lo + sensor.logodds_miss).clamp(lo_min, lo_max))
    occ = h0 - binary_entropy((lo + sensor.logodds_hit).clamp(lo_min, lo_max))
    return free, occ


@tensor_cache(maxsize=32)
def _window_offsets(k: int, width: int, device: torch.device) -> torch.Tensor:
    """`(2k+1)^2` flat offsets, in a grid of ``width`` columns, of a window centred on a cell."""
    a = torch.arange(-k, k + 1, device=device)
    return (a.unsqueeze(-1) * width + a).reshape(-1)


def _window_index(maps: _Crops, half: int, cells: torch.Tensor | None) -> torch.Tensor:
    """Offsets, from a pose's cell in its crop, of the window cells it reads: `Ww^2 + 1` (the
    whole window), or `G x 1 x (L + 1)` for stacked stencils' lists ``cells`` (`G x (L + 1)`,
    :func:`stacked_stencils`, padded with ``Ww^2``). The last slot and padding get
    ``maps.zero_slot``: added to any pose's cell it lands in the crops' zero half, so it reads
    0 (not blocked, no probability, no gain)."""
    window = _window_offsets(half, maps.width, maps.device)
    offsets = torch.nn.functional.pad(window, (0, 1), value=maps.zero_slot)
    return offsets if cells is None else offsets[cells].unsqueeze(1)


def _window_gather(
    maps: _Crops, start: torch.Tensor, offsets: torch.Tensor, names: tuple[str, ...]
) -> list[torch.Tensor]:
    """The windows of crop maps around the cells ``start`` of poses (`Bf x ...`, flat indices
    into the crops): `start.shape x M` for the `... x M` ``offsets`` of :func:`_window_index`."""
    idx = start.unsqueeze(-1) + offsets
    flat = idx.view(start.shape[0], -1)
    return [torch.gather(getattr(maps, name), 1, flat).view(idx.shape) for name in names]


def _stencil_chunk(
    maps: _Crops, start: torch.Tensor, st: Stencil, offsets: torch.Tensor, model: str
) -> torch.Tensor:
    """MI of `Bf x G x n` cell-centred poses (flat ``start`` indices into the crops): group
    ``g``'s poses use stencil ``g`` of a `G x R x S` stacked ``st``
    (:func:`~torch_explore.sensing.stacked_stencils`), or the
    one `R x S` stencil when ``G = 1``; ``offsets`` its :func:`_window_index`. Every pose of a
    group shares its stencil's index tensors (expanded, never copied per pose)."""
    bf, g, n = start.shape
    r, s = st.local.shape[-2:]
    if model == "deterministic":
        blocked_w, g_seen = _window_gather(maps, start, offsets, ("blocked", "gain_seen"))
        local = st.local.view(1, g, 1, r * s).expand(bf, g, n, r * s)
        eb = torch.gather(blocked_w, 3, local)  # uint8, along each beam
        # blocked cells before each entry (uint8 scans are several times faster than int32
        # ones here, and exact while S < 255; longer beams count in int32): the beam reaches
        # the entry when 0 (in place: each fresh temporary of this size costs page faults)
        count = torch.uint8 if s < 255 else torch.int32
        reach = torch.cumsum(eb.view(bf, g, n, r, s), dim=-1, dtype=count)
        reach = reach.sub_(eb.view(bf, g, n, r, s)).eq_(0).to(torch.uint8)
        # a cell is observed when some beam reaches it; what it is observed as (occupied if it
        # blocks, else free) is the cell's own, so its gain is g_seen (occupied wins for free)
        reached = torch.zeros_like(blocked_w)
        reached.scatter_reduce_(3, local, reach.view(bf, g, n, r * s), "amax")
        return (reached * g_seen).sum(dim=-1)
    prob_w, g_free, g_occ = _window_gather(maps, start, offsets, ("prob", "gain_free", "gain_occ"))
    # the pose's own cell (slot 0) is no beam's
    beams = st.beams.view(1, g, 1, r * (s - 1)).expand(bf, g, n, r * (s - 1))
    o, gf, go = (torch.gather(m, 3, beams).view(bf, g, n, r, s - 1)
                 for m in (prob_w, g_free, g_occ))  # fmt: skip
    return _expected_beams(o, gf, go).sum(dim=-1)


def _by_heading_groups(
    start: torch.Tensor, which: torch.Tensor, groups: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Lay `Bf x n` poses out by their stencil ``which`` (`Bf x n`, in ``[0, groups)``).

    Returns:
        ``(start_g, slots)``: `Bf x G x m` the poses' ``start`` by group, in their order
        (``m`` the largest group; short groups padded with the first pose's cell, whose
        results are dropped: every trial's crop has the same shape, so it is a valid cell of
        each), and `Bf x n` each pose's slot in the flattened `G x m` layout.
    """
    bf = which.shape[0]
    member = which.unsqueeze(-1) == torch.arange(groups, device=which.device)  # Bf x n x G
    rank = member.cumsum(dim=1)  # poses of each group so far, itself included
    m = int(rank[:, -1].max())
    slots = rank.gather(2, which.unsqueeze(-1)).squeeze(-1).add_(which, alpha=m).sub_(1)
    start_g = start[:1, :1].expand(bf, groups * m).clone().scatter_(1, slots, start)
    return start_g.view(bf, groups, m), slots


def _gain_of_codes(codes: torch.Tensor, g_free: torch.Tensor, g_occ: torch.Tensor) -> torch.Tensor:
    """`...` entropy drop of the observation codes `... x M` (one scan per row)."""
    zero = torch.zeros((), dtype=g_free.dtype, device=g_free.device)
    gain = torch.where(codes == CELL_OCCUPIED, g_occ, torch.where(codes == CELL_FREE, g_free, zero))
    return gain.sum(dim=-1)


def _expected_beams(o: torch.Tensor, gf: torch.Tensor, go: torch.Tensor) -> torch.Tensor:
    """`... x R` expected entropy drop of beams over cells in order (`... x R x S` inputs).

    With ``S_k = prod_{l<=k} (1 - o_l)`` the probability that the beam passes cell ``k`` and
    ``P_k = o_k S_{k-1}`` that it stops there, summation by parts turns
    ``sum_k P_k (dH_occ(k) + sum_{i<k} dH_free(i)) + S_n sum_i dH_free(i)`` into
    ``sum_k (P_k dH_occ(k) + S_k dH_free(k))``: a cell is observed free when the beam passes it
    and occupied when it stops there. The inputs are fresh gathers and are overwritten (each
    avoided temporary of this size is a page-faulting allocation on the benchmark machine).
    """
    survive = torch.rsub(o, 1.0).cumprod_(dim=-1)  # S_k
    passed = gf.mul_(survive).sum(dim=-1)
    stop = go.mul_(o)  # o_k dH_occ(k), times S_{k-1} below (S_{-1} = 1)
    stop[..., 1:].mul_(survive[..., :-1])
    return passed + stop.sum(dim=-1)


def _general_chunk(
    maps: _Crops, start: torch.Tensor, tr: BeamTraversal, sensor: RangeSensor, model: str
) -> torch.Tensor:
    """MI of `Bf x n` poses anywhere in their cells, traversed one by one."""
    bf, n = start.shape
    k = tr.num_crossings
    base = start.unsqueeze(-1).unsqueeze(-1)
    off_x, off_y = tr.offsets(maps.width)
    if model == "deterministic":
        halves = ((tr.tx, base + off_x), (tr.ty, base + off_y))
        ranges = ranges_from_blocked(maps.blocked.bool(), start, halves, sensor)
        # the scan's codes in a local (2K+1)^2 window around each pose (one code per cell);
        # one slot past the window takes the unobserved entries
        ww = 2 * k + 1
        local_start = torch.full_like(start, k * ww + k)
        lx, ly = tr.offsets(ww)
        lbase = local_start.unsqueeze(-1).unsqueeze(-1)
        local = ((tr.tx, lbase + lx), (tr.ty, lbase + ly))
        codes = scan_codes(local_start, local, tr, ranges, ww, ww * ww + 1, sensor, dump=ww * ww)
        g_free, g_occ = _window_gather(maps, start, _window_index(maps, k, None),
                                       ("gain_free", "gain_occ"))  # fmt: skip
        return _gain_of_codes(codes, g_free.view(bf * n, -1), g_occ.view(bf * n, -1)).view(bf, n)
    t, off = tr.ordered(tr.tx, tr.ty, off_x, off_y)  # *B x N x R x 2K, in crossing order
    repeat = torch.cat(
        (torch.zeros_like(off[..., :1], dtype=torch.bool), off[..., 1:] == off[..., :-1]), -1
    )
    visited = (t < sensor.max_range) & ~repeat
    idx = torch.where(visited, base + off, maps.zero_slot).reshape(bf, -1)
    o, gf, go = (
        torch.gather(getattr(maps, name), 1, idx).reshape(t.shape)
        for name in ("prob", "gain_free", "gain_occ")
    )
    return _expected_beams(o, gf, go).sum(dim=-1)


@dataclass(frozen=True, eq=False)
class _Crops:
    """The belief around a batch of poses, cropped and flattened, with what MI needs of it.

    Each trial's crop covers its poses' cells and ``K`` cells around them (cells outside the
    map hold 0: not blocked, no probability, no gain), followed by as many zeros (the zero
    half): an entry that points nowhere reads ``zero_slot`` past its pose's cell, or
    ``zero_slot`` itself. Only this local window is computed on, never the whole map.

    Attributes:
        gain_free: `Bf x 2 Hc Wc` entropy drop if observed free.
        gain_occ: `Bf x 2 Hc Wc` entropy drop if observed occupied.
        gain_seen: `Bf x 2 Hc Wc` entropy drop if a predicted beam reaches the cell
            (``gain_occ`` where it blocks, else ``gain_free``; deterministic model).
        blocked: `Bf x 2 Hc Wc` uint8, 1 where a predicted beam stops (deterministic).
        prob: `Bf x 2 Hc Wc` occupancy probability (expected model).
        width: ``Wc``.
        zero_slot: ``Hc Wc``.
        device: the maps' device.
    """

    gain_free: torch.Tensor | None
    gain_occ: torch.Tensor | None
    gain_seen: torch.Tensor | None
    blocked: torch.Tensor | None
    prob: torch.Tensor | None
    width: int
    zero_slot: int
    device: torch.device


def _crops(
    lo: torch.Tensor, cells: torch.Tensor, k: int, sensor: RangeSensor, model: str,
    seen_only: bool = False, select: torch.Tensor | None = None,
) -> tuple[_Crops, torch.Tensor]:  # fmt: skip
    """Crop `Bf x H x W` log-odds around the cells `Bf x n x 2` (int64 column, row) of the
    poses (with ``select``, `Bf` int64: crop rows ``select`` of a larger `B x H x W` ``lo``).

    With ``seen_only`` (the deterministic model from cell centres) only ``blocked`` and
    ``gain_seen`` are computed (``gain_free`` / ``gain_occ`` are None): two entropy
    evaluations of the crop instead of three. One trial's crop is a slice of its belief
    (edge cells repeated past the map's border, as the clamped gather of several trials'
    crops reads them), the same tensor either way.

    Returns:
        The :class:`_Crops` and the `Bf x n` flat index of each pose's cell in its crop.
    """
    _, h, w = lo.shape
    bf = cells.shape[0]
    low, high = torch.aminmax(cells, dim=1)  # Bf x 2 (column, row)
    wc, hc = (int(v) + 2 * k + 1 for v in (high - low).amax(dim=0).tolist())
    corner = low.sub_(k)  # Bf x 2: the crops' first column and row
    start = (cells - corner.unsqueeze(1)).mul_(cells.new_tensor((1, wc))).sum(dim=-1)  # Bf x n
    inside = None
    if bf == 1:
        c0, r0 = corner[0].tolist()
        b = 0 if select is None else int(select[0])
        rs, re, cs, ce = max(r0, 0), min(r0 + hc, h), max(c0, 0), min(c0 + wc, w)
        crop = lo[b : b + 1, rs:re, cs:ce]
        pads = (cs - c0, c0 + wc - ce, rs - r0, r0 + hc - re)
        if any(pads):  # past the map: edge cells repeated, zeroed below
            crop = torch.nn.functional.pad(crop, pads, mode="replicate")
            inside = torch.zeros((1, hc, wc), dtype=torch.bool, device=lo.device)
            inside[:, rs - r0 : re - r0, cs - c0 : ce - c0] = True
        else:
            crop = crop.contiguous()
    else:
        win = cell_windows(corner[:, 1:2], corner[:, 0:1], torch.arange(hc, device=lo.device),
                           torch.arange(wc, device=lo.device), (h, w))  # fmt: skip
        inside = win.inside  # Bf x Hc x Wc
        if select is None:
            crop = win.gather(lo).view(bf, hc, wc)
        else:
            crop = torch.take(lo, win.batch_index(select)).view(bf, hc, wc)

    def flat(x: torch.Tensor) -> torch.Tensor:
        # the crop's cells (0 outside the map) and the zero half
        x = x if inside is None else torch.where(inside, x, 0)
        return torch.nn.functional.pad(x.view(bf, -1), (0, hc * wc))

    blocked = prob = seen = g_free = g_occ = None
    if model == "deterministic" and seen_only:
        # what a beam reaching the cell observes: occupied where it stops, else free
        stops = crop > sensor.logodds_threshold
        hit, miss = crop.new_tensor(sensor.logodds_hit), crop.new_tensor(sensor.logodds_miss)
        seen_lo = (crop + torch.where(stops, hit, miss)).clamp_(
            sensor.logodds_min, sensor.logodds_max
        )
        # (two separate passes: in one stacked pass the vectorised exp / log1p would meet the
        # cells in other SIMD lanes and round a few of them differently)
        g = binary_entropy(crop) - binary_entropy(seen_lo)
        maps = _Crops(None, None, flat(g), flat(stops.view(torch.uint8)), None, wc, hc * wc,
                      lo.device)  # fmt: skip
        return maps, start
    g_free, g_occ = observation_gains(OccupancyGrid.unchecked(crop, 1.0, (0.0, 0.0)), sensor)
    if model == "deterministic":
        stops = crop > sensor.logodds_threshold
        blocked = flat(stops.to(torch.uint8))
        seen = flat(torch.where(stops, g_occ, g_free))
    else:
        prob = flat(torch.sigmoid(crop))
    maps = _Crops(flat(g_free), flat(g_occ), seen, blocked, prob, wc, hc * wc, lo.device)
    return maps, start


@functools.lru_cache(maxsize=32)
def stencil_mi_constants(
    sensor: RangeSensor,
    resolution: float,
    dtype: torch.dtype,
    headings: tuple[float, ...],
    model: str,
) -> tuple:
    """The ``stencil_mi`` kernel's arguments fixed by the sensor, resolution, belief dtype,
    headings (ascending) and beam model: the stencil tries' arrays, the model flag and the
    sensor's constants (cached: never written), between ``which`` and ``out``."""
    tr = stencil_tries(sensor, resolution, dtype, headings)
    return (*tr.mi_arrays, model == "deterministic", *sensor_constants(sensor, dtype))


def _constants(
    sensor: RangeSensor, resolution: float, dtype: torch.dtype, model: str
) -> Callable[[tuple[float, ...]], tuple]:
    """:func:`stencil_mi_constants` of these arguments as a function of the headings (what
    the fused wrapper asks for once it has found them), called positionally as the other
    callers call it, so that both share its cache entries."""
    res = float(resolution)
    return lambda headings: stencil_mi_constants(sensor, res, dtype, headings, model)


def predict_information(
    grid: OccupancyGrid,
    poses: torch.Tensor,
    sensor: RangeSensor,
    model: Literal["deterministic", "expected"] = "deterministic",
) -> torch.Tensor:
    """Predicted mutual information of sensing at each pose, in bits.

    Args:
        grid: the current belief, `*B x H x W` log-odds.
        poses: `*B x N x 2` floating tensor of sensing positions ``(x, y)`` in metres inside the
            grid, with the grid's batch shape, or `*B x N x 3` poses ``(x, y, theta)``: the
            beams turn with the heading ``theta`` (radians; ``(x, y)`` is heading 0). Poses
            of each distinct heading share one stencil per heading at cell centres.
        sensor: the :class:`RangeSensor` (beams, range, inverse sensor model, threshold).
        model: ``"deterministic"`` (Algorithm 2) or ``"expected"`` (independent beams).

    Returns:
        `*B x N` tensor of MI in bits, in the grid's dtype.

    Raises:
        InvalidDtypeError: ``grid`` is not an OccupancyGrid or ``poses`` not floating point.
        InvalidShapeError: ``poses`` is not `*B x N x 2` with the grid's batch shape.
        InvalidValueError: NaN/inf poses, or an unknown model.
        OutOfMapError: a pose lies outside the grid.

    Example:
        >>> grid = OccupancyGrid.unknown((40, 40), 0.05, dtype=torch.float64)
        >>> mi = predict_information(grid, torch.tensor([[1.0, 1.0]], dtype=torch.float64),
        ...                          RangeSensor())
        >>> round(float(mi[0]), 1)  # ~1320 unknown cells in range, each observed free
        38.5
    """
    if not isinstance(grid, OccupancyGrid):
        raise InvalidDtypeError(f"grid must be an OccupancyGrid, got {type(grid).__name__}")
    if model not in MODELS:
        raise InvalidValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    check_instance("sensor", sensor, RangeSensor)
    check_poses("poses", poses)
    full = grid.logodds
    check_batch_shape("poses", poses, full.shape[:-2], 2, "*B x N x 2 (or 3)")
    given = poses
    if poses.dtype != full.dtype:
        poses = poses.to(full.dtype)
    n = poses.shape[-2]
    if n and full.numel():  # cell-centred, in the map: one kernel on CPU
        # (the beliefs and poses as they are: the kernel's views are reshaped in NumPy)
        constants = _constants(sensor, grid.resolution, full.dtype, model)
        mi = centred_information(full, None, poses, sensor, grid.resolution, grid.origin, model,
                                 constants)  # fmt: skip
        if mi is not None:
            return mi
    coords = floor_coordinates(poses[..., :2], grid.resolution, grid.origin)
    check_coordinates_in_map("poses", given, coords[0], grid.shape, grid.resolution, grid.origin)
    return predict_information_unchecked(grid, poses, sensor, model, coords=coords)


def predict_information_unchecked(
    grid: OccupancyGrid,
    poses: torch.Tensor,
    sensor: RangeSensor,
    model: str,
    rows: torch.Tensor | None = None,
    coords: tuple[torch.Tensor, torch.Tensor] | None = None,
):
    """:func:`predict_information` without the checks (poses in the grid's dtype).

    With ``rows`` (`n` int64), the poses `n x N x 2` are those of the grid's batch rows
    ``rows`` (of a `B x H x W` grid): the same result as on ``grid.logodds[rows]``, without
    copying those beliefs. ``coords``: the positions' :func:`floor_coordinates`, when the
    caller has them. Poses `... x 3` at cell centres use one stencil per distinct
    heading, stacked (:func:`stacked_stencils`), in one pass; elsewhere they go through
    :func:`~torch_explore.sensing.by_heading`."""
    h, w = grid.shape
    res, origin = grid.resolution, grid.origin
    k = sensor.max_crossings(res)
    batch = grid.batch_shape if rows is None else torch.Size((rows.numel(),))
    n = poses.shape[-2]
    bf = math.prod(batch)
    if n == 0 or bf == 0:
        return grid.logodds.new_zeros((*batch, n))
    lo = grid.logodds.reshape(-1, h, w)
    centred = None if coords is None else is_centred(*coords)
    if centred is not False:  # cell-centred poses (the kernel tests that they are)
        mi = centred_information(lo, rows, poses, sensor, res, origin, model,
                                 _constants(sensor, res, lo.dtype, model))  # fmt: skip
        if mi is not None:
            return mi.reshape(*batch, n)
    p = poses[..., :2].reshape(bf, n, 2)
    g, low = floor_coordinates(p, res, origin) if coords is None else coords
    if centred is None:
        centred = is_centred(g, low)
    heading = None
    if poses.shape[-1] == 3:
        if not centred:  # each heading's poses through the general path
            return by_heading(
                poses, sensor, lambda q, s: predict_information_unchecked(grid, q, s, model, rows)
            )
        heading = poses[..., 2]
    cells = low.to(torch.int64).view(bf, n, 2)  # column, row
    if not centred:
        mi = general_information(lo, rows, g.view(bf, n, 2), cells, sensor, res, model)
        if mi is not None:
            return mi.reshape(*batch, n)
    maps, start = _crops(lo, cells, k, sensor, model, seen_only=centred, select=rows)
    if centred:
        values, which = heading_groups(heading)
        slots = None
        if len(values) == 1:
            st = stencil(turned(sensor, values[0]), res, lo.dtype, lo.device)
            start = start.unsqueeze(1)  # Bf x 1 x n
            per_pose = st.local.numel() + 3 * st.width**2
        else:
            st = stacked_stencils(sensor, res, lo.dtype, lo.device, values)
            start, slots = _by_heading_groups(start, which.view(bf, n), len(values))
            # each pose reads only its heading's cells
            per_pose = len(values) * (st.local[0].numel() + 3 * st.cells.shape[1])
        m = start.shape[2]
        chunk = max(1, MI_CHUNK_ELEMENTS // max(1, bf * per_pose))
        offsets = _window_index(maps, st.half, st.cells)
        mi = [_stencil_chunk(maps, start[..., i : i + chunk], st, offsets, model)
              for i in range(0, m, chunk)]  # fmt: skip
        mi = (mi[0] if len(mi) == 1 else torch.cat(mi, dim=2)).view(bf, -1)
        return (mi if slots is None else mi.gather(1, slots)).reshape(*batch, n)
    out = []
    chunk = max(1, MI_CHUNK_ELEMENTS // max(1, bf * sensor.num_beams * 2 * k))
    for i in range(0, n, chunk):
        tr = traverse_beams(p[:, i : i + chunk], sensor, res, origin)
        out.append(_general_chunk(maps, start[:, i : i + chunk], tr, sensor, model))
    return torch.cat(out, dim=1).reshape(*batch, n)


def integrate_predicted_scans(
    grid: OccupancyGrid, poses: torch.Tensor, sensor: RangeSensor
) -> OccupancyGrid:
    """The belief after Algorithm 2's predicted scan at each pose: the beams are cast in the
    belief (cells above ``sensor.occupied_threshold`` block, unknown cells do not) and the scan
    is integrated by MapUpdate. The deterministic MI of a pose is the entropy drop from
    ``grid`` to this belief; a team conditions a robot's MI on its teammates' chosen targets
    with it.

    Args:
        grid: beliefs `*B x H x W`.
        poses: `*B x 2` positions (or `*B x 3` poses) inside the grid, one per belief.
        sensor: the sensor.

    Returns:
        A new :class:`~torch_explore.OccupancyGrid` (`*B x H x W`).
    """
    check_poses("poses", poses, lead="*B")
    check_batch_shape("poses", poses, grid.batch_shape, 1, "*B x 2 (or 3)")
    blocked = grid.logodds > sensor.logodds_threshold
    h, w = grid.shape
    flat = blocked.reshape(-1, h, w)
    if centred_offset(poses[..., :2], grid.resolution, grid.origin) is not None:
        # cell centres: the scans in their stencils' windows (centred_scans), as the true
        # scans are, equal to casting and integrating on the whole map (tested)
        check_poses_in_map("poses", poses, grid.shape, grid.resolution, grid.origin)
        out = grid.logodds.reshape(-1, h, w).clone()
        ids = torch.arange(out.shape[0], device=out.device)
        p = poses.reshape(out.shape[0], poses.shape[-1]).to(out.dtype)
        if fused_centred_scans(out, flat, ids, ids, p, sensor, grid.resolution,
                               grid.origin) is None:  # fmt: skip
            centred_scans(out, flat, ids, ids, p, sensor, grid.resolution, grid.origin).write(out)
        return OccupancyGrid.unchecked(out.reshape(grid.logodds.shape), grid.resolution,
                                       grid.origin)  # fmt: skip
    p = poses.reshape(flat.shape[0], 1, poses.shape[-1]).to(grid.logodds.dtype)
    res, origin = grid.resolution, grid.origin
    ranges = by_heading(p, sensor, lambda q, s: cast_rays_unchecked(flat, q, s, res, origin))
    return grid.integrate_scan(poses, ranges[:, 0].reshape(*grid.batch_shape, -1), sensor)
