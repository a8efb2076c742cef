from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import random_map, random_poses
from hypothesis import given
from hypothesis import strategies as st
from reference import (
    enumerate_beam_expected,
    ref_beam_expected,
    ref_mi_deterministic,
    ref_mi_expected,
)

import torch_explore as te

SENSOR = te.RangeSensor(num_beams=72, max_range=0.6)


def partial_belief(h, w, seed, batch=()):
    """Random partially known log-odds: ~40 % unknown, obstacles, free and mixed cells."""
    g = torch.Generator().manual_seed(seed)
    lo = torch.randn(*batch, h, w, generator=g, dtype=torch.float64) * 1.2
    lo = torch.where(torch.rand(*batch, h, w, generator=g) < 0.1, lo.abs() + 0.3, lo - 0.4)
    unknown = torch.rand(*batch, h, w, generator=g) < 0.4
    lo = torch.where(unknown, torch.zeros_like(lo), lo)
    s = te.RangeSensor()
    return lo.clamp(s.logodds_min, s.logodds_max)


def centre_poses(n, h, w, res, seed):
    g = torch.Generator().manual_seed(seed)
    cells = torch.stack(
        (torch.randint(h, (n,), generator=g), torch.randint(w, (n,), generator=g)), -1
    )
    return te.cell_to_world(cells, res, (0.0, 0.0), torch.float64)


class TestDeterministic:
    @pytest.mark.parametrize("seed", [0, 1, 2])
    def test_matches_reference_at_continuous_poses(self, seed):
        h, w, res, origin = 26, 30, 0.05, (0.1, -0.3)
        lo = partial_belief(h, w, seed)
        poses = random_poses(5, h, w, res, seed + 1, origin)
        grid = te.OccupancyGrid(lo, res, origin)
        got = te.predict_information(grid, poses, SENSOR)
        ref = [ref_mi_deterministic(lo.numpy(), p.tolist(), SENSOR, res, origin) for p in poses]
        np.testing.assert_allclose(got.numpy(), ref, rtol=1e-9, atol=1e-9)

    @pytest.mark.parametrize("seed", [0, 1])
    def test_matches_reference_at_cell_centres(self, seed):
        # 1/16 m cells: centres are exact in binary, so the reference sees the same offsets
        h, w, res = 24, 24, 0.0625
        sensor = te.RangeSensor(num_beams=360, max_range=0.6)
        lo = partial_belief(h, w, seed + 10)
        poses = centre_poses(6, h, w, res, seed)
        got = te.predict_information(te.OccupancyGrid(lo, res), poses, sensor)
        ref = [ref_mi_deterministic(lo.numpy(), p.tolist(), sensor, res, (0, 0)) for p in poses]
        np.testing.assert_allclose(got.numpy(), ref, rtol=1e-9, atol=1e-9)

    def test_unknown_map_gains_one_miss_per_observed_cell(self):
        s = te.RangeSensor()
        grid = te.OccupancyGrid.unknown((40, 40), 0.05, dtype=torch.float64)
        pose = torch.tensor([[1.0, 1.0]], dtype=torch.float64)
        mi = te.predict_information(grid, pose, s)
        seen = int((grid.observe(pose, torch.ones(1, 360, dtype=torch.float64), s) > 0).sum())
        per_cell = 1.0 - float(te.binary_entropy(torch.tensor(s.logodds_miss, dtype=torch.float64)))
        assert float(mi[0]) == pytest.approx(seen * per_cell, rel=1e-12)
        assert math.pi * 20**2 < seen < math.pi * 21.5**2  # the cells a 1 m scan reaches

    @given(seed=st.integers(0, 100_000))
    def test_non_negative(self, seed):
        lo = partial_belief(20, 20, seed)
        poses = random_poses(4, 20, 20, 0.05, seed)
        mi = te.predict_information(te.OccupancyGrid(lo, 0.05), poses, SENSOR)
        assert bool((mi >= -1e-12).all())

    def test_zero_on_fully_known_clamped_map(self):
        occ = random_map(24, 24, 0.15, 3)
        s = te.RangeSensor()
        hi = torch.tensor(s.logodds_max, dtype=torch.float64)
        lo = torch.where(occ, hi, torch.tensor(s.logodds_min, dtype=torch.float64))
        poses = random_poses(10, 24, 24, 0.05, 4)
        grid = te.OccupancyGrid(lo, 0.05)
        mi = te.predict_information(grid, poses, s)
        assert torch.allclose(mi, torch.zeros_like(mi), atol=1e-12)
        # the expected model averages over surprising outcomes too: on a clamped map every
        # outcome leaves a cell clamped or makes it less certain, so its value is <= 0
        assert bool((te.predict_information(grid, poses, s, "expected") <= 1e-12).all())

    @pytest.mark.parametrize("centred", [False, True])
    @given(seed=st.integers(0, 100_000))
    def test_equals_entropy_drop_of_the_real_scan(self, centred, seed):
        h, w, res = 22, 22, 0.05
        lo = partial_belief(h, w, seed)
        grid = te.OccupancyGrid(lo, res)
        world = lo > SENSOR.logodds_threshold  # the belief, thresholded, is the truth
        poses = centre_poses(4, h, w, res, seed) if centred else random_poses(4, h, w, res, seed)
        mi = te.predict_information(grid, poses, SENSOR)
        for i, p in enumerate(poses):
            ranges = te.cast_rays(world, p.view(1, 2), SENSOR, res)[0]
            after = grid.integrate_scan(p, ranges, SENSOR)
            assert float(mi[i]) == pytest.approx(float(grid.entropy() - after.entropy()), abs=1e-9)


