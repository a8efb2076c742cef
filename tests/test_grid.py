from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import random_map, random_poses
from hypothesis import given
from hypothesis import strategies as st
from reference import ref_entropy_bits, ref_integrate, ref_scan_codes

import torch_explore as te


def random_belief(h, w, seed, batch=()):
    g = torch.Generator().manual_seed(seed)
    lo = torch.randn(*batch, h, w, generator=g, dtype=torch.float64) * 1.5
    known = torch.rand(*batch, h, w, generator=g) < 0.5
    return torch.where(known, lo, torch.zeros_like(lo))


class TestGridBasics:
    @given(h=st.integers(1, 40), w=st.integers(1, 40), batch=st.integers(0, 3))
    def test_unknown_grid_has_one_bit_per_cell(self, h, w, batch):
        shape = (batch, h, w) if batch else (h, w)
        grid = te.OccupancyGrid.unknown(shape, resolution=0.1)
        ent = grid.entropy()
        assert ent.shape == shape[:-2]
        assert torch.allclose(ent, torch.full_like(ent, float(h * w)))

    def test_entropy_matches_reference(self):
        lo = random_belief(7, 9, 0)
        lo[0, 0], lo[0, 1] = 40.0, -60.0  # nearly certain cells stay finite
        grid = te.OccupancyGrid(lo)
        assert float(grid.entropy()) == pytest.approx(ref_entropy_bits(lo.numpy()), rel=1e-12)
        assert torch.allclose(grid.probability(), torch.sigmoid(lo))
        assert float(te.binary_entropy(torch.tensor(math.inf))) == 0.0

    def test_world_cell_round_trip(self):
        grid = te.OccupancyGrid.unknown(
            (20, 30), resolution=0.05, origin=(-1.0, 2.0), dtype=torch.float64
        )
        cells = torch.stack(torch.meshgrid(torch.arange(20), torch.arange(30), indexing="ij"), -1)
        centres = grid.cell_to_world(cells)
        assert torch.equal(grid.world_to_cell(centres), cells)
        # cell (row 0, col 0) covers x in [-1, -0.95), y in [2, 2.05)
        assert torch.equal(grid.world_to_cell(torch.tensor([-1.0, 2.0])), torch.tensor([0, 0]))
        assert torch.equal(grid.world_to_cell(torch.tensor([-0.951, 2.049])), torch.tensor([0, 0]))
        assert torch.equal(grid.world_to_cell(torch.tensor([-0.9499, 2.11])), torch.tensor([2, 1]))
        assert grid.extent == pytest.approx((-1.0, 0.5, 2.0, 3.0))
        assert bool(grid.contains(torch.tensor([0.49, 2.99])))
        assert not bool(grid.contains(torch.tensor([0.5, 2.5])))

    def test_batch_indexing(self):
        grid = te.OccupancyGrid(random_belief(5, 6, 1, (3,)))
        assert torch.equal(grid[1].logodds, grid.logodds[1])
        with pytest.raises(te.InvalidValueError):
            grid[1, 2]

    @pytest.mark.parametrize(
        ("args", "err"),
        [
            ((torch.zeros(4),), te.InvalidShapeError),
            ((torch.zeros(4, 4, dtype=torch.long),), te.InvalidDtypeError),
            ((torch.full((4, 4), float("nan")),), te.InvalidValueError),
            ((torch.zeros(4, 4), 0.0), te.InvalidValueError),
            ((torch.zeros(4, 4), -0.05), te.InvalidValueError),
            ((torch.zeros(4, 4), 0.05, (0.0, math.nan)), te.InvalidValueError),
            ((torch.zeros(4, 4), 0.05, (0.0,)), te.InvalidValueError),
        ],
    )
    def test_bad_construction(self, args, err):
        with pytest.raises(err):
            te.OccupancyGrid(*args)


