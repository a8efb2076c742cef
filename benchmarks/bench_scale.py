"""Scale (issue 15): per-step cost and set-up against the map's size, memory of 64 trials on a
100 m map, and MI at continuous poses against cell centres.

- Per trial-step: GP 10 samples on the built-in maze generator at 9 x 6 m (120 x 180 cells),
  30 x 20 m, 100 x 100 m (2000 x 2000) and, for one trial, 200 x 200 m; 1, 16 and 64 trials
  in lockstep from seeded free starts. The figure is the marginal wall time per trial-step
  between a 40- and a 160-step run (set-up cancels), the lower of two pairs; the peer is the
  9 x 6 m figure of the same batch, measured in the same run.
- Set-up: ``run_trials`` with ``max_steps=1`` (set-up and one step) at 100 x 100 m.
- Memory: peak resident growth of 64 GP trials, 20 steps, on the 100 x 100 m maze, in a fresh
  process, above its level once the map is built and the library warmed up; against the
  beliefs themselves (64 x 2000 x 2000 float32 = 1024 MiB).
- MI: ``predict_information`` of 20 and 300 poses on the exploration state of
  ``bench_information``: cell centres (the actions of the state's action space / of the 0.5 m
  disc), and the same poses moved off their centres by up to 0.4 cells on each axis (seeded).

    .venv/bin/python benchmarks/bench_scale.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import torch
from bench_information import state
from common import Row, time_interleaved

import torch_explore as te
from torch_explore.simulation.lockstep import run_trials

HERE = Path(__file__).resolve().parent
SIZES = ((9.0, 6.0), (30.0, 20.0), (100.0, 100.0))
BATCHES = (1, 16, 64)


def _world(width: float, height: float) -> te.GridMap:
    return te.maze(seed=0, width=width, height=height)


def _wall(world: te.GridMap, starts: torch.Tensor, steps: int) -> tuple[float, int]:
    cfg = te.ExplorationConfig(strategy="gp", samples=10, max_steps=steps)
    b = starts.shape[0]
    t0 = time.perf_counter()
    res = run_trials([world] * b, starts, cfg, list(range(b)), record_computed_mi=False)
    return time.perf_counter() - t0, sum(len(r.steps) for r in res)


def per_step_ms(world: te.GridMap, b: int) -> float:
    """Marginal ms per trial-step between 40- and 160-step runs (the lower of two pairs)."""
    starts = world.random_free_positions(b, seed=1)
    _wall(world, starts[:1], 2)  # warm-up
    best = float("inf")
    for _ in range(2):
        t1, s1 = _wall(world, starts, 40)
        t2, s2 = _wall(world, starts, 160)
        best = min(best, (t2 - t1) / max(1, s2 - s1) * 1e3)
    return best


def step_rows() -> list[Row]:
    rows = []
    small: dict[int, float] = {}
    for width, height in SIZES:
        world = _world(width, height)
        h, w = world.shape
        for b in BATCHES:
            ms = per_step_ms(world, b)
            if (width, height) == SIZES[0]:
                small[b] = ms
            big = (width, height) == SIZES[-1]
            rows.append(Row(
                f"scale: GP 10 per trial-step, {width:g} x {height:g} m maze ({h} x {w}), "
                f"{b} trial{'s' if b > 1 else ''}", ms,
                peer=f"{SIZES[0][0]:g} x {SIZES[0][1]:g} m, {b} trial(s), this run",
                peer_ms=small[b], target="<= 1.2x at 100 x 100 m" if big else "-",
                note="marginal between 40- and 160-step runs, min of 2",
            ))  # fmt: skip
    world = _world(200.0, 200.0)
    ms = per_step_ms(world, 1)
    h, w = world.shape
    rows.append(Row(f"scale: GP 10 per trial-step, 200 x 200 m maze ({h} x {w}), 1 trial", ms,
                    peer="9 x 6 m, 1 trial, this run", peer_ms=small[1],
                    note="marginal between 40- and 160-step runs, min of 2"))  # fmt: skip
    return rows


def setup_rows() -> list[Row]:
    world = _world(100.0, 100.0)
    rows = []
    for b, target in ((1, 1000.0), (16, 3000.0)):
        starts = world.random_free_positions(b, seed=1)
        _wall(world, starts[:1], 1)
        t = min(_wall(world, starts, 1)[0] for _ in range(2)) * 1e3
        rows.append(Row(f"scale: set-up and first step, 100 x 100 m maze, {b} trial(s)", t,
                        target=f"<= {target / 1000:g} s set-up",
                        note="run_trials(max_steps=1): set-up plus one step, min of 2",
                        ))  # fmt: skip
    return rows


_MEMORY = """
import json, torch_explore as te
from common import _status_kb
from torch_explore.simulation.lockstep import run_trials
world = te.maze(seed=0, width=100.0, height=100.0)
starts = world.random_free_positions(64, seed=1)
cfg = te.ExplorationConfig(strategy="gp", max_steps=2)
run_trials([world], starts[:1], cfg, [0])  # warm up
with open("/proc/self/clear_refs", "w") as fh:
    fh.write("5")
