"""Scaling: MI against the number of candidates and the batch size; memory of batched runs.

- ``predict_information`` (deterministic, float32) on the exploration state of
  ``bench_information`` for N = 10 ... 1000 cell-centred candidates (one trial), and for 20
  candidates in each of B = 1 ... 256 trials (time per call and per trial).
- Peak memory of 100 GP trials exploring the maze in lockstep (60 steps), in a fresh process:
  the growth of the peak resident set above the level after start-up.
- Memory over a 1000-step run: one GP trial on the maze that never meets its entropy target
  (``entropy_fraction = 1``, ``info_threshold = 0``), resident set every 100 steps.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import torch
from bench_information import state
from common import Row, time_call

import torch_explore as te

HERE = Path(__file__).resolve().parent

NS = (10, 30, 100, 300, 1000)
BATCHES = (1, 4, 16, 64, 256)


def _candidates(grid: te.OccupancyGrid, n: int, seed: int = 0) -> torch.Tensor:
    """`n x 2` distinct random cell centres of the grid (float32)."""
    g = torch.Generator().manual_seed(seed)
    h, w = grid.shape
    flat = torch.randperm(h * w, generator=g)[:n]
    cells = torch.stack((flat // w, flat % w), dim=-1)
    return te.cell_to_world(cells, grid.resolution, grid.origin, torch.float32)


def mi_rows() -> list[Row]:
    grid, _, space, sensor = state()
    rows = []
    for n in NS:
        poses = _candidates(grid, n)
        ms = time_call(lambda p=poses: te.predict_information(grid, p, sensor), repeats=9)
        rows.append(Row(f"scaling: MI of N = {n} candidates, 1 trial", ms,
                        note=f"{ms / n * 1e3:.1f} us per candidate"))  # fmt: skip
    s20 = te.sample_actions(space, 20, seed=0).positions
    for b in BATCHES:
        big = te.OccupancyGrid(grid.logodds.expand(b, *grid.shape).contiguous(), 0.05)
        p = s20.expand(b, 20, 2).contiguous()
        ms = time_call(lambda g=big, p=p: te.predict_information(g, p, sensor), repeats=5)
        rows.append(Row(f"scaling: MI of 20 candidates in each of B = {b} trials", ms,
                        note=f"{ms / b:.3f} ms per trial"))  # fmt: skip
    return rows


_LOCKSTEP = """
import json, torch_explore as te
from common import _status_kb
from torch_explore.planning.config import ExplorationConfig
from torch_explore.simulation.lockstep import run_trials
world = te.maze(seed=0)
starts = world.random_free_positions(100, seed=1)
run_trials([world] * 2, starts[:2], ExplorationConfig(max_steps=2), [0, 1])  # warm up
with open("/proc/self/clear_refs", "w") as fh:
    fh.write("5")
before = _status_kb("VmRSS")
res = run_trials([world] * 100, starts, ExplorationConfig(strategy="gp", max_steps=60),
                 list(range(100)))
print(json.dumps({"peak_mb": (_status_kb("VmHWM") - before) / 1024,
                  "trial_steps": sum(len(r.steps) for r in res)}))
"""

_LONG = """
import json, torch_explore as te
from common import _status_kb
from torch_explore.planning.config import ExplorationConfig
from torch_explore.simulation.lockstep import run_trials
world = te.maze(seed=0)
start = world.random_free_position(seed=0)
cfg = ExplorationConfig(strategy="gp", max_steps=1000, entropy_fraction=1.0, info_threshold=0.0)
rss, steps = [], [0]
def tick(k):
    steps[0] += k
    if steps[0] % 100 == 0:
        rss.append((steps[0], _status_kb("VmRSS") / 1024))
res = run_trials([world], start.view(1, 2), cfg, [0], on_step=tick)
print(json.dumps({"rss": rss, "steps": len(res[0].steps), "end": res[0].termination}))
"""


def _fresh(code: str) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=HERE
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def memory_rows() -> list[Row]:
    lock = _fresh(_LOCKSTEP)
    rows = [
        Row("memory: peak growth, 100 GP trials in lockstep on the maze", lock["peak_mb"],
            unit="MB", note=f"above the level after start-up; {lock['trial_steps']} trial-steps"),
    ]  # fmt: skip
    long = _fresh(_LONG)
    rss = long["rss"]
    if rss:
        first, last = rss[0], rss[-1]
        growth = last[1] - first[1]
        flat = abs(growth) <= 5.0
        trace = ", ".join(f"{s}: {m:.0f}" for s, m in rss)
        rows.append(
            Row(f"memory over a {long['steps']}-step run (one GP trial, maze)", last[1], unit="MB",
                target=f"flat ({'met' if flat else 'missed'}: {growth:+.1f} MB from step "
                       f"{first[0]} to {last[0]})",
                note=f"resident MB by step: {trace}; ended: {long['end']}")
        )  # fmt: skip
    return rows


def run() -> list[Row]:
    return mi_rows() + memory_rows()


if __name__ == "__main__":
    for r in run():
        print(f"{r.figure}: {r.ours_ms:.2f} ms; {r.target}; {r.note}")
