"""Bad inputs over the public surfaces, table-driven: each is refused with the library's own
error naming what was wrong (never a raw AttributeError, IndexError or a hang), and nothing it
would have written is written."""

from __future__ import annotations

import math

import pytest
import torch

import torch_explore as te
from torch_explore.exceptions import (
    ConfigurationError,
    InvalidDtypeError,
    InvalidValueError,
    MapFileError,
)

WORLD = te.maze(seed=0)
SENSOR = te.RangeSensor()
GRID = WORLD.unknown_grid()
POSE = WORLD.random_free_position(seed=0)


def _space():
    return te.action_space(GRID, POSE, SENSOR)


def _gp_nan():
    hp = te.default_hyperparameters()
    X = torch.rand(1, 6, 2, dtype=torch.float64)
    gp = te.GPSurrogate(hp.gp).fit(X, torch.ones(1, 6, dtype=torch.float64))
    gp.predict(torch.full((1, 3, 2), math.nan, dtype=torch.float64))


def _svr_nan():
    hp = te.default_hyperparameters()
    X = torch.rand(1, 6, 2, dtype=torch.float64)
    svr = te.SVRSurrogate.from_hyperparameters(hp).fit(X, torch.ones(1, 6, dtype=torch.float64))
    svr.predict(torch.tensor([[[0.1, math.inf]]], dtype=torch.float64))


def _tf_cycle():
    from torch_explore.replay import TransformTree

    tree = TransformTree()
    tree.add("map", "odom", 0.0, (0, 0, 0))
    tree.add("odom", "base", 0.0, (0, 0, 0))
    tree.add("base", "map", 0.0, (0, 0, 0))


def _team_starts(k=2, mode="near", seed=0):
    from torch_explore.simulation.teams import team_starts

    team_starts(WORLD, k, seed, mode)


def _team_trials_seed():
    from torch_explore.simulation.teams import run_team_trials

    starts = torch.stack([WORLD.random_free_positions(2, seed=3)])
    run_team_trials([WORLD], starts, te.ExplorationConfig(max_steps=2), 2, [1.5])


CASES = {
    "cast_rays: a string sensor": (
        lambda: te.cast_rays(WORLD.occupied, POSE.view(1, 2), "lidar", 0.05),
        InvalidDtypeError, "sensor must be a RangeSensor, got str"),
    "predict_information: a string sensor": (
        lambda: te.predict_information(GRID, POSE.view(1, 2), "lidar"),
        InvalidDtypeError, "sensor must be a RangeSensor"),
    "RayCaster: a string sensor": (
        lambda: te.RayCaster(WORLD.occupied, "lidar", 0.05), InvalidDtypeError, "sensor must"),
    "action_space: a string sensor": (
        lambda: te.action_space(GRID, POSE, "lidar"), InvalidDtypeError, "sensor must"),
    "dense_information: a string space": (
        lambda: te.dense_information(GRID, "space", SENSOR), InvalidDtypeError,
        "space must be a ActionSpace"),
    "dense_information: a string sensor": (
        lambda: te.dense_information(GRID, _space(), "lidar"), InvalidDtypeError, "sensor must"),
    "integrate_scan: a string sensor": (
        lambda: GRID.integrate_scan(POSE, torch.ones(360), "lidar"), InvalidDtypeError,
        "sensor must"),
    "Planner: a strategy name for its config": (
        lambda: te.Planner("gp"), ConfigurationError, "config must be a ExplorationConfig"),
    "TeamPlanner: a string config": (
        lambda: te.TeamPlanner("gp", 2), ConfigurationError, "config must be"),
    "replay: a strategy name for its config": (
        lambda: te.replay([], "gp"), ConfigurationError, "config must be"),
    "Planner.history: a robot past the batch": (
        lambda: te.Planner(te.ExplorationConfig(), (2,)).history(5), InvalidValueError,
        r"robot must be a robot index in \[0, 2\)"),
    "Planner.history: a bool robot": (
        lambda: te.Planner().history(True), InvalidValueError, "robot must be"),
    "GP predict at NaN": (_gp_nan, InvalidValueError, "Xs must be finite"),
    "SVR predict at inf": (_svr_nan, InvalidValueError, "Xs must be finite"),
    "tf: a cycle": (_tf_cycle, InvalidValueError, "closes a cycle in the tf tree: map -> odom"),
    "team_starts: an unknown mode": (
        lambda: _team_starts(mode="nowhere"), ConfigurationError, "mode must be one of near"),
    "team_starts: no robot": (lambda: _team_starts(k=0), ConfigurationError, "k must be"),
    "team_starts: a fractional seed": (
        lambda: _team_starts(seed=1.5), InvalidValueError, "seed must be an int seed"),
    "run_team_trials: a fractional seed": (
        _team_trials_seed, InvalidValueError, r"seeds must be an int seed in \[0, 2\^63\), got "
        r"1.5"),
    "cast_rays: a range of 1e9 m": (
        lambda: te.cast_rays(WORLD.occupied[:10, :10], POSE.view(1, 2) * 0 + 0.25,
                             te.RangeSensor(max_range=1e9), 0.05),
        InvalidValueError, r"more than MAX_BEAM_CROSSINGS = 8192 .*lower max_range"),
    "integrate_scan: a range of 1e4 m": (
        lambda: te.OccupancyGrid.unknown((10, 10), 0.05).integrate_scan(
            torch.tensor([0.25, 0.25]), torch.ones(360), te.RangeSensor(max_range=1e4)),
        InvalidValueError, "MAX_BEAM_CROSSINGS"),
    "predict_information: a range of 1e4 m": (
        lambda: te.predict_information(te.OccupancyGrid.unknown((10, 10), 0.05),
                                       torch.tensor([[0.275, 0.275]]),
                                       te.RangeSensor(max_range=1e4)),
        InvalidValueError, "MAX_BEAM_CROSSINGS"),
    "RangeSensor: max_reading below max_range": (
        lambda: te.RangeSensor(max_range=2.0, max_reading=1.0), ConfigurationError,
        "max_reading"),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_is_refused_by_name(name):
    fn, error, match = CASES[name]
    with pytest.raises(error, match=match):
        fn()


def test_save_ros_map_refuses_to_write_the_yaml_over_its_image(tmp_path):
    with pytest.raises(InvalidValueError, match="would write the YAML over the image"):
        te.save_ros_map(GRID, tmp_path / "map.pgm")
    assert not list(tmp_path.iterdir())
    assert te.save_ros_map(GRID, tmp_path / "map.yaml").exists()


@pytest.mark.parametrize("field, value", [("resolution", "true"), ("resolution", "'0.05'"),
                                          ("occupied_thresh", "yes")])  # fmt: skip
def test_map_yaml_fields_are_typed(tmp_path, field, value):
    path = te.save_ros_map(GRID, tmp_path / "map.yaml")
    lines = [f"{field}: {value}" if line.startswith(f"{field}:") else line
             for line in path.read_text().splitlines()]  # fmt: skip
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MapFileError, match=field.split("_")[0]):
        te.load_ros_map(path)


