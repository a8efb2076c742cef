"""Cell-centred traversal stencils: the cells every beam from a cell centre enters, in order.

Poses at cell centres all traverse the same cells relative to their own (the traversal of
:func:`~torch_explore.sensing.traversal.traverse_beams` from ``(0.5, 0.5)``), so one stencil per
sensor heading, computed once and cached, serves every such pose: the predicted MI, the true
scans of the lockstep simulation and the action space read a window of the map through it.
"""

from __future__ import annotations

import functools
import heapq
import itertools
import math
from dataclasses import dataclass

import numpy as np
import torch

from torch_explore._caching import normal_mode, tensor_cache
from torch_explore.exceptions import InvalidValueError
from torch_explore.sensing.model import RangeSensor, turned
from torch_explore.sensing.traversal import traverse_beams

__all__ = [
    "STENCIL_WINDOW_CELLS",
    "Stencil",
    "StencilTries",
    "beam_order",
    "beam_windows",
    "heading_groups",
    "stacked_stencils",
    "stencil",
    "stencil_tries",
]


#: The most cells of a cell-centred stencil's window (``(2 half + 1)^2``): a beam fan of
#: 200 m at 5 cm. A pose's MI reads a window of this size per map it needs, so the limit
#: bounds memory before anything is allocated.
STENCIL_WINDOW_CELLS = 1 << 26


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
    visited, drow, dcol = visited[:, :s], drow[:, :s], dcol[:, :s]
    half = int(torch.maximum(drow.abs(), dcol.abs())[visited].max()) if s else 0
    ww = 2 * half + 1
    if ww * ww > STENCIL_WINDOW_CELLS:
        raise InvalidValueError(
            f"max_range / resolution = {sensor.max_range / resolution:g} cells makes a "
            f"cell-centred window of {ww} x {ww} cells, more than STENCIL_WINDOW_CELLS = "
            f"{STENCIL_WINDOW_CELLS} (a usable range of at most "
            f"{(math.isqrt(STENCIL_WINDOW_CELLS) - 1) / 2 * resolution:g} m at "
            f"{resolution:g} m cells): lower max_range (the usable range) or coarsen the grid"
        )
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
    """The cached stencils of some headings for the fused kernels: as tries of their beams
    (the expected model's MI) and as lists of their cells with the beams through each (the
    deterministic model's MI and the true scans).

    Trie: each heading's beams, from their first cell past the pose's own (slot 1) on, with
    shared prefixes merged: a node is a beam prefix. The nodes are listed by depth (a node
    after its parent, and the nodes of one depth independent of each other, which lets the
    CPU overlap them), so walking them in order follows every beam while visiting a shared
    prefix once. Cells: each distinct cell once (1,328 for the paper's sensor against 5,328
    trie nodes), in an order every beam follows, and for each 64-beam word the cells its
    beams enter with their bits: a walk keeps a word's beams still going in one register.

    Attributes:
        node_row: `T` int32 row offset (from the pose's cell) of each node's cell, headings
            one after another.
        node_col: `T` int32 column offset.
        node_parent: `T` int64 index of each node's parent, ``T`` for a beam's first cell
            (whose parent is the pose's own cell).
        node_beams: `T` float64 number of beams through each node.
        node_start: `G + 1` int64: heading ``g``'s nodes are ``node_start[g]:node_start[g+1]``.
        half: the window half width that holds every heading's cells.
        cell_row: `C` int32 row offsets of the distinct cells the beams enter (the pose's own
            cell not among them), each heading's in an order that every beam follows (a
            cell after every cell before it on any beam: :func:`beam_order`), headings one
            after another.
        cell_col: `C` int32 column offsets, in the same order.
        cell_start: `G + 1` int64: heading ``g``'s cells are ``cell_start[g]:cell_start[g+1]``.
        word_cell: `E` int32: the cells (indices into ``cell_row``) that the beams of each
            64-bit word of beams enter (beam ``r`` is bit ``r % 64`` of word ``r // 64``),
            word by word, each word's in beam order.
        word_mask: `E` uint64: the bits of the word's beams through each of those cells.
        word_reset: `E` uint64: all ones at the first entry of each word, 0 elsewhere (the
            walk ORs it in: the word's beams all start going, without a branch).
        word_start: `G + 1` int64: heading ``g``'s entries are
            ``word_start[g]:word_start[g + 1]``.
        cell_pair: `C x 2` int32: each cell's first and last entry (the same one for a cell
            whose beams lie in one word).
        extra_cell: `X` int32: the cells with entries between their first and last (beams
            in three words or more: next to the pose), one row per such entry...
        extra_entry: `X` int32: ...and that entry.
        extra_start: `G + 1` int64: heading ``g``'s rows are
            ``extra_start[g]:extra_start[g + 1]``.
        word_window: `E` int32: each entry's cell as a flat index into the ``(2 half + 1)^2``
            window centred on the pose's cell (the true scans' window of the map).
    """

    node_row: np.ndarray
    node_col: np.ndarray
    node_parent: np.ndarray
    node_beams: np.ndarray
    node_start: np.ndarray
    half: int
    cell_row: np.ndarray
    cell_col: np.ndarray
    cell_start: np.ndarray
    word_cell: np.ndarray
    word_mask: np.ndarray
    word_reset: np.ndarray
    word_start: np.ndarray
    cell_pair: np.ndarray
    extra_cell: np.ndarray
    extra_entry: np.ndarray
    extra_start: np.ndarray
    word_window: np.ndarray

    @property
    def beam_arrays(self) -> tuple:
        """The cells in beam order with their beams' words, then ``half``: the arguments of
        the kernels' deterministic walks (``stencil_mi``, ``true_scans``), in their order."""
        return (self.cell_row, self.cell_col, self.cell_start, self.word_cell, self.word_mask,
                self.word_reset, self.word_start, self.cell_pair, self.extra_cell,
                self.extra_entry, self.extra_start, self.half)  # fmt: skip

    @property
    def mi_arrays(self) -> tuple:
        """The MI kernel's arguments from the tries, in its order: the trie by depth (the
        expected model), then :attr:`beam_arrays`."""
        return (self.node_row, self.node_col, self.node_parent, self.node_beams,
                self.node_start, *self.beam_arrays)  # fmt: skip


