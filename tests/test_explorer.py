from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from PIL import Image

import torch_explore as te
from torch_explore.cli import main
from torch_explore.planning.config import ExplorationConfig
from torch_explore.simulation.lockstep import run_trial, run_trials
from torch_explore.simulation.termination import entropy_threshold, observable_cells
from torch_explore.world.maps import GridMap


def corridor(length_cells=60, width_cells=6, open_right=True):
    """A walled corridor, 0.05 m cells: rows 0..width+1, the inside free."""
    occ = torch.ones(width_cells + 2, length_cells + 2, dtype=torch.bool)
    occ[1:-1, 1:-1] = False
    return GridMap(occ, 0.05, (0.0, 0.0), "corridor")


def centre(row, col):
    return te.cell_to_world(torch.tensor([row, col]), 0.05, (0.0, 0.0))


def trajectory_key(result):
    return [(s.pose, s.action, s.backtrack, round(s.entropy, 3)) for s in result.steps]


class TestConfig:
    @pytest.mark.parametrize(
        "kwargs",
        [
            {"strategy": "magic"},
            {"samples": 0},
            {"info_threshold": -1.0},
            {"entropy_fraction": 0.0},
            {"max_steps": 0},
            {"action_radius": 0.0},
            {"model": "magic"},
        ],
    )
    def test_bad_config(self, kwargs):
        with pytest.raises(te.ConfigurationError):
            ExplorationConfig(**kwargs)

    def test_paper_defaults(self):
        c = ExplorationConfig()
        assert (c.action_radius, c.sensor.max_range, c.sensor.num_beams) == (0.5, 1.0, 360)
        assert c.samples == 10 and c.model == "deterministic"


class TestThreshold:
    def test_observable_cells_and_threshold(self):
        w = corridor(40, 4)
        seen = observable_cells(w, centre(2, 5))
        assert bool(seen.all())  # every wall cell touches the corridor
        thick = torch.ones(12, 12, dtype=torch.bool)
        thick[4:8, 4:8] = False
        seen = observable_cells(GridMap(thick, 0.05), centre(5, 5))
        assert int(seen.sum()) == 36 and not bool(seen[0, 0])  # 16 free + 20 surrounding walls
        s = te.RangeSensor()
        h0 = 42.0 * 6.0
        assert (
            entropy_threshold(w, centre(2, 5), s, 1.0)
            < entropy_threshold(w, centre(2, 5), s, 0.5)
            < h0
        )