@pytest.mark.parametrize(
    "stamps, poses, match",
    [
        ([0.0, 1.0], None, "stamps must be a finite number in"),
        ([1.0, 1.0], None, r"stamps must increase: stamp 1 \(1 s\)"),
        ([1.0, math.nan], None, "stamps must be"),
        ([1.0, 2.0], [[0.0, 0.0, 0.0], [math.nan, 0.0, 0.0]], "poses must be finite.*scan 1"),
    ],
)
def test_write_bag_refuses_what_no_recording_holds(tmp_path, stamps, poses, match):
    pytest.importorskip("rosbags")
    scan = te.LaserScan(torch.ones(8), 0.0, 2 * math.pi / 8, 0.0, 2.0)
    poses = torch.zeros(2, 3) if poses is None else torch.tensor(poses)
    with pytest.raises(InvalidValueError, match=match):
        te.write_bag(tmp_path / "bag", stamps, poses, [scan, scan], ros=2)
    assert not (tmp_path / "bag").exists()


def test_the_team_environment_refuses_what_is_no_seed_or_scale():
    pytest.importorskip("pettingzoo")
    from torch_explore.envs.team import TeamExplorationEnv

    with pytest.raises(ConfigurationError, match="reward_scale"):
        TeamExplorationEnv(robots=2, reward_scale=math.nan)
    env = TeamExplorationEnv(robots=2)
    for seed in (1.5, "abc", -1):
        with pytest.raises(InvalidValueError, match="seed must be an int seed"):
            env.reset(seed=seed)
    env.reset(seed=3)


@pytest.mark.parametrize("size", [(9000, 8000), (30000, 30000)])
def test_an_image_too_large_is_refused_from_its_header(tmp_path, size):
    """A small file that decodes to (or whose header claims) hundreds of millions of pixels
    is refused before decoding, as a MapFileError naming its size."""
    w, h = size
    path = tmp_path / "big.pgm"
    path.write_bytes(f"P5\n{w} {h}\n255\n".encode() + b"\x00" * 64)  # the header claims it
    with pytest.raises(MapFileError, match="more than MAX_MAP_PIXELS") as err:
        te.load_image_map(path, 0.05)
    assert f"{w} x {h}" in str(err.value) or f"{w * h}" in str(err.value)
    yaml_path = tmp_path / "big.yaml"
    yaml_path.write_text("image: big.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n"
                         "occupied_thresh: 0.65\nfree_thresh: 0.196\nnegate: 0\n")  # fmt: skip
    with pytest.raises(MapFileError, match="MAX_MAP_PIXELS"):
        te.load_ros_belief(yaml_path)


