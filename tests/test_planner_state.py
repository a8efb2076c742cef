"""The Planner's state cannot be corrupted: a decision either returns or raises before changing
anything (failures injected after each stage), a restored state is checked, bad robot indices
and seeds are clear errors, and a belief of another dtype is handled."""

from __future__ import annotations

import math

import pytest
import torch

import torch_explore as te
import torch_explore.planning.planner as planner_module


def setting():
    world = te.maze(seed=0)
    sensor = te.RangeSensor()
    poses = world.random_free_positions(2, seed=4).float()
    ranges = te.cast_rays(world.occupied, poses.unsqueeze(1), sensor, world.resolution)[:, 0]
    belief = te.OccupancyGrid.unknown((2, *world.shape), world.resolution)
    return world, belief.integrate_scan(poses, ranges, sensor), poses


def snapshot(planner):
    return {k: v.clone() for k, v in planner.state_dict().items()}


def same(a, b):
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


class BoomError(RuntimeError):
    pass


@pytest.mark.parametrize(
    "stage",
    ["action_space_unchecked", "with_headings", "sample_actions", "predict_information_unchecked",
     "strategy", "fallback"],
)  # fmt: skip
def test_a_failure_at_any_stage_changes_nothing(monkeypatch, stage):
    _, belief, poses = setting()
    config = te.ExplorationConfig(strategy="da", fallback="frontier", headings=2,
                                  info_threshold=1e6)  # fmt: skip
    planner = te.Planner(config, batch_shape=(2,), seed=3)
    first = planner.decide(belief, poses)  # a history to keep
    before = snapshot(planner)

    def boom(*args, **kwargs):
        raise BoomError(stage)

    if stage == "strategy":
        monkeypatch.setattr(planner, "strategy", boom)
    elif stage == "fallback":
        monkeypatch.setattr(planner, "_fallback", boom)
    else:
        monkeypatch.setattr(planner_module, stage, boom)
    with pytest.raises(BoomError):
        planner.decide(belief, first.target)
    assert same(snapshot(planner), before)
    monkeypatch.undo()
    # the next decision is the one an untouched planner makes
    twin = te.Planner(config, batch_shape=(2,), seed=3)
    twin.decide(belief, poses)
    a, b = planner.decide(belief, first.target), twin.decide(belief, first.target)
    assert torch.equal(a.target, b.target) and same(snapshot(planner), snapshot(twin))


def test_a_float64_belief_after_a_float32_one_is_decided():
    _, belief, poses = setting()
    planner = te.Planner(te.ExplorationConfig(strategy="da"), batch_shape=(2,), seed=0)
    d32 = planner.decide(belief, poses)
    b64 = te.OccupancyGrid(belief.logodds.double(), belief.resolution, belief.origin)
    d64 = planner.decide(b64, d32.target.double())
    assert d64.target.dtype == torch.float64 and bool(torch.isfinite(d64.target).all())
    assert planner.state_dict()["history"].dtype == torch.float32  # the first poses' dtype
    assert planner.decisions.tolist() == [2, 2]


def test_load_state_dict_checks_everything_before_changing_anything():
    _, belief, poses = setting()
    planner = te.Planner(te.ExplorationConfig(strategy="da"), batch_shape=(2,), seed=0)
    planner.decide(belief, poses)
    good = snapshot(planner)
    bad_pose = dict(good, history=good["history"].clone())
    bad_pose["history"][0, 0, 0] = math.nan
    off_map = dict(good, history=good["history"].clone())
    off_map["history"][1, 0] = torch.tensor([1000.0, 1000.0])
    cases = [
        (dict(good, history=good["history"].tolist()), te.InvalidDtypeError, "history"),
        (dict(good, length=good["length"].float()), te.InvalidDtypeError, "length"),
        (bad_pose, te.InvalidValueError, "finite"),
        (dict(good, steps=-good["steps"] - 1), te.InvalidValueError, "steps"),
        (dict(good, length=good["length"] + 100), te.InvalidValueError, "length"),
        ({k: v for k, v in good.items() if k != "seeds"}, te.InvalidValueError, "seeds"),
        ([1, 2], te.InvalidDtypeError, "dict"),
    ]
    for state, err, match in cases:
        with pytest.raises(err, match=match):
            planner.load_state_dict(state)
        assert same(snapshot(planner), good)
    with pytest.raises(te.OutOfMapError, match="history"):
        planner.load_state_dict(off_map, grid=belief)
    planner.load_state_dict(off_map)  # without a map to check against, accepted as given
    with pytest.raises(te.OutOfMapError, match="ActionHistory"):  # and refused at decide
        planner.decide(belief, poses)
    planner.load_state_dict(good, grid=belief)
    assert same(snapshot(planner), good)


