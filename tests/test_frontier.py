"""Frontier exploration: the search against a slow reference on small grids, the fallback, and
the coverage metric."""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import pytest
import torch

import torch_explore as te
from torch_explore.strategies.frontier import frontier_plan


def ref_plan(lo, start, res, clearance, gain):
    """Plain loops: frontier cells, their 8-connected groups, Dijkstra over passable cells
    (steps of 1 and sqrt 2, as a geometric grid path), and the lowest-cost frontier."""
    h, w = lo.shape
    free, unknown, occ = lo < 0, lo == 0, lo > 0
    front = set()
    for r in range(h):
        for c in range(w):
            if (
                free[r, c]
                and (r, c) != start
                and any(
                    0 <= r + dr < h and 0 <= c + dc < w and unknown[r + dr, c + dc]
                    for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
                )
            ):
                front.add((r, c))
    if not front:
        return None
    occ_cells = [(r, c) for r in range(h) for c in range(w) if occ[r, c]]

    def room(r, c):  # distance to the nearest occupied cell, as the EDT of ~occupied gives
        if not occ_cells:
            return math.inf
        return min(math.hypot(r - a, c - b) for a, b in occ_cells) * res

    passable = {(r, c) for r in range(h) for c in range(w)
                if free[r, c] and room(r, c) >= clearance} | {start}  # fmt: skip
    dist = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if d > dist[(r, c)]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                n = (r + dr, c + dc)
                if (dr or dc) and n in passable:
                    nd = d + math.hypot(dr, dc)
                    if nd < dist.get(n, math.inf):
                        dist[n] = nd
                        heapq.heappush(heap, (nd, n))
    groups, seen = [], set()
    for cell in sorted(front):
        if cell in seen:
            continue
        stack, group = [cell], []
        seen.add(cell)
        while stack:
            r, c = stack.pop()
            group.append((r, c))
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    n = (r + dr, c + dc)
                    if n in front and n not in seen:
                        seen.add(n)
                        stack.append(n)
        groups.append(group)
    best = None
    for group in groups:
        reach = [dist[g] for g in group if g in dist]
        if not reach:
            continue
        cost = min(reach) * res - gain * len(group) * res
        if best is None or cost < best[0] - 1e-12:
            best = (cost, len(group), min(reach))
    return best