def test_a_replay_refuses_a_grid_an_outlier_pose_would_make():
    scan = te.LaserScan(torch.ones(8), 0.0, 2 * math.pi / 8, 0.0, 2.0)
    from torch_explore.replay import BagScan

    scans = [BagScan(0.0, scan, (0.0, 0.0, 0.0)), BagScan(1.0, scan, (0.5, 0.0, 0.0)),
             BagScan(2.0, scan, (1e5, 3.0, 0.0))]  # fmt: skip
    with pytest.raises(InvalidValueError, match=r"MAX_REPLAY_CELLS.*scan 2 at \(100000.0"):
        te.replay(scans, te.ExplorationConfig(strategy="da"))


@pytest.mark.parametrize(
    "argv, match",
    [
        (["run", "--robots", "0"], "argument --robots: must be an int >= 1, got 0"),
        (["run", "--robots", "-2"], "argument --robots: must be an int >= 1, got -2"),
        (["run", "--robots", "2", "--seed", "-1"], "argument --seed: must be an int seed"),
        (["run", "--seed", "1.5"], "argument --seed: must be an int seed in [0, 2^63)"),
        (["experiment", "--config", "x.yaml", "--workers", "0"], "argument --workers"),
    ],
)
def test_the_command_line_refuses_bad_counts_and_seeds_as_usage_errors(argv, match, capsys):
    from torch_explore.cli import main

    with pytest.raises(SystemExit) as done:
        main([*argv, "--out", "unused"])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert match in err, err


def test_team_experiments_refuse_options_they_do_not_honour(tmp_path, capsys):
    from torch_explore.cli import main
    from torch_explore.experiments.teams import TeamExperimentConfig

    config = tmp_path / "teams.yaml"
    config.write_text("maps: [maze]\nstrategies: [da]\nrobots: [2]\ncoordinations: [sequential]"
                      "\nstarts: [near]\ntrials: 1\nmax_steps: 2\n")  # fmt: skip
    for extra in (["--trials", "1"], ["--cases", "nonsense"], ["--workers", "2"]):
        assert main(["experiment", "--config", str(config), "--out", str(tmp_path / "o"),
                     *extra]) == 2  # fmt: skip
        assert f"{extra[0]}: a team experiment runs every case" in capsys.readouterr().err
    assert not (tmp_path / "o" / "results.csv").exists()
    with pytest.raises(ConfigurationError, match="robots lists a team size more than once"):
        TeamExperimentConfig(robots=(2, 2))


@pytest.mark.parametrize("weights_only", [True, False])
def test_a_crafted_file_is_refused_when_loaded(tmp_path, weights_only):
    """Beliefs and maps load under ``torch.load`` through their constructors' checks: NaN
    log-odds, a negative resolution or a batched map are refused at load, not met later (a
    NaN belief once gave a Planner target)."""
    good = te.OccupancyGrid.unknown((4, 5), 0.05)
    torch.save(good, tmp_path / "good.pt")
    back = torch.load(tmp_path / "good.pt", weights_only=weights_only)
    assert torch.equal(back.logodds, good.logodds) and back.resolution == 0.05
    for name, field, value, match in [
        ("nan", "logodds", torch.full((4, 5), math.nan), "must not contain NaN"),
        ("res", "resolution", -1.0, "resolution must be a positive"),
    ]:
        bad = te.OccupancyGrid.unknown((4, 5), 0.05)
        object.__setattr__(bad, field, value)  # what a crafted file holds
        torch.save(bad, tmp_path / f"{name}.pt")
        with pytest.raises(InvalidValueError, match=match):
            torch.load(tmp_path / f"{name}.pt", weights_only=weights_only)
    world = te.maze(seed=0)
    object.__setattr__(world, "occupied", torch.zeros(2, 4, 5, dtype=torch.bool))
    torch.save(world, tmp_path / "map.pt")
    with pytest.raises(InvalidValueError, match="must be H x W"):
        torch.load(tmp_path / "map.pt", weights_only=weights_only)


def test_corrupt_bags_are_recording_file_errors_with_the_reader_as_cause(tmp_path):
    pytest.importorskip("rosbags")
    scan = te.LaserScan(torch.ones(8), 0.0, 2 * math.pi / 8, 0.0, 2.0)
    poses = torch.zeros(3, 3)
    bag1 = te.write_bag(tmp_path / "run.bag", [1.0, 2.0, 3.0], poses, [scan] * 3, ros=1)
    cut = tmp_path / "cut.bag"
    cut.write_bytes(bag1.read_bytes()[: bag1.stat().st_size // 2])
    empty = tmp_path / "empty.bag"
    empty.write_bytes(b"")
    text = tmp_path / "notes.bag"
    text.write_text("not a bag\n")
    folder = tmp_path / "nometa"
    folder.mkdir()
    (folder / "x.db3").write_bytes(b"\x00" * 100)
    gz = tmp_path / "run.gz"
    gz.write_bytes(b"\x1f\x8b" + b"\x00" * 40)
    for path in (cut, empty, text, folder, tmp_path / "emptydir", gz):
        if path.name == "emptydir":
            path.mkdir()
        with pytest.raises(te.RecordingFileError, match="cannot read the bag") as err:
            list(te.read_bag(path))
        assert err.value.__cause__ is not None, path
    assert len(list(te.read_bag(bag1))) == 3  # the whole bag reads
