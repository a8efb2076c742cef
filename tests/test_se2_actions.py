"""The action space over (x, y, theta) (issue 16): each cell of C_action, and the robot's own
cell, with each heading; 3-D Sobol sampling snapped to distinct (cell, heading) pairs; the
dense oracle over the pairs."""

from __future__ import annotations

import math

import pytest
import torch

import torch_explore as te

SENSOR = te.RangeSensor(num_beams=90, fov=math.pi / 2)


def explored(seed: int = 0):
    world = te.maze(seed=seed)
    start = world.random_free_position(seed=seed)
    grid = world.unknown_grid()
    full = te.RangeSensor()
    ranges = te.cast_rays(world.occupied, start.view(1, 2), full, 0.05)[0]
    return grid.integrate_scan(start, ranges, full), start


@pytest.mark.parametrize("k", [1, 4, 8])
def test_every_cell_with_every_heading(k):
    grid, start = explored()
    plain = te.action_space(grid, start, SENSOR)
    space = te.action_space(grid, start, SENSOR, headings=k)
    if k == 1:
        assert space.positions.shape[-1] == 2 and torch.equal(space.positions, plain.positions)
        return
    assert space.headings == k and space.positions.shape[-1] == 3
    real = space.positions[space.mask]
    cells = {tuple(c) for c in plain.cells[plain.mask].tolist()}
    own = tuple(te.world_to_cell(start, 0.05, (0.0, 0.0)).tolist())
    want = {(c, h) for c in cells for h in range(k)} | {(own, h) for h in range(1, k)}
    got = {(tuple(c), round(float(t) * k / (2 * math.pi)))
           for c, t in zip(space.cells[space.mask].tolist(), real[:, 2], strict=True)}  # fmt: skip
    assert got == want and int(space.counts) == len(want)
    values = te.heading_values(k)
    assert set(real[:, 2].double().tolist()) <= set(values.float().double().tolist())
    centres = te.cell_to_world(space.cells, 0.05, (0.0, 0.0), real.dtype)
    assert torch.equal(space.positions[..., :2][space.mask], centres[space.mask])


def test_robot_heading_excludes_staying_and_batches_equal_stacked():
    grid, start = explored()
    pose = torch.cat((start, torch.tensor([math.pi / 2])))
    space = te.action_space(grid, pose, SENSOR, headings=4)
    own = te.world_to_cell(start, 0.05, (0.0, 0.0))
    at_own = (space.cells == own).all(dim=-1) & space.mask
    turns = sorted(space.positions[at_own][:, 2].tolist())
    assert turns == pytest.approx([0.0, math.pi, 1.5 * math.pi])
    g2, s2 = explored(1)
    both = te.OccupancyGrid(torch.stack((grid.logodds, g2.logodds)), 0.05)
    poses = torch.stack((pose, torch.cat((s2, torch.tensor([0.0])))))
    batch = te.action_space(both, poses, SENSOR, headings=4)
    for i, (g, p) in enumerate(((grid, pose), (g2, poses[1]))):
        one = te.action_space(g, p, SENSOR, headings=4)
        c = int(one.counts)
        assert torch.equal(batch.positions[i, :c], one.positions[:c])
        assert int(batch.counts[i]) == c


def test_sobol_samples_are_distinct_pairs_and_seeded():
    grid, start = explored()
    space = te.action_space(grid, start, SENSOR, headings=8)
    a = te.sample_actions(space, 20, seed=3)
    b = te.sample_actions(space, 20, seed=3)
    c = te.sample_actions(space, 20, seed=4)
    assert torch.equal(a.positions, b.positions) and not torch.equal(a.positions, c.positions)
    assert a.positions.shape == (20, 3) and bool(a.mask.all())
    assert len(set(a.index.tolist())) == 20  # distinct (cell, heading) pairs
    assert torch.equal(a.positions, space.positions[a.index])
    headings = {round(float(t) * 8 / (2 * math.pi)) % 8 for t in a.positions[:, 2]}
    assert len(headings) >= 6  # 20 points spread over the 8 headings
    # each sample takes its own Sobol heading while a free cell at it is left
    u = torch.quasirandom.SobolEngine(3, scramble=True, seed=3).draw(20, dtype=torch.float64)
    want = torch.round(u[:, 2] * 8).long() % 8
    have = torch.round(a.positions[:, 2].double() * 8 / (2 * math.pi)).long() % 8
    assert torch.equal(want, have)


def test_small_spaces_are_exhausted_and_dense_oracle_is_exact():
    occ = torch.ones(20, 20, dtype=torch.bool)
    occ[8:11, 8:11] = False  # a 3 x 3 room
    world = te.GridMap(occ, 0.05, (0.0, 0.0), "room")
    start = te.cell_to_world(torch.tensor([9, 9]), 0.05)
    full = te.RangeSensor()
    grid = world.unknown_grid().integrate_scan(
        start, te.cast_rays(world.occupied, start.view(1, 2), full, 0.05)[0], full
    )
    space = te.action_space(grid, start, SENSOR, headings=4)
    assert int(space.counts) == 9 * 4 - 1
    sample = te.sample_actions(space, 50, seed=0)
    assert bool(sample.exhausted) and int(sample.counts) == 35
    dense = te.dense_information(grid, space, SENSOR)
    each = torch.stack([te.predict_information(grid, p.view(1, 3), SENSOR)[0]
                        for p in space.positions])  # fmt: skip
    torch.testing.assert_close(dense, each, rtol=1e-5, atol=1e-4)
    assert len({round(float(v), 3) for v in dense}) > 4  # the heading matters with 90 degrees


def test_bad_headings():
    grid, start = explored()
    for bad in (0, 2.5, True):
        with pytest.raises(te.InvalidValueError, match="headings"):
            te.action_space(grid, start, SENSOR, headings=bad)
