"""Small bad inputs across the API give a TorchExploreError naming the argument, the value and
what was expected (or the documented result)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

import torch_explore as te

HP = te.default_hyperparameters()
PLAN = Path(te.__file__).parent / "data" / "maps" / "dungeon" / "train_1.png"
X0 = torch.zeros(0, 2, dtype=torch.float64)
Y0 = torch.zeros(0, dtype=torch.float64)
XS = torch.rand(3, 2, dtype=torch.float64)


@pytest.mark.parametrize("name", ["gp", "svr", "bki"])
def test_surrogates_fitted_to_no_sample_predict_zero(name):
    mean, _ = te.models.make_surrogate(name, HP).fit(X0, Y0).predict(XS, variance=False)
    assert torch.equal(mean, torch.zeros(3, dtype=torch.float64))


def world():
    return te.maze(seed=0)


@pytest.mark.parametrize(
    "call, err, match",
    [
        (lambda: te.run_trial(world(), torch.tensor([1, 1]), te.ExplorationConfig(max_steps=2)),
         te.InvalidDtypeError, "starts must be a floating-point tensor"),
        (lambda: te.maze(seed=-1), te.InvalidValueError, r"seed must be an int seed in \[0, 2"),
        (lambda: te.unstructured(seed=2.5), te.InvalidValueError, "seed must be an int seed"),
        (lambda: world().random_free_positions(-1, seed=0), te.InvalidValueError, "n must be"),
        (lambda: world().random_free_positions(2, seed=2**64), te.InvalidValueError, "seed"),
        (lambda: te.run_trials([world()], world().random_free_positions(1, seed=0),
                               te.ExplorationConfig(max_steps=2), [2**64]),
         te.InvalidValueError, "seeds must be an int seed"),
        (lambda: te.OccupancyGrid.from_ros([0, 0], 2, 1, 0.05, clamp=(0.1,)),
         te.InvalidValueError, "clamp must be a pair"),
        (lambda: te.load_image_map(PLAN, resolution=0.05, start_color=(1, 2)),
         te.InvalidValueError, "start_color must be an"),
        (lambda: te.RangeSensor(max_range="far"), te.ConfigurationError, "max_range"),
        (lambda: te.RangeSensor(prob_hit="x"), te.ConfigurationError, "prob_hit"),
        (lambda: te.sample_actions(te.action_space(world().unknown_grid(),
                                                   world().random_free_position(seed=0),
                                                   te.RangeSensor()), 5, 2**64),
         te.InvalidValueError, "seed must be an int seed"),
    ],
)  # fmt: skip
def test_small_bad_inputs_are_library_errors(call, err, match):
    with pytest.raises(err, match=match):
        call()


def test_bad_hyperparameter_files_are_file_errors(tmp_path):
    (tmp_path / "bad.json").write_bytes(b"\xff\xfe{}")
    with pytest.raises(te.HyperparameterFileError, match="not UTF-8"):
        te.load_hyperparameters(tmp_path / "bad.json")
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(te.HyperparameterFileError, match="nested too deeply"):
        te.load_hyperparameters(tmp_path / "deep.json")


def test_environment_actions_that_are_not_numbers_are_errors():
    gym = pytest.importorskip("gymnasium")
    env = gym.make("torch_explore/Maze-v0", max_steps=3)
    env.reset(seed=0)
    for action in ("up", ["a", "b"]):
        with pytest.raises(te.InvalidValueError, match="action must be numbers"):
            env.step(action)


def test_a_scheduler_that_is_no_address_is_a_configuration_error(capsys):
    pytest.importorskip("dask.distributed")
    from torch_explore.cli import main

    assert main(["experiment", "--config", "experiments/paper.yaml", "--out", "/tmp/unused",
                 "--scheduler", "notaurl", "--trials", "1"]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "--scheduler 'notaurl'" in err and "Traceback" not in err


def test_action_space_memory_follows_the_grid_and_a_budget():
    """At 1 mm cells and a 5 m radius: a small grid costs the grid, not the radius; a grid
    where the candidates would exceed the budget is refused naming the size."""
    sensor = te.RangeSensor(max_range=5.0, num_beams=8)
    small = te.OccupancyGrid(torch.full((10, 10), -2.0), resolution=0.001)
    robot = torch.tensor([0.0055, 0.0045])
    space = te.action_space(small, robot, sensor, radius=5.0)
    assert int(space.counts) == 99  # every other cell of the grid: free and in sight
    big = te.OccupancyGrid(torch.full((3000, 3000), -2.0), resolution=0.001)
    with pytest.raises(te.InvalidValueError, match=r"radius 5 m at 0.001 m cells .* million"):
        te.action_space(big, torch.tensor([1.5005, 1.5005]), sensor, radius=5.0)


@pytest.mark.parametrize("centred", [True, False])
def test_line_of_sight_in_chunks_equals_the_whole_stencil(monkeypatch, centred):
    """A large reach is traversed in chunks of candidates: the same action space, exactly."""
    import torch_explore.decision.space as actions

    g = torch.Generator().manual_seed(5)
    lo = torch.where(torch.rand(3, 60, 70, generator=g) < 0.15, 3.0, -1.0)
    grid = te.OccupancyGrid(lo, 0.02, (0.1, -0.3))
    robots = grid.cell_to_world(torch.tensor([[30, 35], [5, 60], [52, 10]]))
    if not centred:
        robots = robots + torch.tensor([0.004, -0.003])
    sensor = te.RangeSensor(max_range=0.6)
    want = te.action_space(grid, robots, sensor, radius=0.5)
    monkeypatch.setattr(actions, "SIGHT_STENCIL_ELEMENTS", 0)
    monkeypatch.setattr(actions, "SIGHT_CHUNK_ELEMENTS", 5000)
    got = te.action_space(grid, robots, sensor, radius=0.5)
    assert torch.equal(got.mask, want.mask) and torch.equal(got.cells, want.cells)
    assert torch.equal(got.positions, want.positions) and int(want.counts.min()) > 10