@pytest.mark.parametrize(
    "call, err, match",
    [
        (lambda p, b, x: p.decide(b[:0], x[:0], robots=[]), te.InvalidValueError, "at least"),
        (lambda p, b, x: p.decide(b[:1], x[:1], robots=[5]), te.InvalidValueError, r"\[0, 2\)"),
        (lambda p, b, x: p.decide(b, x, robots=[1, 1]), te.InvalidValueError, "distinct"),
        (lambda p, b, x: p.decide(b[:1], x[:1], robots=[0.5]), te.InvalidValueError, "ints"),
        (lambda p, b, x: p.reset([5]), te.InvalidValueError, r"\[0, 2\)"),
        (lambda p, b, x: p.reset("x"), te.InvalidValueError, "robot indices"),
    ],
)  # fmt: skip
def test_bad_robot_indices_are_clear_errors(call, err, match):
    _, belief, poses = setting()
    planner = te.Planner(te.ExplorationConfig(strategy="da"), batch_shape=(2,), seed=0)
    with pytest.raises(err, match=match):
        call(planner, belief, poses)


@pytest.mark.parametrize("seed", [1.5, "x", [1], [1, 2**63], [True, 2], None])
def test_bad_seeds_are_clear_errors(seed):
    with pytest.raises(te.InvalidValueError, match="seed"):
        te.Planner(te.ExplorationConfig(strategy="da"), batch_shape=(2,), seed=seed)


def test_a_history_is_checked_against_each_map_it_is_decided_on():
    """decide checks each robot's history once per map (and after any change from outside
    the planner), not at every decision: a map that no longer holds the history is refused,
    whichever robots decide; a restored state is checked again."""
    _, belief, poses = setting()
    planner = te.Planner(te.ExplorationConfig(strategy="da"), batch_shape=(2,), seed=0)
    for _ in range(3):
        d = planner.decide(belief, poses)
        poses = d.target
    far = planner.history(0)[:, :2].max(dim=0).values  # the history's largest x, y
    cols, rows = int(far[0] / belief.resolution), int(far[1] / belief.resolution)
    # the history's farthest x cut off
    small = te.OccupancyGrid(belief.logodds[:, : rows + 1, :cols], belief.resolution,
                             belief.origin)  # fmt: skip
    inside = poses.clone()
    inside[:, 0] = inside[:, 0].clamp(max=(cols - 0.5) * belief.resolution)
    inside[:, 1] = inside[:, 1].clamp(max=(rows + 0.5) * belief.resolution)
    with pytest.raises(te.OutOfMapError, match="ActionHistory"):
        planner.decide(small, inside)
    one = te.OccupancyGrid(small.logodds[:1], small.resolution, small.origin)
    with pytest.raises(te.OutOfMapError, match="ActionHistory"):  # robot 0 alone, too
        planner.decide(one, inside[:1], robots=[0])
    planner.decide(belief, poses)  # the first map still holds it
    state = planner.state_dict()
    state["history"][1, 0] = torch.tensor([1000.0, 1000.0])
    planner.load_state_dict(state)
    with pytest.raises(te.OutOfMapError, match="ActionHistory"):  # restored: checked again
        planner.decide(belief, poses)