def beam_order(paths: list[tuple[tuple[int, int], ...]]) -> list[tuple[int, int]]:
    """The distinct cells of ``paths`` (each a beam's cells, in order) in an order that every
    path follows: a cell comes after every cell before it on any path (a topological order
    of the cells under "precedes on some beam", ties by first appearance).

    Such an order exists for the stencils' beams, which start at the centre of the pose's
    cell (offset ``(0, 0)``): a straight beam moves away from that centre on each axis, so
    every step along it raises ``|row| + |col|`` of the offset by 1 (an edge) or 2 (a
    corner), and "precedes on some beam" has no cycle.

    Raises:
        InvalidValueError: the paths meet some cells in opposite orders (no such order).
    """
    first: dict[tuple[int, int], int] = {}
    for path in paths:
        for cell in path:
            first.setdefault(cell, len(first))
    after: list[set[int]] = [set() for _ in first]
    before = [0] * len(first)
    for path in paths:
        for a, b in itertools.pairwise(path):
            i, j = first[a], first[b]
            if j not in after[i]:
                after[i].add(j)
                before[j] += 1
    ready = [i for i in range(len(first)) if before[i] == 0]
    heapq.heapify(ready)
    order = []
    while ready:
        i = heapq.heappop(ready)
        order.append(i)
        for j in after[i]:
            before[j] -= 1
            if before[j] == 0:
                heapq.heappush(ready, j)
    if len(order) != len(first):
        raise InvalidValueError(
            f"the beams meet {len(first) - len(order)} cells in opposite orders: no order of "
            "the cells follows every beam"
        )
    cells = list(first)
    return [cells[i] for i in order]


