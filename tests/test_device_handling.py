"""The CUDA code path's device handling, checked on CPU (no GPU is lent to the test machine).

A decision step on CUDA tensors runs the eager path; it must not copy tensors to the host and
back behind the user's back. These tests run that path on CPU and record every
``Tensor.cpu()`` and ``Tensor.numpy()`` made from inside the library during
:meth:`~torch_explore.Planner.decide`: none for the information-theoretic strategies, and only
the frontier strategy's documented copy for its CPU graph search.
"""

from __future__ import annotations

import collections
import traceback

import pytest
import torch

import torch_explore as te
from torch_explore import fused

PACKAGE = "torch_explore/"


def host_copies(monkeypatch, fn):
    """Run ``fn`` and count the ``.cpu()`` / ``.numpy()`` calls made from inside the package,
    by calling file."""
    calls: collections.Counter = collections.Counter()
    for name in ("cpu", "numpy"):
        real = getattr(torch.Tensor, name)

        def spy(self, *args, _real=real, _name=name, **kwargs):
            caller = traceback.extract_stack(limit=2)[0].filename.replace("\\", "/")
            if PACKAGE in caller:
                calls[(_name, caller.split(PACKAGE)[-1])] += 1
            return _real(self, *args, **kwargs)

        monkeypatch.setattr(torch.Tensor, name, spy)
    fn()
    monkeypatch.undo()
    return calls


def beliefs():
    """Two robots' beliefs of the maze after one scan each, and their poses."""
    world, sensor = te.maze(seed=0), te.RangeSensor()
    poses = world.random_free_positions(2, seed=3) + 0.01  # off the cell centres
    grids = []
    for p in poses:
        scan = te.cast_rays(world.occupied, p[None], sensor, world.resolution, world.origin)[0]
        grids.append(te.OccupancyGrid.unknown(world.shape, world.resolution).integrate_scan(
            p, scan, sensor).logodds)  # fmt: skip
    return te.OccupancyGrid(torch.stack(grids), world.resolution, world.origin), poses


@pytest.mark.parametrize(
    "strategy", ["gp", "da", "svr", "bki", "dense", "random", "gp-ucb", "bki-ucb"]
)
def test_information_strategies_keep_the_step_on_the_device(monkeypatch, strategy):
    grid, poses = beliefs()
    planner = te.Planner(te.ExplorationConfig(strategy=strategy, samples=10), (2,), seed=0)
    with fused.use_fused(False):  # the path CUDA tensors take
        calls = host_copies(monkeypatch, lambda: [planner.decide(grid, poses) for _ in range(3)])
    assert not calls, f"host copies in the step: {dict(calls)}"


def test_frontier_copies_only_for_its_graph_search(monkeypatch):
    """(And the spy sees copies made inside the package: the check above can fail.)"""
    grid, poses = beliefs()
    planner = te.Planner(te.ExplorationConfig(strategy="frontier"), (2,), seed=0)
    with fused.use_fused(False):
        calls = host_copies(monkeypatch, lambda: planner.decide(grid, poses))
    assert calls and {file for _, file in calls} == {"strategies/frontier.py"}
