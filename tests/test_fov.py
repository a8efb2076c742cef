"""A sensor with a limited field of view (``RangeSensor(fov=...)``), at heading 0 (issue 16's
first part): beam angles as documented, every caster, the scan integration and both MI models
exact against the slow references, and the default bit-identical to the full circle."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import random_map, random_poses
from reference import (
    beam_dirs,
    ref_cast,
    ref_integrate,
    ref_mi_deterministic,
    ref_mi_expected,
)

import torch_explore as te

FOVS = [math.pi / 2, 1.5 * math.pi, 2.0]  # 90 and 270 degrees, and ~115 degrees


def test_angles_spread_over_the_field_of_view():
    s = te.RangeSensor(num_beams=90, fov=math.pi / 2)
    a = s.beam_angles()
    step = math.pi / 2 / 90
    np.testing.assert_allclose(a.numpy(), -math.pi / 4 + step * (np.arange(90) + 0.5), atol=1e-15)
    assert float(a.min()) > -math.pi / 4 and float(a.max()) < math.pi / 4
    assert torch.allclose(a, -a.flip(0), atol=1e-15)  # symmetric about the heading
    d = s.beam_directions()
    assert torch.equal(d, torch.tensor(beam_dirs(s), dtype=torch.float64))
    torch.testing.assert_close(d, torch.stack((a.cos(), a.sin()), -1), atol=1e-15, rtol=0)
    assert not s.full_circle and te.RangeSensor().full_circle


def test_the_default_is_the_full_circle_bit_for_bit():
    full = te.RangeSensor(fov=2 * math.pi)
    assert full == te.RangeSensor() and full.fov == math.tau
    assert torch.equal(full.beam_directions(), te.RangeSensor().beam_directions())


@pytest.mark.parametrize("fov", [0.0, -1.0, 7.0, math.inf, math.nan])
def test_bad_fov(fov):
    with pytest.raises(te.ConfigurationError, match="fov"):
        te.RangeSensor(fov=fov)


@pytest.mark.parametrize("fov", FOVS)
@pytest.mark.parametrize("seed", [0, 1])
def test_cast_rays_and_ray_caster_match_the_reference(fov, seed):
    h, w, res, origin = 34, 40, 0.05, (0.2, -0.1)
    occ = random_map(h, w, 0.1, seed)
    poses = random_poses(6, h, w, res, seed + 3, origin)
    sensor = te.RangeSensor(num_beams=72, fov=fov)
    got = te.cast_rays(occ, poses, sensor, res, origin)
    ref = np.array([ref_cast(occ.numpy(), p.tolist(), sensor, res, origin) for p in poses])
    np.testing.assert_allclose(got.numpy(), ref, atol=1e-9, rtol=0)
    caster = te.RayCaster(occ, sensor, res, origin)
    assert torch.equal(caster.cast(poses), got)
    centres = te.cell_to_world(te.world_to_cell(poses, res, origin), res, origin, torch.float64)
    assert torch.equal(caster.cast(centres), te.cast_rays(occ, centres, sensor, res, origin))


@pytest.mark.parametrize("fov", FOVS)
def test_integrate_scan_matches_the_reference(fov):
    h, w, res, origin = 30, 34, 0.05, (0.2, 0.1)
    occ = random_map(h, w, 0.1, 4)
    sensor = te.RangeSensor(num_beams=60, max_range=0.8, fov=fov)
    pose = random_poses(1, h, w, res, 5, origin)[0]
    ranges = te.cast_rays(occ, pose.view(1, 2), sensor, res, origin)[0]
    lo = torch.randn(h, w, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    new = te.OccupancyGrid(lo, res, origin).integrate_scan(pose, ranges, sensor)
    ref = ref_integrate(lo.numpy(), pose.tolist(), ranges.tolist(), sensor, res, origin)
    np.testing.assert_allclose(new.logodds.numpy(), ref, atol=1e-12)


def _belief(h, w, seed):
    g = torch.Generator().manual_seed(seed)
    lo = torch.randn(h, w, generator=g, dtype=torch.float64) * 1.5
    return torch.where(torch.rand(h, w, generator=g) < 0.5, 0.0, lo)


@pytest.mark.parametrize("fov", FOVS)
def test_mi_matches_the_references(fov):
    h, w, res = 24, 24, 0.0625  # centres exact in binary
    sensor = te.RangeSensor(num_beams=90, max_range=0.6, fov=fov)
    lo = _belief(h, w, 7)
    grid = te.OccupancyGrid(lo, res)
    cont = random_poses(4, h, w, res, 8)
    centres = te.cell_to_world(te.world_to_cell(cont, res), res, (0.0, 0.0), torch.float64)
    for poses in (cont, centres):  # the general path and the shared stencil
        got = te.predict_information(grid, poses, sensor)
        ref = [ref_mi_deterministic(lo.numpy(), p.tolist(), sensor, res, (0, 0)) for p in poses]
        np.testing.assert_allclose(got.numpy(), ref, rtol=1e-9, atol=1e-9)
        got = te.predict_information(grid, poses, sensor, "expected")
        ref = [ref_mi_expected(lo.numpy(), p.tolist(), sensor, res, (0, 0)) for p in poses]
        np.testing.assert_allclose(got.numpy(), ref, rtol=1e-9, atol=1e-9)


def test_a_narrow_sensor_sees_less_and_explores():
    world = te.maze(seed=0)
    start = world.random_free_position(seed=1)
    wide = te.run_trial(world, start, te.ExplorationConfig(max_steps=15), seed=0)
    narrow_sensor = te.RangeSensor(num_beams=90, fov=math.pi / 2)
    narrow = te.run_trial(world, start, te.ExplorationConfig(max_steps=15, sensor=narrow_sensor),
                          seed=0)  # fmt: skip
    assert narrow.initial_entropy > wide.initial_entropy  # a quarter of the beams saw less
    assert narrow.final_entropy < narrow.initial_entropy
