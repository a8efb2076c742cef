"""The choice of caster for true scans of fixed maps: dense casting or the clearance tables.

:func:`~torch_explore.sensing.casting.cast_rays` and
:class:`~torch_explore.sensing.raycaster.RayCaster` return identical ranges; which one is
faster depends on how many poses a call holds. :class:`MapScanner` makes that choice in one
place, for the lockstep simulation, the environments and anything else that scans fixed
ground-truth maps many times.
"""

from __future__ import annotations

import torch

from torch_explore.exceptions import ConfigurationError
from torch_explore.fused.scans import marches
from torch_explore.sensing.casting import cast_rays_unchecked
from torch_explore.sensing.model import RangeSensor, by_heading
from torch_explore.sensing.raycaster import RayCaster

__all__ = ["SCAN_CASTER_POSES", "MapScanner"]

#: Below this many poses per call the scans use ``cast_rays`` (fewer, larger tensor ops than
#: the caster's lockstep jumps); measured crossover on the maze: ~16 poses.
SCAN_CASTER_POSES = 16


class MapScanner:
    """True scans of a batch of fixed maps, by the faster of the two exact casters.

    One :class:`~torch_explore.sensing.raycaster.RayCaster` holds each map once, built at the
    first call with at least :data:`SCAN_CASTER_POSES` poses (its tables cost ~1 s per
    2000 x 2000 map; runs that scan few poses at a time never build it); smaller calls (on the
    eager path: the fused caster is faster at any size once built), and sensors reaching
    beyond its tables, use ``cast_rays`` (both give identical ranges).

    Args:
        occupied: `Bm x H x W` bool maps (True where a cell blocks beams).
        sensor: the range sensor.
        resolution: cell size in metres.
        origin: world ``(x, y)`` of the maps' outer corner.
    """

    def __init__(
        self,
        occupied: torch.Tensor,
        sensor: RangeSensor,
        resolution: float,
        origin: tuple[float, float],
    ) -> None:
        self.occupied = occupied
        self.sensor = sensor
        self.resolution, self.origin = resolution, origin
        self._caster: list[RayCaster | None] = []  # [] until built, [None] if it cannot be

    def __call__(self, maps: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
        """`n x R` ranges of one scan per pose (no checks).

        Args:
            maps: `n` int64 index of the map (into ``occupied``) each pose scans.
            poses: `n x 2` positions in metres inside the maps, or `n x 3` poses
                ``(x, y, theta)`` (the beams turned with the heading).
        """
        sensor, res, origin = self.sensor, self.resolution, self.origin
        if poses.shape[0] >= SCAN_CASTER_POSES and not self._caster:
            try:
                self._caster.append(RayCaster(self.occupied, sensor, res, origin))
            except ConfigurationError:
                self._caster.append(None)
        p = poses.unsqueeze(1)  # n x 1 x 2, or n x 1 x 3 with headings (the beams turned)
        caster = self._caster[0] if self._caster else None
        # once built, the fused caster beats cast_rays at any size (85 us against 0.9 ms for
        # one maze pose); the eager one only from SCAN_CASTER_POSES poses
        small = poses.shape[0] < SCAN_CASTER_POSES and not marches(poses)
        if caster is None or small:
            one = self.occupied[maps]

            def cast(q: torch.Tensor, s: RangeSensor) -> torch.Tensor:
                return cast_rays_unchecked(one, q, s, res, origin)

            return by_heading(p, sensor, cast)[:, 0]
        return by_heading(p, sensor, lambda q, s: caster.cast_unchecked(q, maps, s))[:, 0]
