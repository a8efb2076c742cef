"""A robot footprint: with ``robot_radius`` every action's cell, and every cell the segment to it
crosses outside the robot's own footprint, keeps that clearance from believed obstacles; the
default (a point robot, the paper's) is unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from reference import ref_traverse

import torch_explore as te


def scanned_belief(seed=0, scans=4):
    world = te.maze(seed=seed)
    sensor = te.RangeSensor()
    grid = world.unknown_grid()
    for s in range(scans):
        p = world.random_free_position(seed=s)
        r = te.cast_rays(world.occupied, p.view(1, 2), sensor, world.resolution)[0]
        grid = grid.integrate_scan(p, r, sensor)
    return world, grid, world.random_free_position(seed=0)


def clear_cells(lo, res, radius):
    """Brute force: no believed-occupied cell (or beyond the map) within ``radius``."""
    h, w = lo.shape
    occ = np.pad(lo > 0, 1 + int(radius / res), constant_values=True)
    e = int(radius / res)
    out = np.zeros((h, w), dtype=bool)
    for r in range(h):
        for c in range(w):
            ok = True
            for i in range(-e, e + 1):
                for j in range(-e, e + 1):
                    if (i * i + j * j) * res * res <= radius * radius + 1e-12 and occ[
                        r + i + e + 1, c + j + e + 1
                    ]:
                        ok = False
            out[r, c] = ok
    return out


def test_clearance_mask_equals_the_brute_force():
    g = torch.Generator().manual_seed(2)
    lo = torch.randn(1, 14, 17, generator=g, dtype=torch.float64) - 0.8
    got = te.decision.clearance_mask(lo, 0.05, 0.12)[0].numpy()
    assert (got == clear_cells(lo[0].numpy(), 0.05, 0.12)).all()


@pytest.mark.parametrize("offset", [0.0, 0.011])
def test_actions_keep_the_clearance_and_are_a_subset_of_the_point_robots(offset):
    _, grid, robot = scanned_belief()
    robot = robot + offset
    sensor = te.RangeSensor()
    point = te.action_space(grid, robot, sensor)
    wide = te.action_space(grid, robot, sensor, robot_radius=0.15)
    assert 0 < int(wide.counts) < int(point.counts)
    lo = grid.logodds.numpy()
    clear = clear_cells(lo, grid.resolution, 0.15)
    cells = wide.cells[wide.mask].tolist()
    assert all(clear[r, c] for r, c in cells)
    assert set(map(tuple, cells)) <= set(map(tuple, point.cells[point.mask].tolist()))
    # the segment to each action crosses only clear cells outside the robot's footprint
    res, (ox, oy) = grid.resolution, grid.origin
    rx, ry = (float(v) for v in robot)
    for (r, c), (x, y) in zip(cells, wide.positions[wide.mask].tolist(), strict=True):
        d = math.hypot(x - rx, y - ry)
        for (row, col), t in ref_traverse(rx, ry, (x - rx) / d, (y - ry) / d, d, res, (ox, oy)):
            cx, cy = ox + (col + 0.5) * res, oy + (row + 0.5) * res
            if t < d and math.hypot(cx - rx, cy - ry) > 0.15:
                assert clear[row, col], (r, c, row, col)


def test_a_trial_with_a_footprint_explores_differently_from_a_point():
    world = te.maze(seed=0)
    start = world.random_free_position(seed=3)
    base = te.ExplorationConfig(strategy="gp", max_steps=40)
    point = te.run_trial(world, start, base, seed=1)
    wide = te.run_trial(world, start, te.ExplorationConfig(strategy="gp", max_steps=40,
                                                           robot_radius=0.12), seed=1)  # fmt: skip
    assert len(wide.steps) > 10 and wide.final_entropy < wide.initial_entropy
    assert [s.action for s in wide.steps] != [s.action for s in point.steps]  # it matters


def test_robot_radius_is_checked():
    with pytest.raises(te.ConfigurationError, match="robot_radius"):
        te.ExplorationConfig(robot_radius=-0.1)
    _, grid, robot = scanned_belief(scans=1)
    with pytest.raises(te.InvalidValueError, match="robot_radius"):
        te.action_space(grid, robot, te.RangeSensor(), robot_radius="wide")


def test_a_frontier_path_leaves_through_the_robots_own_footprint():
    """A robot standing 0.05 m from a wall with a 0.15 m radius: the cells around it lack the
    clearance, yet it stands there already; its path may leave through its own footprint (as
    its action space does) and keeps the clearance beyond it."""
    from scipy import ndimage

    from torch_explore.strategies.frontier import frontier_plan

    lo = np.full((20, 40), -1.0)
    lo[:, 10] = 2.0  # a wall along column 10
    lo[:, 30:] = 0.0  # unknown beyond column 30: the frontier is column 29
    start = (10, 11)
    assert frontier_plan(lo, start, 0.05, 0.15, 1.0) is None  # trapped without its footprint
    path, _, _ = frontier_plan(lo, start, 0.05, 0.15, 1.0, footprint=0.15)
    assert path[0] == start and path[-1][1] == 29
    room = ndimage.distance_transform_edt(lo <= 0) * 0.05
    for r, c in path:
        own = math.hypot(r - start[0], c - start[1]) * 0.05 <= 0.15 + 1e-9
        assert own or room[r, c] >= 0.15, (r, c)


def test_a_frontier_robot_with_a_footprint_leaves_a_tight_start():
    """Trial 6 of the baselines on the unstructured map starts near an obstacle: with a 0.15 m
    radius the frontier robot was exhausted at step 0 before its path could leave its own
    footprint."""
    world = te.unstructured(seed=0)
    start = torch.tensor([2.525, 5.325])
    config = te.ExplorationConfig(strategy="frontier", robot_radius=0.15, max_steps=30)
    result = te.run_trial(world, start, config, seed=6)
    assert len(result.steps) == 30 and result.final_coverage > 2 * result.initial_coverage
