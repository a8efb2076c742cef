from __future__ import annotations

import math

import pytest
import torch
from conftest import random_map
from reference import ref_mi_deterministic, ref_traverse

import torch_explore as te
from torch_explore.decision.sampling import _sobol_points

SENSOR = te.RangeSensor()


def explored_belief(seed, scans=3, h=40, w=40, density=0.08):
    """A belief built by integrating a few real scans of a random world (float64)."""
    occ = random_map(h, w, density, seed)
    occ[18:22, 18:22] = False
    grid = te.OccupancyGrid.unknown((h, w), 0.05, dtype=torch.float64)
    g = torch.Generator().manual_seed(seed)
    robot = te.cell_to_world(torch.tensor([20, 20]), 0.05, (0, 0), torch.float64)
    poses = [robot] + [
        robot + (torch.rand(2, generator=g, dtype=torch.float64) - 0.5) * 0.3
        for _ in range(scans - 1)
    ]
    for p in poses:
        grid = grid.integrate_scan(p, te.cast_rays(occ, p.view(1, 2), SENSOR, 0.05)[0], SENSOR)
    return grid, robot


def ref_action_cells(grid, robot, radius, sensor):
    """Every valid action cell, checked one by one.

    From a robot at a cell centre the segments are traversed in cell units from (0.5, 0.5)
    with directions from the integer offsets (translation invariant: exact corner ties go
    straight into the diagonal cell); from an off-centre robot, in metres from the robot.
    """
    lo = grid.logodds
    h, w = grid.shape
    res = grid.resolution
    rr, rc = (int(v) for v in te.world_to_cell(robot, res, grid.origin))
    gx = (robot[0].item() - grid.origin[0]) / res
    gy = (robot[1].item() - grid.origin[1]) / res
    centred = abs(gx - rc - 0.5) <= 1e-3 and abs(gy - rr - 0.5) <= 1e-3
    out = set()
    for r in range(h):
        for c in range(w):
            if (r, c) == (rr, rc) or float(lo[r, c]) >= 0:
                continue
            cx, cy = (c + 0.5) * res, (r + 0.5) * res
            dist = math.hypot(cx - robot[0].item(), cy - robot[1].item())
            if dist > min(radius, sensor.max_range) + 1e-12:
                continue
            if centred:
                dc, dr = c - rc, r - rr
                d = math.hypot(dc, dr)
                local = ref_traverse(0.5, 0.5, dc / d, dr / d, d, 1.0, (0.0, 0.0))
                cells = [((a + rr, b + rc), t) for (a, b), t in local]
            else:
                ux, uy = (cx - robot[0].item()) / dist, (cy - robot[1].item()) / dist
                cells = ref_traverse(
                    robot[0].item(), robot[1].item(), ux, uy, dist, res, grid.origin
                )
            if all(0 <= a < h and 0 <= b < w and float(lo[a, b]) < 0 for (a, b), _ in cells[1:]):
                out.add((r, c))
    return out


