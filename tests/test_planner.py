"""The Planner: Algorithm 1's decision step for robots and simulators that are not ours."""

from __future__ import annotations

import math
from typing import ClassVar

import pytest
import torch

import torch_explore as te
from torch_explore.planning.config import step_seed


def scanned_belief(world, poses, sensor):
    """Beliefs `B x H x W` after one true scan at each pose `B x 2`."""
    b = poses.shape[0]
    occ = world.occupied.expand(b, -1, -1)
    ranges = te.cast_rays(occ, poses.unsqueeze(1), sensor, world.resolution, world.origin)
    grid = te.OccupancyGrid.unknown((b, *world.shape), world.resolution, world.origin)
    return grid.integrate_scan(poses, ranges[:, 0], sensor)


@pytest.fixture(scope="module")
def world():
    return te.maze(seed=0)


@pytest.mark.parametrize("strategy", ["da", "gp", "svr", "dense"])
def test_decision_fields_and_one_robot(world, strategy):
    sensor = te.RangeSensor()
    pose = world.random_free_position(seed=3)
    belief = scanned_belief(world, pose.view(1, 2), sensor)[0]
    planner = te.Planner(te.ExplorationConfig(strategy=strategy, samples=10), seed=4)
    d = planner.decide(belief, pose)
    assert d.target.shape == (2,) and d.value.shape == ()
    assert bool(d.informative) and not bool(d.backtracked) and not bool(d.exhausted)
    assert d.space.positions.shape[-1] == 2 and d.space.mask.ndim == 1
    assert d.sample.positions.shape == (10, 2) and d.sample_mi.shape == (10,)
    assert d.action_values.shape == d.space.mask.shape == d.action_set.shape
    # the target is an action of the space, and the best candidate
    hit = (d.space.positions == d.target).all(-1) & d.space.mask
    assert bool(hit.any())
    assert float(d.value) == float(d.values.values.max())
    assert float(d.action_values.max()) == float(d.value)
    assert bool(d.action_set.any()) and bool(d.action_set[hit].all())
    assert d.seconds >= d.mi_seconds > 0 and d.strategy_seconds >= 0
    if strategy == "da":  # values over the samples, by their exact MI
        assert d.values.index is not None
        assert torch.equal(d.values.values, torch.where(d.sample.mask, d.sample_mi, -math.inf))
    else:
        assert d.values.index is None and d.values.values.shape == d.space.mask.shape
    assert planner.history().shape == (2, 2)  # the pose and the target
    assert torch.equal(planner.history()[1], d.target)


def test_seeded_decisions_use_the_robot_seed_and_decision_count(world):
    sensor = te.RangeSensor()
    pose = world.random_free_position(seed=3)
    belief = scanned_belief(world, pose.view(1, 2), sensor)[0]
    config = te.ExplorationConfig(strategy="gp", samples=10)
    a = te.Planner(config, seed=7).decide(belief, pose)
    b = te.Planner(config, seed=7).decide(belief, pose)
    assert torch.equal(a.target, b.target) and torch.equal(a.sample_mi, b.sample_mi)
    space = te.action_space(belief, pose, sensor)
    want = te.sample_actions(space, 10, step_seed(7, 1))
    assert torch.equal(a.sample.index, want.index)


def test_batched_equals_stacked(world):
    sensor = te.RangeSensor()
    poses = world.random_free_positions(4, seed=9)
    poses[1] += torch.tensor([0.011, -0.017])  # anywhere in a free cell
    beliefs = scanned_belief(world, poses, sensor)
    config = te.ExplorationConfig(strategy="svr", samples=10)
    batched = te.Planner(config, (4,), seed=[3, 4, 5, 6])
    singles = [te.Planner(config, seed=s) for s in (3, 4, 5, 6)]
    for _ in range(3):
        d = batched.decide(beliefs, poses)
        for i, planner in enumerate(singles):
            di = planner.decide(beliefs[i], poses[i])
            assert torch.equal(d.target[i], di.target)
            assert float(d.value[i]) == float(di.value)
            assert bool(d.backtracked[i]) == bool(di.backtracked)
        poses = d.target
        beliefs = scanned_belief(world, poses, sensor)


def test_backtracking_and_exhaustion_follow_the_history():
    """On a fully known map nothing is informative: the robot walks its history back."""
    world = te.maze(seed=0)
    sensor = te.RangeSensor()
    known = te.OccupancyGrid(
        torch.where(world.occupied, sensor.logodds_max, sensor.logodds_min).float(),
        world.resolution,
        world.origin,
    )
    poses = world.random_free_positions(3, seed=1)
    planner = te.Planner(te.ExplorationConfig(strategy="gp"), seed=0)
    state = {"history": torch.cat((poses.unsqueeze(0), torch.zeros(1, 5, 2)), dim=1),
             "length": torch.tensor([3]), "steps": torch.tensor([3]),
             "seeds": torch.tensor([0])}  # fmt: skip
    planner.load_state_dict(state)
    d = planner.decide(known, poses[2])
    assert bool(d.backtracked) and not bool(d.informative)
    assert torch.equal(d.target, poses[1]) and planner.history().shape == (2, 2)
    d = planner.decide(known, poses[1])
    assert torch.equal(d.target, poses[0]) and bool(d.backtracked)
    d = planner.decide(known, poses[0])
    assert bool(d.exhausted) and torch.equal(d.target, poses[0])
    assert int(planner.decisions) == 6