def random_belief(seed, h=14, w=17):
    g = np.random.default_rng(seed)
    lo = np.zeros((h, w))
    seen = g.random((h, w)) < 0.6
    occ = g.random((h, w)) < 0.15
    lo[seen & ~occ] = -0.4
    lo[seen & occ] = 0.85
    start = (h // 2, w // 2)
    lo[start] = -0.4
    return lo, start


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("clearance", [0.0, 0.06])
def test_frontier_search_equals_the_reference(seed, clearance):
    lo, start = random_belief(seed)
    got = frontier_plan(lo, start, 0.05, clearance, 1.0)
    want = ref_plan(lo, start, 0.05, clearance, 1.0)
    if want is None:
        assert got is None
        return
    path, cost, size = got
    assert cost == pytest.approx(want[0], abs=1e-9) and size == want[1]
    assert path[0] == start
    goal = path[-1]
    assert lo[goal] < 0  # a free frontier cell
    length = sum(math.hypot(a[0] - b[0], a[1] - b[1]) for a, b in itertools.pairwise(path))
    assert length == pytest.approx(want[2], abs=1e-9)  # a shortest path to it


def test_no_frontier_means_done():
    lo = np.full((6, 6), -0.4)  # everything seen free
    assert frontier_plan(lo, (2, 2), 0.05, 0.0, 1.0) is None
    world = te.maze(seed=0)
    sensor = te.RangeSensor()
    known = te.OccupancyGrid(torch.where(world.occupied, sensor.logodds_max,
                                         sensor.logodds_min).float(), 0.05)  # fmt: skip
    planner = te.Planner(te.ExplorationConfig(strategy="frontier"), seed=0)
    pose = world.random_free_position(seed=0)
    d = planner.decide(known, pose)
    assert bool(d.exhausted) and not bool(d.backtracked)


def test_frontier_waypoints_travel_at_most_the_action_radius():
    world = te.maze(seed=0)
    start = world.random_free_position(seed=2)
    config = te.ExplorationConfig(strategy="frontier", max_steps=60)
    res = te.run_trial(world, start, config, seed=0)
    poses = [start.tolist()] + [list(s.action) for s in res.steps]
    hops = [math.dist(a, b) for a, b in itertools.pairwise(poses)]
    assert max(hops) <= config.action_radius + 1e-6
    assert all(s.frontier and not s.backtrack for s in res.steps)
    assert res.final_coverage > res.initial_coverage
    # batched equals stacked
    starts = world.random_free_positions(2, seed=4)
    both = te.run_trials([world] * 2, starts, config, [0, 1])
    for i in range(2):
        alone = te.run_trial(world, starts[i], config, seed=i)
        assert [s.action for s in alone.steps] == [s.action for s in both[i].steps]


def test_frontier_fallback_replaces_backtracking():
    world = te.maze(seed=0)
    start = world.random_free_position(seed=0)
    config = te.ExplorationConfig(strategy="gp", samples=10, max_steps=200, fallback="frontier")
    res = te.run_trial(world, start, config, seed=0)
    assert not any(s.backtrack for s in res.steps)
    assert any(s.frontier for s in res.steps)
    plain = te.run_trial(world, start, te.ExplorationConfig(strategy="gp", samples=10,
                                                            max_steps=200), seed=0)  # fmt: skip
    k = next(i for i, s in enumerate(plain.steps) if s.backtrack)
    # identical up to the first time nothing was informative
    assert [s.action for s in res.steps[:k]] == [s.action for s in plain.steps[:k]]
    with pytest.raises(te.ConfigurationError, match="fallback"):
        te.ExplorationConfig(fallback="teleport")


def test_coverage_is_counted_incrementally_right():
    world = te.unstructured(seed=1)
    start = world.random_free_position(seed=1)
    res = te.run_trial(world, start, te.ExplorationConfig(strategy="da", max_steps=40), seed=0)
    obs = te.simulation.observable_cells(world, start)
    known = (res.belief.abs() >= te.simulation.KNOWN_LOGODDS) & obs
    assert res.final_coverage == pytest.approx(float(known.sum()) / float(obs.sum()), abs=1e-12)
    cov = res.coverages()
    assert all(b >= a for a, b in itertools.pairwise(cov))  # a static world: never less known
    assert res.scans == 41 and res.decisions == 40


def full_grid_search(lo, start, res, clearance, footprint=0.0, blocked=None):
    """The search as it was before the crop and the dilation: scipy's EDT of the whole grid and
    scikit-image's MCP on the whole grid."""
    from scipy import ndimage
    from skimage.graph import MCP_Geometric

    free, occupied = lo < 0, lo > 0
    passable = free & (ndimage.distance_transform_edt(~occupied) * res >= clearance)
    if footprint > 0:
        rows, cols = np.ogrid[: lo.shape[0], : lo.shape[1]]
        passable |= free & (((rows - start[0]) ** 2 + (cols - start[1]) ** 2) * res**2
                            <= footprint**2 + 1e-12)  # fmt: skip
    if blocked is not None:
        passable &= ~blocked
    passable[start] = True
    mcp = MCP_Geometric(np.where(passable, 1.0, np.inf), fully_connected=True)
    dist, _ = mcp.find_costs([start])
    return dist, mcp


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("res", [0.05, 0.1, 0.03])
def test_near_obstacles_equals_the_distance_transform(seed, res):
    from scipy import ndimage

    from torch_explore.strategies.frontier import near_obstacles

    g = np.random.default_rng(seed)
    occupied = g.random((23, 31)) < [0.0, 0.01, 0.1, 0.4][seed % 4]
    edt = ndimage.distance_transform_edt(~occupied) * res
    for clearance in (0.0, 0.05, 0.1, 0.15, 0.1414, 2 * res, 0.37):
        np.testing.assert_array_equal(near_obstacles(occupied, res, clearance), edt < clearance)


@pytest.mark.parametrize("seed", range(16))
def test_the_cropped_search_equals_the_whole_grid_search(seed):
    """Distances bit for bit, and the same path to every reachable cell, with the free space in
    a part of a larger grid (the crop matters), footprints and blocked cells."""
    from torch_explore.strategies.frontier import travel_distances

    g = np.random.default_rng(seed)
    lo = np.zeros((40, 48))
    r0, c0 = g.integers(0, 20), g.integers(0, 24)
    sub = lo[r0 : r0 + 16, c0 : c0 + 20]
    seen = g.random(sub.shape) < 0.8
    occ = g.random(sub.shape) < 0.12
    sub[seen & ~occ], sub[seen & occ] = -0.4, 0.85
    start = (r0 + 8, c0 + 10)
    lo[start] = -0.4
    footprint = [0.0, 0.12][seed % 2]
    blocked = None
    if seed % 3 == 0:
        blocked = np.zeros(lo.shape, dtype=bool)
        blocked[start[0] + 2, start[1] - 1 : start[1] + 2] = True
    clearance = [0.0, 0.06, 0.1][seed % 3]
    dist, search = travel_distances(lo, start, 0.05, clearance, footprint, blocked)
    want, mcp = full_grid_search(lo, start, 0.05, clearance, footprint, blocked)
    np.testing.assert_array_equal(dist, want)
    for goal in zip(*np.nonzero(np.isfinite(want)), strict=True):
        assert search.traceback(goal) == [tuple(int(v) for v in p) for p in mcp.traceback(goal)]
