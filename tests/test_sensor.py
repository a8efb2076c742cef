from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import random_map, random_poses
from hypothesis import given
from hypothesis import strategies as st
from reference import beam_dirs, ref_cast, ref_traverse

import torch_explore as te
from torch_explore.sensing.traversal import traverse_beams


class TestRangeSensor:
    def test_defaults_are_octomap_and_paper(self):
        s = te.RangeSensor()
        assert (s.num_beams, s.max_range) == (360, 1.0)
        assert (s.prob_hit, s.prob_miss, s.clamp_min, s.clamp_max) == (0.7, 0.4, 0.12, 0.97)
        assert s.occupied_threshold == 0.5
        assert s.logodds_hit == pytest.approx(math.log(0.7 / 0.3))
        assert s.logodds_threshold == 0.0

    def test_beam_angles(self):
        a = te.RangeSensor(num_beams=8).beam_angles()
        assert torch.allclose(a, torch.arange(8, dtype=torch.float64) * math.pi / 4)

    @pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
    def test_beam_directions_are_exactly_symmetric(self, dtype):
        d = te.RangeSensor().beam_directions(dtype)
        a = te.RangeSensor().beam_angles(torch.float64)
        torch.testing.assert_close(
            d.double(),
            torch.stack((a.cos(), a.sin()), -1),
            atol=1e-6 if dtype == torch.float32 else 1e-15,  # agrees with cos/sin
            rtol=0,
        )
        assert torch.equal(
            d[[0, 90, 180, 270]].abs(),
            torch.tensor([[1.0, 0], [0, 1], [1, 0], [0, 1]], dtype=dtype),
        )
        for j in (45, 135, 225, 315):
            assert d[j, 0].abs() == d[j, 1].abs()
        first = d[1:90]
        assert torch.equal(first.flip(0), first[:, [1, 0]])  # mirror about the diagonal
        assert torch.equal(d[91:180], torch.stack((-first[:, 1], first[:, 0]), -1))  # 1/4 turn
        odd = te.RangeSensor(num_beams=7).beam_directions()
        assert torch.allclose(odd[:, 0], te.RangeSensor(num_beams=7).beam_angles().cos())

    @pytest.mark.parametrize(
        "kwargs",
        [
            {"num_beams": 0},
            {"num_beams": 2.5},
            {"max_range": -1.0},
            {"max_range": math.inf},
            {"prob_hit": 0.4},
            {"prob_miss": 0.6},
            {"clamp_min": 0.45, "prob_miss": 0.4},
            {"clamp_max": 0.6},
            {"occupied_threshold": 1.0},
        ],
    )
    def test_bad_config_raises(self, kwargs):
        with pytest.raises(te.ConfigurationError):
            te.RangeSensor(**kwargs)

    def test_frozen(self):
        with pytest.raises(AttributeError):
            te.RangeSensor().max_range = 2.0  # type: ignore[misc]


class TestTraversal:
    def test_matches_amanatides_woo_cell_sets(self):
        sensor = te.RangeSensor(num_beams=90, max_range=1.3)
        poses = random_poses(12, 30, 40, 0.05, seed=3, origin=(-0.4, 0.7))
        tr = traverse_beams(poses, sensor, 0.05, (-0.4, 0.7))
        rows, cols, entry = tr.entries()
        for n in range(poses.shape[0]):
            for j, (ca, sa) in enumerate(beam_dirs(sensor)):
                ref = ref_traverse(*poses[n].tolist(), ca, sa, 1.3, 0.05, (-0.4, 0.7))
                keep = entry[n, j] < 1.3
                got = sorted(
                    zip(
                        rows[n, j][keep].tolist(),
                        cols[n, j][keep].tolist(),
                        entry[n, j][keep].tolist(),
                        strict=True,
                    ),
                    key=lambda c: c[2],
                )
                assert [(r, c) for r, c, _ in got] == [c for c, _ in ref]
                np.testing.assert_allclose([c[2] for c in got], [t for _, t in ref], atol=1e-9)

    def test_axis_aligned_beam_never_steps_sideways(self):
        sensor = te.RangeSensor(num_beams=4, max_range=0.5)
        pose = torch.tensor([[0.52, 0.53]], dtype=torch.float64)
        tr = traverse_beams(pose, sensor, 0.1)
        rows, cols, entry = tr.entries()
        keep = entry[0, 0] < 0.5  # beam 0 points at +x
        assert set(rows[0, 0][keep].tolist()) == {5}
        # x = 0.52 crosses x = 0.6, 0.7, ..., 1.0 at 0.08, 0.18, ..., 0.48 < 0.5
        assert sorted(cols[0, 0][keep].tolist()) == [5, 6, 7, 8, 9, 10]

    def test_offsets_stay_within_the_pad(self):
        sensor = te.RangeSensor(max_range=0.37)
        poses = torch.tensor([[0.0, 0.0], [0.449, 0.299], [0.2, 0.0]], dtype=torch.float64)
        tr = traverse_beams(poses, sensor, 0.05)
        rows, cols, _ = tr.entries()
        k = tr.num_crossings
        assert int((rows - tr.start_row[..., None, None]).abs().max()) <= k
        assert int((cols - tr.start_col[..., None, None]).abs().max()) <= k

    def test_merged_order_is_sorted_permutation(self):
        sensor = te.RangeSensor(num_beams=50)
        poses = random_poses(7, 20, 20, 0.05, seed=9)
        tr = traverse_beams(poses, sensor, 0.05)
        k = tr.num_crossings
        ids = torch.arange(2 * k)
        t, slot = tr.ordered(tr.tx, tr.ty, ids[:k].expand_as(tr.tx), ids[k:].expand_as(tr.ty))
        assert bool((t[..., 1:] >= t[..., :-1]).all())
        both = torch.sort(slot, -1).values  # every crossing exactly once
        assert torch.equal(both, ids.expand_as(both))

    def test_shared_stencil_equals_per_pose_traversal_at_cell_centres(self):
        sensor = te.RangeSensor()
        res = 0.0625  # binary-exact: cell centres have fractional offset exactly 0.5
        cells = torch.tensor([[3, 4], [10, 2], [7, 7]])
        poses = te.cell_to_world(cells, res, (0.0, 0.0), torch.float64)
        per = traverse_beams(poses, sensor, res)
        shared = traverse_beams(poses, sensor, res, shared_offset=(0.5, 0.5))
        assert shared.shared and shared.tx.shape == (360, sensor.max_crossings(res))
        for a, b in zip(per.entries(), shared.entries(), strict=True):
            assert torch.equal(a, b)


