"""RayCaster: exact ray marching on clearance tables, equal to cast_rays bit for bit."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
from conftest import random_map, random_poses
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import ref_cast

import torch_explore as te
from torch_explore.sensing.raycaster import (
    CLEARANCE_SHAPES,
    _beam_constants,
    _select_columns,
    clearance_tables,
)


def brute_clearance(blocked: np.ndarray, cap: int) -> np.ndarray:
    """`T x H x W` table values (1 + E, 0 at blocked cells), rectangle by rectangle."""
    h, w = blocked.shape
    out = np.zeros((4 * len(CLEARANCE_SHAPES), h, w), dtype=np.int64)

    def free(r, c):
        return not (0 <= r < h and 0 <= c < w) or not blocked[r, c]

    for (s, (aspect, x_major)), q in itertools.product(enumerate(CLEARANCE_SHAPES), range(4)):
        sx, sy = (-1 if q & 1 else 1), (-1 if q & 2 else 1)
        cap_e = -(-cap // aspect)
        for r, c in itertools.product(range(h), range(w)):
            if blocked[r, c]:
                continue
            e = 0
            while e < cap_e:
                nxt = e + 1
                cols, rows = (aspect * nxt, nxt) if x_major else (nxt, aspect * nxt)
                if not all(free(r + sy * i, c + sx * j) for i in range(rows) for j in range(cols)):
                    break
                e = nxt
            out[4 * s + q, r, c] = e + 1
    return out


class TestClearanceTables:
    @pytest.mark.parametrize("seed", [0, 1])
    def test_matches_brute_force(self, seed):
        occ = random_map(13, 17, 0.12, seed)
        cap = 6
        got = clearance_tables(occ, cap)
        assert got.shape == (4 * len(CLEARANCE_SHAPES), 13, 17) and got.dtype == torch.uint8
        np.testing.assert_array_equal(got.numpy(), brute_clearance(occ.numpy(), cap))

    def test_batched_equals_stacked(self):
        maps = torch.stack([random_map(9, 11, 0.2, s) for s in range(3)])
        batched = clearance_tables(maps.view(3, 1, 9, 11), 5)
        for i in range(3):
            assert torch.equal(batched[i, 0], clearance_tables(maps[i], 5))

    def test_zero_exactly_at_blocked_cells(self):
        occ = random_map(20, 20, 0.3, 3)
        t = clearance_tables(occ, 8)
        assert torch.equal(t == 0, occ.expand_as(t))

    def test_bad_cap(self):
        with pytest.raises(ValueError, match="cap"):
            clearance_tables(torch.zeros(3, 3, dtype=torch.bool), 0)


class TestRayCaster:
    @pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
    @pytest.mark.parametrize("seed", [0, 1, 2])
    def test_equals_cast_rays_on_random_maps(self, seed, dtype):
        h, w, res, origin = 50, 64, 0.05, (0.3, -0.2)
        occ = random_map(h, w, (0.02, 0.08, 0.25)[seed], seed)
        poses = random_poses(40, h, w, res, seed + 10, origin).to(dtype)
        sensor = te.RangeSensor()
        caster = te.RayCaster(occ, sensor, res, origin)
        got = caster.cast(poses)
        assert got.dtype == dtype and got.shape == (40, 360)
        assert torch.equal(got, te.cast_rays(occ, poses, sensor, res, origin))

    @pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
    def test_cell_centres_equal_cast_rays(self, dtype):
        # centred poses meet exact grid corners on the diagonals; both casters use the
        # shared-stencil convention
        occ = random_map(40, 40, 0.1, 5)
        g = torch.Generator().manual_seed(6)
        cells = torch.randint(0, 40, (30, 2), generator=g).to(torch.float64)
        poses = ((cells + 0.5) * 0.05).to(dtype)
        sensor = te.RangeSensor()
        got = te.RayCaster(occ, sensor, 0.05).cast(poses)
        assert torch.equal(got, te.cast_rays(occ, poses, sensor, 0.05))

    def test_matches_slow_reference(self):
        h, w, res = 30, 36, 0.05
        occ = random_map(h, w, 0.1, 8)
        poses = random_poses(6, h, w, res, 9)
        sensor = te.RangeSensor(num_beams=90)
        got = te.RayCaster(occ, sensor, res).cast(poses)
        ref = np.array([ref_cast(occ.numpy(), p.tolist(), sensor, res, (0, 0)) for p in poses])
        np.testing.assert_allclose(got.numpy(), ref, atol=1e-9, rtol=0)

    @pytest.mark.parametrize(
        ("num_beams", "max_range", "res"), [(37, 0.7, 0.1), (360, 2.0, 0.05), (8, 0.3, 0.02)]
    )
    def test_other_sensors_and_resolutions(self, num_beams, max_range, res):
        occ = random_map(60, 50, 0.06, 11)
        poses = random_poses(25, 60, 50, res, 12)
        sensor = te.RangeSensor(num_beams=num_beams, max_range=max_range)
        got = te.RayCaster(occ, sensor, res).cast(poses)
        assert torch.equal(got, te.cast_rays(occ, poses, sensor, res))

    def test_open_map_and_pose_in_obstacle(self):
        sensor = te.RangeSensor()
        empty = torch.zeros(30, 30, dtype=torch.bool)
        r = te.RayCaster(empty, sensor, 0.05).cast(torch.tensor([[0.76, 0.74]]))
        assert torch.all(r == 1.0)  # nothing blocks; beams leave the map
        occ = empty.clone()
        occ[4, 4] = True
        assert torch.all(te.RayCaster(occ, sensor, 0.05).cast(torch.tensor([[0.225, 0.21]])) == 0)

    def test_batched_maps_equal_stacked_and_broadcast(self):
        maps = torch.stack([random_map(30, 30, 0.1, s) for s in range(3)])
        poses = torch.stack([random_poses(5, 30, 30, 0.05, 20 + s) for s in range(3)])
        sensor = te.RangeSensor(num_beams=120)
        caster = te.RayCaster(maps, sensor, 0.05)
        batched = caster.cast(poses)
        stacked = torch.stack(
            [te.RayCaster(maps[i], sensor, 0.05).cast(poses[i]) for i in range(3)]
        )
        assert torch.equal(batched, stacked)
        assert torch.equal(batched, te.cast_rays(maps, poses, sensor, 0.05))
        one = te.RayCaster(maps[0], sensor, 0.05).cast(poses)  # one map, three pose sets
        assert torch.equal(one[2], te.cast_rays(maps[0], poses[2], sensor, 0.05))
        two = caster.cast(poses.view(1, 3, 5, 2).expand(2, 3, 5, 2))  # a 2-D batch
        assert torch.equal(two[1], batched)

    def test_chunking_and_compaction_do_not_change_results(self, monkeypatch):
        occ = random_map(40, 40, 0.05, 4)
        poses = random_poses(30, 40, 40, 0.05, 5)
        sensor = te.RangeSensor()
        caster = te.RayCaster(occ, sensor, 0.05)
        full = caster.cast(poses)
        monkeypatch.setattr("torch_explore.sensing.raycaster.CAST_CHUNK_RAYS", 1)
        monkeypatch.setattr("torch_explore.sensing.raycaster.COMPACT", 1)  # whenever a beam stops
        assert torch.equal(caster.cast(poses), full)
        monkeypatch.setattr("torch_explore.sensing.raycaster.COMPACT", 10**9)  # never
        assert torch.equal(caster.cast(poses), full)

    @pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
    @pytest.mark.parametrize("density", [0.0, 0.002, 0.01, 0.03])
    def test_sparse_maps_where_most_sectors_are_answered_at_once(self, density, dtype):
        # open space: most (pose, sector) rows are settled from the pose's cell, the rest are
        # marched; rectangles that just reach max_range are the critical case
        h, w, res = 90, 110, 0.05
        occ = random_map(h, w, density, 21)
        poses = random_poses(60, h, w, res, 22).to(dtype)
        sensor = te.RangeSensor()
        got = te.RayCaster(occ, sensor, res).cast(poses)
        assert torch.equal(got, te.cast_rays(occ, poses, sensor, res))

    @pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
    @pytest.mark.parametrize(("num_beams", "max_range", "res"), [(360, 1.0, 0.05), (90, 0.7, 0.1)])
    def test_first_jump_needs_are_exact_bounds(self, num_beams, max_range, res, dtype):
        # per sector and table, the least value 1 + E at a pose's cell that ends every beam
        # of the sector starting in that table in its first jump, whatever its offset in the
        # cell, by the jump's own arithmetic: t = min_axis (max(mul E, 1) - 1 + first) dl
        sensor = te.RangeSensor(num_beams=num_beams, max_range=max_range)
        tables = 4 * len(CLEARANCE_SHAPES)
        beams = _beam_constants(sensor, res, 50, tables, dtype, torch.device("cpu"), torch.int32)
        s = beams.need_table.shape[0]
        dl = beams.sector_f[0:2].reshape(2, -1)
        mul = beams.sector_f[2:4].reshape(2, -1)
        table = beams.sector_i[2].reshape(-1)
        cap = sensor.max_crossings(res) + 1
        lim = torch.tensor(max_range, dtype=dtype)

        def t_first(b, e, first):
            k = (mul[:, b] * e).clamp(min=1) - 1
            return ((k + first) * dl[:, b]).min()

        want = {}
        for b in range(num_beams):
            cap_e = -(-cap // int(mul[:, b].max()))
            e_need = next((e for e in range(cap_e + 1) if t_first(b, e, 0.0) >= lim), 255)
            if e_need < 255:  # one less is not enough from the cell's edge
                assert e_need == 0 or t_first(b, e_need - 1, 0.0) < lim
                for first in (0.37, 1.0):
                    assert t_first(b, e_need, first) >= lim
            key = (b // (num_beams // s), int(table[b]))
            want[key] = max(want.get(key, 0), e_need + 1)
        got = {
            (i, int(t)): int(v)
            for i in range(s)
            for t, v in zip(beams.need_table[i], beams.need_value[i], strict=True)
            if v > 0
        }
        assert got == want

    def test_select_columns_is_bit_exact(self):
        g = torch.Generator().manual_seed(0)
        for dtype, lo, hi in ((torch.int32, -(2**31), 2**31 - 1), (torch.int64, -(2**62), 2**62)):
            x = torch.randint(lo, hi, (4, 500), generator=g, dtype=dtype)
            x[0, :4] = torch.tensor([-1, -12, 2**20 * 7, 0], dtype=dtype)  # NaN bit patterns
            keep = torch.randperm(500, generator=g)[:123].sort().values
            assert torch.equal(_select_columns(x, keep), x.index_select(1, keep))

    def test_empty_pose_set(self):
        caster = te.RayCaster(torch.zeros(10, 10, dtype=torch.bool), te.RangeSensor(), 0.05)
        assert caster.cast(torch.zeros(0, 2)).shape == (0, 360)

    @settings(max_examples=25, deadline=None)
    @given(
        seed=st.integers(0, 10_000),
        density=st.floats(0.0, 0.6),
        float32=st.booleans(),
    )
    def test_property_equals_cast_rays(self, seed, density, float32):
        occ = random_map(24, 28, density, seed)
        poses = random_poses(6, 24, 28, 0.05, seed + 1)
        poses = poses.float() if float32 else poses
        sensor = te.RangeSensor(num_beams=72)
        got = te.RayCaster(occ, sensor, 0.05).cast(poses)
        assert torch.equal(got, te.cast_rays(occ, poses, sensor, 0.05))
        assert bool((got >= 0).all() and (got <= sensor.max_range).all())

    def test_dungeon_floor_plan(self, dungeon_png):
        gmap = te.load_image_map(dungeon_png, 0.05, occupied_thresh=0.45, free_thresh=0.45)
        poses = gmap.random_free_positions(20, seed=3)
        poses = (
            poses
            + (torch.rand(poses.shape, generator=torch.Generator().manual_seed(4)) - 0.5) * 0.04
        )
        sensor = te.RangeSensor()
        got = te.RayCaster(gmap.occupied, sensor, 0.05).cast(poses)
        assert torch.equal(got, te.cast_rays(gmap.occupied, poses, sensor, 0.05))

    def test_bad_input(self):
        sensor = te.RangeSensor()
        occ = torch.zeros(10, 12, dtype=torch.bool)
        with pytest.raises(te.InvalidDtypeError, match="occupied"):
            te.RayCaster(occ.float(), sensor, 0.05)
        with pytest.raises(te.InvalidValueError, match="resolution"):
            te.RayCaster(occ, sensor, 0.0)
        with pytest.raises(te.ConfigurationError, match="253 cells"):
            te.RayCaster(occ, te.RangeSensor(max_range=20.0), 0.05)
        caster = te.RayCaster(occ, sensor, 0.05)
        with pytest.raises(te.OutOfMapError, match="poses"):
            caster.cast(torch.tensor([[0.7, 0.1]]))  # x beyond 0.6 m
        with pytest.raises(te.InvalidValueError, match="poses"):
            caster.cast(torch.tensor([[float("nan"), 0.1]]))
        with pytest.raises(te.InvalidShapeError, match="poses"):
            caster.cast(torch.zeros(3, 4))
        with pytest.raises(te.InvalidDtypeError, match="poses"):
            caster.cast(torch.zeros(3, 2, dtype=torch.long))
        batched = te.RayCaster(occ.expand(3, 10, 12), sensor, 0.05)
        with pytest.raises(te.InvalidShapeError, match="broadcast"):
            batched.cast(torch.full((2, 4, 2), 0.2))