class TestExpected:
    @pytest.mark.parametrize("seed", [0, 1, 2])
    def test_matches_reference(self, seed):
        h, w, res, origin = 26, 30, 0.05, (0.0, 0.2)
        lo = partial_belief(h, w, seed)
        poses = random_poses(4, h, w, res, seed + 3, origin)
        got = te.predict_information(te.OccupancyGrid(lo, res, origin), poses, SENSOR, "expected")
        ref = [ref_mi_expected(lo.numpy(), p.tolist(), SENSOR, res, origin) for p in poses]
        np.testing.assert_allclose(got.numpy(), ref, rtol=1e-9)

    def test_matches_reference_at_cell_centres(self):
        h, w, res = 24, 24, 0.0625
        lo = partial_belief(h, w, 5)
        poses = centre_poses(5, h, w, res, 6)
        got = te.predict_information(te.OccupancyGrid(lo, res), poses, SENSOR, "expected")
        ref = [ref_mi_expected(lo.numpy(), p.tolist(), SENSOR, res, (0, 0)) for p in poses]
        np.testing.assert_allclose(got.numpy(), ref, rtol=1e-9)

    @pytest.mark.parametrize("n", [1, 3, 7, 12])
    def test_equals_exact_enumeration_on_a_short_beam(self, n):
        # one beam along +x through cells 1..n of a single row
        res = 0.05
        sensor = te.RangeSensor(num_beams=1, max_range=(n - 0.25) * res)
        g = torch.Generator().manual_seed(n)
        lo = torch.randn(1, n + 1, generator=g, dtype=torch.float64) * 1.5
        lo[0, 0] = 0.0
        grid = te.OccupancyGrid(lo, res)
        pose = torch.tensor([[0.5 * res, 0.5 * res]], dtype=torch.float64)
        mi = te.predict_information(grid, pose, sensor, "expected")
        exact = enumerate_beam_expected(lo[0, 1:].tolist(), sensor)
        assert float(mi[0]) == pytest.approx(exact, rel=1e-10)
        assert ref_beam_expected(lo[0, 1:].tolist(), sensor) == pytest.approx(exact, rel=1e-10)

    def test_positive_on_unknown_space(self):
        grid = te.OccupancyGrid.unknown((30, 30), 0.05, dtype=torch.float64)
        mi = te.predict_information(grid, random_poses(5, 30, 30, 0.05, 1), SENSOR, "expected")
        assert bool((mi > 0).all())


class TestBatchingAndChunks:
    @pytest.mark.parametrize("model", te.MODELS)
    @pytest.mark.parametrize("centred", [False, True])
    def test_batched_equals_stacked(self, model, centred):
        h, w, res = 24, 26, 0.05
        lo = partial_belief(h, w, 7, (3,))
        pick = centre_poses if centred else random_poses
        poses = torch.stack([pick(5, h, w, res, 20 + i) for i in range(3)])
        batched = te.predict_information(te.OccupancyGrid(lo, res), poses, SENSOR, model)
        stacked = torch.stack(
            [
                te.predict_information(te.OccupancyGrid(lo[i], res), poses[i], SENSOR, model)
                for i in range(3)
            ]
        )
        assert batched.shape == (3, 5)
        torch.testing.assert_close(batched, stacked, rtol=1e-12, atol=1e-12)

    @pytest.mark.parametrize("model", te.MODELS)
    def test_chunking_does_not_change_results(self, model, monkeypatch):
        lo = partial_belief(20, 20, 2, (2,))
        poses = torch.stack([random_poses(7, 20, 20, 0.05, 30 + i) for i in range(2)])
        grid = te.OccupancyGrid(lo, 0.05)
        full = te.predict_information(grid, poses, SENSOR, model)
        monkeypatch.setattr("torch_explore.decision.information.MI_CHUNK_ELEMENTS", 1)
        torch.testing.assert_close(
            te.predict_information(grid, poses, SENSOR, model), full, rtol=1e-12, atol=1e-12
        )

    def test_float32_close_to_float64(self):
        lo = partial_belief(24, 24, 4)
        poses = centre_poses(8, 24, 24, 0.05, 4)
        for model in te.MODELS:
            a = te.predict_information(te.OccupancyGrid(lo, 0.05), poses, SENSOR, model)
            b = te.predict_information(
                te.OccupancyGrid(lo.float(), 0.05), poses.float(), SENSOR, model
            )
            assert b.dtype == torch.float32
            torch.testing.assert_close(b.double(), a, rtol=1e-4, atol=1e-4)


