"""Windows of a map around cells, clamped to the map: the one gather every local computation
reads the map through.

The decision step's crops, the action space's line-of-sight window, the true scans'
stencil window and the environments' observation crops all read a rectangle of cells around
each of a batch of cells. :func:`cell_windows` computes the flat indices of such windows once,
clamped to the map (past its border the edge cells are repeated, so every index is valid) with
the mask of the cells that really lie inside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = ["CellWindows", "cell_windows"]


@dataclass(frozen=True, eq=False)
class CellWindows:
    """The flat indices of `n` windows of `Hw x Ww` cells into an `H x W` map.

    Attributes:
        index: `n x Hw x Ww` int64 flat index ``row * W + col`` of each window cell, clamped
            to the map (edge cells repeated past its border).
        inside: `n x Hw x Ww` bool, the window cell lies inside the map.
        rows_inside: `n x Hw` bool, the window's row lies inside the map.
        cols_inside: `n x Ww` bool, the window's column lies inside the map.
        cells: ``H * W``, the cells of one map (the stride between maps of a batch).
    """

    index: torch.Tensor
    inside: torch.Tensor
    rows_inside: torch.Tensor
    cols_inside: torch.Tensor
    cells: int

    def within_map(self) -> bool:
        """Every window lies wholly inside the map (no index was clamped)."""
        return bool(self.rows_inside.all()) and bool(self.cols_inside.all())

    def batch_index(self, maps: torch.Tensor) -> torch.Tensor:
        """`n x (Hw Ww)` flat indices into a `B x H x W` batch of maps, window ``i`` in map
        ``maps[i]`` (`n` int64), for :func:`torch.take` and in-place writes."""
        return maps.view(-1, 1) * self.cells + self.index.view(self.index.shape[0], -1)

    def gather(self, maps: torch.Tensor) -> torch.Tensor:
        """`n x (Hw Ww)` the windows' cells of `n x H x W` maps (window ``i`` of map ``i``)."""
        n = self.index.shape[0]
        return torch.gather(maps.reshape(n, -1), 1, self.index.view(n, -1))


def cell_windows(
    rows: torch.Tensor,
    cols: torch.Tensor,
    row_offsets: torch.Tensor,
    col_offsets: torch.Tensor,
    shape: tuple[int, int],
) -> CellWindows:
    """Windows of cells at offsets from cells, clamped to an `H x W` map.

    Args:
        rows: `n x 1` int64 rows of the cells the windows are placed by.
        cols: `n x 1` int64 columns of those cells.
        row_offsets: `Hw` int64 row offsets of the window's cells from ``rows`` (for a window
            centred on the cell, ``-k .. k``).
        col_offsets: `Ww` int64 column offsets from ``cols``.
        shape: ``(H, W)`` of the map.

    Returns:
        The :class:`CellWindows`.
    """
    h, w = shape
    r, c = rows + row_offsets, cols + col_offsets  # n x Hw, n x Ww
    r_in, c_in = r.clamp(0, h - 1), c.clamp(0, w - 1)
    r_ok, c_ok = r_in == r, c_in == c
    inside = r_ok.unsqueeze(2) & c_ok.unsqueeze(1)
    index = r_in.unsqueeze(2) * w + c_in.unsqueeze(1)
    return CellWindows(index, inside, r_ok, c_ok, h * w)
