"""A sensor with a limited field of view (``RangeSensor(fov=...)``) and poses with a heading
``(x, y, theta)`` (issue 16's first part): beam angles as documented, every caster, the scan
integration and both MI models exact against the slow references (which turn each beam by the
pose's heading), batched equal to per-pose, and heading 0 / the full circle bit-identical to
poses ``(x, y)``."""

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


def _check_mi(sensor, seed, n, headings=None):
    """MI of continuous and cell-centred poses (with headings from ``headings`` values, if
    given) against both references; returns the grid and the last poses."""
    h, w, res = 24, 24, 0.0625  # centres exact in binary
    lo = _belief(h, w, seed)
    grid = te.OccupancyGrid(lo, res)
    cont = random_poses(n, h, w, res, seed + 1)
    centres = te.cell_to_world(te.world_to_cell(cont, res), res, (0.0, 0.0), torch.float64)
    for xy in (cont, centres):  # the general path and the shared stencil(s)
        poses = xy if headings is None else _headed(xy, seed + 2, choices=headings)
        for model, ref_mi in (("deterministic", ref_mi_deterministic),
                              ("expected", ref_mi_expected)):  # fmt: skip
            got = te.predict_information(grid, poses, sensor, model)
            ref = [ref_mi(lo.numpy(), p.tolist(), sensor, res, (0, 0)) for p in poses]
            np.testing.assert_allclose(got.numpy(), ref, rtol=1e-9, atol=1e-9)
    return grid, poses


@pytest.mark.parametrize("fov", FOVS)
def test_mi_matches_the_references(fov):
    _check_mi(te.RangeSensor(num_beams=90, max_range=0.6, fov=fov), 7, 4)


def test_a_narrow_sensor_sees_less_and_explores():
    world = te.maze(seed=0)
    start = world.random_free_position(seed=1)
    wide = te.run_trial(world, start, te.ExplorationConfig(max_steps=15), seed=0)
    narrow_sensor = te.RangeSensor(num_beams=90, fov=math.pi / 2)
    narrow = te.run_trial(world, start, te.ExplorationConfig(max_steps=15, sensor=narrow_sensor,
                                                             headings=1), seed=0)  # fmt: skip
    assert narrow.initial_entropy > wide.initial_entropy  # a quarter of the beams saw less
    assert narrow.final_entropy < narrow.initial_entropy


def _headed(poses: torch.Tensor, seed: int, choices: int | None = None) -> torch.Tensor:
    """`N x 3` poses: the positions with random headings (from ``choices`` values, or any)."""
    g = torch.Generator().manual_seed(seed)
    n = poses.shape[0]
    if choices is None:
        th = (torch.rand(n, generator=g, dtype=torch.float64) - 0.5) * 4 * math.pi
    else:
        th = torch.randint(choices, (n,), generator=g).double() * (2 * math.pi / choices)
    return torch.cat((poses, th.unsqueeze(1)), dim=1)


def test_turned_sensor_directions():
    s = te.RangeSensor(num_beams=4)
    t = te.sensing.turned(s, math.pi / 2)
    assert te.sensing.turned(s, 0.0) is s
    torch.testing.assert_close(t.beam_directions()[0], torch.tensor([0.0, 1.0],
                               dtype=torch.float64), atol=1e-16, rtol=0)  # fmt: skip
    assert t != s and hash(t) != hash(s)


@pytest.mark.parametrize("fov", [2 * math.pi, math.pi / 2])
@pytest.mark.parametrize("choices", [None, 4])
def test_cast_rays_with_headings_match_the_reference(fov, choices):
    h, w, res, origin = 34, 40, 0.05, (0.2, -0.1)
    occ = random_map(h, w, 0.1, 3)
    poses = _headed(random_poses(9, h, w, res, 4, origin), 5, choices)
    sensor = te.RangeSensor(num_beams=48, fov=fov)
    got = te.cast_rays(occ, poses, sensor, res, origin)
    ref = np.array([ref_cast(occ.numpy(), p.tolist(), sensor, res, origin) for p in poses])
    np.testing.assert_allclose(got.numpy(), ref, atol=1e-9, rtol=0)
    for i in range(0, 9, 4):  # batched equals each pose alone
        assert torch.equal(got[i], te.cast_rays(occ, poses[i : i + 1], sensor, res, origin)[0])
    caster = te.RayCaster(occ, sensor, res, origin)
    assert torch.equal(caster.cast(poses), got)
    batch = torch.stack((poses, poses.flip(0)))  # *B x N x 3 against one map
    assert torch.equal(te.cast_rays(occ, batch, sensor, res, origin)[1], got.flip(0))


