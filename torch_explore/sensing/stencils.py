"""Cell-centred traversal stencils: the cells every beam from a cell centre enters, in order.

Poses at cell centres all traverse the same cells relative to their own (the traversal of
:func:`~torch_explore.sensing.traversal.traverse_beams` from ``(0.5, 0.5)``), so one stencil per
sensor heading, computed once and cached, serves every such pose: the predicted MI, the true
scans of the lockstep simulation and the action space read a window of the map through it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import torch

from torch_explore._caching import normal_mode, tensor_cache
from torch_explore.exceptions import InvalidValueError
from torch_explore.sensing.model import RangeSensor, turned
from torch_explore.sensing.traversal import traverse_beams

__all__ = [
    "Stencil",
    "beam_windows",
    "stacked_stencils",
    "stencil",
]


@dataclass(frozen=True, eq=False)
class Stencil:
    """The cells every beam from a cell centre enters, in order, as window offsets.

    Attributes:
        local: `R x S` int64 index of each beam's ``s``-th cell in a ``Ww x Ww`` window
            centred on the pose's cell, slot 0 the pose's own cell; beams shorter than ``S``
            are padded with ``Ww * Ww``, a slot past the window that the callers keep empty.
        half: the window's half width ``(Ww - 1) / 2`` in cells.
        cells: for stacked stencils (:func:`stacked_stencils`), `Hh x (L + 1)` the window cells
            (indices into the ``Ww x Ww`` window, padded with ``Ww * Ww``, always in the last
            column) each heading's beams enter; ``local`` then indexes that list (``L`` is its
            empty slot), so a pose reads only the cells its field of view reaches.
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
def stencil(
    sensor: RangeSensor, resolution: float, dtype: torch.dtype, device: torch.device
) -> Stencil:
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
    return Stencil(torch.cat((own, local), dim=1), half)


@tensor_cache(maxsize=32)
def stacked_stencils(
    sensor: RangeSensor,
    resolution: float,
    dtype: torch.dtype,
    device: torch.device,
    headings: tuple[float, ...],
) -> Stencil:
    """The stencils of the sensor turned to each of ``headings``, stacked: ``local`` is
    `Hh x R x S` in one window (the widest one's), short beams padded with its empty slot."""
    sts = [stencil(turned(sensor, h), resolution, dtype, device) for h in headings]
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
    table = torch.stack([torch.nn.functional.pad(c, (0, n_cells + 1 - len(c)), value=ww * ww)
                         for c in lists])  # fmt: skip
    # each heading's empty slot must be the same index: the end of the padded list
    local = torch.stack([torch.where(loc == len(c), n_cells, loc)
                         for loc, c in zip(locals_, lists, strict=True)])  # fmt: skip
    return Stencil(local, half, table)


def beam_windows(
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
    values, which = [0.0], None
    if heading is not None:
        values, which = torch.unique(heading, return_inverse=True)
        values = values.tolist()
    if len(values) == 1:
        st = stencil(turned(sensor, values[0]), resolution, dtype, device)
        return st.half, st.local.reshape(1, -1).expand(n, -1), tuple(st.local.shape)
    st = stacked_stencils(sensor, resolution, dtype, device, tuple(values))
    per = st.local.reshape(st.local.shape[0], -1)  # Hh x (R S), into each heading's list
    window = torch.gather(st.cells, 1, per)  # Hh x (R S): window indices
    return st.half, window[which], tuple(st.local.shape[1:])


def _repeats(drow: torch.Tensor, dcol: torch.Tensor) -> torch.Tensor:
    """`... x S` bool: the entry repeats the previous one (both crossings of a corner)."""
    same = (drow[..., 1:] == drow[..., :-1]) & (dcol[..., 1:] == dcol[..., :-1])
    return torch.cat((torch.zeros_like(same[..., :1]), same), dim=-1)
