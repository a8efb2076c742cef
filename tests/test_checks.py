"""The public boundary's position checks: ``check_poses_in_map`` and ``check_finite`` decide
every input as torch's grid coordinates and ``isfinite`` do, whether they take the NumPy path
(float32 / float64 CPU tensors, the fused path on) or torch's (other dtypes, other devices,
the eager reference), with the same messages."""

from __future__ import annotations

import math

import pytest
import torch

from torch_explore import fused
from torch_explore._checks import check_finite, cpu_values
from torch_explore._geometry import grid_coordinates
from torch_explore.exceptions import InvalidValueError, OutOfMapError
from torch_explore.sensing.bounds import check_poses_in_map

MAPS = [((120, 180), 0.05, (0.0, 0.0)), ((37, 53), 0.037, (-12.345678, 7.654321)),
        ((9, 4), 0.1, (0.1, -3.7))]  # fmt: skip


def random_maps(n: int, seed: int) -> list:
    """``n`` maps of random sizes, resolutions and origins (their edges round differently in
    each dtype)."""
    g = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(n):
        h, w = (int(v) for v in torch.randint(1, 400, (2,), generator=g))
        res = float(torch.rand(1, generator=g) * 0.2 + 0.01)
        origin = tuple(
            float(v) for v in (torch.rand(2, generator=g, dtype=torch.float64) - 0.5) * 100
        )
        out.append(((h, w), res, origin))
    return out


def inside_by_torch(poses, shape, res, origin) -> bool:
    """The reference: torch's grid coordinates, every position in ``[0, W) x [0, H)``."""
    gx, gy = grid_coordinates(poses, res, origin)
    h, w = shape
    return bool(((gx >= 0) & (gx < w) & (gy >= 0) & (gy < h)).all())


def edge_poses(shape, res, origin, dtype, n, seed) -> torch.Tensor:
    """`n x 2` positions on and next to the map's four edges (up to two ulps either side, in the
    dtype), a few inside, and some NaN / inf."""
    g = torch.Generator().manual_seed(seed)
    h, w = shape
    x = torch.rand(n, generator=g, dtype=torch.float64) * w * res + origin[0]
    y = torch.rand(n, generator=g, dtype=torch.float64) * h * res + origin[1]
    edge = torch.randint(6, (n,), generator=g)
    x = torch.where(edge == 0, torch.tensor(origin[0], dtype=torch.float64), x)
    x = torch.where(edge == 1, torch.tensor(origin[0] + w * res, dtype=torch.float64), x)
    y = torch.where(edge == 2, torch.tensor(origin[1], dtype=torch.float64), y)
    y = torch.where(edge == 3, torch.tensor(origin[1] + h * res, dtype=torch.float64), y)
    p = torch.stack((x, y), 1).to(dtype)
    step = torch.randint(-2, 3, (n, 2), generator=g)  # -2..2 ulps in the dtype
    for _ in range(2):
        up, down = step > 0, step < 0
        p = torch.where(up, torch.nextafter(p, torch.full_like(p, math.inf)), p)
        p = torch.where(down, torch.nextafter(p, torch.full_like(p, -math.inf)), p)
        step = step - up.long() + down.long()
    special = torch.rand(n, generator=g) < 0.02
    p[special, 0] = torch.tensor([math.nan, math.inf, -math.inf])[
        torch.arange(int(special.sum())) % 3
    ].to(dtype)
    return p


def verdict(fn, *args):
    try:
        fn(*args)
    except (OutOfMapError, InvalidValueError) as err:
        return type(err), str(err)
    return None


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64, torch.float16])
@pytest.mark.parametrize("case", range(len(MAPS)))
def test_in_map_check_decides_each_position_as_torch(dtype, case):
    shape, res, origin = MAPS[case]
    poses = edge_poses(shape, res, origin, dtype, 2000, case)
    assert (cpu_values(poses) is not None) == (dtype != torch.float16 and fused.fused_enabled())
    inside = []
    for i in range(poses.shape[0]):  # one position at a time: each is its own verdict
        p = poses[i]
        got = verdict(check_poses_in_map, "pose", p, shape, res, origin)
        assert (got is None) == inside_by_torch(p, shape, res, origin), p
        inside.append(got is None)
    inside = torch.tensor(inside)
    assert 0 < int(inside.sum()) < inside.numel()
    # a batch: rejected as soon as one position is out, with the torch path's message
    assert verdict(check_poses_in_map, "p", poses[inside], shape, res, origin) is None
    got = verdict(check_poses_in_map, "p", poses, shape, res, origin)
    assert got is not None and got[0] is OutOfMapError and "outside, first" in got[1]


@pytest.mark.parametrize("on", [True, False])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_in_map_check_at_the_edges_of_random_maps(dtype, on):
    """Positions a few ulps around the edges of 150 random maps, one at a time, on the NumPy
    path (fused on) and torch's (off)."""
    with fused.use_fused(on):
        for k, (shape, res, origin) in enumerate(random_maps(150, 11)):
            for p in edge_poses(shape, res, origin, dtype, 60, 100 + k):
                got = verdict(check_poses_in_map, "pose", p, shape, res, origin)
                assert (got is None) == inside_by_torch(p, shape, res, origin), (p, origin)


@pytest.mark.parametrize("on", [True, False])
def test_in_map_check_on_views_headings_and_gradients(on):
    """Poses with headings, requiring gradients, strided, empty."""
    shape, res, origin = MAPS[0]
    base = torch.tensor([[1.0, 2.0, 0.3], [8.99, 0.01, -1.0], [9.0, 1.0, 0.0]],
                        dtype=torch.float64, requires_grad=True)  # fmt: skip
    strided = (torch.zeros(4, 6) + 0.5)[:, ::3]  # non-contiguous columns
    with fused.use_fused(on):
        assert verdict(check_poses_in_map, "p", base[:2], shape, res, origin) is None
        assert verdict(check_poses_in_map, "p", base, shape, res, origin)[0] is OutOfMapError
        assert not strided.is_contiguous() and (cpu_values(strided) is not None) == on
        assert verdict(check_poses_in_map, "p", strided, shape, res, origin) is None
        assert verdict(check_poses_in_map, "p", torch.zeros(0, 2), shape, res, origin) is None


@pytest.mark.parametrize("on", [True, False])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64, torch.float16, torch.bfloat16])
def test_finite_check_matches_isfinite(dtype, on):
    g = torch.Generator().manual_seed(3)
    with fused.use_fused(on):
        _finite_cases(g, dtype)


def _finite_cases(g, dtype):
    for k in range(200):
        v = torch.randn(int(torch.randint(0, 5, (1,), generator=g)), 3, generator=g).to(dtype)
        if k % 3 and v.numel():
            v.view(-1)[k % v.numel()] = (math.nan, math.inf, -math.inf)[k % 3]
        got = verdict(check_finite, "x", v)
        assert (got is None) == bool(torch.isfinite(v).all())
        if got is not None:
            bad = "NaN" if bool(torch.isnan(v).any()) else "inf"
            assert got == (InvalidValueError, f"x must be finite, got a tensor containing {bad}")
    assert verdict(check_finite, "n", torch.tensor([1, 2])) is None  # integers: always finite
