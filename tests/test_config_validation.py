"""Configurations validated at the boundary: experiment YAML values typed and ranged, unknown
keys named with the nearest valid one, duplicate cases and maps refused, the exploration
config's fields checked, and ``--out`` checked before any computation."""

from __future__ import annotations

import json

import pytest

import torch_explore as te
from torch_explore.cli import main
from torch_explore.experiments.runner import load_experiment_config, run_experiment

BASE = "maps: [maze]\nstrategies: [da]\nsamples: [10]\ntrials: 1\nmax_steps: 2\n"


@pytest.mark.parametrize(
    "extra, match",
    [
        ("info_threshold: abc\n", "info_threshold must be a finite number"),
        ("entropy_fraction: high\n", "entropy_fraction must be a finite number in \\(0, 1\\]"),
        ("fov_degrees: wide\n", "fov_degrees must be a finite number in \\(0, 360\\]"),
        ("seed: abc\n", "seed must be an int >= 0, got 'abc'"),
        ("map_seed: -1\n", "map_seed must be an int >= 0, got -1"),
        ("hyperparameters: 5\n", "hyperparameters must be the path"),
        ("map_files: {m: {ros: 5}}\n", r"map_files\['m'\]\['ros'\] must be a path"),
        ("marker_start: maybe\n", "marker_start must be true or false"),
        ("num_beams: 0\n", "num_beams must be a positive int"),
        ("oracle_trials: -2\n", "oracle_trials must be an int >= 0"),
        ("trails: 5\n", "unknown key\\(s\\) trails \\(did you mean trials\\?\\)"),
        ("max_range: 0\n", "max_range must be a finite number in \\(0, inf\\) metres"),
        ("action_radius: far\n", "action_radius must be a finite number"),
    ],
)  # fmt: skip
def test_bad_yaml_values_name_the_field_and_value(tmp_path, extra, match):
    path = tmp_path / "exp.yaml"
    text = BASE + extra
    if extra.startswith(("maps", "seed")):
        text = extra + BASE
    path.write_text(text)
    with pytest.raises(te.ConfigurationError, match=match) as err:
        load_experiment_config(path)
    assert str(path) in str(err.value)


def test_a_file_that_is_not_utf8_is_a_configuration_error(tmp_path):
    path = tmp_path / "exp.yaml"
    path.write_bytes(BASE.encode() + b"\xff\xfe\n")
    with pytest.raises(te.ConfigurationError, match="not UTF-8"):
        load_experiment_config(path)


@pytest.mark.parametrize("key, value", [("maps", "[maze, maze]"), ("samples", "[10, 10]"),
                                        ("strategies", "[da, gp, da]")])  # fmt: skip
def test_duplicate_maps_strategies_and_samples_are_refused(tmp_path, key, value):
    path = tmp_path / "exp.yaml"
    lines = [line for line in BASE.splitlines() if not line.startswith(key)]
    path.write_text("\n".join([*lines, f"{key}: {value}"]) + "\n")
    with pytest.raises(te.ConfigurationError, match=f"{key} lists .* more than once"):
        load_experiment_config(path)


def test_duplicate_cases_are_refused_before_anything_runs(tmp_path):
    path = tmp_path / "exp.yaml"
    path.write_text(BASE)
    config = load_experiment_config(path)
    with pytest.raises(te.ConfigurationError, match="maze/da/10 more than once"):
        run_experiment(config, tmp_path / "out", cases=["maze/da/10", "maze/da/10"])
    assert not (tmp_path / "out" / "results.csv").exists()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"sensor": "lidar"}, "sensor must be a RangeSensor"),
        ({"hyperparameters": "x"}, "hyperparameters must be Hyperparameters"),
        ({"info_threshold": "abc"}, "info_threshold"),
        ({"entropy_fraction": 1.5}, "entropy_fraction"),
        ({"action_radius": "far"}, "action_radius"),
        ({"samples": 2.5}, "samples must be a positive int"),
    ],
)  # fmt: skip
def test_exploration_config_fields_are_checked(kwargs, match):
    with pytest.raises(te.ConfigurationError, match=match):
        te.ExplorationConfig(**kwargs)


@pytest.mark.parametrize("command", ["run", "demo", "experiment", "fit"])
def test_an_out_that_cannot_be_written_is_refused_before_computing(tmp_path, command, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    config = tmp_path / "exp.yaml"
    config.write_text(BASE)
    args = {
        "run": ["run", "--map", "maze", "--max-steps", "2", "--out", str(blocker / "sub")],
        "demo": ["demo", "--out", str(blocker)],
        "experiment": ["experiment", "--config", str(config), "--out", str(blocker)],
        "fit": ["fit", "--states", "8", "--out", str(tmp_path)],  # a folder where a file goes
    }[command]
    assert main(args) != 0
    err = capsys.readouterr().err
    assert "--out" in err and "Traceback" not in err


def test_a_folder_where_an_output_file_goes_is_refused(tmp_path, capsys):
    (tmp_path / "summary.json").mkdir()
    assert main(["run", "--map", "maze", "--max-steps", "2", "--out", str(tmp_path)]) != 0
    assert "summary.json would be written there, but is a folder" in capsys.readouterr().err


def test_a_real_scale_sensor_and_action_radius_from_the_yaml_and_the_command_line(tmp_path):
    """``max_range`` and ``action_radius`` (YAML) and ``--range`` / ``--action-radius``
    (``run``) reach the exploration: a 2 m sensor and a 1 m radius."""
    path = tmp_path / "exp.yaml"
    path.write_text(BASE + "max_range: 2.0\naction_radius: 1.0\n")
    config = load_experiment_config(path)
    explore = config.exploration(config.cases()[0])
    assert explore.sensor.max_range == 2.0 and explore.action_radius == 1.0
    out = tmp_path / "run"
    argv = ["run", "--map", "maze", "--strategy", "da", "--max-steps", "3", "--range", "2",
            "--action-radius", "1.0", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())["config"]
    assert summary["action_radius"] == 1.0 and summary["max_range"] == 2.0