class TestStencil:
    @pytest.mark.parametrize("model", te.MODELS)
    # 1/16 m cells: the per-pose path computes centre offsets of exactly 0.5 too (at 0.05 m
    # they are off by an ulp, and a 45-degree beam through a corner between two diagonal
    # obstacle cells may then be stopped instead of passing: the stencil is the definition)
    @pytest.mark.parametrize("res", [0.0625, 0.125])
    def test_stencil_equals_per_pose_traversal(self, model, res, monkeypatch):
        h, w = 30, 30
        lo = partial_belief(h, w, 8, (2,))
        poses = torch.stack([centre_poses(9, h, w, res, 40 + i) for i in range(2)])
        grid = te.OccupancyGrid(lo, res)
        fast = te.predict_information(grid, poses, SENSOR, model)
        # force the general path: per-pose traversal at the exact centres
        exact = te.cell_to_world(te.world_to_cell(poses, res, (0, 0)), res, (0, 0), torch.float64)
        monkeypatch.setattr("torch_explore.decision.information.is_centred", lambda *a: False)
        slow = te.predict_information(grid, exact, SENSOR, model)
        torch.testing.assert_close(fast, slow, rtol=1e-12, atol=1e-12)

    def test_diagonal_beam_goes_straight_through_corners(self):
        sensor = te.RangeSensor(num_beams=8, max_range=0.3)
        pose = torch.tensor([[0.525, 0.525]], dtype=torch.float64)  # centre of cell (10, 10)
        rows, cols, entry = te.traverse_beams(pose, sensor, 0.05).entries()
        keep = entry[0, 1] < 0.3  # beam 1 points at 45 degrees
        cells = {
            (r - 10, c - 10)
            for r, c in zip(rows[0, 1][keep].tolist(), cols[0, 1][keep].tolist(), strict=True)
        }
        assert cells == {(i, i) for i in range(5)}  # 0.3 m reaches the corner of cell (4, 4)


class TestBadInput:
    def test_errors(self):
        grid = te.OccupancyGrid.unknown((10, 10), 0.05)
        s = te.RangeSensor()
        with pytest.raises(te.InvalidShapeError, match=r"\*B x N x 2"):
            te.predict_information(grid, torch.zeros(3), s)
        with pytest.raises(te.InvalidShapeError, match="batch shape"):
            te.predict_information(grid, torch.full((2, 3, 2), 0.1), s)
        with pytest.raises(te.InvalidValueError, match="finite"):
            te.predict_information(grid, torch.tensor([[math.nan, 0.1]]), s)
        with pytest.raises(te.OutOfMapError):
            te.predict_information(grid, torch.tensor([[0.6, 0.1]]), s)
        # at cell centres too (the fused kernel tests them first, then these checks raise)
        with pytest.raises(te.OutOfMapError):
            te.predict_information(grid, torch.tensor([[0.525, 0.125]]), s)
        with pytest.raises(te.OutOfMapError):
            te.predict_information(grid, torch.tensor([[0.125, -0.025]]), s)
        with pytest.raises(te.InvalidValueError, match="finite"):
            te.predict_information(grid, torch.tensor([[0.125, 0.125, math.nan]]), s)
        with pytest.raises(te.InvalidValueError, match="finite"):
            te.predict_information(grid, torch.tensor([[0.125, 0.125, math.inf]]), s)
        with pytest.raises(te.InvalidValueError, match="model must be one of"):
            te.predict_information(grid, torch.tensor([[0.1, 0.1]]), s, "magic")
        with pytest.raises(te.InvalidDtypeError):
            te.predict_information(torch.zeros(10, 10), torch.tensor([[0.1, 0.1]]), s)
        with pytest.raises(te.InvalidValueError, match="NaN"):
            te.OccupancyGrid(torch.full((4, 4), math.nan))

    def test_empty_pose_set(self):
        grid = te.OccupancyGrid.unknown((2, 10, 10), 0.05)
        assert te.predict_information(grid, torch.zeros(2, 0, 2), te.RangeSensor()).shape == (2, 0)
