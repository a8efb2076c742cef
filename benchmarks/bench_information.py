"""Mutual information: 10, 20 and ~300 candidate poses (one trial), 64 trials x 20 poses.

The belief is a real exploration state: the unstructured map (seed 0) after six greedy steps
of the dense oracle from a seeded start; candidates are Sobol samples of its action space, the
whole action space (dense oracle), and the ~300 cell centres of the full 0.5 m disc. float32.
Peak memory is the growth of the peak resident set over three runs of the case in a fresh
process, above its level once the inputs are built (the kernel's high-water mark is reset
first): what running the case costs a process on top of its data.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import torch
from common import Row, time_call

import torch_explore as te

HERE = Path(__file__).resolve().parent

TARGETS = {"20": 2.0, "dense": 20.0, "disc": 20.0, "64x20": 64.0}


def state(steps: int = 6):
    """(grid, robot, action space, sensor) of a seeded exploration state."""
    world = te.unstructured(seed=0)
    sensor = te.RangeSensor()
    pos = world.random_free_position(seed=0)
    grid = world.unknown_grid(torch.float32)
    for _ in range(steps):
        ranges = te.cast_rays(world.occupied, pos.view(1, 2), sensor, 0.05)[0]
        grid = grid.integrate_scan(pos, ranges, sensor)
        space = te.action_space(grid, pos, sensor)
        pos = space.positions[te.dense_information(grid, space, sensor).argmax()]
    ranges = te.cast_rays(world.occupied, pos.view(1, 2), sensor, 0.05)[0]
    grid = grid.integrate_scan(pos, ranges, sensor)
    return grid, pos, te.action_space(grid, pos, sensor), sensor


def cases():
    """name -> (callable, description) for every benchmarked case."""
    grid, pos, space, sensor = state()
    disc = []
    rc = te.world_to_cell(pos, 0.05, (0.0, 0.0))
    for dr in range(-10, 11):
        for dc in range(-10, 11):
            if 0 < dr * dr + dc * dc <= 100:
                disc.append((int(rc[0]) + dr, int(rc[1]) + dc))
    disc_pos = te.cell_to_world(torch.tensor(disc), 0.05, (0.0, 0.0), torch.float32)
    big = te.OccupancyGrid(grid.logodds.expand(64, *grid.shape).contiguous(), 0.05)
    s20 = te.sample_actions(space, 20, seed=0).positions
    s10 = te.sample_actions(space, 10, seed=0).positions
    p64 = s20.expand(64, 20, 2).contiguous()
    out = {}
    for model in te.MODELS:
        out[f"{model}/10"] = (
            lambda m=model: te.predict_information(grid, s10, sensor, m),
            "10 Sobol poses",
        )
        out[f"{model}/20"] = (
            lambda m=model: te.predict_information(grid, s20, sensor, m),
            "20 Sobol poses",
        )
        out[f"{model}/dense"] = (
            lambda m=model: te.dense_information(grid, space, sensor, m),
            f"dense oracle, {int(space.counts)} actions",
        )
        out[f"{model}/disc"] = (
            lambda m=model: te.predict_information(grid, disc_pos, sensor, m),
            f"{disc_pos.shape[0]} poses (full 0.5 m disc)",
        )
        out[f"{model}/64x20"] = (
            lambda m=model: te.predict_information(big, p64, sensor, m),
            "64 trials x 20 poses",
        )
    return out


def _fresh_peak_mb(name: str) -> float:
    """Peak RSS growth of one case run three times in a fresh process (after its setup)."""
    code = (
        f"import sys; sys.path.insert(0, {str(HERE)!r}); import bench_information as b; "
        f"from common import peak_rss_growth_mb; fn = b.cases()[{name!r}][0]; "
        "print(peak_rss_growth_mb(fn))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def run() -> list[Row]:
    rows = []
    for name, (fn, what) in cases().items():
        model, case = name.split("/")
        ms = time_call(fn, repeats=15 if case in ("10", "20") else 7)
        target = TARGETS.get(case)
        verdict = (
            "-" if target is None else f"<= {target:g} ms ({'met' if ms <= target else 'missed'})"
        )
        rows.append(
            Row(
                f"predict_information {model}, {what}",
                ms,
                target=verdict,
                note=f"peak memory {_fresh_peak_mb(name):.1f} MB",
            )
        )
    return rows


if __name__ == "__main__":
    res = run()
    print(json.dumps([[r.figure, round(r.ours_ms, 2), r.target, r.note] for r in res], indent=1))