class TestCastRays:
    @pytest.mark.parametrize("seed", [0, 1, 2])
    def test_matches_reference_on_random_maps(self, seed):
        h, w, res, origin = 36, 44, 0.05, (0.3, -0.2)
        occ = random_map(h, w, 0.08, seed)
        poses = random_poses(8, h, w, res, seed + 10, origin)
        sensor = te.RangeSensor()
        got = te.cast_rays(occ, poses, sensor, res, origin)
        assert got.shape == (8, 360) and got.dtype == torch.float64
        ref = np.array([ref_cast(occ.numpy(), p.tolist(), sensor, res, origin) for p in poses])
        np.testing.assert_allclose(got.numpy(), ref, atol=1e-9, rtol=0)

    def test_float32_agrees_with_reference(self):
        occ = random_map(40, 40, 0.1, 7)
        poses = random_poses(6, 40, 40, 0.05, 8)
        sensor = te.RangeSensor()
        got = te.cast_rays(occ, poses.float(), sensor, 0.05)
        assert got.dtype == torch.float32
        ref = np.array([ref_cast(occ.numpy(), p.tolist(), sensor, 0.05, (0, 0)) for p in poses])
        close = np.isclose(got.numpy(), ref, atol=1e-5)
        assert close.mean() > 0.999  # float32 may flip a cell only within ~1e-7 of a corner

    def test_wall_distance(self):
        occ = torch.zeros(40, 40, dtype=torch.bool)
        occ[:, 30] = True  # x in [1.5, 1.55)
        r = te.cast_rays(
            occ, torch.tensor([[1.0, 1.0]], dtype=torch.float64), te.RangeSensor(), 0.05
        )
        assert r[0, 0] == pytest.approx(0.5, abs=1e-12)
        assert r[0, 30] == pytest.approx(0.5 / math.cos(math.radians(30)), abs=1e-9)
        assert r[0, 180] == 1.0  # the beam leaves the map at x = 0 before reaching 1 m

    def test_pose_in_obstacle_is_zero(self):
        occ = torch.zeros(10, 10, dtype=torch.bool)
        occ[4, 4] = True
        r = te.cast_rays(occ, torch.tensor([[0.225, 0.225]]), te.RangeSensor(), 0.05)
        assert torch.all(r == 0)

    def test_batched_equals_stacked(self):
        maps = torch.stack([random_map(30, 30, 0.1, s) for s in range(3)])
        poses = torch.stack([random_poses(5, 30, 30, 0.05, 20 + s) for s in range(3)])
        sensor = te.RangeSensor(num_beams=120)
        batched = te.cast_rays(maps, poses, sensor, 0.05)
        stacked = torch.stack([te.cast_rays(maps[i], poses[i], sensor, 0.05) for i in range(3)])
        assert torch.equal(batched, stacked)
        # one map broadcast over a batch of pose sets, and a 2-D batch
        bcast = te.cast_rays(maps[0], poses, sensor, 0.05)
        assert torch.equal(bcast[1], te.cast_rays(maps[0], poses[1], sensor, 0.05))
        two = te.cast_rays(
            maps.view(3, 1, 30, 30).expand(3, 2, 30, 30),
            poses.view(3, 1, 5, 2).expand(3, 2, 5, 2),
            sensor,
            0.05,
        )
        assert torch.equal(two[:, 1], batched)

    def test_chunking_does_not_change_results(self, monkeypatch):
        occ = random_map(30, 30, 0.1, 4)
        poses = random_poses(9, 30, 30, 0.05, 5)
        sensor = te.RangeSensor()
        full = te.cast_rays(occ, poses, sensor, 0.05)
        monkeypatch.setattr("torch_explore.sensing.casting.RAY_CHUNK_ELEMENTS", 1)
        assert torch.equal(te.cast_rays(occ, poses, sensor, 0.05), full)

    def test_empty_pose_set(self):
        occ = torch.zeros(10, 10, dtype=torch.bool)
        r = te.cast_rays(occ, torch.zeros(0, 2), te.RangeSensor(), 0.05)
        assert r.shape == (0, 360)

    @given(
        seed=st.integers(0, 10_000),
        density=st.floats(0.0, 0.5),
        max_range=st.floats(0.05, 2.0),
        res=st.sampled_from([0.03, 0.05, 0.1]),
    )
    def test_ranges_within_bounds(self, seed, density, max_range, res):
        occ = random_map(20, 25, density, seed)
        poses = random_poses(4, 20, 25, res, seed)
        sensor = te.RangeSensor(num_beams=72, max_range=max_range)
        r = te.cast_rays(occ, poses, sensor, res)
        assert bool(((r >= 0) & (r <= max_range)).all())
        # an empty map: every beam returns max_range
        free = te.cast_rays(torch.zeros_like(occ), poses, sensor, res)
        assert bool((free == max_range).all())

    @pytest.mark.parametrize(
        ("occ", "poses", "err"),
        [
            (torch.zeros(10, 10), torch.zeros(1, 2), te.InvalidDtypeError),
            (torch.zeros(10, dtype=torch.bool), torch.zeros(1, 2), te.InvalidShapeError),
            (torch.zeros(10, 10, dtype=torch.bool), torch.zeros(1, 4), te.InvalidShapeError),
            (torch.zeros(10, 10, dtype=torch.bool), torch.zeros(2), te.InvalidShapeError),
            (
                torch.zeros(10, 10, dtype=torch.bool),
                torch.zeros(1, 2, dtype=torch.long),
                te.InvalidDtypeError,
            ),
            (
                torch.zeros(10, 10, dtype=torch.bool),
                torch.tensor([[float("nan"), 0.1]]),
                te.InvalidValueError,
            ),
            (
                torch.zeros(10, 10, dtype=torch.bool),
                torch.tensor([[0.1, math.inf]]),
                te.InvalidValueError,
            ),
            (torch.zeros(10, 10, dtype=torch.bool), torch.tensor([[0.6, 0.1]]), te.OutOfMapError),
            (torch.zeros(10, 10, dtype=torch.bool), torch.tensor([[-0.01, 0.1]]), te.OutOfMapError),
            (torch.zeros(2, 10, 10, dtype=torch.bool), torch.zeros(3, 1, 2), te.InvalidShapeError),
        ],
    )
    def test_bad_input_raises(self, occ, poses, err):
        with pytest.raises(err) as info:
            te.cast_rays(occ, poses, te.RangeSensor(), 0.05)
        assert isinstance(info.value, te.TorchExploreError)

    def test_messages_name_the_argument(self):
        with pytest.raises(
            te.InvalidShapeError,
            match=r"poses must be \*B x N x 2 \(x, y\) or \*B x N x 3 \(x, y, theta\), got 3 x 7",
        ):
            te.cast_rays(
                torch.zeros(4, 4, dtype=torch.bool), torch.zeros(3, 7), te.RangeSensor(), 0.05
            )
        with pytest.raises(te.InvalidValueError, match="resolution"):
            te.cast_rays(
                torch.zeros(4, 4, dtype=torch.bool), torch.zeros(1, 2), te.RangeSensor(), 0.0
            )


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_cells_and_centred_equals_world_to_cell_and_centred_offset(dtype):
    from torch_explore._geometry import cells_and_centred
    from torch_explore.sensing.traversal import centred_offset

    g = torch.Generator().manual_seed(3)
    res, origin = 0.05, (0.3, -1.2)
    cells = torch.randint(-5, 200, (4, 7, 2), generator=g)
    centres = te.cell_to_world(cells, res, origin, dtype)
    jitter = ((torch.rand(centres.shape, generator=g) - 0.5) * 0.1 * res).to(dtype)
    for pts in (centres, centres + jitter, centres + 2e-4 * res, centres[:0]):
        got_cells, got_centred = cells_and_centred(pts, res, origin)
        assert torch.equal(got_cells, te.world_to_cell(pts, res, origin))
        assert got_centred == (centred_offset(pts, res, origin) is not None)
    assert torch.equal(cells_and_centred(centres, res, origin)[0], cells)
    assert cells_and_centred(centres, res, origin)[1]
    assert not cells_and_centred(centres + jitter, res, origin)[1]
