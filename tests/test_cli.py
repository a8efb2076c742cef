from __future__ import annotations

import json
import subprocess
import sys

import pytest

from torch_explore.cli import main


def test_demo_writes_figure_and_summary(tmp_path):
    assert main(["demo", "--out", str(tmp_path / "d"), "--quiet"]) == 0
    png = tmp_path / "d" / "demo.png"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert set(summary["maps"]) == {"maze", "unstructured"}
    for info in summary["maps"].values():
        assert info["entropy_before_bits"] == info["shape_cells"][0] * info["shape_cells"][1]
        assert 0 < info["information_gained_bits"] < 1000
        assert 0 < info["beams_hit"] <= 360


def test_bad_arguments_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["demo", "--out", str(tmp_path), "--maps", "atlantis"])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "atlantis" in err[0]
    assert main(["demo", "--out", str(tmp_path), "--resolution", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "resolution" in err[0] and "Traceback" not in err[0]


def test_console_script_runs():
    out = subprocess.run(
        [sys.executable, "-m", "torch_explore.cli", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0 and "torch-explore" in out.stdout


@pytest.mark.parametrize("command", ["run", "demo", "experiment"])
def test_out_naming_a_file_is_a_clear_error(tmp_path, capsys, command):
    existing = tmp_path / "a-file"
    existing.write_text("not a folder")
    args = {
        "run": ["run", "--max-steps", "2"],
        "demo": ["demo"],
        "experiment": ["experiment", "--config", "experiments/paper.yaml"],
    }[command]
    assert main([*args, "--out", str(existing), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is an existing file" in err[0] and "Traceback" not in err[0]
    assert existing.read_text() == "not a folder"  # untouched


def test_distributed_does_not_import_experiments():
    """One direction only: experiments drive distributed, never the reverse."""
    import ast
    from pathlib import Path

    import torch_explore.experiments.distributed as dist

    tree = ast.parse(Path(dist.__file__).read_text())
    names = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    names |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert not any(m and m.startswith("torch_explore.experiments") for m in names)


@pytest.mark.parametrize("strategy", ["frontier", "gp-ucb", "bki", "bki-ucb", "random"])
def test_every_baseline_runs_from_the_cli_on_a_floor_plan(tmp_path, strategy):
    from conftest import DUNGEON

    plan = DUNGEON / "train_1.png"
    if not plan.exists():
        pytest.skip(f"shared dungeon maps not found at {DUNGEON}")
    out = tmp_path / strategy
    args = ["run", "--map", str(plan), "--resolution", "0.05", "--occupied-thresh", "0.45",
            "--free-thresh", "0.45", "--start-color", "255", "216", "0", "--strategy", strategy,
            "--max-steps", "4", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["map"] == "train_1" and summary["steps"] == 4
    assert summary["start"] == pytest.approx([22.0, 10.8])  # the marker
    assert summary["final_coverage"] > summary["coverage"][0]


def test_a_packaged_floor_plan_by_name(tmp_path):
    assert main(["run", "--map", "train_1", "--max-steps", "2", "--out", str(tmp_path),
                 "--quiet"]) == 0  # fmt: skip
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["map"] == "train_1" and summary["start"] == pytest.approx([22.0, 10.8])


def test_run_with_a_field_of_view_explores_over_headings(tmp_path):
    assert main(["run", "--map", "maze", "--strategy", "da", "--fov", "90", "--beams", "90",
                 "--max-steps", "3", "--out", str(tmp_path), "--quiet"]) == 0  # fmt: skip
    header = (tmp_path / "steps.csv").read_text().splitlines()[0].split(",")
    assert header[:7] == ["step", "x", "y", "theta", "action_x", "action_y", "action_theta"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["config"]["headings"] == 8 and summary["config"]["fov_degrees"] == 90
    assert len(summary["start"]) == 3 and (tmp_path / "trajectory.png").exists()


def test_progress_bars_count_what_is_done(tmp_path, capsys):
    """A resumed experiment's bar starts at what is done; a run's bar ends full."""
    config = tmp_path / "exp.yaml"
    config.write_text("maps: [maze]\nstrategies: [da]\nsamples: [10]\ntrials: 2\n"
                      "max_steps: 2\noracle_trials: 0\n")  # fmt: skip
    out = tmp_path / "exp"
    args = ["experiment", "--config", str(config), "--out", str(out), "--no-figures"]
    assert main(args) == 0
    capsys.readouterr()
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "2/2" in err and "0/2" not in err
    assert main(["run", "--map", "maze", "--strategy", "da", "--max-steps", "3",
                 "--out", str(tmp_path / "run")]) == 0  # fmt: skip
    err = capsys.readouterr().err.split("\r")[-1]
    # the run's bar counts the entropy reduction it works towards, and says why it stopped
    assert "% of the entropy reduction" in err and "/1000" not in err
    assert "3 steps, iteration limit" in err
    share = float(err.split("|")[2].split("/100 %")[0])
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    drop = summary["entropy"][0] - summary["entropy"][-1]
    attainable = summary["entropy"][0] - summary["entropy_threshold"]
    assert share == pytest.approx(100 * drop / attainable, abs=0.06)
