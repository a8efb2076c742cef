"""Property tests over the public API (hypothesis): over random small grids, resolutions,
origins, poses (NaN, inf and off-map among them), headings, fields of view and beliefs (with
+-inf log-odds), every call returns finite results of the documented shapes or raises a
TorchExploreError; batched equals stacked; RayCaster equals cast_rays.

The default suite runs a bounded profile (a few dozen examples per property, about a minute in
all); ``make test-slow`` runs the same properties with many more examples.
"""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import torch_explore as te

FAST = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
SLOW = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

RES = st.sampled_from([0.05, 0.1, 0.037])
ORIGIN = st.tuples(st.floats(-3, 3), st.floats(-3, 3))
COORD = st.one_of(st.floats(-0.2, 1.2), st.just(math.nan), st.just(math.inf))


@st.composite
def worlds(draw):
    """A small random world: occupancy, a belief with some certain cells, geometry, sensor."""
    h, w = draw(st.integers(4, 16)), draw(st.integers(4, 16))
    seed = draw(st.integers(0, 2**31 - 1))
    g = torch.Generator().manual_seed(seed)
    occupied = torch.rand(h, w, generator=g) < draw(st.floats(0.0, 0.4))
    logodds = torch.randn(h, w, generator=g, dtype=torch.float64) * 2
    certain = torch.rand(h, w, generator=g)
    logodds[certain < 0.05] = math.inf
    logodds[certain > 0.95] = -math.inf
    fov = draw(st.sampled_from([2 * math.pi, math.pi / 2, 4.0]))
    beams = draw(st.integers(1, 40))
    sensor = te.RangeSensor(num_beams=beams, max_range=draw(st.floats(0.05, 0.6)), fov=fov)
    return occupied, logodds, draw(RES), draw(ORIGIN), sensor, g


def poses_in(h, w, res, origin, n, fractions, heading):
    """`n x 2` (or `n x 3`) poses at grid fractions of the map (outside [0, 1): off the map)."""
    xy = torch.tensor(fractions[: 2 * n], dtype=torch.float64).view(n, 2)
    xy = xy * torch.tensor([w * res, h * res], dtype=torch.float64)
    xy = xy + torch.tensor(origin, dtype=torch.float64)
    if heading is None:
        return xy
    return torch.cat((xy, torch.full((n, 1), heading, dtype=torch.float64)), dim=1)


def finite_or_library_error(fn):
    """``fn()``'s result, or None when it raised a TorchExploreError (any other error fails)."""
    try:
        return fn()
    except te.TorchExploreError:
        return None


def check_casting_and_mi(world, fractions, heading, n):
    occupied, logodds, res, origin, sensor, _ = world
    h, w = occupied.shape
    poses = poses_in(h, w, res, origin, n, fractions, heading)
    ranges = finite_or_library_error(lambda: te.cast_rays(occupied, poses, sensor, res, origin))
    valid = bool(torch.isfinite(poses).all()) and bool(
        ((poses[:, :2] - torch.tensor(origin, dtype=torch.float64)) / res >= 0).all()
        and ((poses[:, 0] - origin[0]) / res < w).all()
        and ((poses[:, 1] - origin[1]) / res < h).all()
    )
    if ranges is None:
        return
    assert valid, "poses off the map or not finite were accepted"
    assert ranges.shape == (n, sensor.num_beams)
    assert bool(torch.isfinite(ranges).all()) and bool((ranges >= 0).all())
    assert bool((ranges <= sensor.max_range).all())
    if sensor.max_crossings(res) + 1 <= 254:
        caster = te.RayCaster(occupied, sensor, res, origin)
        assert torch.equal(caster.cast(poses), ranges)
    stacked = torch.stack([te.cast_rays(occupied, p.view(1, -1), sensor, res, origin)[0]
                           for p in poses])  # fmt: skip
    assert torch.equal(stacked, ranges)
    grid = te.OccupancyGrid(logodds, res, origin)
    for model in te.MODELS:
        mi = te.predict_information(grid, poses, sensor, model)
        assert mi.shape == (n,) and bool(torch.isfinite(mi).all())
        clamped = bool(((logodds >= sensor.logodds_min) & (logodds <= sensor.logodds_max)).all())
        if model == "deterministic" and clamped:  # (a belief beyond the clamp can lose bits)
            assert bool((mi >= -1e-9).all())
        one = torch.cat([te.predict_information(grid, p.view(1, -1), sensor, model)
                         for p in poses])  # fmt: skip
        torch.testing.assert_close(one, mi, rtol=1e-9, atol=1e-9)
    new = grid.integrate_scan(poses[0], ranges[0], sensor)
    assert new.logodds.shape == (h, w) and not bool(torch.isnan(new.logodds).any())