@tensor_cache(maxsize=64)
def _heading_tries(
    sensor: RangeSensor, resolution: float, dtype: torch.dtype, heading: float
) -> dict[str, np.ndarray | int]:
    """One heading's part of :func:`stencil_tries`, with indices local to it (its nodes,
    cells and word entries counted from 0; a root node's parent -1), built once per heading
    (the Python walk over every beam cell: ~0.7 s at 10 m and 10 cm cells)."""
    st = stencil(turned(sensor, heading), resolution, dtype, torch.device("cpu"))
    ww = st.width
    index: dict[tuple[tuple[int, int], ...], int] = {}  # prefix -> node, first seen
    count: list[int] = []
    paths = [tuple((int(v) // ww - st.half, int(v) % ww - st.half) for v in beam
                   if v < ww * ww) for beam in st.beams.numpy()]  # fmt: skip
    through: dict[tuple[int, int], int] = {}  # cell -> the beams through it, as bits
    for r, path in enumerate(paths):
        for cell in path:
            through[cell] = through.get(cell, 0) | (1 << r)
    # per word of beams: the entries (cell, the word's bits through it)
    per_word: list[list[tuple[int, int]]] = [[] for _ in range(-(-len(paths) // 64))]
    cell_rows, cell_cols = [], []
    for cell in beam_order(paths):
        bits = through[cell]
        for k, entry in enumerate(per_word):
            if (bits >> (64 * k)) & (2**64 - 1):
                entry.append((len(cell_rows), (bits >> (64 * k)) & (2**64 - 1)))
        cell_rows.append(cell[0])
        cell_cols.append(cell[1])
    for path in paths:
        for d in range(1, len(path) + 1):
            node = index.setdefault(path[:d], len(index))
            if node == len(count):
                count.append(0)
            count[node] += 1
    order = sorted(index, key=len)  # by depth (stable: first seen first)
    slot = {prefix: i for i, prefix in enumerate(order)}
    rows = [prefix[-1][0] for prefix in order]
    cols = [prefix[-1][1] for prefix in order]
    parents = [slot[prefix[:-1]] if len(prefix) > 1 else -1 for prefix in order]
    beams = [count[index[prefix]] for prefix in order]
    flat: list[tuple[int, int]] = []
    resets: list[int] = []
    for entry in per_word:
        resets.extend([2**64 - 1] + [0] * (len(entry) - 1) if entry else [])
        flat.extend(entry)
    of_cell: list[list[int]] = [[] for _ in cell_rows]  # each cell's entries
    for e, (c, _) in enumerate(flat):
        of_cell[c].append(e)
    extra = [(c, e) for c in range(len(cell_rows)) for e in of_cell[c][1:-1]]
    return {
        "node_row": np.array(rows, dtype=np.int32),
        "node_col": np.array(cols, dtype=np.int32),
        "node_parent": np.array(parents, dtype=np.int64),
        "node_beams": np.array(beams, dtype=np.float64),
        "half": st.half,
        "cell_row": np.array(cell_rows, dtype=np.int32),
        "cell_col": np.array(cell_cols, dtype=np.int32),
        "word_cell": np.array([c for c, _ in flat], dtype=np.int32),
        "word_mask": np.array([m for _, m in flat], dtype=np.uint64),
        "word_reset": np.array(resets, dtype=np.uint64),
        "cell_pair": np.array([(e[0], e[-1]) for e in of_cell], dtype=np.int32).reshape(-1, 2),
        "extra_cell": np.array([c for c, _ in extra], dtype=np.int32),
        "extra_entry": np.array([e for _, e in extra], dtype=np.int32),
    }


@tensor_cache(maxsize=32)
def stencil_tries(
    sensor: RangeSensor, resolution: float, dtype: torch.dtype, headings: tuple[float, ...]
) -> StencilTries:
    """The :class:`StencilTries` of the sensor turned to each of ``headings`` (cached): each
    heading's part built once (:func:`_heading_tries`), the parts of any set of headings
    assembled with their offsets (a decision's sampled headings vary from call to call)."""
    parts = [_heading_tries(sensor, resolution, dtype, float(h)) for h in headings]

    def starts(key: str) -> np.ndarray:
        return np.cumsum([0] + [len(p[key]) for p in parts], dtype=np.int64)

    node_start, cell_start = starts("node_row"), starts("cell_row")
    word_start, extra_start = starts("word_cell"), starts("extra_cell")

    def joined(key: str, shift: np.ndarray | None = None) -> np.ndarray:
        arrays = [p[key] if shift is None else p[key] + np.asarray(shift[g], p[key].dtype)
                  for g, p in enumerate(parts)]  # fmt: skip
        return np.concatenate(arrays)

    parent = np.concatenate([np.where(p["node_parent"] < 0, -1, p["node_parent"] + node_start[g])
                             for g, p in enumerate(parts)])  # fmt: skip
    parent[parent < 0] = len(parent)
    cell_row, cell_col = joined("cell_row"), joined("cell_col")
    word_cell = joined("word_cell", cell_start)
    half = max(p["half"] for p in parts)
    ww = 2 * half + 1
    window = ((cell_row[word_cell].astype(np.int64) + half) * ww + cell_col[word_cell]
              + half).astype(np.int32)  # fmt: skip
    pairs = np.concatenate([p["cell_pair"] + np.int32(word_start[g])
                            for g, p in enumerate(parts)]).reshape(-1, 2)  # fmt: skip
    return StencilTries(
        node_row=joined("node_row"),
        node_col=joined("node_col"),
        node_parent=parent,
        node_beams=joined("node_beams"),
        node_start=node_start,
        half=half,
        cell_row=cell_row,
        cell_col=cell_col,
        cell_start=cell_start,
        word_cell=word_cell,
        word_mask=joined("word_mask"),
        word_reset=joined("word_reset"),
        word_start=word_start,
        cell_pair=pairs,
        extra_cell=joined("extra_cell", cell_start),
        extra_entry=joined("extra_entry", word_start),
        extra_start=extra_start,
        word_window=window,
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