class TestIntegrateScan:
    @pytest.mark.parametrize("seed", [0, 1, 2, 3])
    def test_matches_reference(self, seed):
        h, w, res, origin = 30, 34, 0.05, (0.2, 0.1)
        occ = random_map(h, w, 0.1, seed)
        sensor = te.RangeSensor(num_beams=180, max_range=0.8)
        pose = random_poses(1, h, w, res, seed + 100, origin)[0]
        ranges = te.cast_rays(occ, pose.view(1, 2), sensor, res, origin)[0]
        lo = random_belief(h, w, seed + 5)
        new = te.OccupancyGrid(lo, res, origin).integrate_scan(pose, ranges, sensor)
        ref = ref_integrate(lo.numpy(), pose.tolist(), ranges.tolist(), sensor, res, origin)
        np.testing.assert_allclose(new.logodds.numpy(), ref, atol=1e-12)

    def test_matches_reference_for_external_ranges(self):
        # ranges that are not crossing distances (as from a real scanner)
        h, w, res = 24, 24, 0.05
        sensor = te.RangeSensor(num_beams=90, max_range=0.6)
        g = torch.Generator().manual_seed(11)
        pose = torch.tensor([0.61, 0.57], dtype=torch.float64)
        ranges = torch.rand(90, generator=g, dtype=torch.float64) * 0.6
        ranges[::7] = 0.6
        grid = te.OccupancyGrid.unknown((h, w), res, dtype=torch.float64)
        new = grid.integrate_scan(pose, ranges, sensor)
        ref = ref_integrate(np.zeros((h, w)), pose.tolist(), ranges.tolist(), sensor, res, (0, 0))
        np.testing.assert_allclose(new.logodds.numpy(), ref, atol=1e-12)

    def test_once_per_scan_occupied_wins_and_clamps(self):
        sensor = te.RangeSensor(num_beams=360, max_range=1.0)
        occ = torch.zeros(40, 40, dtype=torch.bool)
        occ[:, 30] = True
        pose = torch.tensor([1.0, 1.0], dtype=torch.float64)
        ranges = te.cast_rays(occ, pose.view(1, 2), sensor, 0.05)[0]
        grid = te.OccupancyGrid.unknown((40, 40), 0.05, dtype=torch.float64)
        new = grid.integrate_scan(pose, ranges, sensor)
        vals = set(np.round(new.logodds.numpy().ravel(), 9).tolist())
        # every updated cell moved by exactly one hit or one miss, never by several
        assert vals <= {0.0, round(sensor.logodds_hit, 9), round(sensor.logodds_miss, 9)}
        assert new.logodds[20, 30] == pytest.approx(sensor.logodds_hit)  # wall straight ahead
        assert new.logodds[20, 25] == pytest.approx(sensor.logodds_miss)
        # many scans saturate at the clamps
        for _ in range(30):
            new = new.integrate_scan(pose, ranges, sensor)
        assert new.logodds.max() == pytest.approx(sensor.logodds_max)
        assert new.logodds.min() == pytest.approx(sensor.logodds_min)
        assert torch.equal(grid.logodds, torch.zeros(40, 40, dtype=torch.float64))  # unchanged

    def test_batched_equals_stacked(self):
        h, w, res = 28, 28, 0.05
        sensor = te.RangeSensor(num_beams=120)
        maps = torch.stack([random_map(h, w, 0.1, s) for s in range(4)])
        poses = torch.cat([random_poses(1, h, w, res, 40 + s) for s in range(4)])
        ranges = te.cast_rays(maps, poses.unsqueeze(1), sensor, res).squeeze(1)
        lo = random_belief(h, w, 9, (4,))
        batched = te.OccupancyGrid(lo, res).integrate_scan(poses, ranges, sensor)
        stacked = torch.stack(
            [
                te.OccupancyGrid(lo[i], res).integrate_scan(poses[i], ranges[i], sensor).logodds
                for i in range(4)
            ]
        )
        assert torch.equal(batched.logodds, stacked)

    @given(seed=st.integers(0, 100_000), density=st.floats(0.02, 0.3), steps=st.integers(1, 5))
    def test_entropy_never_rises_in_a_static_world(self, seed, density, steps):
        h, w, res = 24, 24, 0.05
        occ = random_map(h, w, density, seed)
        sensor = te.RangeSensor(num_beams=90, max_range=0.7)
        grid = te.OccupancyGrid.unknown((h, w), res, dtype=torch.float64)
        poses = random_poses(steps, h, w, res, seed + 1)
        ent = float(grid.entropy())
        for p in poses:
            ranges = te.cast_rays(occ, p.view(1, 2), sensor, res)[0]
            grid = grid.integrate_scan(p, ranges, sensor)
            new = float(grid.entropy())
            assert new <= ent + 1e-9
            ent = new

    def test_observe_codes_match_reference(self):
        h, w, res = 20, 20, 0.05
        occ = random_map(h, w, 0.15, 5)
        sensor = te.RangeSensor(num_beams=60, max_range=0.5)
        poses = random_poses(3, h, w, res, 6)
        ranges = te.cast_rays(occ, poses, sensor, res)
        codes = te.OccupancyGrid.unknown((h, w), res).observe(poses, ranges, sensor)
        assert codes.shape == (3, h, w)
        for i in range(3):
            ref = ref_scan_codes((h, w), poses[i].tolist(), ranges[i].tolist(), sensor, res, (0, 0))
            np.testing.assert_array_equal(codes[i].numpy(), ref)

    @pytest.mark.parametrize(
        ("pose", "ranges", "err"),
        [
            (torch.zeros(4), torch.zeros(360), te.InvalidShapeError),
            (torch.zeros(2, 2), torch.zeros(2, 360), te.InvalidShapeError),
            (torch.tensor([0.1, 0.1]), torch.zeros(180), te.InvalidShapeError),
            (torch.tensor([0.1, 0.1]), torch.full((360,), -0.1), te.InvalidValueError),
            (torch.tensor([math.nan, 0.1]), torch.zeros(360), te.InvalidValueError),
            (torch.tensor([5.0, 0.1]), torch.zeros(360), te.OutOfMapError),
        ],
    )
    def test_bad_input_raises(self, pose, ranges, err):
        grid = te.OccupancyGrid.unknown((10, 10), 0.05)
        with pytest.raises(err):
            grid.integrate_scan(pose, ranges, te.RangeSensor())