class TestActionSpace:
    @pytest.mark.parametrize("seed", [0, 1, 2])
    def test_matches_reference(self, seed):
        grid, robot = explored_belief(seed)
        space = te.action_space(grid, robot, SENSOR)
        got = {
            tuple(c) for c, m in zip(space.cells.tolist(), space.mask.tolist(), strict=True) if m
        }
        assert got == ref_action_cells(grid, robot, 0.5, SENSOR)
        assert 50 < len(got) <= math.pi * 10.5**2
        # every action: within the radius, believed free, a cell centre
        pos = space.positions[space.mask]
        assert bool(((pos - robot).norm(dim=-1) <= 0.5 + 1e-9).all())
        assert bool(
            (
                grid.probability()[space.cells[space.mask][:, 0], space.cells[space.mask][:, 1]]
                < 0.5
            ).all()
        )
        torch.testing.assert_close(
            te.cell_to_world(space.cells, 0.05, (0, 0), torch.float64), space.positions
        )

    def test_off_centre_robot_matches_reference(self):
        grid, robot = explored_belief(4)
        robot = robot + torch.tensor([0.013, -0.007], dtype=torch.float64)
        space = te.action_space(grid, robot, SENSOR, radius=0.4)
        got = {
            tuple(c) for c, m in zip(space.cells.tolist(), space.mask.tolist(), strict=True) if m
        }
        assert got == ref_action_cells(grid, robot, 0.4, SENSOR)

    def test_translation_invariant_from_cell_centres(self):
        # the same belief around the robot, shifted by whole cells and seen from another
        # origin: the same actions, shifted (exact corner ties do not depend on position)
        grid, robot = explored_belief(5)
        big = torch.zeros(70, 90, dtype=torch.float64)
        big[17:57, 29:69] = grid.logodds
        origin = (-1.3, 2.45)
        shifted = te.OccupancyGrid(big, 0.05, origin)
        robot2 = te.cell_to_world(torch.tensor([20 + 17, 20 + 29]), 0.05, origin, torch.float64)
        a = te.action_space(grid, robot, SENSOR)
        b = te.action_space(shifted, robot2, SENSOR)
        assert torch.equal(a.mask, b.mask)
        assert torch.equal(a.cells + torch.tensor([17, 29]), b.cells)

    def test_batched_equals_stacked(self):
        items = [explored_belief(s) for s in range(3)]
        grid = te.OccupancyGrid(torch.stack([g.logodds for g, _ in items]), 0.05)
        robots = torch.stack([r for _, r in items])
        space = te.action_space(grid, robots, SENSOR)
        for i, (g, r) in enumerate(items):
            one = te.action_space(g, r, SENSOR)
            n = int(one.counts)
            assert int(space.counts[i]) == n
            assert torch.equal(space.cells[i][:n], one.cells[:n])
            assert not bool(space.mask[i][n:].any())

    def test_enclosed_robot_has_an_empty_space(self):
        occ = torch.zeros(20, 20, dtype=torch.bool)
        occ[8:13, 8:13] = True
        occ[9:12, 9:12] = False
        occ[10, 10] = False
        robot = te.cell_to_world(torch.tensor([10, 10]), 0.05, (0, 0), torch.float64)
        grid = te.OccupancyGrid.unknown((20, 20), 0.05, dtype=torch.float64)
        grid = grid.integrate_scan(
            robot, te.cast_rays(occ, robot.view(1, 2), SENSOR, 0.05)[0], SENSOR
        )
        occ2 = occ.clone()
        occ2[9:12, 9:12] = True
        occ2[10, 10] = False  # a robot in a 1-cell hole: no free neighbour
        grid2 = te.OccupancyGrid.unknown((20, 20), 0.05, dtype=torch.float64)
        grid2 = grid2.integrate_scan(
            robot, te.cast_rays(occ2, robot.view(1, 2), SENSOR, 0.05)[0], SENSOR
        )
        space = te.action_space(grid2, robot, SENSOR)
        assert bool(space.empty) and int(space.counts) == 0 and space.positions.shape == (0, 2)
        sample = te.sample_actions(space, 10, seed=0)
        assert (
            bool(sample.exhausted) and int(sample.counts) == 0 and sample.positions.shape == (10, 2)
        )
        assert te.dense_information(grid2, space, SENSOR).shape == (0,)
        assert int(te.action_space(grid, robot, SENSOR).counts) == 8  # the 3 x 3 room

    def test_unknown_start_has_no_action(self):
        grid = te.OccupancyGrid.unknown((20, 20), 0.05)
        assert bool(te.action_space(grid, torch.tensor([0.5, 0.5]), SENSOR).empty)

    def test_bad_input(self):
        grid = te.OccupancyGrid.unknown((20, 20), 0.05)
        with pytest.raises(te.InvalidShapeError):
            te.action_space(grid, torch.zeros(4), SENSOR)
        with pytest.raises(te.OutOfMapError):
            te.action_space(grid, torch.tensor([2.0, 0.5]), SENSOR)
        with pytest.raises(te.InvalidValueError):
            te.action_space(grid, torch.tensor([math.nan, 0.5]), SENSOR)
        with pytest.raises(te.InvalidValueError, match="radius"):
            te.action_space(grid, torch.tensor([0.5, 0.5]), SENSOR, radius=-1)


