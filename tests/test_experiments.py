from __future__ import annotations

import csv

import pytest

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
from torch_explore.reports import write_reports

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
    assert {"table1.md", "oracle.md", "fig5_maze.png", "fig5_unstructured.png"} <= names
    table = (out / "table1.md").read_text()
    assert "10 GP" in table and "20 DA" in table and "paper steps per trial" in table
    assert (out / "fig5_maze.png").read_bytes()[:4] == b"\x89PNG"


def test_same_results_as_direct_trials(tmp_path):
    from torch_explore.experiments import trial_seed
    from torch_explore.simulation import run_trial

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
        ("strategies: [random]\n", "strategies"),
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