def test_windowed_integration_equals_whole_map_integration():
    from torch_explore.simulation.scans import observe_true_scans

    s = te.RangeSensor()
    b, h, w, origin = 5, 40, 50, (0.2, -0.1)
    occ = torch.stack([random_map(h, w, 0.1, i) for i in range(b)])
    g = torch.Generator().manual_seed(0)
    cells = torch.stack(
        (torch.randint(h, (b,), generator=g), torch.randint(w, (b,), generator=g)), -1
    )
    cells[0] = torch.tensor([0, 0])  # windows that stick out of the map
    cells[1] = torch.tensor([h - 1, 3])
    poses = te.cell_to_world(cells, 0.05, origin, torch.float64)
    lo = torch.randn(b, h, w, generator=g, dtype=torch.float64) * 0.5
    ranges = te.cast_rays(occ, poses.unsqueeze(1), s, 0.05, origin).squeeze(1)
    ref = te.OccupancyGrid(lo, 0.05, origin).integrate_scan(poses, ranges, s)
    windowed = lo.clone()
    ids = torch.arange(b)
    drop = observe_true_scans(windowed, occ, ids, ids, poses, s, 0.05, origin,
                              float64_entropy=True)  # fmt: skip
    assert torch.equal(windowed, ref.logodds)
    expected = te.OccupancyGrid(lo, 0.05, origin).entropy() - ref.entropy()
    torch.testing.assert_close(drop, expected, rtol=1e-9, atol=1e-9)


class TestRos:
    """``OccupancyGrid.from_ros`` / ``to_ros``: nav_msgs/OccupancyGrid-style data."""

    def message(self):
        """A hand-made 3 x 4 message: row 0 at the origin (no flip), -1 unknown, percent."""
        return [
            -1, 0, 0, 100,   # row 0 (y in [oy, oy + res))
            -1, 0, 30, 100,  # row 1
            -1, -1, 65, 90,  # row 2
        ]  # fmt: skip

    def test_hand_made_message(self):
        g = te.OccupancyGrid.from_ros(self.message(), 4, 3, 0.1, (-1.0, 2.0, 0.0), clamp=None)
        assert g.shape == (3, 4) and g.resolution == 0.1 and g.origin == (-1.0, 2.0)
        p = g.probability()
        assert float(p[0, 3]) == 1.0 and float(p[0, 1]) == 0.0  # certain without clamps
        assert float(p[1, 2]) == pytest.approx(0.3) and float(p[2, 3]) == pytest.approx(0.9)
        assert float(g.logodds[0, 0]) == 0.0 and float(g.logodds[2, 1]) == 0.0  # unknown
        # row 0 is at the origin: the world point just above the origin is cell (0, 0)
        assert g.world_to_cell(torch.tensor([-0.95, 2.05])).tolist() == [0, 0]
        assert g.world_to_cell(torch.tensor([-0.65, 2.25])).tolist() == [2, 3]

    def test_round_trip(self):
        msg = self.message()
        g = te.OccupancyGrid.from_ros(msg, 4, 3, 0.1, (-1.0, 2.0), clamp=None)
        back = g.to_ros()
        assert back.data.dtype == torch.int8 and back.data.tolist() == msg
        assert (back.width, back.height, back.resolution, back.origin) == (4, 3, 0.1, (-1.0, 2.0))
        again = te.OccupancyGrid.from_ros(back.data, back.width, back.height, back.resolution,
                                          back.origin, clamp=None)  # fmt: skip
        assert torch.equal(again.logodds, g.logodds)
        # every percent survives the round trip (50 is the unknown belief, read back as -1)
        every = list(range(101))
        out = te.OccupancyGrid.from_ros(every, 101, 1, 0.05, clamp=None).to_ros().data.tolist()
        assert out == [-1 if v == 50 else v for v in every]

    def test_default_clamps_to_the_sensor_model(self):
        sensor = te.RangeSensor()
        g = te.OccupancyGrid.from_ros(self.message(), 4, 3, 0.1)
        assert float(g.logodds.max()) == pytest.approx(sensor.logodds_max, rel=1e-6)
        assert float(g.logodds.min()) == pytest.approx(sensor.logodds_min, rel=1e-6)
        assert g.to_ros().data.tolist()[3] == 97

    def test_a_scan_updates_a_ros_map_like_an_own_belief(self):
        world = te.maze(seed=0)
        sensor = te.RangeSensor()
        h, w = world.shape
        unknown = te.OccupancyGrid.from_ros([-1] * (h * w), w, h, 0.05)
        assert torch.equal(unknown.logodds, world.unknown_grid().logodds)
        pose = world.random_free_position(seed=0)
        ranges = te.cast_rays(world.occupied, pose.view(1, 2), sensor, 0.05)[0]
        a = unknown.integrate_scan(pose, ranges, sensor)
        b = world.unknown_grid().integrate_scan(pose, ranges, sensor)
        assert torch.equal(a.logodds, b.logodds)

    @pytest.mark.parametrize(
        ("kwargs", "error", "match"),
        [
            ({"data": [0] * 11}, te.InvalidShapeError, "height \\* width"),
            ({"data": [0] * 11 + [101]}, te.InvalidValueError, "0..100"),
            ({"data": [0] * 11 + [-2]}, te.InvalidValueError, "0..100"),
            ({"width": 0}, te.InvalidValueError, "width"),
            ({"origin": (0.0, 0.0, 0.5)}, te.InvalidValueError, "rotated"),
            ({"origin": (0.0,)}, te.InvalidValueError, "origin"),
            ({"clamp": (0.6, 0.9)}, te.InvalidValueError, "clamp"),
            ({"resolution": -1.0}, te.InvalidValueError, "resolution"),
            ({"data": [0.5] * 12}, te.InvalidValueError, "integers"),
            ({"data": ["a"] * 12}, te.InvalidValueError, "integers"),
        ],
    )
    def test_bad_messages(self, kwargs, error, match):
        args = {"data": [0] * 12, "width": 4, "height": 3, "resolution": 0.1,
                "origin": (0.0, 0.0)} | kwargs  # fmt: skip
        with pytest.raises(error, match=match):
            te.OccupancyGrid.from_ros(**args)

    def test_to_ros_needs_one_grid(self):
        with pytest.raises(te.InvalidShapeError, match="unbatched"):
            te.OccupancyGrid.unknown((2, 3, 4)).to_ros()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("heading", ["none", "each", "shared"])
