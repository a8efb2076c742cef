"""The examples run, and do what they say."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import torch

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("ros", [False, True])
def test_robot_loop_builds_a_right_map_from_foreign_ranges(ros):
    res = load("robot_loop").robot_loop(steps=20, seed=1, ros=ros, scanner="exact")
    assert res["scanner"].startswith("exact")
    assert res["moves"] >= 15 and res["path_length"] > 2.0
    ent = res["entropy"]
    assert ent[-1] < ent[0] - 1000
    belief, world = res["belief"], res["world"]
    occupied = belief.probability() > 0.5
    assert int(occupied.sum()) > 100
    # every cell the robot believes occupied is a true obstacle: hits land in the right cell
    assert not bool((occupied & ~world.occupied).any())
    # and the exact scanner is independent of the library's caster but agrees with it
    loop = load("robot_loop")
    import torch_explore as te

    scanner = loop.ExactScanner(world, te.RangeSensor(), noise=0.0, seed=0)
    pose = world.random_free_position(seed=4, dtype=torch.float64) + 0.01
    mine = scanner.scan(pose)
    theirs = te.cast_rays(world.occupied, pose.view(1, 2), te.RangeSensor(), 0.05)[0]
    assert float((mine - theirs).abs().max()) < 1e-9


def test_robot_loop_with_range_libc():
    pytest.importorskip("range_libc")
    res = load("robot_loop").robot_loop(steps=10, seed=2, scanner="range_libc")
    assert res["scanner"] == "range_libc ray marching" and res["moves"] >= 5
    assert res["entropy"][-1] < res["entropy"][0] - 500


def test_robot_loop_command_line(tmp_path, capsys):
    assert load("robot_loop").main(["--steps", "5", "--out", str(tmp_path)]) == 0
    assert "moves" in capsys.readouterr().out
    assert (tmp_path / "summary.json").exists() and (tmp_path / "belief.png").exists()
