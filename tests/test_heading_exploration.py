"""Exploration over (x, y, theta) with a limited field of view (issue 16): the Planner returns
headings, rotating in place is an action, the lockstep MapUpdate turns the true scans with the
heading (equal to replaying the trajectory's scans), batched equals single, and the surrogates
need a heading length scale."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

import torch_explore as te

NARROW = te.RangeSensor(num_beams=90, fov=math.pi / 2)


def config(strategy: str, **kw) -> te.ExplorationConfig:
    return te.ExplorationConfig(**{"strategy": strategy, "sensor": NARROW, "max_steps": 25, **kw})


def test_defaults_and_positions_stay_positions():
    assert te.ExplorationConfig().num_headings == 1
    assert config("da").num_headings == te.planning.DEFAULT_HEADINGS == 8
    assert config("da", headings=1).pose_dims == 2
    with pytest.raises(te.ConfigurationError, match="headings"):
        config("da", headings=0)


@pytest.mark.parametrize("strategy", ["da", "dense", "random"])
def test_trajectories_turn_and_scans_replay(strategy):
    world = te.maze(seed=0)
    start = world.random_free_position(seed=2)
    cfg = config(strategy)
    res = te.run_trial(world, start, cfg, seed=1)
    traj = res.trajectory
    assert traj.shape[1] == 3 and len(res.steps) > 5
    values = set(te.heading_values(8).float().tolist())
    assert {round(t, 6) for t in traj[1:, 2].tolist()} <= {round(v, 6) for v in values}
    # replay: the start's scan, then one scan per move, each turned by its heading
    belief = world.unknown_grid()
    for pose in traj:
        ranges = te.cast_rays(world.occupied, pose.view(1, 3).float(), NARROW, 0.05)[0]
        belief = belief.integrate_scan(pose.float(), ranges, NARROW)
    assert torch.equal(belief.logodds, res.belief)
    assert res.final_entropy == pytest.approx(float(te.binary_entropy(belief.logodds.double())
                                                     .sum()), rel=1e-8)  # fmt: skip
    steps = (traj[1:, :2] - traj[:-1, :2]).norm(dim=1)
    assert res.path_length == pytest.approx(float(steps.sum()), abs=1e-4)


def test_rotating_in_place_happens_and_batches_equal_singles():
    world = te.maze(seed=0)
    starts = world.random_free_positions(4, seed=5)
    cfg = config("dense", max_steps=30)
    batch = te.run_trials([world] * 4, starts, cfg, [0, 1, 2, 3])
    turns = 0
    for i, r in enumerate(batch):
        single = te.run_trial(world, starts[i], cfg, seed=i)
        assert [s.action for s in r.steps] == [s.action for s in single.steps]
        assert torch.equal(r.belief, single.belief)
        turns += sum(s.action[:2] == s.pose[:2] and not s.backtrack for s in r.steps)
    assert turns >= 1  # some steps only turn the sensor


def test_planner_decides_poses_and_keeps_them_in_its_history():
    world = te.maze(seed=0)
    pose = world.random_free_position(seed=3)
    planner = te.Planner(config("da"), seed=0)
    belief = world.unknown_grid()
    for _ in range(4):
        p3 = pose if pose.shape[0] == 3 else torch.cat((pose, torch.zeros(1)))
        ranges = te.cast_rays(world.occupied, p3.view(1, 3), NARROW, 0.05)[0]
        belief = belief.integrate_scan(p3, ranges, NARROW)
        d = planner.decide(belief, p3)
        assert d.target.shape == (3,) and d.space.positions.shape[-1] == 3
        pose = d.target
    assert planner.history().shape[1] == 3


def test_regression_needs_a_heading_lengthscale():
    world = te.maze(seed=0)
    start = world.random_free_position(seed=2)
    hp = te.default_hyperparameters()  # the 360-degree fit: positions only
    assert hp.gp.heading_lengthscale is None
    with pytest.raises(te.ConfigurationError, match="heading_lengthscale"):
        te.run_trial(world, start, config("gp", hyperparameters=hp), seed=0)
    hp = dataclasses.replace(hp, gp=dataclasses.replace(hp.gp, heading_lengthscale=1.0))
    for strategy in ("gp", "svr"):
        res = te.run_trial(world, start, config(strategy, hyperparameters=hp), seed=0)
        assert len(res.steps) == 25 and res.final_entropy < res.initial_entropy
    with pytest.raises(te.ConfigurationError, match="BKI"):
        te.run_trial(world, start, config("bki", hyperparameters=hp), seed=0)
    hp = dataclasses.replace(hp, bki_heading_lengthscale=1.0)
    for strategy in ("bki", "bki-ucb"):
        res = te.run_trial(world, start, config(strategy, hyperparameters=hp), seed=0)
        assert len(res.steps) == 25 and res.trajectory.shape[1] == 3


@pytest.mark.parametrize("degrees", [90, 180, 240, 270])
def test_the_default_runs_on_any_scanner(degrees):
    """No fit of one's own: the GP and the SVR over poses take the packaged fit of the
    sensor's field of view (its heading length scale), without a warning."""
    import warnings

    sensor = te.RangeSensor(num_beams=degrees, fov=math.radians(degrees))
    world = te.maze(seed=0)
    start = world.random_free_position(seed=2)
    packaged = te.default_hyperparameters(sensor.fov)
    assert packaged.gp.heading_lengthscale > 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for strategy in ("gp", "svr"):
            cfg = config(strategy, sensor=sensor, max_steps=6)
            assert cfg.resolved_hyperparameters() is packaged
            res = te.run_trial(world, start, cfg, seed=0)
            assert len(res.steps) == 6 and res.final_entropy < res.initial_entropy


def test_a_field_of_view_far_from_every_fit_warns():
    from torch_explore.models.hyperparameters import DefaultHyperparametersWarning

    with pytest.warns(DefaultHyperparametersWarning, match="135-degree field of view"):
        hp = te.default_hyperparameters(math.radians(135))
    assert hp is te.default_hyperparameters(math.pi)  # the nearest (a tie: the wider)
    assert te.default_hyperparameters(math.radians(200)) is te.default_hyperparameters(math.pi)
    assert te.default_hyperparameters(2 * math.pi) is te.default_hyperparameters()


def test_frontier_waypoints_keep_the_heading():
    world = te.maze(seed=0)
    start = world.random_free_position(seed=2)
    res = te.run_trial(world, start, config("frontier", max_steps=12), seed=0)
    moves = [s for s in res.steps if s.frontier]
    assert moves and all(s.action[2] == s.pose[2] for s in moves)
