"""Sensing: the range sensor and its inverse model, exact grid traversal, stencils and casting.

The bottom of the library's layers: nothing here imports the world, the models or anything
above them. Modules:

* :mod:`~torch_explore.sensing.model`: :class:`RangeSensor` (beams, range, field of view, the
  inverse sensor model), turning it to a heading, grouping poses by heading;
* :mod:`~torch_explore.sensing.traversal`: exact batched grid traversal of beams and segments;
* :mod:`~torch_explore.sensing.stencils`: the cell-centred traversal stencils;
* :mod:`~torch_explore.sensing.laserscan`: real robots' scans, REP 117's readings;
* :mod:`~torch_explore.sensing.bounds`: the in-map checks of positions;
* :mod:`~torch_explore.sensing.casting`: dense exact ray casting, :func:`cast_rays`;
* :mod:`~torch_explore.sensing.raycaster`: :class:`RayCaster`, casting on clearance tables;
* :mod:`~torch_explore.sensing.scanner`: :class:`MapScanner`, the choice between the two.
"""

from torch_explore.sensing.bounds import check_coordinates_in_map, check_poses_in_map
from torch_explore.sensing.casting import (
    RAY_CHUNK_ELEMENTS,
    cast_rays,
    cast_rays_unchecked,
    ranges_from_blocked,
)
from torch_explore.sensing.laserscan import LaserScan, check_ranges, prepare_ranges
from torch_explore.sensing.model import RangeSensor, by_heading, turned
from torch_explore.sensing.raycaster import CLEARANCE_SHAPES, RayCaster, clearance_tables
from torch_explore.sensing.scanner import SCAN_CASTER_POSES, MapScanner
from torch_explore.sensing.stencils import (
    Stencil,
    StencilTries,
    beam_windows,
    stacked_stencils,
    stencil,
    stencil_tries,
)
from torch_explore.sensing.traversal import (
    CENTRE_TOLERANCE,
    RANGE_SNAP_CELLS,
    BeamTraversal,
    centred_offset,
    endpoint_offsets,
    snap_ranges,
    traverse_beams,
    traverse_grid,
    traverse_segments,
)

__all__ = [
    "CENTRE_TOLERANCE",
    "CLEARANCE_SHAPES",
    "RANGE_SNAP_CELLS",
    "RAY_CHUNK_ELEMENTS",
    "SCAN_CASTER_POSES",
    "BeamTraversal",
    "LaserScan",
    "MapScanner",
    "RangeSensor",
    "RayCaster",
    "Stencil",
    "StencilTries",
    "beam_windows",
    "by_heading",
    "cast_rays",
    "cast_rays_unchecked",
    "centred_offset",
    "check_ranges",
    "check_coordinates_in_map",
    "check_poses_in_map",
    "clearance_tables",
    "endpoint_offsets",
    "prepare_ranges",
    "ranges_from_blocked",
    "snap_ranges",
    "stacked_stencils",
    "stencil",
    "stencil_tries",
    "traverse_beams",
    "traverse_grid",
    "traverse_segments",
    "turned",
]
