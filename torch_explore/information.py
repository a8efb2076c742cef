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

from torch_explore._checks import check_batch_shape, check_finite, check_tensor
from torch_explore._geometry import grid_coordinates
from torch_explore.exceptions import InvalidDtypeError, InvalidValueError
from torch_explore.grid import CELL_FREE, CELL_OCCUPIED, OccupancyGrid, binary_entropy, scan_codes
from torch_explore.sensor import (
    BeamTraversal,
    RangeSensor,
    centred_offset,
    check_poses_in_map,
    ranges_from_blocked,
    traverse_beams,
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


def _pad_flat(x: torch.Tensor, k: int, value: float | bool) -> torch.Tensor:
    """`Bf x (H+2k)(W+2k)`: the maps `Bf x H x W` surrounded by ``value``."""
    return torch.nn.functional.pad(x, (k, k, k, k), value=value).reshape(x.shape[0], -1)


def _window_offsets(k: int, width: int, device: torch.device) -> torch.Tensor:
    """`(2k+1)^2` flat offsets, in a grid of ``width`` columns, of a window centred on a cell."""
    a = torch.arange(-k, k + 1, device=device)
    return (a.unsqueeze(-1) * width + a).reshape(-1)


@dataclass(frozen=True, eq=False)
class _Stencil:
    """The cells every beam from a cell centre enters, in order, as window offsets.

    Attributes:
        local: `R x S` int64 index of each beam's ``s``-th cell in a ``Ww x Ww`` window
            centred on the pose's cell, slot 0 the pose's own cell; beams shorter than ``S``
            are padded with ``Ww * Ww``, a slot past the window that the callers keep empty.
        half: the window's half width ``(Ww - 1) / 2`` in cells.
    """

    local: torch.Tensor
    half: int

    @property
    def width(self) -> int:
        """``Ww``."""
        return 2 * self.half + 1


@functools.lru_cache(maxsize=32)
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
    visited, drow, dcol = visited[:, :s], drow[:, :s], dcol[:, :s]
    half = int(torch.maximum(drow.abs(), dcol.abs())[visited].max()) if s else 0
    ww = 2 * half + 1
    local = torch.where(visited, (drow + half) * ww + (dcol + half), ww * ww)
    own = torch.full((local.shape[0], 1), half * ww + half, dtype=torch.int64, device=device)
    return _Stencil(torch.cat((own, local), dim=1), half)


def _repeats(drow: torch.Tensor, dcol: torch.Tensor) -> torch.Tensor:
    """`... x S` bool: the entry repeats the previous one (both crossings of a corner)."""
    same = (drow[..., 1:] == drow[..., :-1]) & (dcol[..., 1:] == dcol[..., :-1])
    return torch.cat((torch.zeros_like(same[..., :1]), same), dim=-1)


def _window_gather(
    flat_maps: list[torch.Tensor], start: torch.Tensor, half: int, width: int
) -> list[torch.Tensor]:
    """`Bf x n x (Ww^2 + 1)` windows of padded flat maps around each pose's cell.

    The last slot reads global index 0, a pad corner out of every beam's reach (0 / False).
    """
    bf, n = start.shape
    off = _window_offsets(half, width, start.device)
    idx = torch.cat((start.unsqueeze(-1) + off, start.new_zeros(bf, n, 1)), dim=-1)
    flat = idx.reshape(bf, -1)
    return [torch.gather(m, 1, flat).reshape(bf * n, -1) for m in flat_maps]


def _stencil_chunk(
    maps: dict[str, torch.Tensor],
    start: torch.Tensor,
    st: _Stencil,
    model: str,
) -> torch.Tensor:
    """MI of `Bf x n` cell-centred poses (global padded flat ``start`` indices)."""
    bf, n = start.shape
    width = maps["width"]
    local = st.local.reshape(1, -1).expand(bf * n, -1)  # (Bf n) x (R S)
    shape = (bf * n, *st.local.shape)
    if model == "deterministic":
        blocked_w, g_free, g_occ = _window_gather(
            [maps["blocked"], maps["gain_free"], maps["gain_occ"]], start, st.half, width
        )
        eb = torch.gather(blocked_w, 1, local).reshape(shape)  # uint8, along each beam
        through = torch.cumsum(eb, dim=-1, dtype=torch.int32) - eb  # blocked cells before
        code = torch.where(through > 0, 0, eb + 1).to(torch.uint8)  # 1 free, 2 occupied
        codes = torch.zeros_like(blocked_w)
        codes.scatter_reduce_(1, local, code.reshape(bf * n, -1), "amax")
        zero = torch.zeros((), dtype=g_free.dtype, device=g_free.device)
        gain = torch.where(
            codes == CELL_OCCUPIED, g_occ, torch.where(codes == CELL_FREE, g_free, zero)
        )
        return gain[:, :-1].sum(dim=-1).reshape(bf, n)
    prob_w, g_free, g_occ = _window_gather(
        [maps["prob"], maps["gain_free"], maps["gain_occ"]], start, st.half, width
    )
    o = torch.gather(prob_w, 1, local).reshape(shape)[..., 1:]  # the pose's own cell is not
    gf = torch.gather(g_free, 1, local).reshape(shape)[..., 1:]  # part of any beam
    go = torch.gather(g_occ, 1, local).reshape(shape)[..., 1:]
    return _expected_beams(o, gf, go).sum(dim=-1).reshape(bf, n)


def _expected_beams(o: torch.Tensor, gf: torch.Tensor, go: torch.Tensor) -> torch.Tensor:
    """`... x R` expected entropy drop of beams over cells in order (`... x R x S` inputs)."""
    survive = torch.cumprod(1.0 - o, dim=-1)  # prod_{l<=k} (1 - o_l)
    before = torch.cat((torch.ones_like(survive[..., :1]), survive[..., :-1]), dim=-1)
    free_before = torch.cumsum(gf, dim=-1) - gf  # sum_{i<k} dH_free(i)
    return (o * before * (go + free_before)).sum(-1) + survive[..., -1] * gf.sum(-1)


def _deterministic_chunk(
    maps: dict[str, torch.Tensor],
    tr: BeamTraversal,
    sensor: RangeSensor,
    width: int,
) -> torch.Tensor:
    k = tr.num_crossings
    ww = 2 * k + 1
    start, idx_x, idx_y = tr.flat_index(width)  # padded global layout
    ranges = ranges_from_blocked(
        maps["blocked"].bool(), start, ((tr.tx, idx_x), (tr.ty, idx_y)), sensor
    )
    # the scan's codes in a local (2K+1)^2 window around each pose: dedups cells per scan
    local_start = torch.full_like(start, k * ww + k)
    lx, ly = tr.offsets(ww)
    base = local_start.unsqueeze(-1).unsqueeze(-1)
    halves = ((tr.tx, base + lx), (tr.ty, base + ly))
    # one slot past the window takes the unobserved entries
    codes = scan_codes(local_start, halves, tr, ranges, ww, ww * ww + 1, sensor, dump=ww * ww)
    codes = codes[:, : ww * ww]
    bf = start.shape[0]
    widx = (start.unsqueeze(-1) + _window_offsets(k, width, start.device)).reshape(bf, -1)
    g_free = torch.gather(maps["gain_free"], 1, widx).reshape(codes.shape)
    g_occ = torch.gather(maps["gain_occ"], 1, widx).reshape(codes.shape)
    zero = torch.zeros((), dtype=g_free.dtype, device=g_free.device)
    gain = torch.where(codes == CELL_OCCUPIED, g_occ, torch.where(codes == CELL_FREE, g_free, zero))
    return gain.sum(dim=-1).reshape(start.shape)


def _expected_chunk(
    maps: dict[str, torch.Tensor],
    tr: BeamTraversal,
    sensor: RangeSensor,
    width: int,
) -> torch.Tensor:
    p = tr.num_crossings
    start = (tr.start_row + p) * width + (tr.start_col + p)  # *B x N
    off_x, off_y = tr.offsets(width)
    t, off = tr.ordered(tr.tx, tr.ty, off_x, off_y)  # (R x 2K shared, or *B x N x R x 2K)
    idx = start.unsqueeze(-1).unsqueeze(-1) + off  # Bf x n x R x 2K
    bf = start.shape[0]
    flat = idx.reshape(bf, -1)
    repeat = torch.cat(
        (torch.zeros_like(off[..., :1], dtype=torch.bool), off[..., 1:] == off[..., :-1]), -1
    )
    visited = ((t < sensor.max_range) & ~repeat).to(maps["prob"].dtype)
    o = torch.gather(maps["prob"], 1, flat).reshape(idx.shape) * visited
    g_free = torch.gather(maps["gain_free"], 1, flat).reshape(idx.shape) * visited
    g_occ = torch.gather(maps["gain_occ"], 1, flat).reshape(idx.shape) * visited
    return _expected_beams(o, g_free, g_occ).sum(dim=-1)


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
            grid, with the grid's batch shape.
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
        >>> round(float(mi[0]), 1)  # ~1253 unknown cells within 1 m, each observed free
        387.8
    """
    if not isinstance(grid, OccupancyGrid):
        raise InvalidDtypeError(f"grid must be an OccupancyGrid, got {type(grid).__name__}")
    if model not in MODELS:
        raise InvalidValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    check_tensor("poses", poses, trailing=(None, 2), expected="*B x N x 2", kind="float")
    check_batch_shape("poses", poses, grid.batch_shape, 2, "*B x N x 2")
    check_finite("poses", poses)
    check_poses_in_map("poses", poses, grid.shape, grid.resolution, grid.origin)
    return _predict(grid, poses.to(grid.logodds.dtype), sensor, model)


def _predict(grid: OccupancyGrid, poses: torch.Tensor, sensor: RangeSensor, model: str):
    """:func:`predict_information` without the checks (poses in the grid's dtype)."""
    h, w = grid.shape
    res, origin = grid.resolution, grid.origin
    k = sensor.max_crossings(res)
    batch, n = grid.batch_shape, poses.shape[-2]
    bf = math.prod(batch)
    lo = grid.logodds.reshape(bf, h, w)
    g_free, g_occ = observation_gains(OccupancyGrid(lo, res, origin), sensor)
    maps: dict = {"gain_free": _pad_flat(g_free, k, 0.0), "gain_occ": _pad_flat(g_occ, k, 0.0)}
    maps["width"] = w + 2 * k
    if model == "deterministic":
        blocked = lo > sensor.logodds_threshold
        maps["blocked"] = _pad_flat(blocked.to(torch.uint8), k, 0)
        chunk_fn = _deterministic_chunk
    else:
        maps["prob"] = _pad_flat(torch.sigmoid(lo), k, 0.0)
        chunk_fn = _expected_chunk
    p = poses.reshape(bf, n, 2)
    out = []
    if centred_offset(p, res, origin) is not None:
        st = _stencil(sensor, res, lo.dtype, lo.device)
        gx, gy = grid_coordinates(p, res, origin)
        start = (torch.floor(gy).long() + k) * maps["width"] + (torch.floor(gx).long() + k)
        per_pose = max(1, bf * (st.local.numel() + 3 * st.width**2))
        chunk = max(1, MI_CHUNK_ELEMENTS // per_pose)
        for i in range(0, n, chunk):
            out.append(_stencil_chunk(maps, start[:, i : i + chunk], st, model))
    else:
        per_pose = max(1, bf * sensor.num_beams * 2 * k)
        chunk = max(1, MI_CHUNK_ELEMENTS // per_pose)
        for i in range(0, n, chunk):
            tr = traverse_beams(p[:, i : i + chunk], sensor, res, origin)
            out.append(chunk_fn(maps, tr, sensor, maps["width"]))
    if not out:
        return lo.new_zeros((*batch, 0))
    return torch.cat(out, dim=1).reshape(*batch, n)