before = _status_kb("VmRSS")
res = run_trials([world] * 64, starts, te.ExplorationConfig(strategy="gp", max_steps=20),
                 list(range(64)))
print(json.dumps({"peak_mb": (_status_kb("VmHWM") - before) / 1024,
                  "steps": sum(len(r.steps) for r in res)}))
"""


def memory_rows() -> list[Row]:
    out = subprocess.run([sys.executable, "-c", _MEMORY], capture_output=True, text=True,
                         check=True, cwd=HERE)  # fmt: skip
    got = json.loads(out.stdout.strip().splitlines()[-1])
    beliefs = 64 * 2000 * 2000 * 4 / 2**20
    return [Row("scale: memory, 64 GP trials x 20 steps on the 100 x 100 m maze", got["peak_mb"],
                unit="MB", target="<= 1.3x the beliefs (1024 MiB)",
                note=f"peak resident growth, fresh process: {got['peak_mb'] / beliefs:.2f}x the "
                     f"beliefs; {got['steps']} trial-steps")]  # fmt: skip


def _off_centre(poses: torch.Tensor, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return poses + (torch.rand(poses.shape, generator=g) - 0.5) * 0.8 * 0.05


def mi_rows() -> list[Row]:
    grid, pos, space, sensor = state()
    s20 = te.sample_actions(space, 20, seed=0).positions
    rc = te.world_to_cell(pos, 0.05, (0.0, 0.0))
    disc = [(int(rc[0]) + dr, int(rc[1]) + dc) for dr in range(-10, 11) for dc in range(-10, 11)
            if 0 < dr * dr + dc * dc <= 100]  # fmt: skip
    d300 = te.cell_to_world(torch.tensor(disc[:300]), 0.05, (0.0, 0.0), torch.float32)
    rows = []
    for model in te.MODELS:
        for name, centred in (("20", s20), ("300", d300)):
            off = _off_centre(centred, 0)
            (c, o), (cm, om) = time_interleaved(
                [lambda p=centred, m=model: te.predict_information(grid, p, sensor, m),
                 lambda p=off, m=model: te.predict_information(grid, p, sensor, m)], repeats=15,
            )  # fmt: skip
            rows.append(Row(f"scale: MI of {name} continuous poses, {model}", o,
                            peer=f"the same {name} at cell centres", peer_ms=c,
                            target="<= 1.5x", note=f"medians {om:.2f} vs {cm:.2f} ms"))  # fmt: skip
    return rows


def run() -> list[Row]:
    return [*step_rows(), *setup_rows(), *memory_rows(), *mi_rows()]


if __name__ == "__main__":
    parts = {"steps": step_rows, "setup": setup_rows, "memory": memory_rows, "mi": mi_rows}
    chosen = [parts[a] for a in sys.argv[1:]] or list(parts.values())
    for fn in chosen:
        for r in fn():
            print(
                f"| {r.figure} | {r.ours_ms:.2f} | {r.peer} | {r.peer_ms} | {r.ratio} | "
                f"{r.target} | {r.note} |"
            )
