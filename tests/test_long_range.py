"""Real scanners' ranges at fine cells: beams longer than the 253 cells the cell-centred
stencils once took (their blocked-cell counts now exact in int32 past 254 cells): MI at cell
centres and anywhere in the cell, fused and eager, both beam models, casting and scan
integration equal their slow references; a window past the stencil budget is refused naming
what to change."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from reference import ref_cast, ref_integrate, ref_mi_deterministic, ref_mi_expected

import torch_explore as te
from torch_explore.fused import fused_available, use_fused


def setting(max_range: float, res: float, cells: int, beams: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    origin = (0.3, -0.2)
    occ = torch.rand(cells, cells, generator=g) < 0.002
    known = torch.rand(cells, cells, generator=g) < 0.5
    lo = torch.where(known, torch.where(occ, 2.0, -1.5), 0.0).double()
    grid = te.OccupancyGrid(lo, res, origin)
    sensor = te.RangeSensor(num_beams=beams, max_range=max_range)
    at = torch.tensor([[cells // 2, cells // 2], [cells // 10, cells - 7], [cells - 3, 5]])
    poses = torch.stack([origin[0] + (at[:, 1].double() + 0.5) * res,
                         origin[1] + (at[:, 0].double() + 0.5) * res], -1)  # fmt: skip
    return occ, grid, sensor, poses, origin


@pytest.mark.parametrize("model", ["deterministic", "expected"])
@pytest.mark.parametrize("centred", [True, False])
def test_mi_past_253_cells_equals_the_reference(model, centred):
    """16 m at 5 cm: 320 cells a beam, ~450 on a diagonal (the stencils' counts in int32)."""
    _, grid, sensor, poses, origin = setting(16.0, 0.05, 400, 90)
    if not centred:
        poses = poses + torch.tensor([0.011, -0.017], dtype=torch.float64)
    ref = ref_mi_deterministic if model == "deterministic" else ref_mi_expected
    want = torch.tensor([ref(grid.logodds.numpy(), p.tolist(), sensor, 0.05, origin)
                         for p in poses[:2]], dtype=torch.float64)  # fmt: skip
    with use_fused(False):
        eager = te.predict_information(grid, poses, sensor, model)
    torch.testing.assert_close(eager[:2], want, rtol=1e-9, atol=1e-9)
    if fused_available():
        fused = te.predict_information(grid, poses, sensor, model)
        torch.testing.assert_close(fused, eager, rtol=1e-10, atol=1e-9)
    # the short-beam path (uint8 counts) is what it was: one of the poses at 1 m
    short = te.RangeSensor(num_beams=90, max_range=1.0)
    with use_fused(False):
        near = te.predict_information(grid, poses[:1], short, model)
    want = ref(grid.logodds.numpy(), poses[0].tolist(), short, 0.05, origin)
    assert float(near[0]) == pytest.approx(want, rel=1e-9)


def test_casting_and_scan_integration_at_long_range():
    occ, grid, sensor, poses, origin = setting(16.0, 0.05, 400, 90, seed=3)
    poses = poses.float().double()  # the grid's float32 centres, as maps give them
    ranges = te.cast_rays(occ, poses.view(1, 3, 2), sensor, 0.05, origin)[0]
    want = np.array([ref_cast(occ.numpy(), p.tolist(), sensor, 0.05, origin) for p in poses])
    np.testing.assert_allclose(ranges.numpy(), want, atol=1e-6, rtol=0)
    assert bool((ranges > 8.0).any())  # beams that reach far
    got = grid.integrate_scan(poses[0], ranges[0], sensor).logodds.numpy()
    ref = ref_integrate(grid.logodds.numpy(), poses[0].tolist(), ranges[0].tolist(), sensor,
                        0.05, origin)  # fmt: skip
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


def test_a_window_past_the_budget_is_refused_naming_what_to_change(monkeypatch):
    from torch_explore.sensing import stencils

    monkeypatch.setattr(stencils, "STENCIL_WINDOW_CELLS", 1000)
    sensor = te.RangeSensor(max_range=1.371)  # (a range no other test caches a stencil of)
    with pytest.raises(te.InvalidValueError, match=r"lower max_range \(the usable range\)"):
        stencils.stencil(sensor, 0.05, torch.float64, torch.device("cpu"))


@pytest.mark.slow
@pytest.mark.parametrize("max_range, res", [(80.0, 0.05), (30.0, 0.025)])
def test_real_scanner_ranges_at_fine_cells(max_range, res):
    """The issue's ranges: 80 m at 5 cm (1,600 cells a beam) and 30 m at 2.5 cm, one pose at
    a cell centre against the slow reference, fused and eager."""
    cells = int(max_range / res) + 20
    g = torch.Generator().manual_seed(9)
    known = torch.rand(cells, cells, generator=g) < 0.3
    occ = torch.rand(cells, cells, generator=g) < 0.0005
    lo = torch.where(known, torch.where(occ, 2.0, -1.5), 0.0).double()
    grid = te.OccupancyGrid(lo, res)
    sensor = te.RangeSensor(num_beams=180, fov=math.pi, max_range=max_range)
    pose = torch.tensor([[(cells // 2 + 0.5) * res, (cells // 2 + 0.5) * res]],
                        dtype=torch.float64)  # fmt: skip
    want = ref_mi_deterministic(lo.numpy(), pose[0].tolist(), sensor, res, (0.0, 0.0))
    with use_fused(False):
        eager = te.predict_information(grid, pose, sensor)
    assert float(eager[0]) == pytest.approx(want, rel=1e-9)
    if fused_available():
        assert float(te.predict_information(grid, pose, sensor)[0]) == pytest.approx(want, rel=1e-9)
