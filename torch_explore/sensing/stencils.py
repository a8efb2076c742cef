"""Cell-centred traversal stencils: the cells every beam from a cell centre enters, in order.

Poses at cell centres all traverse the same cells relative to their own (the traversal of
:func:`~torch_explore.sensing.traversal.traverse_beams` from ``(0.5, 0.5)``), so one stencil per
sensor heading, computed once and cached, serves every such pose: the predicted MI, the true
scans of the lockstep simulation and the action space read a window of the map through it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import torch

from torch_explore._caching import normal_mode, tensor_cache
from torch_explore.exceptions import InvalidValueError
from torch_explore.sensing.model import RangeSensor, turned
from torch_explore.sensing.traversal import traverse_beams

__all__ = [
    "Stencil",
    "StencilTries",
    "beam_windows",
    "heading_groups",
    "stacked_stencils",
    "stencil",
    "stencil_tries",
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


@dataclass(frozen=True, eq=False)
class StencilTries:
    """The cached stencils of some headings as tries of their beams, for the MI kernels.

    Each heading's beams, from their first cell past the pose's own (slot 1) on, with shared
    prefixes merged: a node is a beam prefix. The nodes are listed by depth (a node after
    its parent, and the nodes of one depth independent of each other, which lets the CPU
    overlap them), so walking them in order follows every beam while visiting a shared prefix
    once.

    Attributes:
        node_row: `T` int32 row offset (from the pose's cell) of each node's cell, headings
            one after another.
        node_col: `T` int32 column offset.
        node_parent: `T` int64 index of each node's parent, ``T`` for a beam's first cell
            (whose parent is the pose's own cell).
        node_beams: `T` float64 number of beams through each node.
        node_start: `G + 1` int64: heading ``g``'s nodes are ``node_start[g]:node_start[g+1]``
            (in both orders).
        half: the window half width that holds every heading's cells.
        pre_row: `T` int32 row offsets of the same nodes in preorder (a node before its
            subtree, each subtree contiguous): a walk that meets a blocking cell jumps past
            everything behind it on the beams through it.
        pre_col: `T` int32 column offsets, in preorder.
        pre_skip: `T` int32: the preorder index just past each node's subtree.
    """

    node_row: np.ndarray
    node_col: np.ndarray
    node_parent: np.ndarray
    node_beams: np.ndarray
    node_start: np.ndarray
    half: int
    pre_row: np.ndarray
    pre_col: np.ndarray
    pre_skip: np.ndarray


@tensor_cache(maxsize=32)
def stencil_tries(
    sensor: RangeSensor, resolution: float, dtype: torch.dtype, headings: tuple[float, ...]
) -> StencilTries:
    """The :class:`StencilTries` of the sensor turned to each of ``headings`` (cached)."""
    rows, cols, parents, beams, node_start, halves = [], [], [], [], [0], []
    pre_rows, pre_cols, skips = [], [], []
    for h in headings:
        st = stencil(turned(sensor, h), resolution, dtype, torch.device("cpu"))
        halves.append(st.half)
        ww = st.width
        index: dict[tuple[tuple[int, int], ...], int] = {}  # prefix -> node, first seen
        count: list[int] = []
        for beam in st.beams.numpy():
            path = tuple((int(v) // ww - st.half, int(v) % ww - st.half) for v in beam
                         if v < ww * ww)  # fmt: skip
            for d in range(1, len(path) + 1):
                node = index.setdefault(path[:d], len(index))
                if node == len(count):
                    count.append(0)
                count[node] += 1
        order = sorted(index, key=len)  # by depth (stable: first seen first)
        slot = {prefix: node_start[-1] + i for i, prefix in enumerate(order)}
        for prefix in order:
            rows.append(prefix[-1][0])
            cols.append(prefix[-1][1])
            parents.append(slot[prefix[:-1]] if len(prefix) > 1 else -1)
            beams.append(count[index[prefix]])
        # preorder (the prefixes sorted: a node before its subtree, each subtree contiguous)
        pre = sorted(index)
        at = {prefix: i for i, prefix in enumerate(pre)}
        size = [1] * len(pre)
        for prefix in reversed(pre):
            if len(prefix) > 1:
                size[at[prefix[:-1]]] += size[at[prefix]]
        for i, prefix in enumerate(pre):
            pre_rows.append(prefix[-1][0])
            pre_cols.append(prefix[-1][1])
            skips.append(node_start[-1] + i + size[i])
        node_start.append(len(rows))
    parent = np.array(parents, dtype=np.int64)
    parent[parent < 0] = len(parent)
    return StencilTries(
        node_row=np.array(rows, dtype=np.int32),
        node_col=np.array(cols, dtype=np.int32),
        node_parent=parent,
        node_beams=np.array(beams, dtype=np.float64),
        node_start=np.array(node_start, dtype=np.int64),
        half=max(halves),
        pre_row=np.array(pre_rows, dtype=np.int32),
        pre_col=np.array(pre_cols, dtype=np.int32),
        pre_skip=np.array(skips, dtype=np.int32),
    )


def heading_groups(heading: torch.Tensor | None) -> tuple[tuple[float, ...], torch.Tensor | None]:
    """The distinct headings of poses, ascending, and each pose's index among them (int64, of
    ``heading``'s shape): one stencil per distinct heading. ``((0.0,), None)`` for poses
    without headings."""
    if heading is None:
        return (0.0,), None
    values, which = torch.unique(heading, return_inverse=True)
    return tuple(values.tolist()), which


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
    values, which = heading_groups(heading)
    if len(values) == 1:
        st = stencil(turned(sensor, values[0]), resolution, dtype, device)
        return st.half, st.local.reshape(1, -1).expand(n, -1), tuple(st.local.shape)
    st = stacked_stencils(sensor, resolution, dtype, device, values)
    per = st.local.reshape(st.local.shape[0], -1)  # Hh x (R S), into each heading's list
    window = torch.gather(st.cells, 1, per)  # Hh x (R S): window indices
    return st.half, window[which], tuple(st.local.shape[1:])


def _repeats(drow: torch.Tensor, dcol: torch.Tensor) -> torch.Tensor:
    """`... x S` bool: the entry repeats the previous one (both crossings of a corner)."""
    same = (drow[..., 1:] == drow[..., :-1]) & (dcol[..., 1:] == dcol[..., :-1])
    return torch.cat((torch.zeros_like(same[..., :1]), same), dim=-1)