POSE_ARGS = dict(
    fractions=st.lists(COORD, min_size=8, max_size=8),
    heading=st.one_of(st.none(), st.floats(-7, 7), st.just(math.nan)),
    n=st.integers(1, 4),
)


@FAST
@given(world=worlds(), **POSE_ARGS)
def test_casting_and_mi_return_finite_results_or_library_errors(world, fractions, heading, n):
    check_casting_and_mi(world, fractions, heading, n)


@pytest.mark.slow
@SLOW
@given(world=worlds(), **POSE_ARGS)
def test_casting_and_mi_properties_long(world, fractions, heading, n):
    check_casting_and_mi(world, fractions, heading, n)


def check_decision(world, fraction, strategy, headings):
    occupied, logodds, res, origin, sensor, _ = world
    h, w = occupied.shape
    grid = te.OccupancyGrid(logodds.float(), res, origin)
    pose = poses_in(h, w, res, origin, 1, fraction, None)[0].float()
    hp = None
    if headings > 1 and strategy == "gp":
        hp = te.load_hyperparameters("experiments/hyperparameters_fov90.json")
    config = te.ExplorationConfig(strategy=strategy, samples=4, sensor=sensor, headings=headings,
                                  action_radius=max(res, 0.2), hyperparameters=hp)  # fmt: skip
    planner = te.Planner(config, seed=1)
    before = {k: v.clone() for k, v in planner.state_dict().items()}
    decision = finite_or_library_error(lambda: planner.decide(grid, pose))
    if decision is None:
        after = planner.state_dict()
        assert all(torch.equal(before[k], after[k]) for k in before)
        return
    d = config.pose_dims
    assert decision.target.shape == (d,) and bool(torch.isfinite(decision.target).all())
    assert grid.contains(decision.target[:2].view(1, 2))[0]
    assert decision.sample_mi.shape == (4,) and bool(torch.isfinite(decision.sample_mi).all())


DECISION_ARGS = dict(
    fraction=st.lists(st.one_of(st.floats(0.0, 0.999), st.just(math.nan), st.just(1.5)),
                      min_size=2, max_size=2),
    strategy=st.sampled_from(["da", "gp", "svr", "dense", "random", "bki"]),
    headings=st.sampled_from([1, 1, 4]),
)  # fmt: skip


@FAST
@given(world=worlds(), **DECISION_ARGS)
def test_decisions_are_finite_in_the_map_or_library_errors(world, fraction, strategy, headings):
    if strategy == "bki" and headings > 1:
        strategy = "da"  # BKI over poses needs a fitted heading length
    check_decision(world, fraction, strategy, headings)


@pytest.mark.slow
@SLOW
@given(world=worlds(), **DECISION_ARGS)
def test_decision_properties_long(world, fraction, strategy, headings):
    if strategy == "bki" and headings > 1:
        strategy = "da"
    check_decision(world, fraction, strategy, headings)


@FAST
@given(
    radius=st.one_of(st.floats(-1, 2), st.just(math.nan), st.just("far")),
    samples=st.one_of(st.integers(-2, 30), st.just(2.5)),
    threshold=st.one_of(st.floats(-5, 100), st.just(math.inf)),
    fraction=st.one_of(st.floats(-0.5, 1.5), st.just(math.nan)),
)
def test_configs_are_built_or_refused_with_configuration_errors(radius, samples, threshold,
                                                                 fraction):  # fmt: skip
    try:
        config = te.ExplorationConfig(
            action_radius=radius, samples=samples, info_threshold=threshold,
            entropy_fraction=fraction,
        )  # fmt: skip
    except te.ConfigurationError:
        return
    assert config.action_radius > 0 and config.samples >= 1
    assert math.isfinite(config.info_threshold) and 0 < config.entropy_fraction <= 1


@FAST
@given(action=st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=3),
    st.text(max_size=3),
))  # fmt: skip
def test_environment_actions_step_or_raise_library_errors(action):
    gym = pytest.importorskip("gymnasium")
    env = gym.make("torch_explore/Maze-v0", max_steps=2)
    env.reset(seed=0)
    try:
        obs, reward, *_ = env.step(action)
    except te.TorchExploreError:
        return
    assert math.isfinite(float(reward)) and obs["belief"].shape[0] == 2
