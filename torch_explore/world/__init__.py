"""The world: occupancy grids (beliefs) and ground-truth maps, their generators and loaders.

* :mod:`~torch_explore.world.grid`: :class:`OccupancyGrid` (log-odds, entropy eq. 1,
  MapUpdate, ``nav_msgs/OccupancyGrid`` conversion), the world <-> cell transforms and the
  test of points against per-robot cell masks (``cells_set``);
* :mod:`~torch_explore.world.maps`: :class:`GridMap` ground truths, the paper's generated maps,
  the packaged floor plans, ROS map_server and image loaders;
* :mod:`~torch_explore.world.windows`: the clamped window gather around cells that every
  local computation reads the map through;
* :mod:`~torch_explore.world.scans`: scans of occupancy maps from cell centres, integrated in
  their stencils' windows (the simulation's true scans, a team's predicted ones).
"""

from torch_explore.world.grid import (
    CELL_FREE,
    CELL_OCCUPIED,
    OccupancyGrid,
    RosOccupancyGrid,
    binary_entropy,
    cell_to_world,
    cells_set,
    world_to_cell,
)
from torch_explore.world.maps import (
    BUILTIN_MAPS,
    FLOOR_PLANS,
    GridMap,
    floor_plan,
    load_image_map,
    load_map,
    load_ros_belief,
    load_ros_map,
    maze,
    save_ros_map,
    unstructured,
)
from torch_explore.world.scans import ScanWindows, centred_scans
from torch_explore.world.windows import CellWindows, cell_windows

__all__ = [
    "BUILTIN_MAPS",
    "CELL_FREE",
    "CELL_OCCUPIED",
    "FLOOR_PLANS",
    "CellWindows",
    "GridMap",
    "OccupancyGrid",
    "RosOccupancyGrid",
    "ScanWindows",
    "binary_entropy",
    "cell_to_world",
    "cell_windows",
    "cells_set",
    "centred_scans",
    "floor_plan",
    "load_image_map",
    "load_map",
    "load_ros_belief",
    "load_ros_map",
    "maze",
    "save_ros_map",
    "unstructured",
    "world_to_cell",
]
