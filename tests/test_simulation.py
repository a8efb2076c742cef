"""The simulation's fast paths against the public operations they stand for."""

from __future__ import annotations

import pytest
import torch
from conftest import random_map

import torch_explore as te
from torch_explore.simulation.scans import observe_true_scans


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_true_scans_equal_cast_and_integrate(dtype):
    s = te.RangeSensor()
    b, h, w, origin = 6, 40, 50, (0.2, -0.1)
    worlds = torch.stack([random_map(h, w, d, i) for i, d in enumerate((0.02, 0.1, 0.3))])
    which = torch.tensor([0, 1, 2, 1, 0, 2])
    g = torch.Generator().manual_seed(0)
    cells = torch.stack(
        (torch.randint(h, (b,), generator=g), torch.randint(w, (b,), generator=g)), -1
    )
    cells[0] = torch.tensor([0, 0])  # windows that stick out of the map
    cells[1] = torch.tensor([h - 1, 3])
    cells[2] = torch.tensor([5, w - 1])
    poses = te.cell_to_world(cells, 0.05, origin, dtype)
    worlds[which[3], cells[3, 0], cells[3, 1]] = True  # a pose inside an obstacle sees 0
    lo = (torch.randn(b, h, w, generator=g, dtype=torch.float64) * 0.5).to(dtype)
    ranges = te.cast_rays(worlds[which], poses.unsqueeze(1), s, 0.05, origin).squeeze(1)
    # item i updates trial trials[i] (of a larger batch) with a scan of world which[i]
    trials = torch.tensor([4, 0, 7, 2, 1, 3])
    lo = torch.cat((lo, lo[:2] * 2))  # 8 trials
    ref = te.OccupancyGrid(lo[trials], 0.05, origin).integrate_scan(poses, ranges, s)
    got = lo.clone()
    drop = observe_true_scans(got, worlds, trials, which, poses, s, 0.05, origin)
    want = lo.clone()
    want[trials] = ref.logodds
    assert torch.equal(got, want)
    expected = te.OccupancyGrid(lo[trials], 0.05, origin).entropy() - ref.entropy()
    tol = 1e-9 if dtype == torch.float64 else 1e-3
    torch.testing.assert_close(drop, expected.double(), rtol=tol, atol=tol)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_true_scans_with_windows_inside_the_map(dtype):
    # every window lies in the map: the window is written back whole
    s = te.RangeSensor()
    b, h, w = 4, 90, 100
    worlds = torch.stack([random_map(h, w, d, 10 + i) for i, d in enumerate((0.03, 0.15))])
    which = torch.tensor([0, 1, 1, 0])
    cells = torch.tensor([[30, 30], [45, 50], [60, 70], [40, 61]])
    poses = te.cell_to_world(cells, 0.05, (0.0, 0.0), dtype)
    worlds[:, cells[:, 0], cells[:, 1]] = False
    g = torch.Generator().manual_seed(1)
    lo = (torch.randn(b, h, w, generator=g, dtype=torch.float64) * 0.7).to(dtype)
    ranges = te.cast_rays(worlds[which], poses.unsqueeze(1), s, 0.05).squeeze(1)
    ref = te.OccupancyGrid(lo, 0.05).integrate_scan(poses, ranges, s)
    got = lo.clone()
    drop = observe_true_scans(got, worlds, torch.arange(b), which, poses, s, 0.05, (0.0, 0.0))
    assert torch.equal(got, ref.logodds)
    expected = te.OccupancyGrid(lo, 0.05).entropy() - ref.entropy()
    tol = 1e-9 if dtype == torch.float64 else 1e-3
    torch.testing.assert_close(drop, expected.double(), rtol=tol, atol=tol)


def test_marks_without_observable_cells_are_refused():
    """Marks flag observable cells: without the masks the call says so and writes nothing."""
    s = te.RangeSensor()
    worlds = torch.zeros(1, 30, 30, dtype=torch.bool)
    lo = torch.zeros(1, 30, 30)
    flags = torch.zeros(1, 30, 30, dtype=torch.bool)
    poses = te.cell_to_world(torch.tensor([[15, 15]]), 0.05, (0.0, 0.0), torch.float32)
    one = torch.zeros(1, dtype=torch.long)
    with pytest.raises(te.InvalidValueError, match="observable"):
        observe_true_scans(lo, worlds, one, one, poses, s, 0.05, (0.0, 0.0),
                           marks=(flags, one.view(1, 1)))  # fmt: skip
    assert not lo.any() and not flags.any()


def test_scanner_small_and_large_batches_agree():
    from torch_explore.sensing.scanner import SCAN_CASTER_POSES
    from torch_explore.simulation.state import TrialState

    world = te.maze(seed=3)
    sensor = te.RangeSensor()
    poses = world.random_free_positions(40, seed=2).float()
    state = TrialState([world] * 40, poses, sensor, 0.9)
    occ, which = state.occ, state.which
    assert occ.shape[0] == 1 and torch.equal(which, torch.zeros(40, dtype=torch.long))
    big = state.scanner(which, poses)  # the RayCaster
    small = torch.cat([state.scanner(which[i : i + 4], poses[i : i + 4]) for i in range(0, 40, 4)])
    assert SCAN_CASTER_POSES > 4 and torch.equal(big, small)
    assert torch.equal(big, te.cast_rays(world.occupied, poses, sensor, world.resolution))


def test_steps_run_in_inference_mode_but_leave_no_inference_tensors():
    from torch_explore.decision.information import stencil_mi_constants
    from torch_explore.decision.sampling import _sobol_tables
    from torch_explore.decision.space import _centred_space_constants, _sight_arrays, _sight_stencil
    from torch_explore.planning.config import ExplorationConfig
    from torch_explore.sensing.stencils import _heading_tries, stencil, stencil_tries
    from torch_explore.simulation.lockstep import run_trial
    from torch_explore.world.scans import scan_constants

    caches = (stencil, stencil_tries, _heading_tries, _sight_stencil, _sight_arrays,
              _sobol_tables, stencil_mi_constants, scan_constants,
              _centred_space_constants)  # fmt: skip
    for cache in caches:
        cache.cache_clear()  # built afresh inside the run's inference-mode steps
    world = te.maze(seed=1)
    cfg = ExplorationConfig(strategy="gp", samples=10, max_steps=4)
    res = run_trial(world, world.random_free_position(seed=0), cfg, seed=0)
    assert len(res.steps) == 4
    assert not res.belief.is_inference()
    res.belief.add_(0.0)  # in place, outside inference mode
    sensor = cfg.sensor
    st = stencil(sensor, world.resolution, torch.float32, torch.device("cpu"))
    assert stencil.cache_info().hits >= 1  # the run's build, not a new one
    assert not st.local.is_inference() and not st.beams.is_inference()
    # a cached stencil can be saved for backward by autograd afterwards
    lo = torch.zeros(1, 50, 50, requires_grad=True)
    grid = te.OccupancyGrid(lo, world.resolution)
    poses = te.cell_to_world(torch.tensor([[[20, 20], [30, 25]]]), world.resolution)
    mi = te.predict_information(grid, poses, sensor)
    mi.sum().backward()
    assert lo.grad is not None and bool(torch.isfinite(lo.grad).all())