class TestSobol:
    def test_distinct_inside_reproducible(self):
        grid, robot = explored_belief(0)
        space = te.action_space(grid, robot, SENSOR)
        a = te.sample_actions(space, 20, seed=3)
        b = te.sample_actions(space, 20, seed=3)
        c = te.sample_actions(space, 20, seed=4)
        assert torch.equal(a.index, b.index) and not torch.equal(a.index, c.index)
        assert len(set(a.index.tolist())) == 20 and bool(a.mask.all()) and not bool(a.exhausted)
        assert bool(space.mask[a.index].all())
        torch.testing.assert_close(a.positions, space.positions[a.index])

    def test_spread_over_the_disc(self):
        # Sobol points are low-discrepancy: the samples cover every quadrant around the robot
        grid = te.OccupancyGrid(torch.full((40, 40), -2.0, dtype=torch.float64), 0.05)
        robot = te.cell_to_world(torch.tensor([20, 20]), 0.05, (0, 0), torch.float64)
        sample = te.sample_actions(te.action_space(grid, robot, SENSOR), 16, seed=0)
        d = sample.positions - robot
        quadrants = {(bool(x > 0), bool(y > 0)) for x, y in d.tolist()}
        assert len(quadrants) == 4
        assert float(d.norm(dim=-1).mean()) > 0.25

    @pytest.mark.parametrize("n", [1, 2, 3, 10, 20, 33])
    def test_batched_sobol_equals_one_engine_per_seed(self, n):
        seeds = [*range(40), 2**31 - 5, 123_456_789]
        got = _sobol_points(n, seeds, torch.float64)
        ref = torch.stack(
            [
                torch.quasirandom.SobolEngine(2, scramble=True, seed=s).draw(n, dtype=torch.float64)
                for s in seeds
            ]
        )
        assert torch.equal(got, ref)
        assert torch.equal(_sobol_points(n, seeds[:2], torch.float64), ref[:2])  # engine path

    def test_matches_sequential_greedy_reference(self):
        # many trials, some where two Sobol points snap to the same nearest action (the
        # sequential greedy then decides), some where none do (each takes its nearest)
        items = [explored_belief(s) for s in range(6)]
        grid = te.OccupancyGrid(torch.stack([g.logodds for g, _ in items]), 0.05)
        robots = torch.stack([r for _, r in items])
        space = te.action_space(grid, robots, SENSOR, radius=0.2)
        seeds = list(range(100, 106))
        got = te.sample_actions(space, 20, seeds)
        u = _sobol_points(20, seeds, torch.float64)
        clashes = 0
        for b in range(6):
            valid = [j for j, m in enumerate(space.mask[b].tolist()) if m]
            if len(valid) <= 20:
                continue
            r = 0.2 * u[b, :, 0].sqrt()
            th = 2 * math.pi * u[b, :, 1]
            pts = robots[b] + torch.stack((r * th.cos(), r * th.sin()), -1)
            d2 = ((pts[:, None] - space.positions[b][None]) ** 2).sum(-1)
            nearest = [min(valid, key=lambda j, i=i: (float(d2[i, j]), j)) for i in range(20)]
            clashes += len(set(nearest)) < 20
            free, want = set(valid), []
            for i in range(20):
                j = min(free, key=lambda j, i=i: (float(d2[i, j]), j))
                want.append(j)
                free.remove(j)
            assert got.index[b].tolist() == want
        assert clashes >= 1  # the sequential path was exercised

    def test_exhausted_returns_everything(self):
        grid = te.OccupancyGrid.unknown((20, 20), 0.05, dtype=torch.float64)
        lo = grid.logodds.clone()
        lo[10, 10:14] = -1.0  # robot cell and 3 free cells in a row
        grid = grid.replace(lo)
        robot = te.cell_to_world(torch.tensor([10, 10]), 0.05, (0, 0), torch.float64)
        space = te.action_space(grid, robot, SENSOR)
        assert int(space.counts) == 3
        sample = te.sample_actions(space, 10, seed=0)
        assert bool(sample.exhausted) and int(sample.counts) == 3
        assert sorted(sample.index[sample.mask].tolist()) == [0, 1, 2]

    def test_per_item_seeds(self):
        items = [explored_belief(s) for s in range(2)]
        grid = te.OccupancyGrid(torch.stack([g.logodds for g, _ in items]), 0.05)
        space = te.action_space(grid, torch.stack([r for _, r in items]), SENSOR)
        both = te.sample_actions(space, 10, seed=[5, 6])
        for i, (g, r) in enumerate(items):
            one = te.sample_actions(te.action_space(g, r, SENSOR), 10, seed=5 + i)
            assert torch.equal(both.index[i], one.index)
        with pytest.raises(te.InvalidValueError, match="one seed per batch item"):
            te.sample_actions(space, 10, seed=[1, 2, 3])
        with pytest.raises(te.InvalidValueError):
            te.sample_actions(space, 0, seed=1)


class TestDenseOracle:
    def test_matches_reference_and_predict(self):
        grid, robot = explored_belief(1)
        space = te.action_space(grid, robot, SENSOR)
        dense = te.dense_information(grid, space, SENSOR)
        idx = torch.nonzero(space.mask).squeeze(-1)[::25]
        for i in idx.tolist():
            ref = ref_mi_deterministic(
                grid.logodds.numpy(), space.positions[i].tolist(), SENSOR, 0.05, (0, 0)
            )
            assert float(dense[i]) == pytest.approx(ref, rel=1e-3)
        direct = te.predict_information(grid, space.positions, SENSOR)
        torch.testing.assert_close(dense, torch.where(space.mask, direct, 0.0))
        sample = te.sample_actions(space, 10, seed=0)
        torch.testing.assert_close(
            dense[sample.index], te.predict_information(grid, sample.positions, SENSOR)
        )