class TestAlgorithm1:
    @pytest.mark.parametrize("strategy", ["da", "gp", "svr", "dense"])
    def test_corridor_heads_for_the_unknown(self, strategy):
        w = corridor(80, 6)
        start = centre(3, 6)  # 0.25 m from the closed left end: all the unknown is to the right
        r = run_trial(w, start, ExplorationConfig(strategy=strategy, max_steps=3), seed=1)
        assert r.steps[0].action[0] > float(start[0]) + 0.1
        assert not r.steps[0].backtrack

    def test_dead_end_backtracks_then_stops(self):
        w = corridor(30, 4)  # 1.5 m closed corridor
        cfg = ExplorationConfig(
            strategy="gp", info_threshold=4.0, entropy_fraction=1.0, max_steps=200
        )
        r = run_trial(w, centre(2, 3), cfg, seed=0)
        assert any(s.backtrack for s in r.steps)
        assert r.termination in ("exhausted", "entropy")
        if r.termination == "exhausted":
            assert r.steps[-1].backtrack  # drained its history, stepping back
        # every backtrack returns to an earlier pose of the trajectory
        visited = [r.start] + [s.action for s in r.steps]
        for k, s in enumerate(r.steps):
            if s.backtrack:
                assert s.action in visited[:k]

    def test_enclosed_start_stops_at_once(self):
        occ = torch.ones(9, 9, dtype=torch.bool)
        occ[4, 4] = False
        w = GridMap(occ, 0.05, (0.0, 0.0), "cell")
        r = run_trial(w, centre(4, 4), ExplorationConfig(entropy_fraction=1.0), seed=0)
        assert r.termination in ("exhausted", "entropy") and len(r.steps) == 0
        occ2 = torch.ones(12, 12, dtype=torch.bool)
        occ2[5, 5] = False
        occ2[1:3, 1:3] = False  # a second free pocket the robot can never reach
        r2 = run_trial(GridMap(occ2, 0.05), centre(5, 5), ExplorationConfig(entropy_fraction=1.0))
        assert r2.termination == "exhausted" and r2.steps == ()

    def test_entropy_never_rises_and_seeds_reproduce(self):
        w = te.unstructured(seed=2)
        start = w.random_free_position(seed=3)
        cfg = ExplorationConfig(strategy="gp", max_steps=40)
        a = run_trial(w, start, cfg, seed=5)
        e = a.entropies()
        assert all(e[i + 1] <= e[i] + 1e-3 for i in range(len(e) - 1))
        b = run_trial(w, start, cfg, seed=5)
        assert trajectory_key(a) == trajectory_key(b)
        c = run_trial(w, start, cfg, seed=6)
        assert trajectory_key(a) != trajectory_key(c)
        assert all(
            abs(s.action[0] - s.pose[0]) ** 2 + abs(s.action[1] - s.pose[1]) ** 2 <= 0.5**2 + 1e-6
            for s in a.steps
        )

    @pytest.mark.parametrize("strategy", ["da", "gp", "svr"])
    def test_batched_equals_single_trials(self, strategy):
        maps = [te.maze(seed=4), te.maze(seed=5), te.maze(seed=4)]
        starts = torch.stack([m.random_free_position(seed=i) for i, m in enumerate(maps)])
        cfg = ExplorationConfig(strategy=strategy, max_steps=25)
        seeds = [11, 12, 13]
        batch = run_trials(maps, starts, cfg, seeds)
        for i in range(3):
            single = run_trial(maps[i], starts[i], cfg, seed=seeds[i])
            assert trajectory_key(batch[i]) == trajectory_key(single)
            assert batch[i].termination == single.termination

    def test_trials_finishing_at_different_steps_keep_their_results(self):
        # trials end one by one and several at once (entropy reached, exhausted, max_steps):
        # the running ones move up the state's rows, the finished ones retire behind them
        maze = te.maze(seed=4)
        dead_end = corridor(12, 4, open_right=False)
        cfg = ExplorationConfig(strategy="gp", entropy_fraction=0.15, max_steps=30)
        starts = [maze.random_free_position(seed=i) for i in range(9)]
        worlds = [maze] * 9
        batch = run_trials(worlds, torch.stack(starts), cfg, list(range(9)))
        ends = {r.termination for r in batch}
        assert len({len(r.steps) for r in batch}) >= 5 and ends >= {"entropy", "max_steps"}
        for i in range(9):
            single = run_trial(worlds[i], starts[i], cfg, seed=i)
            assert trajectory_key(batch[i]) == trajectory_key(single)
            assert batch[i].termination == single.termination
            assert torch.equal(batch[i].belief, single.belief)
            assert batch[i].entropy_threshold == single.entropy_threshold
        short = run_trials([dead_end] * 3, torch.stack([centre(2, 3), centre(2, 8), centre(3, 5)]),
                           ExplorationConfig(strategy="da", max_steps=40), [0, 1, 2])  # fmt: skip
        for i, r in enumerate(short):
            alone = run_trial(dead_end, torch.tensor(r.start), ExplorationConfig(
                strategy="da", max_steps=40), seed=i)  # fmt: skip
            assert trajectory_key(r) == trajectory_key(alone) and r.termination == alone.termination
            assert torch.equal(r.belief, alone.belief)

    def test_bad_starts(self):
        w = corridor(20, 4)
        with pytest.raises(te.OutOfMapError, match="free cell"):
            run_trial(w, centre(0, 0), ExplorationConfig())
        with pytest.raises(te.OutOfMapError, match="inside the map"):
            run_trial(w, torch.tensor([5.0, 0.1]), ExplorationConfig())
        with pytest.raises(te.InvalidShapeError):
            run_trials([w], torch.zeros(2, 2), ExplorationConfig(), [0])