def test_a_scan_integrated_in_its_window_equals_the_whole_map(monkeypatch, dtype, heading):
    """``integrate_scan`` in the window of the beams' reach alone (the path for maps much
    larger than the reach) gives the whole-map update bit for bit: both dtypes, headings each
    their own or shared, a batch and its items, a pose by the map's corner, REP 117 readings,
    a limited field of view, min_range and a max_reading past the range."""
    from torch_explore.world import grid as grid_module

    g = torch.Generator().manual_seed(11)
    h, w, res, origin = 60, 70, 0.05, (0.3, -0.2)
    sensors = (te.RangeSensor(num_beams=64, max_range=0.8, min_range=0.05),
               te.RangeSensor(num_beams=45, fov=math.pi / 2, max_range=0.6),
               te.RangeSensor(num_beams=30, max_range=0.5, max_reading=2.0))  # fmt: skip
    for sensor in sensors:
        lo = (torch.rand(3, h, w, generator=g, dtype=torch.float64) * 4 - 2).to(dtype)
        u = torch.rand(3, 2, generator=g, dtype=torch.float64)
        xy = torch.stack([origin[0] + u[:, 0] * w * res, origin[1] + u[:, 1] * h * res], -1)
        xy[0] = torch.tensor([origin[0] + 0.01, origin[1] + 0.02])  # by the corner
        theta = torch.rand(3, 1, generator=g, dtype=torch.float64) * 6
        shared = torch.cat([xy, theta[:1].expand(3, 1)], -1)
        poses = {"none": xy, "each": torch.cat([xy, theta], -1), "shared": shared}[heading]
        poses = poses.to(dtype)
        r = torch.rand(3, sensor.num_beams, generator=g, dtype=torch.float64) * 1.2
        r[0, 3], r[1, 4], r[2, 5] = math.inf, math.nan, -math.inf
        r = r.to(dtype)
        for grid, p, ranges in [(te.OccupancyGrid(lo, res, origin), poses, r)] + [
            (te.OccupancyGrid(lo[i], res, origin), poses[i], r[i]) for i in range(3)
        ]:
            monkeypatch.setattr(grid_module, "SCAN_WINDOW_SHARE", 0.0)  # the whole map
            whole = grid.integrate_scan(p, ranges, sensor).logodds
            monkeypatch.setattr(grid_module, "SCAN_WINDOW_SHARE", 1e9)  # the window
            window = grid.integrate_scan(p, ranges, sensor).logodds
            assert torch.equal(whole, window)
            assert not torch.equal(whole, grid.logodds)