def test_state_dict_round_trip_reproduces_decisions(world):
    sensor = te.RangeSensor()
    poses = world.random_free_positions(2, seed=2)
    config = te.ExplorationConfig(strategy="gp", samples=10)
    planner = te.Planner(config, (2,), seed=10)

    def walk(p, pose, k):
        out = []
        for _ in range(k):
            d = p.decide(scanned_belief(world, pose, sensor), pose)
            pose = d.target
            out.append(d.target)
        return pose, out

    pose, _ = walk(planner, poses, 3)
    saved = planner.state_dict()
    _, first = walk(planner, pose, 3)
    other = te.Planner(config, (2,), seed=0)
    other.load_state_dict(saved)
    _, again = walk(other, pose, 3)
    assert all(torch.equal(a, b) for a, b in zip(first, again, strict=True))
    planner.reset([1])
    assert planner.history(1).shape == (0, 2) and planner.history(0).shape[0] >= 2
    assert planner.decisions.tolist() == [6, 0]
    with pytest.raises(te.InvalidShapeError, match="state must hold"):
        te.Planner(config, (3,)).load_state_dict(saved)


def test_history_grows_past_its_capacity(world):
    sensor = te.RangeSensor()
    pose = world.random_free_position(seed=5)
    planner = te.Planner(te.ExplorationConfig(strategy="da"), seed=1, history_capacity=2)
    for _ in range(6):
        belief = scanned_belief(world, pose.view(1, 2), sensor)[0]
        pose = planner.decide(belief, pose).target
    assert planner.history().shape[0] == 7


def test_subset_of_robots(world):
    sensor = te.RangeSensor()
    poses = world.random_free_positions(3, seed=4)
    beliefs = scanned_belief(world, poses, sensor)
    config = te.ExplorationConfig(strategy="gp", samples=10)
    full = te.Planner(config, (3,), seed=0).decide(beliefs, poses)
    part = te.Planner(config, (3,), seed=0)
    d = part.decide(beliefs[[0, 2]], poses[[0, 2]], robots=[0, 2])
    assert torch.equal(d.target, full.target[[0, 2]])
    assert part.decisions.tolist() == [1, 0, 1]


class NearestUnknown:
    """A user's strategy: value every action by the unknown cells around it (no MI)."""

    name: ClassVar[str] = "nearest-unknown"
    exact: ClassVar[bool] = False

    def __call__(self, problem: te.DecisionProblem) -> te.StrategyValues:
        p = problem.belief.probability()  # B x H x W
        unknown = ((p - 0.5).abs() < 0.01).float().unsqueeze(1)
        counts = torch.nn.functional.conv2d(unknown, torch.ones(1, 1, 9, 9), padding=4)[:, 0]
        rows, cols = problem.space.cells[..., 0], problem.space.cells[..., 1]
        b = torch.arange(rows.shape[0]).unsqueeze(1)
        return problem.over_space(counts[b, rows, cols])


def test_user_defined_strategy_plugs_in(world):
    te.register_strategy(NearestUnknown)
    assert "nearest-unknown" in te.available_strategies()
    sensor = te.RangeSensor()
    start = world.random_free_position(seed=2)
    for strategy in ("nearest-unknown", NearestUnknown()):
        config = te.ExplorationConfig(strategy=strategy, samples=5, max_steps=30)
        assert config.strategy_name == "nearest-unknown"
        res = te.run_trial(world, start, config, seed=0)
        assert len(res.steps) == 30 and res.final_entropy < res.initial_entropy
    belief = scanned_belief(world, start.view(1, 2), sensor)[0]
    d = te.Planner(te.ExplorationConfig(strategy=NearestUnknown())).decide(belief, start)
    assert bool(d.informative)


def test_bad_input():
    world = te.maze(seed=0)
    belief = world.unknown_grid()
    planner = te.Planner(te.ExplorationConfig(), (2,))
    with pytest.raises(te.InvalidShapeError, match="belief must be"):
        planner.decide(belief, torch.ones(2, 2))
    beliefs = te.OccupancyGrid.unknown((2, *world.shape), 0.05)
    with pytest.raises(te.InvalidShapeError, match="pose must be"):
        planner.decide(beliefs, torch.ones(3, 2))
    with pytest.raises(te.InvalidValueError, match="finite"):
        planner.decide(beliefs, torch.tensor([[1.0, 1.0], [math.nan, 1.0]]))
    with pytest.raises(te.OutOfMapError):
        planner.decide(beliefs, torch.tensor([[1.0, 1.0], [100.0, 1.0]]))
    with pytest.raises(te.InvalidDtypeError, match="OccupancyGrid"):
        planner.decide(torch.zeros(2, 5, 5), torch.ones(2, 2))
    with pytest.raises(te.InvalidValueError, match="robots must be"):
        planner.decide(beliefs[:1], torch.ones(1, 2), robots=[5])
    with pytest.raises(te.InvalidValueError, match="seed"):
        te.Planner(te.ExplorationConfig(), (2,), seed=[1, 2, 3])
    with pytest.raises(te.ConfigurationError, match="strategy must be"):
        te.ExplorationConfig(strategy="magic")
    with pytest.raises(te.ConfigurationError, match="strategy must be"):
        te.ExplorationConfig(strategy=object())
    with pytest.raises(te.ConfigurationError, match="taken"):

        class Impostor:
            name = "gp"

        te.register_strategy(Impostor)