def test_whole_maze_exploration_reaches_the_threshold():
    w = te.maze(seed=0)
    r = run_trial(
        w, w.random_free_position(seed=0), ExplorationConfig(strategy="gp", samples=10), seed=0
    )
    assert r.termination == "entropy"
    assert r.final_entropy <= r.entropy_threshold < r.initial_entropy
    assert 50 < len(r.steps) < 1000


class TestCLI:
    def write_map(self, tmp_path):
        occ = np.ones((24, 40), dtype=bool)
        occ[2:-2, 2:-2] = False
        occ[2:14, 20] = True  # a wall with a gap
        img = np.where(occ, 0, 254).astype(np.uint8)
        Image.fromarray(img).save(tmp_path / "room.pgm")
        (tmp_path / "room.yaml").write_text(
            "image: room.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
            "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
        )
        return tmp_path / "room.yaml"

    def test_run_end_to_end(self, tmp_path):
        yaml_path = self.write_map(tmp_path)
        out = tmp_path / "out"
        args = [
            "run",
            "--map",
            str(yaml_path),
            "--strategy",
            "gp",
            "--samples",
            "10",
            "--seed",
            "1",
            "--start",
            "0.3",
            "0.3",
            "--max-steps",
            "30",
            "--out",
            str(out),
            "--quiet",
        ]
        assert main(args) == 0
        summary = json.loads((out / "summary.json").read_text())
        for key in (
            "steps",
            "entropy",
            "final_entropy",
            "path_length",
            "mean_step_seconds",
            "termination",
        ):
            assert key in summary
        assert len(summary["entropy"]) == summary["steps"] + 1
        assert summary["final_entropy"] == summary["entropy"][-1]
        assert len(summary["coverage"]) == summary["steps"] + 1
        assert summary["final_coverage"] == summary["coverage"][-1]
        assert 0 < summary["coverage"][0] < summary["final_coverage"] <= 1
        assert summary["scans"] == summary["steps"] + 1 and summary["decisions"] >= summary["steps"]
        assert summary["mean_decision_seconds"] > 0 and summary["fallback"] == "backtrack"
        lines = (out / "steps.csv").read_text().strip().splitlines()
        # the header, the first scan's row (step 0) and one row per step
        assert lines[0].startswith("step,x,y") and len(lines) == summary["steps"] + 2
        assert (out / "trajectory.png").read_bytes()[:4] == b"\x89PNG"
        assert math.isfinite(summary["mean_step_seconds"]) and summary["mean_step_seconds"] > 0

    @pytest.mark.parametrize(
        "extra",
        [
            ["--strategy", "magic"],
            ["--map", "nowhere.yaml"],
            ["--map", "BAD"],
            ["--start", "0.0", "0.0"],
            ["--start", "50", "50"],
            ["--samples", "0"],
            ["--hyperparameters", "missing.json"],
        ],
    )
    def test_bad_arguments(self, tmp_path, capsys, extra):
        yaml_path = self.write_map(tmp_path)
        (tmp_path / "bad.yaml").write_text("image: [\n")
        extra = [str(tmp_path / "bad.yaml") if e == "BAD" else e for e in extra]
        args = ["run", "--map", str(yaml_path), "--out", str(tmp_path / "o"), "--quiet", *extra]
        try:
            code = main(args)
        except SystemExit as exc:  # argparse's own errors
            code = exc.code
        assert code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "Traceback" not in err[0] and "error" in err[0]


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["da", "gp", "svr", "dense"])
@pytest.mark.parametrize("samples", [10, 20])
def test_every_strategy_explores_the_unstructured_map(strategy, samples):
    w = te.unstructured(seed=0)
    cfg = ExplorationConfig(strategy=strategy, samples=samples)
    r = run_trial(w, w.random_free_position(seed=1), cfg, seed=1)
    assert r.termination == "entropy" and r.final_entropy <= r.entropy_threshold