def test_heading_zero_is_the_pose_without_heading():
    h, w, res = 30, 30, 0.05
    occ = random_map(h, w, 0.1, 6)
    xy = random_poses(5, h, w, res, 7)
    xyt = torch.cat((xy, torch.zeros(5, 1, dtype=torch.float64)), dim=1)
    sensor = te.RangeSensor()
    assert torch.equal(te.cast_rays(occ, xyt, sensor, res), te.cast_rays(occ, xy, sensor, res))
    grid = te.OccupancyGrid(_belief(h, w, 1), res)
    assert torch.equal(te.predict_information(grid, xyt, sensor),
                       te.predict_information(grid, xy, sensor))  # fmt: skip


@pytest.mark.parametrize("fov", [2 * math.pi, 1.5 * math.pi])
def test_integrate_scan_with_a_heading_matches_the_reference(fov):
    h, w, res, origin = 30, 34, 0.05, (0.2, 0.1)
    occ = random_map(h, w, 0.1, 8)
    sensor = te.RangeSensor(num_beams=60, max_range=0.8, fov=fov)
    poses = _headed(random_poses(3, h, w, res, 9, origin), 10)
    ranges = te.cast_rays(occ, poses, sensor, res, origin)
    lo = torch.randn(3, h, w, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    new = te.OccupancyGrid(lo, res, origin).integrate_scan(poses, ranges, sensor)
    for i in range(3):
        ref = ref_integrate(lo[i].numpy(), poses[i].tolist(), ranges[i].tolist(), sensor, res,
                            origin)  # fmt: skip
        np.testing.assert_allclose(new.logodds[i].numpy(), ref, atol=1e-12)


@pytest.mark.parametrize("fov", [2 * math.pi, math.pi / 2])
def test_mi_with_headings_matches_the_references(fov):
    sensor = te.RangeSensor(num_beams=60, max_range=0.6, fov=fov)
    grid, poses = _check_mi(sensor, 9, 6, headings=3)  # repeated headings: a stencil each
    lo = grid.logodds
    batched = te.OccupancyGrid(torch.stack((lo, lo.flip(0))), grid.resolution)
    both = torch.stack((poses, poses.flip(0)))
    got = te.predict_information(batched, both, sensor)
    assert torch.equal(got[0], te.predict_information(grid, poses, sensor))


def _heading_groups_reference(which: torch.Tensor, groups: int):
    """Per trial, per group: the poses in their order (the layout's definition)."""
    return [[[i for i in range(which.shape[1]) if int(which[b, i]) == g] for g in range(groups)]
            for b in range(which.shape[0])]  # fmt: skip


@pytest.mark.parametrize("seed", range(4))
def test_heading_groups_lay_poses_out_by_heading(seed):
    from torch_explore.decision.information import _by_heading_groups

    g = torch.Generator().manual_seed(seed)
    bf, n, groups = 3, [1, 7, 40, 300][seed], [2, 3, 8, 8][seed]
    which = torch.randint(groups, (bf, n), generator=g)
    which[0] = groups - 1  # a trial with one group only: the others are all padding
    start = torch.randint(1000, (bf, n), generator=g)
    start_g, slots = _by_heading_groups(start, which, groups)
    ref = _heading_groups_reference(which, groups)
    m = max(len(p) for trial in ref for p in trial)
    assert start_g.shape == (bf, groups, m)
    for b in range(bf):
        for grp in range(groups):
            for j, i in enumerate(ref[b][grp]):
                assert int(slots[b, i]) == grp * m + j
                assert int(start_g[b, grp, j]) == int(start[b, i])
            # padding repeats the first pose's cell (valid in every trial's crop)
            assert (start_g[b, grp, len(ref[b][grp]) :] == start[0, 0]).all()


@pytest.mark.parametrize("model", te.MODELS)
def test_mi_of_uneven_heading_groups_equals_each_heading_alone(model):
    """Trials whose poses hold different sets of headings (one has a single heading, so the
    others' groups are padding there) in one call equal each heading's poses evaluated alone
    (one stencil, the whole window), and the references."""
    h, w, res = 26, 22, 0.0625
    sensor = te.RangeSensor(num_beams=40, max_range=0.5, fov=math.pi / 2)
    lo = torch.stack([_belief(h, w, s) for s in (11, 12, 13)])
    grid = te.OccupancyGrid(lo, res)
    cells = [te.world_to_cell(random_poses(9, h, w, res, s), res) for s in (14, 15, 16)]
    xy = torch.stack([te.cell_to_world(c, res, (0.0, 0.0), torch.float64) for c in cells])
    th = torch.randint(8, (3, 9), generator=torch.Generator().manual_seed(17)).double()
    th[0] = 3.0
    poses = torch.cat((xy, (th * (math.pi / 4)).unsqueeze(-1)), dim=-1)
    got = te.predict_information(grid, poses, sensor, model)
    for b in range(3):
        one = te.OccupancyGrid(lo[b], res)
        alone = torch.stack([te.predict_information(one, poses[b, i : i + 1], sensor, model)[0]
                             for i in range(9)])  # fmt: skip
        torch.testing.assert_close(got[b], alone, rtol=1e-12, atol=1e-12)
    ref_mi = ref_mi_deterministic if model == "deterministic" else ref_mi_expected
    ref = [ref_mi(lo[2].numpy(), p.tolist(), sensor, res, (0, 0)) for p in poses[2, :4]]
    np.testing.assert_allclose(got[2, :4].numpy(), ref, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("model,seen_only", [("deterministic", True), ("deterministic", False),
                                             ("expected", False)])  # fmt: skip
@pytest.mark.parametrize("where", ["inside", "corner", "edge"])
def test_one_trials_crop_slice_equals_the_gathered_crop(model, seen_only, where):
    """One trial's crop is a slice of its belief (edges repeated past the border), several
    trials' a clamped gather: the same maps and starts, bit for bit, with or without rows."""
    from torch_explore.decision.information import _crops

    h, w, k = 40, 36, 6
    sensor = te.RangeSensor()
    lo = _belief(h, w, 21).unsqueeze(0)
    cells = {"inside": [[10, 12], [20, 25], [14, 14]], "corner": [[0, 0], [3, 5]],
             "edge": [[35, 20], [30, 39]]}[where]  # fmt: skip
    cells = torch.tensor([cells])  # 1 x n x 2 (column, row)
    one, s1 = _crops(lo, cells, k, sensor, model, seen_only)
    two, s2 = _crops(lo.expand(2, h, w), cells.expand(2, -1, -1), k, sensor, model, seen_only)
    rows, s3 = _crops(lo.expand(3, h, w), cells, k, sensor, model, seen_only,
                      select=torch.tensor([2]))  # fmt: skip
    assert torch.equal(s1, s2[:1]) and torch.equal(s1, s3)
    for name in ("gain_free", "gain_occ", "gain_seen", "blocked", "prob"):
        a, b, c = (getattr(m, name) for m in (one, two, rows))
        assert (a is None) == (b is None) == (c is None)
        if a is not None:
            assert torch.equal(a, b[:1]) and torch.equal(a, c), name
            assert not a[:, one.zero_slot :].any()  # the zero half


@pytest.mark.parametrize("bad,error,match", [
    ([[math.nan, 0.1, 0.0]], te.InvalidValueError, "finite"),
    ([[0.1, math.inf, 0.0]], te.InvalidValueError, "finite"),
    ([[0.1, 0.1, math.nan]], te.InvalidValueError, "finite"),
    ([[0.1, 0.1, math.inf]], te.InvalidValueError, "finite"),
    ([[0.1, 0.1, 0.0], [0.6, 0.1, 0.0]], te.OutOfMapError, "1 outside, first"),
    ([[0.1, -0.01]], te.OutOfMapError, "inside the map"),
])  # fmt: skip
def test_bad_poses_are_named(bad, error, match):
    grid = te.OccupancyGrid.unknown((10, 10), 0.05)
    with pytest.raises(error, match=match):
        te.predict_information(grid, torch.tensor(bad), te.RangeSensor(fov=math.pi))
