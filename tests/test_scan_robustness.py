"""MapUpdate does not depend on the last bit of a range (issue: scans from other sources).

Ranges for the same beams computed outside the library, by an independent exact traversal in
float64 (entry distances from the boundary coordinates, not the library's closed form), in
float32, and perturbed by a micrometre either way, must put each hit in the cell the beam
enters there: at most 0.1 % of hit cells misplaced.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from reference import beam_dirs, ref_traverse

import torch_explore as te


def exact_scan(occ: np.ndarray, pose, sensor, res, origin):
    """Per beam: the blocking cell (or None) and its entry distance, computed geometrically."""
    h, w = occ.shape
    px, py = pose
    out = []
    for ca, sa in beam_dirs(sensor):
        hit, r = None, sensor.max_range
        prev = None
        for (row, col), _ in ref_traverse(px, py, ca, sa, sensor.max_range, res, origin):
            if prev is not None and 0 <= row < h and 0 <= col < w and occ[row, col]:
                # the entry distance from the boundary crossed: x or y (either at a corner)
                if col != prev[1]:
                    xb = origin[0] + (col if col > prev[1] else col + 1) * res
                    r = (xb - px) / ca
                else:
                    yb = origin[1] + (row if row > prev[0] else row + 1) * res
                    r = (yb - py) / sa
                hit = (row, col)
                break
            prev = (row, col)
        out.append((hit, min(r, sensor.max_range)))
    return out


def misplaced(grid, pose, ranges, sensor, truth) -> tuple[int, int]:
    """(misplaced hits, hits): true blocking cells not observed occupied, or observed free."""
    codes = grid.observe(pose.view(1, 1, 2), ranges.view(1, 1, -1), sensor)[0, 0].numpy()
    hits = {cell for cell, _ in truth if cell is not None}
    wrong = sum(codes[r, c] != te.world.CELL_OCCUPIED for r, c in hits)
    return wrong, len(hits)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_hits_land_in_the_entered_cell(dtype):
    sensor = te.RangeSensor()
    g = torch.Generator().manual_seed(0)
    totals = {"exact": [0, 0], "+1e-6": [0, 0], "-1e-6": [0, 0]}
    for seed in range(4):
        world = (te.maze if seed % 2 else te.unstructured)(seed=seed)
        occ = world.occupied.numpy()
        grid = te.OccupancyGrid.unknown(world.shape, world.resolution, world.origin, dtype=dtype)
        for pose in world.random_free_positions(6, seed=seed, dtype=torch.float64):
            pose = pose + (torch.rand(2, generator=g, dtype=torch.float64) - 0.5) * 0.04
            if not bool(world.is_free(pose)):
                continue
            truth = exact_scan(occ, pose.tolist(), sensor, world.resolution, world.origin)
            r64 = torch.tensor([r for _, r in truth], dtype=torch.float64)
            hit = r64 < sensor.max_range
            for name, r in (("exact", r64), ("+1e-6", r64 + 1e-6 * hit),
                            ("-1e-6", r64 - 1e-6 * hit)):  # fmt: skip
                r = r.clamp(0.0, sensor.max_range).to(dtype)
                wrong, n = misplaced(grid, pose.to(dtype), r, sensor, truth)
                totals[name][0] += wrong
                totals[name][1] += n
    for name, (wrong, n) in totals.items():
        assert n > 1000
        assert wrong <= math.floor(1e-3 * n), f"{name}: {wrong} of {n} hits misplaced"


def test_library_ranges_give_the_same_map_as_before():
    """With the library's own ranges, snapping changes nothing (bit-identical codes)."""
    world = te.maze(seed=1)
    sensor = te.RangeSensor()
    poses = world.random_free_positions(6, seed=3, dtype=torch.float64)
    poses = poses + torch.tensor([0.007, -0.013], dtype=torch.float64)
    poses = poses[world.is_free(poses)]
    ranges = te.cast_rays(world.occupied, poses.unsqueeze(0), sensor, 0.05)[0]
    grid = te.OccupancyGrid.unknown(world.shape, 0.05, dtype=torch.float64)
    from reference import ref_scan_codes

    for p, r in zip(poses, ranges, strict=True):
        codes = grid.observe(p.view(1, 1, 2), r.view(1, 1, -1), sensor)[0, 0].numpy()
        want = ref_scan_codes(world.shape, p.tolist(), r.tolist(), sensor, 0.05, (0.0, 0.0))
        np.testing.assert_array_equal(codes, want)
