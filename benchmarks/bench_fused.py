"""Issue 24's targets: the fused path (``torch_explore.fused``) against the eager reference,
both measured in this run, one intra-op thread (the threading bench_contention chose).

- Decision step, one maze trial (seed-0 start, 150 steps), GP / DA / SVR 10 samples:
  ``mean_step_seconds`` of ``run_trial``, five runs per path in turn; figure the minimum of
  the runs, medians in the note. Trajectories may differ between the paths (rounding).
- 64 GP 10 trials in lockstep on the maze (60 steps): wall time per trial-step, two runs each,
  on one intra-op thread and on two (torch's default on this machine; the parallel kernels).
- MI of 20 candidates (the expected model), minor page faults per call, fused and eager.
- The first decision of a fresh process (``Planner.decide`` on the maze, kernels compiled on
  first use): with an empty Numba cache, and once it is on disk; the process's import and map
  building are reported beside it.

    .venv/bin/python benchmarks/bench_fused.py
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import torch
from bench_information import state
from common import Row

import torch_explore as te
from torch_explore.fused import use_fused
from torch_explore.simulation.lockstep import run_trial, run_trials

TARGETS = {"gp": 0.5, "da": 0.4, "svr": 1.0}

FIRST = r"""
import time
t0 = time.perf_counter()
import torch
import torch_explore as te
world = te.maze(seed=0)
start = world.random_free_position(seed=0)
grid = world.unknown_grid()
ranges = te.cast_rays(world.occupied, start.view(1, 2), te.RangeSensor(), world.resolution)[0]
grid = grid.integrate_scan(start, ranges, te.RangeSensor())
planner = te.Planner(te.ExplorationConfig(strategy="gp", samples=10), seed=0)
t1 = time.perf_counter()
planner.decide(grid, start)
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def step_rows() -> list[Row]:
    world = te.maze(seed=0)
    start = world.random_free_position(seed=0)
    rows = []
    for strategy, target in TARGETS.items():
        cfg = te.ExplorationConfig(strategy=strategy, samples=10, max_steps=150)
        times: dict[bool, list[float]] = {True: [], False: []}
        for f in (True, False):
            with use_fused(f):
                run_trial(world, start, te.ExplorationConfig(strategy=strategy, samples=10,
                                                             max_steps=5))  # fmt: skip
        for _ in range(5):
            for f in (True, False):
                with use_fused(f):
                    r = run_trial(world, start, cfg, seed=0)
                times[f].append(r.mean_step_seconds * 1e3)
        ours, eager = min(times[True]), min(times[False])
        verdict = "met" if ours <= target else "missed"
        rows.append(Row(f"fused: decision step, {strategy.upper()} 10, one maze trial, 150 steps",
                        ours, peer="the eager path, same run", peer_ms=eager,
                        target=f"<= {target:g} ms ({verdict})",
                        note=f"min of 5 runs; medians {statistics.median(times[True]):.2f} vs "
                        f"{statistics.median(times[False]):.2f} ms"))  # fmt: skip
    return rows


def lockstep_rows() -> list[Row]:
    world = te.maze(seed=0)
    starts = world.random_free_positions(64, seed=1)
    cfg = te.ExplorationConfig(strategy="gp", samples=10, max_steps=60)
    rows = []
    for threads in (1, 2):  # the bench's one thread, and torch's default on this machine
        if threads > (os.cpu_count() or 1):
            continue
        torch.set_num_threads(threads)
        per: dict[bool, list[float]] = {True: [], False: []}
        for f in (True, False):
            with use_fused(f):
                run_trials([world] * 2, starts[:2], te.ExplorationConfig(max_steps=3), [0, 1])
                run_trials([world] * 8, starts[:8], te.ExplorationConfig(max_steps=3),
                           list(range(8)))  # the parallel variants compiled  # fmt: skip
        for _ in range(2):
            for f in (True, False):
                with use_fused(f):
                    t0 = time.perf_counter()
                    res = run_trials([world] * 64, starts, cfg, list(range(64)))
                    wall = time.perf_counter() - t0
                per[f].append(wall / sum(len(r.steps) for r in res) * 1e3)
        ours, eager = min(per[True]), min(per[False])
        rows.append(Row(f"fused: 64 GP 10 trials in lockstep, maze, 60 steps, per trial-step, "
                        f"{threads} thread{'s' if threads > 1 else ''}", ours,
                        peer="the eager path, same run", peer_ms=eager,
                        target=f"<= 0.15 ms ({'met' if ours <= 0.15 else 'missed'})",
                        note="min of 2 runs, wall time incl. set-up and bookkeeping"))  # fmt: skip
    torch.set_num_threads(1)
    return rows


def page_fault_rows() -> list[Row]:
    grid, _, space, sensor = state()
    poses = te.sample_actions(space, 20, seed=0).positions
    rows = []
    for f in (True, False):
        with use_fused(f):
            for _ in range(5):
                te.predict_information(grid, poses, sensor, "expected")
            before = resource.getrusage(resource.RUSAGE_SELF)
            t0 = time.perf_counter()
            for _ in range(50):
                te.predict_information(grid, poses, sensor, "expected")
            wall = (time.perf_counter() - t0) / 50 * 1e3
            after = resource.getrusage(resource.RUSAGE_SELF)
        faults = (after.ru_minflt - before.ru_minflt) / 50
        sys_ms = (after.ru_stime - before.ru_stime) / 50 * 1e3
        rows.append(Row(f"fused: expected-model MI of 20 candidates, {'fused' if f else 'eager'}"
                        " path, minor page faults per call", faults, unit="faults",
                        target="gone" if f else "-",
                        note=f"{sys_ms:.3f} ms system, {wall:.3f} ms wall per call"))  # fmt: skip
    return rows


def first_decision_rows() -> list[Row]:
    rows = []
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "OMP_NUM_THREADS": "1"}
        runs = []
        for _ in range(2):
            out = subprocess.run([sys.executable, "-c", FIRST], capture_output=True, text=True,
                                 env=env, check=True)  # fmt: skip
            runs.append([float(v) for v in out.stdout.split()])
    for (setup, first), what, target in zip(runs, ("an empty kernel cache", "cached kernels"),
                                            (30.0, 5.0), strict=True):  # fmt: skip
        rows.append(Row(f"fused: first decision of a fresh process, {what}", first * 1e3,
                        target=f"<= {target:g} s ({'met' if first <= target else 'missed'})",
                        note=f"Planner.decide, GP 10, maze; import and map set-up before it "
                        f"{setup:.1f} s"))  # fmt: skip
    return rows


def run() -> list[Row]:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return [*step_rows(), *lockstep_rows(), *page_fault_rows(), *first_decision_rows()]
    finally:
        torch.set_num_threads(threads)


if __name__ == "__main__":
    for r in run():
        print(json.dumps([r.figure, round(r.ours_ms, 3), r.peer_ms and round(r.peer_ms, 3),
                          r.ratio, r.target, r.note]))  # fmt: skip
