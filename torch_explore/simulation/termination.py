"""When a trial is done: the entropy threshold over the cells a robot can observe, and coverage.

The entropy threshold means the same on every map: with ``H_0`` the entropy of the unknown map
and ``H_known`` the entropy the map has when every observable cell (every free cell reachable
from the start, and every obstacle cell next to one) is known as well as the clamped sensor
model allows, the threshold is ``H_0 - entropy_fraction * (H_0 - H_known)``: the default 0.9
asks for 90 % of the attainable reduction. (Measured on the maze with the GP strategy: 88 %
after 200 steps, 91 % after 300, 98.5 % after 600 and no more afterwards, as cells seen only
from afar never saturate.)
"""

from __future__ import annotations

import numpy as np
import torch
from scipy import ndimage

from torch_explore.sensing.model import RangeSensor
from torch_explore.world.grid import binary_entropy, world_to_cell
from torch_explore.world.maps import GridMap

__all__ = [
    "KNOWN_LOGODDS",
    "component_cells",
    "entropy_threshold",
    "free_components",
    "observable_cells",
]


#: A cell has left the unknown band once ``|logodds| >= KNOWN_LOGODDS`` (occupancy outside
#: (0.45, 0.55)): one observation moves a cell by -0.405 (free) or +0.847 (occupied) with the
#: default sensor model, so a cell observed once counts. Coverage is the share of a trial's
#: observable cells (:func:`observable_cells`) that have left it.
KNOWN_LOGODDS = 0.2


def observable_cells(world: GridMap, start: torch.Tensor) -> torch.Tensor:
    """`H x W` bool: free cells 4-connected to the start's cell, and obstacle cells next to one
    (8-neighbourhood): what a robot exploring from ``start`` can ever see."""
    world.check_free("start", start)
    labels = free_components(world)
    row, col = (int(v) for v in world_to_cell(start, world.resolution, world.origin))
    return component_cells(world, labels, int(labels[row, col]))


def free_components(world: GridMap) -> np.ndarray:
    """`H x W` int labels of the 4-connected free components (0 on obstacles)."""
    free = world.free.cpu().numpy()
    labels, _ = ndimage.label(free, structure=ndimage.generate_binary_structure(2, 1))
    return labels


def component_cells(world: GridMap, labels: np.ndarray, label: int) -> torch.Tensor:
    """:func:`observable_cells` of any start in free component ``label`` of ``labels``."""
    free = world.free.cpu().numpy()
    reach = labels == label
    near = ndimage.binary_dilation(reach, structure=np.ones((3, 3), dtype=bool))
    seen = reach | (near & ~free)
    return torch.from_numpy(seen)


def entropy_threshold(
    world: GridMap,
    start: torch.Tensor,
    sensor: RangeSensor,
    fraction: float = 0.9,
    seen: torch.Tensor | None = None,
) -> float:
    """The map entropy, in bits, at which a trial from ``start`` on ``world`` is done.

    ``H_0 - fraction * (H_0 - H_known)``, with ``H_0`` the entropy of the unknown map and
    ``H_known`` that of the map whose observable cells are all known as well as the sensor
    model allows (free cells at ``clamp_min``, obstacle cells at ``clamp_max``): ``fraction``
    of the attainable entropy reduction. ``seen`` is :func:`observable_cells` if the caller has
    it already.
    """
    seen = observable_cells(world, start) if seen is None else seen
    occ = world.occupied.cpu()
    h0 = float(seen.numel())
    ends = torch.tensor([sensor.logodds_min, sensor.logodds_max], dtype=torch.float64)
    h_free, h_occ = (float(v) for v in binary_entropy(ends))
    n_free = int((seen & ~occ).sum())
    n_occ = int((seen & occ).sum())
    h_known = h0 - n_free * (1.0 - h_free) - n_occ * (1.0 - h_occ)
    return h0 - fraction * (h0 - h_known)
