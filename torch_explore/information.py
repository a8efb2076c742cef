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
deterministic model is >= 0 at the default threshold of 0.5 and exactly 0 on such a map.

Poses that all sit at cell centres (to 1e-3 of a cell), such as the action space's, share one
precomputed traversal stencil and are evaluated at the exact centres, as :func:`cast_rays` and
:meth:`OccupancyGrid.integrate_scan` do; other poses are traversed one by one (still exactly).
Poses are processed in chunks that hold at most :data:`MI_CHUNK_ELEMENTS` (trial, pose, beam,
crossing) elements.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal

import torch

from torch_explore._caching import normal_mode, tensor_cache
from torch_explore._checks import check_batch_shape, check_finite, check_poses
from torch_explore._geometry import cells_and_centred
from torch_explore.exceptions import InvalidDtypeError, InvalidValueError
from torch_explore.grid import CELL_FREE, CELL_OCCUPIED, OccupancyGrid, binary_entropy, scan_codes
from torch_explore.sensor import (
    BeamTraversal,
    RangeSensor,
    by_heading,
    check_poses_in_map,
    ranges_from_blocked,
    traverse_beams,
    turned,
)

__all__ = [
    "MI_CHUNK_ELEMENTS",
    "MODELS",
    "observation_gains",
    "predict_information",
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
    """`(2k+1)^2 + 1` flat offsets, in a grid of ``width`` columns, of a window centred on a
    cell, and a last 0 (overwritten with the zero slot by :func:`_window_gather`)."""
    a = torch.arange(-k, k + 1, device=device)
    return torch.cat(((a.unsqueeze(-1) * width + a).reshape(-1), a.new_zeros(1)))


@dataclass(frozen=True, eq=False)
class _Stencil:
    """The cells every beam from a cell centre enters, in order, as window offsets.

    Attributes:
        local: `R x S` int64 index of each beam's ``s``-th cell in a ``Ww x Ww`` window
            centred on the pose's cell, slot 0 the pose's own cell; beams shorter than ``S``
            are padded with ``Ww * Ww``, a slot past the window that the callers keep empty.
        half: the window's half width ``(Ww - 1) / 2`` in cells.
        cells: for stacked stencils (:func:`_stencils`), `Hh x L` the window cells (indices
            into the ``Ww x Ww`` window, padded with ``Ww * Ww``) each heading's beams enter;
            ``local`` then indexes that list (``L`` is its empty slot), so a pose reads only
            the cells its field of view reaches.
    """

    local: torch.Tensor
    half: int
    cells: torch.Tensor | None = None

    @functools.cached_property
    @normal_mode
    def beams(self) -> torch.Tensor:
        """`R x (S-1)`: ``local`` without slot 0 (the pose's own cell), contiguous."""
        return self.local[..., 1:].contiguous()

    @property
    def width(self) -> int:
        """``Ww``."""
        return 2 * self.half + 1


@tensor_cache(maxsize=32)
def _stencil(
    sensor: RangeSensor, resolution: float, dtype: torch.dtype, device: torch.device
) -> _Stencil:
    """The traversal stencil of a pose at a cell centre (computed once, then cached)."""
    centre = torch.full((1, 1, 2), 0.5 * resolution, dtype=dtype, device=device)
    tr = traverse_beams(centre, sensor, resolution, (0.0, 0.0), shared_offset=(0.5, 0.5))
    t, drow, dcol = tr.ordered(tr.tx, tr.ty, tr.drow_x, tr.drow_y, tr.dcol_x, tr.dcol_y)
    visited = (t < sensor.max_range) & ~_repeats(drow, dcol)  # R x 2K
    keep = torch.argsort((~visited).to(torch.int8), dim=-1, stable=True)  # visited first
    visited, drow, dcol = (torch.gather(v, -1, keep) for v in (visited, drow, dcol))
    s = int(visited.sum(dim=-1).max())
    if s >= 254:
        raise InvalidValueError(
            f"max_range / resolution = {sensor.max_range / resolution:g} cells is too long for "
            "the cell-centred stencil (beams of at most 253 cells)"
        )
    visited, drow, dcol = visited[:, :s], drow[:, :s], dcol[:, :s]
    half = int(torch.maximum(drow.abs(), dcol.abs())[visited].max()) if s else 0
    ww = 2 * half + 1
    local = torch.where(visited, (drow + half) * ww + (dcol + half), ww * ww)
    own = torch.full((local.shape[0], 1), half * ww + half, dtype=torch.int64, device=device)
    return _Stencil(torch.cat((own, local), dim=1), half)


@tensor_cache(maxsize=32)
def _stencils(
    sensor: RangeSensor,
    resolution: float,
    dtype: torch.dtype,
    device: torch.device,
    headings: tuple[float, ...],
) -> _Stencil:
    """The stencils of the sensor turned to each of ``headings``, stacked: ``local`` is
    `Hh x R x S` in one window (the widest one's), short beams padded with its empty slot."""
    sts = [_stencil(turned(sensor, h), resolution, dtype, device) for h in headings]
    half = max(st.half for st in sts)
    ww = 2 * half + 1
    s = max(st.local.shape[1] for st in sts)
    lists, locals_ = [], []
    for st in sts:
        w0 = st.width
        pad = st.local == w0 * w0
        row, col = st.local // w0 - st.half, st.local % w0 - st.half
        local = torch.where(pad, ww * ww, (row + half) * ww + (col + half))  # in the window
        cells, inverse = torch.unique(local, return_inverse=True)  # sorted: the pad is last
        if int(cells[-1]) == ww * ww:
            cells = cells[:-1]  # the pad slot maps to len(cells), the list's empty slot
        lists.append(cells)
        locals_.append(torch.nn.functional.pad(inverse, (0, s - local.shape[1]),
                                               value=len(cells)))  # fmt: skip
    n_cells = max(len(c) for c in lists)
    table = torch.stack([torch.nn.functional.pad(c, (0, n_cells - len(c)), value=ww * ww)
                         for c in lists])  # fmt: skip
    # each heading's empty slot must be the same index: the end of the padded list
    local = torch.stack([torch.where(loc == len(c), n_cells, loc)
                         for loc, c in zip(locals_, lists, strict=True)])  # fmt: skip
    return _Stencil(local, half, table)


def _beam_windows(
    sensor: RangeSensor,
    resolution: float,
    dtype: torch.dtype,
    device: torch.device,
    heading: torch.Tensor | None,
    n: int,
) -> tuple[int, torch.Tensor, tuple[int, int]]:
    """Each of ``n`` cell-centred poses' beam cells as window indices: ``(half, index, (R, S))``
    with `n x (R S)` ``index`` into the ``(2 half + 1)^2`` window (its empty slot past it for
    short beams); ``heading`` (`n`, or None for heading 0) turns each pose's beams."""
    values = [0.0] if heading is None else torch.unique(heading).tolist()
    if len(values) == 1:
        st = _stencil(turned(sensor, values[0]), resolution, dtype, device)
        return st.half, st.local.reshape(1, -1).expand(n, -1), tuple(st.local.shape)
    st = _stencils(sensor, resolution, dtype, device, tuple(values))
    table = torch.tensor(values, dtype=heading.dtype, device=heading.device)
    which = torch.searchsorted(table, heading.contiguous())
    ww = st.width
    cells = torch.nn.functional.pad(st.cells, (0, 1), value=ww * ww)  # the list's empty slot
    per = st.local.reshape(st.local.shape[0], -1)  # Hh x (R S), into each heading's list
    window = torch.gather(cells, 1, per)  # Hh x (R S): window indices
    return st.half, window[which], tuple(st.local.shape[1:])


def _repeats(drow: torch.Tensor, dcol: torch.Tensor) -> torch.Tensor:
    """`... x S` bool: the entry repeats the previous one (both crossings of a corner)."""
    same = (drow[..., 1:] == drow[..., :-1]) & (dcol[..., 1:] == dcol[..., :-1])
    return torch.cat((torch.zeros_like(same[..., :1]), same), dim=-1)


def _window_gather(
    maps: _Crops,
    start: torch.Tensor,
    half: int,
    names: tuple[str, ...],
    cells: torch.Tensor | None = None,
):
    """`(Bf n) x (Ww^2 + 1)` windows of crop maps around each pose's cell.

    The last slot reads the crops' extra zero slot, so entries that point past the window read
    0 (not blocked, no probability, no gain). With ``cells`` (`Bf x n x L` window indices,
    ``Ww^2`` for padding) only those cells are read: `(Bf n) x (L + 1)`.
    """
    bf, n = start.shape
    offsets = _window_offsets(half, maps.width, start.device)
    if cells is None:
        idx = start.unsqueeze(-1) + offsets
    else:
        pad = torch.full((*cells.shape[:-1], 1), offsets.shape[0] - 1, dtype=cells.dtype,
                         device=cells.device)  # fmt: skip
        cells = torch.cat((cells, pad), dim=-1)
        idx = torch.where(cells == offsets.shape[0] - 1, maps.zero_slot,
                          start.unsqueeze(-1) + offsets[cells])  # fmt: skip
    idx[..., -1] = maps.zero_slot
    flat = idx.reshape(bf, -1)
    return [torch.gather(getattr(maps, name), 1, flat).reshape(bf * n, -1) for name in names]


def _stencil_chunk(
    maps: _Crops,
    start: torch.Tensor,
    st: _Stencil,
    model: str,
    which: torch.Tensor | None = None,
) -> torch.Tensor:
    """MI of `Bf x n` cell-centred poses (flat ``start`` indices into the crops); with
    ``which`` (`Bf x n` int64), pose ``(b, i)`` uses stencil ``which[b, i]`` of a stacked
    `Hh x R x S` ``st`` (:func:`_stencils`)."""
    bf, n = start.shape
    cells = None
    if which is None:
        local = st.local.reshape(1, -1).expand(bf * n, -1)  # (Bf n) x (R S)
        shape = (bf * n, *st.local.shape)
    else:
        local = st.local.index_select(0, which.reshape(-1)).reshape(bf * n, -1)
        shape = (bf * n, *st.local.shape[1:])
        cells = st.cells.index_select(0, which.reshape(-1)).reshape(bf, n, -1)  # what it reaches
    if model == "deterministic":
        blocked_w, g_seen = _window_gather(maps, start, st.half, ("blocked", "gain_seen"), cells)
        eb = torch.gather(blocked_w, 1, local).reshape(shape)  # uint8, along each beam
        # blocked cells before each entry (uint8 scans are several times faster than int32
        # ones here; S < 255 keeps the count exact): the beam reaches the entry when 0
        # (in place: each fresh temporary of this size costs page faults here)
        reach = torch.cumsum(eb, dim=-1, dtype=torch.uint8).sub_(eb).eq_(0)
        # a cell is observed when some beam reaches it; what it is observed as (occupied if it
        # blocks, else free) is the cell's own, so its gain is g_seen (occupied wins for free)
        reached = torch.zeros_like(blocked_w)
        reached.scatter_reduce_(1, local, reach.reshape(bf * n, -1), "amax")
        return (reached * g_seen).sum(dim=-1).reshape(bf, n)
    prob_w, g_free, g_occ = _window_gather(maps, start, st.half,
                                           ("prob", "gain_free", "gain_occ"), cells)  # fmt: skip
    if which is None:  # the pose's own cell is no beam's
        beams = st.beams.reshape(1, -1).expand(bf * n, -1)
        shape = (bf * n, *st.beams.shape)
    else:
        beams = st.beams.index_select(0, which.reshape(-1)).reshape(bf * n, -1)
        shape = (bf * n, *st.beams.shape[1:])
    o, gf, go = (torch.gather(m, 1, beams).reshape(shape) for m in (prob_w, g_free, g_occ))
    return _expected_beams(o, gf, go).sum(dim=-1).reshape(bf, n)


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
        g_free, g_occ = _window_gather(maps, start, k, ("gain_free", "gain_occ"))
        return _gain_of_codes(codes, g_free, g_occ).reshape(bf, n)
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
    map hold 0: not blocked, no probability, no gain); a last extra slot holds 0 for entries
    that point nowhere. Only this local window is computed on, never the whole map.

    Attributes:
        gain_free: `Bf x (Hc Wc + 1)` entropy drop if observed free.
        gain_occ: `Bf x (Hc Wc + 1)` entropy drop if observed occupied.
        gain_seen: `Bf x (Hc Wc + 1)` entropy drop if a predicted beam reaches the cell
            (``gain_occ`` where it blocks, else ``gain_free``; deterministic model).
        blocked: `Bf x (Hc Wc + 1)` uint8, 1 where a predicted beam stops (deterministic).
        prob: `Bf x (Hc Wc + 1)` occupancy probability (expected model).
        width: ``Wc``.
        zero_slot: ``Hc Wc``.
    """

    gain_free: torch.Tensor | None
    gain_occ: torch.Tensor | None
    gain_seen: torch.Tensor | None
    blocked: torch.Tensor | None
    prob: torch.Tensor | None
    width: int
    zero_slot: int


def _crops(
    lo: torch.Tensor, rows: torch.Tensor, cols: torch.Tensor, k: int, sensor: RangeSensor,
    model: str, seen_only: bool = False, select: torch.Tensor | None = None,
) -> tuple[_Crops, torch.Tensor]:  # fmt: skip
    """Crop `Bf x H x W` log-odds around the cells `Bf x n` (rows, cols) of the poses (with
    ``select``, `Bf` int64: crop rows ``select`` of a larger `B x H x W` ``lo``).

    With ``seen_only`` (the deterministic model from cell centres) only ``blocked`` and
    ``gain_seen`` are computed (``gain_free`` / ``gain_occ`` are None): two entropy
    evaluations of the crop instead of three.

    Returns:
        The :class:`_Crops` and the `Bf x n` flat index of each pose's cell in its crop.
    """
    _, h, w = lo.shape
    bf = rows.shape[0]
    rc = torch.stack((rows, cols))  # 2 x Bf x n
    low, high = torch.aminmax(rc, dim=2)  # 2 x Bf
    hc, wc = (int(v) + 2 * k + 1 for v in (high - low).amax(dim=1).tolist())
    corner = low.sub_(k)  # 2 x Bf: the crops' first row and column
    start = (rc - corner.unsqueeze(2)).unbind(0)
    start = start[0] * wc + start[1]  # Bf x n, each pose's cell in its crop
    rr = corner[0].unsqueeze(1) + torch.arange(hc, device=lo.device)  # Bf x Hc
    cc = corner[1].unsqueeze(1) + torch.arange(wc, device=lo.device)  # Bf x Wc
    rr_in, cc_in = rr.clamp(0, h - 1), cc.clamp(0, w - 1)
    inside = (rr_in == rr).unsqueeze(2) & (cc_in == cc).unsqueeze(1)  # Bf x Hc x Wc
    idx = rr_in.unsqueeze(2) * w + cc_in.unsqueeze(1)  # Bf x Hc x Wc
    if select is None:
        crop = torch.gather(lo.reshape(bf, h * w), 1, idx.reshape(bf, -1)).reshape(bf, hc, wc)
    else:
        at = select.view(-1, 1) * (h * w) + idx.reshape(bf, -1)
        crop = torch.take(lo, at).reshape(bf, hc, wc)

    def flat(x: torch.Tensor) -> torch.Tensor:
        # the crop's cells (0 outside the map) and one extra zero slot
        return torch.nn.functional.pad(torch.where(inside, x, 0).reshape(bf, -1), (0, 1))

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
        return _Crops(None, None, flat(g), flat(stops.view(torch.uint8)), None, wc, hc * wc), start
    g_free, g_occ = observation_gains(OccupancyGrid.trusted(crop, 1.0, (0.0, 0.0)), sensor)
    if model == "deterministic":
        stops = crop > sensor.logodds_threshold
        blocked = flat(stops.to(torch.uint8))
        seen = flat(torch.where(stops, g_occ, g_free))
    else:
        prob = flat(torch.sigmoid(crop))
    maps = _Crops(flat(g_free), flat(g_occ), seen, blocked, prob, wc, hc * wc)
    return maps, start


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
    check_poses("poses", poses)
    check_batch_shape("poses", poses, grid.batch_shape, 2, "*B x N x 2 (or 3)")
    check_finite("poses", poses)
    check_poses_in_map("poses", poses, grid.shape, grid.resolution, grid.origin)
    return _predict(grid, poses.to(grid.logodds.dtype), sensor, model)


def _predict(
    grid: OccupancyGrid,
    poses: torch.Tensor,
    sensor: RangeSensor,
    model: str,
    rows: torch.Tensor | None = None,
):
    """:func:`predict_information` without the checks (poses in the grid's dtype).

    With ``rows`` (`n` int64), the poses `n x N x 2` are those of the grid's batch rows
    ``rows`` (of a `B x H x W` grid): the same result as on ``grid.logodds[rows]``, without
    copying those beliefs. Poses `... x 3` at cell centres use one stencil per distinct
    heading, stacked (:func:`_stencils`), in one pass; elsewhere they go through
    :func:`~torch_explore.sensor.by_heading`."""
    h, w = grid.shape
    res, origin = grid.resolution, grid.origin
    k = sensor.max_crossings(res)
    batch = grid.batch_shape if rows is None else torch.Size((rows.numel(),))
    n = poses.shape[-2]
    bf = math.prod(batch)
    if n == 0 or bf == 0:
        return grid.logodds.new_zeros((*batch, n))
    lo = grid.logodds.reshape(-1, h, w)
    p = poses[..., :2].reshape(bf, n, 2)
    cells, centred = cells_and_centred(p, res, origin)
    heading = None
    if poses.shape[-1] == 3:
        if not centred:  # each heading's poses through the general path
            return by_heading(poses, sensor, lambda q, s: _predict(grid, q, s, model, rows))
        heading = poses[..., 2]
    crows, ccols = cells[..., 0], cells[..., 1]
    maps, start = _crops(lo, crows, ccols, k, sensor, model, seen_only=centred, select=rows)
    out = []
    if centred:
        which = None
        values = [0.0] if heading is None else torch.unique(heading).tolist()
        if len(values) == 1:
            st = _stencil(turned(sensor, values[0]), res, lo.dtype, lo.device)
        else:
            st = _stencils(sensor, res, lo.dtype, lo.device, tuple(values))
            table = torch.tensor(values, dtype=heading.dtype, device=heading.device)
            which = torch.searchsorted(table, heading.reshape(bf, n).contiguous())
        if which is None:
            per_pose = st.local.numel() + 3 * st.width**2
        else:  # each pose reads only its heading's cells
            per_pose = st.local[0].numel() + 3 * st.cells.shape[1]
        chunk = max(1, MI_CHUNK_ELEMENTS // max(1, bf * per_pose))
        for i in range(0, n, chunk):
            pick = None if which is None else which[:, i : i + chunk]
            out.append(_stencil_chunk(maps, start[:, i : i + chunk], st, model, pick))
    else:
        chunk = max(1, MI_CHUNK_ELEMENTS // max(1, bf * sensor.num_beams * 2 * k))
        for i in range(0, n, chunk):
            tr = traverse_beams(p[:, i : i + chunk], sensor, res, origin)
            out.append(_general_chunk(maps, start[:, i : i + chunk], tr, sensor, model))
    return torch.cat(out, dim=1).reshape(*batch, n)
