from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import pytest
import torch

import torch_explore as te
from torch_explore.cli import main
from torch_explore.experiments import (
    RESULT_COLUMNS,
    STEP_COLUMNS,
    ExperimentConfig,
    load_experiment_config,
    read_results,
    run_experiment,
)
from torch_explore.experiments.reports import write_reports

SMALL = ExperimentConfig(trials=2, max_steps=25, batch_size=2, oracle_trials=1)
CASES = ["maze/gp/10", "unstructured/da/20"]


def keys(rows):
    return sorted((r["map"], r["strategy"], r["samples"], r["trial"]) for r in rows)


def test_small_experiment_with_resume(tmp_path):
    out = tmp_path / "run"
    first = run_experiment(SMALL, out, cases=CASES, stop_after=3)  # "killed" after 3 trials
    assert first["new_trials"] == 3
    assert len(read_results(out)) == 3
    second = run_experiment(SMALL, out, cases=CASES)
    assert second["new_trials"] == 1
    rows = read_results(out)
    assert keys(rows) == [
        ("maze", "gp", "10", "0"),
        ("maze", "gp", "10", "1"),
        ("unstructured", "da", "20", "0"),
        ("unstructured", "da", "20", "1"),
    ]
    assert run_experiment(SMALL, out, cases=CASES)["new_trials"] == 0  # nothing repeated
    with open(out / "results.csv", newline="") as fh:
        assert tuple(csv.DictReader(fh).fieldnames) == RESULT_COLUMNS
    with open(out / "steps.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        steps = list(reader)
        assert tuple(reader.fieldnames) == STEP_COLUMNS
    for r in rows:  # every finished trial's steps once: step 0 .. steps
        mine = [
            s
            for s in steps
            if (s["map"], s["strategy"], s["samples"], s["trial"])
            == (r["map"], r["strategy"], r["samples"], r["trial"])
        ]
        assert [int(s["step"]) for s in mine] == list(range(int(r["steps"]) + 1))
    # the same starts and seeds across cases
    starts = {
        (r["trial"], r["start_x"], r["start_y"], r["seed"]) for r in rows if r["map"] == "maze"
    }
    assert len(starts) == 2
    oracle = [r for r in rows if r["oracle"] == "1"]
    assert {r["trial"] for r in oracle} == {"0"} and all(
        float(r["mean_regret"]) >= 0 for r in oracle
    )
    paths = write_reports(out)
    names = {p.name for p in paths}
    assert {"table1.md", "oracle.md", "fig5_maze.png", "fig5_unstructured.png",
            "coverage_maze.png", "coverage_unstructured.png"} <= names  # fmt: skip
    table = (out / "table1.md").read_text()
    assert "10 GP" in table and "20 DA" in table and "paper steps per trial" in table
    assert (out / "fig5_maze.png").read_bytes()[:4] == b"\x89PNG"


def test_same_results_as_direct_trials(tmp_path):
    from torch_explore.experiments.runner import trial_seed
    from torch_explore.simulation.lockstep import run_trial

    run_experiment(SMALL, tmp_path, cases=["maze/svr/10"])
    rows = read_results(tmp_path)
    world = te.maze(seed=0)
    starts = world.random_free_positions(SMALL.trials, seed=SMALL.seed)
    for r in rows:
        t = int(r["trial"])
        res = run_trial(
            world, starts[t], SMALL.exploration(SMALL.cases()[4]), seed=trial_seed(0, t)
        )
        assert int(r["steps"]) == len(res.steps)
        assert float(r["final_entropy"]) == pytest.approx(res.final_entropy, rel=1e-6)


def test_config_file_errors(tmp_path):
    cfg = load_experiment_config("experiments/paper.yaml")
    assert len(cfg.cases()) == 12 and cfg.trials == 100
    bad = tmp_path / "bad.yaml"
    for text, match in [
        ("maps: [moon]\n", "built-in"),
        ("trials: 0\n", "positive"),
        ("colour: red\n", "unknown key"),
        ("maps: [\n", "malformed"),
        ("strategies: [magic]\n", "strategies"),
    ]:
        bad.write_text(text)
        with pytest.raises(te.ConfigurationError, match=match) as info:
            load_experiment_config(bad)
        assert str(bad) in str(info.value)
    with pytest.raises(te.ConfigurationError, match="cannot read"):
        load_experiment_config(tmp_path / "absent.yaml")
    with pytest.raises(te.ConfigurationError, match="unknown case"):
        run_experiment(SMALL, tmp_path / "x", cases=["maze/gp/30"])


def test_cli_experiment(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "maps: [maze]\nstrategies: [da]\nsamples: [10]\ntrials: 2\nmax_steps: 10\n"
        "oracle_trials: 0\nbatch_size: 2\n"
    )
    out = tmp_path / "o"
    assert (
        main(["experiment", "--config", str(cfg), "--out", str(out), "--quiet", "--no-figures"])
        == 0
    )
    assert len(read_results(out)) == 2 and (out / "table1.md").exists()
    assert main(["experiment", "--config", str(tmp_path / "nope.yaml"), "--out", str(out)]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_map_files_and_marker_start(tmp_path):
    """A floor plan from an image file as a map family; trial 0 at its start marker."""
    import numpy as np
    from PIL import Image

    img = np.full((40, 60, 3), 195, dtype=np.uint8)  # free
    img[0, :], img[-1, :], img[:, 0], img[:, -1] = 127, 127, 127, 127  # walls
    img[10:30, 30] = 127
    img[20:24, 8:12] = (255, 216, 0)  # the start marker
    Image.fromarray(img).save(tmp_path / "plan.png")
    cfg = tmp_path / "plans.yaml"
    cfg.write_text(
        "map_files:\n  plan: {image: plan.png, resolution: 0.05, occupied_thresh: 0.45, "
        "free_thresh: 0.45, start_color: [255, 216, 0]}\n"
        "maps: [plan]\nmarker_start: true\nstrategies: [da]\nsamples: [10]\ntrials: 3\n"
        "max_steps: 12\noracle_trials: 0\nbatch_size: 3\n"
    )
    config = load_experiment_config(cfg)
    world = config.world("plan")
    assert world.shape == (40, 60) and world.name == "plan"
    starts = config.starts(world)
    assert tuple(starts[0].tolist()) == pytest.approx(world.start)
    assert starts.shape == (3, 2) and bool(world.is_free(starts).all())
    out = tmp_path / "o"
    assert main(["experiment", "--config", str(cfg), "--out", str(out), "--quiet"]) == 0
    rows = read_results(out)
    assert len(rows) == 3 and {r["map"] for r in rows} == {"plan"}
    first = next(r for r in rows if r["trial"] == "0")
    assert (float(first["start_x"]), float(first["start_y"])) == pytest.approx(world.start)
    assert (out / "decision_plan.png").exists()
    bad = tmp_path / "bad.yaml"
    for text, match in [
        ("map_files:\n  plan: {file: plan.png}\nmaps: [plan]\n", "one of 'image' or 'ros'"),
        ("map_files:\n  maze: {image: plan.png}\nmaps: [maze]\n", "redefine built-in"),
        ("maps: [plan]\n", "names in map_files"),
        ("map_files: [1]\n", "mapping"),
    ]:
        bad.write_text(text)
        with pytest.raises(te.ConfigurationError, match=match):
            load_experiment_config(bad)
    bad.write_text("map_files:\n  p: {image: absent.png, resolution: 0.05}\nmaps: [p]\n")
    with pytest.raises(te.MapFileError, match=r"absent\.png"):
        load_experiment_config(bad).world("p")
    bad.write_text("map_files:\n  p: {image: plan.png, resolution: 0.05, zoom: 2}\nmaps: [p]\n")
    with pytest.raises(te.ConfigurationError, match="zoom"):
        load_experiment_config(bad).world("p")


def test_null_and_low_gain_moves_count_the_stalls():
    """``null_moves``: moves after which the entropy did not drop; ``low_gain_moves``: moves
    that gained less than the information threshold, both from the recorded entropies."""
    from torch_explore.experiments.runner import NULL_MOVE_BITS, Case, _result_row
    from torch_explore.simulation.records import StepRecord, TrialResult

    def step(k, entropy):
        return StepRecord(k, (0.0, 0.0), (0.1, 0.0), 2.0, 2.0, entropy, 0.1 * k, False, 0, 0, 0)

    entropies = [100.0, 90.0, 90.0, 89.5, 89.5 - NULL_MOVE_BITS / 2, 80.0]
    steps = tuple(step(k, e) for k, e in enumerate(entropies[1:], 1))
    res = TrialResult(0, (0.0, 0.0), steps, "max_steps", 100.0, 10.0, None, "m")
    row = _result_row(Case("m", "gp", 10), 0, res, False, 1.0)
    assert row["null_moves"] == 2  # 90 -> 90 and the sub-tolerance drop
    assert row["low_gain_moves"] == 3  # and 90 -> 89.5


def test_results_of_another_version_are_refused_untouched(tmp_path):
    out = tmp_path / "old"
    out.mkdir()
    old = "map,strategy,samples,trial,steps\nmaze,gp,10,0,5\n"
    (out / "results.csv").write_text(old)
    with pytest.raises(te.ConfigurationError, match="not this version's"):
        run_experiment(SMALL, out, cases=["maze/gp/10"])
    assert (out / "results.csv").read_text() == old


def test_a_field_of_view_experiment(tmp_path):
    import math

    cfg = load_experiment_config("experiments/fov90.yaml")
    assert cfg.sensor() == te.RangeSensor(num_beams=90, fov=math.pi / 2)
    ex = cfg.exploration(cfg.cases()[1])
    assert ex.num_headings == 8 and ex.hyperparameters.gp.heading_lengthscale is not None
    small = dataclasses.replace(cfg, maps=("maze",), strategies=("da", "gp"), samples=(10,),
                                trials=2, max_steps=6, batch_size=2)  # fmt: skip
    run_experiment(small, tmp_path)
    rows = read_results(tmp_path)
    assert len(rows) == 4 and {int(r["steps"]) for r in rows} == {6}
    bad = tmp_path / "bad.yaml"
    for text, match in [("fov_degrees: 0\n", "fov"), ("num_beams: 0\n", "num_beams"),
                        ("headings: 0\n", "headings"),
                        ("robot_radius: -0.1\n", "robot_radius")]:  # fmt: skip
        bad.write_text(text)
        with pytest.raises(te.ConfigurationError, match=match):
            load_experiment_config(bad)


def test_cli_and_experiments_write_the_same_step_rows(tmp_path):
    """One writer of a trial's rows: ``torch-explore run``'s steps.csv holds the experiment
    runner's columns (less the trial's key) and, for the same trial, the same values."""
    import torch

    from torch_explore.experiments.runner import TRIAL_KEY, trial_seed

    (tmp_path / "exp.yaml").write_text(
        "maps: [maze]\nstrategies: [gp]\nsamples: [10]\ntrials: 1\nmax_steps: 6\n"
        "oracle_trials: 0\nseed: 4\n"
    )
    config = load_experiment_config(tmp_path / "exp.yaml")
    run_experiment(config, tmp_path / "exp")
    start = config.starts(config.world("maze"))[0].tolist()
    assert main(["run", "--map", "maze", "--strategy", "gp", "--samples", "10",
                 "--max-steps", "6", "--seed", str(trial_seed(4, 0)), "--start", *map(str, start),
                 "--out", str(tmp_path / "cli"), "--quiet"]) == 0  # fmt: skip
    with open(tmp_path / "exp" / "steps.csv", newline="") as fh:
        exp = list(csv.DictReader(fh))
    with open(tmp_path / "cli" / "steps.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        cli = list(reader)
    assert tuple(reader.fieldnames) == STEP_COLUMNS[len(TRIAL_KEY) :]
    assert len(cli) == len(exp) == 7 and torch.isfinite(torch.tensor(float(cli[-1]["x"])))
    for a, b in zip(cli, exp, strict=True):
        for k, v in a.items():
            if not k.endswith("_seconds"):
                assert v == b[k], k


def test_map_instances_are_generator_seeds(tmp_path):
    """``maze@3`` is the maze generated with seed 3 (issue 25's instances), named so."""
    from torch_explore.experiments.runner import map_instance

    assert map_instance("maze") == ("maze", None) and map_instance("maze@3") == ("maze", 3)
    assert map_instance("maze@x") is None and map_instance("office@1") is None
    cfg = load_experiment_config("experiments/instances.yaml")
    world = cfg.world("unstructured@7")
    assert world.name == "unstructured@7"
    assert torch.equal(world.occupied, te.unstructured(seed=7).occupied)
    assert torch.equal(cfg.world("maze@0").occupied, te.maze(seed=0).occupied)
    bad = tmp_path / "bad.yaml"
    bad.write_text("maps: [maze@-1]\n")
    with pytest.raises(te.ConfigurationError, match="maze@N"):
        load_experiment_config(bad)


@pytest.mark.parametrize("name", ["instances.yaml", "instances_dense.yaml"])
def test_the_instance_experiments_run_two_trials(tmp_path, name):
    from torch_explore.cli import main
    from torch_explore.experiments import read_results

    cfg = load_experiment_config(f"experiments/{name}")
    assert len(cfg.maps) == 20 and cfg.trials == 20
    case = cfg.cases()[0].key
    out = tmp_path / "out"
    assert main(["experiment", "--config", f"experiments/{name}", "--trials", "2", "--cases",
                 case, "--out", str(out), "--no-figures", "--quiet"]) == 0  # fmt: skip
    rows = read_results(out)
    assert len(rows) == 2 and {r["map"] for r in rows} == {case.split("/")[0]}


def test_the_settings_experiments_load_and_vary_one_setting_each():
    """Issue 25's settings study: every file differs from base.yaml in the one setting it names
    (and, for a sensor model, in the trainer's hyperparameters for that sensor)."""
    base = load_experiment_config("experiments/settings/base.yaml")
    assert base.trials == 50 and base.maps == ("maze", "unstructured") and base.map_seed == 0
    assert base.sensor() == te.RangeSensor() and base.hyperparameters is None
    files = sorted(Path("experiments/settings").glob("*.yaml"))
    assert len(files) == 11
    for f in files:
        cfg = load_experiment_config(f)
        diff = {k.name for k in dataclasses.fields(cfg)
                if k.compare and getattr(cfg, k.name) != getattr(base, k.name)}  # fmt: skip
        kind = f.stem.split("_")[0]
        expected = {"base": set(), "entropy": {"entropy_fraction"}, "info": {"info_threshold"},
                    "samples": {"samples", "strategies"},
                    "sensor": {"prob_hit", "prob_miss", "hyperparameters"}}[kind]  # fmt: skip
        assert diff == expected, f
        if kind == "sensor":
            hp = te.load_hyperparameters(cfg.hyperparameters)
            assert (
                f"--prob-hit {cfg.prob_hit:g} --prob-miss {cfg.prob_miss:g}"
                in json.loads(Path(cfg.hyperparameters).read_text())["fit"]["command"]
            )
            assert cfg.exploration(cfg.cases()[0]).hyperparameters == hp
            assert cfg.sensor().prob_hit == cfg.prob_hit and cfg.sensor().prob_miss == cfg.prob_miss


@pytest.mark.parametrize("name", ["sensor_hit0.9_miss0.2", "samples"])
def test_the_settings_experiments_run_two_trials(tmp_path, name):
    from torch_explore.cli import main
    from torch_explore.experiments import read_results

    out = tmp_path / "out"
    case = {"sensor_hit0.9_miss0.2": "maze/gp/10", "samples": "unstructured/svr/5"}[name]
    assert main(["experiment", "--config", f"experiments/settings/{name}.yaml", "--trials", "2",
                 "--cases", case, "--out", str(out), "--no-figures", "--quiet"]) == 0  # fmt: skip
    rows = read_results(out)
    assert len(rows) == 2 and {r["strategy"] for r in rows} == {case.split("/")[1]}
    assert all(r["oracle"] == "1" and float(r["mean_regret"]) >= 0 for r in rows)


def test_a_sensor_model_in_an_experiment_is_checked(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("prob_hit: 0.9\nprob_miss: 0.05\n")
    with pytest.raises(te.ConfigurationError, match=r"bad\.yaml.*clamp"):
        load_experiment_config(bad)
    bad.write_text("prob_hit: high\n")
    with pytest.raises(te.ConfigurationError, match="prob_hit"):
        load_experiment_config(bad)


def test_the_remedy_experiments_run_on_the_trainers_maps_only():
    """Issue 25, item 3: GP settings are compared on the trainer's maps (generator seeds >=
    TRAINING_MAP_SEED_OFFSET), never on the maps the report's tables come from."""
    from torch_explore.experiments.runner import map_instance
    from torch_explore.training import TRAINING_MAP_SEED_OFFSET

    files = sorted(Path("experiments/settings/remedy").glob("*.yaml"))
    assert len(files) >= 4
    for f in files:
        cfg = load_experiment_config(f)
        assert all(map_instance(m)[1] >= TRAINING_MAP_SEED_OFFSET for m in cfg.maps), f
        assert (cfg.prob_hit, cfg.prob_miss) == (0.9, 0.2)
        te.load_hyperparameters(cfg.hyperparameters)


def test_a_remedy_experiment_runs_two_trials(tmp_path):
    from torch_explore.cli import main
    from torch_explore.experiments import read_results

    out = tmp_path / "out"
    assert main(["experiment", "--config", "experiments/settings/remedy/gp_l0.2.yaml",
                 "--trials", "2", "--cases", "unstructured@10001/gp/10", "--out", str(out),
                 "--no-figures", "--quiet"]) == 0  # fmt: skip
    assert len(read_results(out)) == 2


def test_the_remedy_choice_takes_the_fewest_steps_on_the_trainers_maps(tmp_path, monkeypatch):
    """choose_remedy.py writes the GP variant with the fewest mean steps over the trainer's maps
    as a loadable experiment on the reported maps, with that variant's hyperparameters."""
    import importlib.util

    monkeypatch.syspath_prepend("experiments")  # the script imports its folder's analyze_instances
    spec = importlib.util.spec_from_file_location("choose_remedy", "experiments/choose_remedy.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    chosen = tmp_path / "chosen" / "sensor.yaml"
    monkeypatch.setattr(mod, "CHOSEN", chosen)
    runs = tmp_path / "remedy"
    head = "map,strategy,samples,trial,steps\n"
    rows = {"refs": [("da", 200, 210)], "gp_ml": [("gp", 230, 200)], "gp_l0.5": [("gp", 190, 200)],
            "gp_l0.2": [("gp", 195, 205)]}  # fmt: skip
    (runs / "samples").mkdir(parents=True)  # more samples are measured, not chosen from
    (runs / "samples" / "results.csv").write_text(head + "maze@10000,gp,20,0,100\n")
    for name, cases in rows.items():
        (runs / name).mkdir(parents=True)
        body = "".join(f"maze@10000,{s},10,{t},{v}\n" for s, *vals in cases
                       for t, v in enumerate(vals))  # fmt: skip
        (runs / name / "results.csv").write_text(head + body)
    mod.main([str(runs)])
    cfg = load_experiment_config(chosen)
    assert "gp_l0.5" in chosen.read_text()
    assert cfg.maps == ("maze", "unstructured") and cfg.strategies == ("gp",)
    assert (cfg.prob_hit, cfg.prob_miss) == (0.9, 0.2)
    hp = te.load_hyperparameters(cfg.hyperparameters)
    ref = te.load_hyperparameters("experiments/settings/remedy/"
                                  "hyperparameters_hit0.9_miss0.2_l0.5.json")  # fmt: skip
    assert hp == ref
    # the trainer's own fit winning: nothing to run beyond sensor_hit0.9_miss0.2.yaml
    chosen.unlink()
    (runs / "gp_ml" / "results.csv").write_text(head + "maze@10000,gp,10,0,150\n"
                                                "maze@10000,gp,10,1,160\n")  # fmt: skip
    mod.main([str(runs)])
    assert not chosen.exists()


def test_the_sharp_sensor_on_instances_shares_the_seed0_runs_starts_and_model(tmp_path):
    """Issue 25, item 3: settings/instances/ repeats sensor_hit0.9_miss0.2.yaml on the ten
    unstructured instances; on instance 0 its trials are that file's first 20 (same map, starts,
    sensor and hyperparameters), so the two runs can be compared trial by trial."""
    from torch_explore.cli import main
    from torch_explore.experiments import read_results

    path = "experiments/settings/instances/sensor_hit0.9_miss0.2.yaml"
    cfg = load_experiment_config(path)
    ref = load_experiment_config("experiments/settings/sensor_hit0.9_miss0.2.yaml")
    assert cfg.maps == tuple(f"unstructured@{i}" for i in range(10))
    assert cfg.sensor() == ref.sensor()
    assert te.load_hyperparameters(cfg.hyperparameters) == te.load_hyperparameters(
        ref.hyperparameters
    )
    w, w0 = cfg.world("unstructured@0"), ref.world("unstructured")
    assert torch.equal(w.occupied, w0.occupied)
    assert torch.equal(cfg.starts(w), ref.starts(w0)[: cfg.trials])
    out = tmp_path / "out"
    args = ["--cases", "unstructured@3/da/10", "--out", str(out), "--no-figures", "--quiet"]
    assert main(["experiment", "--config", path, "--trials", "2", *args]) == 0
    assert len(read_results(out)) == 2
    # more samples under that sensor on the seed-0 maps: the same maps, starts and model
    more = load_experiment_config("experiments/settings/sensor_samples/sensor_hit0.9_miss0.2.yaml")
    assert more.samples == (20, 40) and more.maps == ref.maps and more.trials == ref.trials
    assert more.sensor() == ref.sensor() and torch.equal(more.starts(w0), ref.starts(w0))
    assert te.load_hyperparameters(more.hyperparameters) == te.load_hyperparameters(
        ref.hyperparameters
    )
