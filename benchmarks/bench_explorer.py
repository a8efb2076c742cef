"""Decision step of Algorithm 1 (Sobol MI + regression + argmax + map update), per strategy.

``mean_step_seconds`` of single trials on the maze (seed 0 start, 150 steps at most), as
``torch-explore run`` records it (the median of five identical runs); the paper's Table 1
(MATLAB on a 3.0 GHz Xeon, 4 cores, 2015, unstructured map) is the peer. Then 64 trials in
lockstep (``run_trials``) on 64 maze starts: wall time per trial-step.
"""

from __future__ import annotations

import time

from common import Row

import torch_explore as te
from torch_explore.planning.config import ExplorationConfig
from torch_explore.simulation.lockstep import run_trial, run_trials

PAPER_S = {("gp", 10): 2.18, ("svr", 10): 2.18, ("da", 10): 2.19,
           ("gp", 20): 3.83, ("svr", 20): 3.79, ("da", 20): 3.79}  # fmt: skip


def run() -> list[Row]:
    world = te.maze(seed=0)
    start = world.random_free_position(seed=0)
    rows = []
    for (strategy, n), paper in PAPER_S.items():
        cfg = ExplorationConfig(strategy=strategy, samples=n, max_steps=150)
        run_trial(world, start, ExplorationConfig(strategy=strategy, samples=n, max_steps=5))
        # the median of five runs' means: a neighbour's load on this VM comes in bursts
        # that can slow a whole run by a third (the trajectories are identical)
        runs = [run_trial(world, start, cfg, seed=0) for _ in range(5)]
        means = sorted(x.mean_step_seconds * 1e3 for x in runs)
        r, ms = runs[0], means[2]
        target = {10: 2.0, 20: 3.0}[n] if strategy == "gp" else None
        verdict = (
            "-" if target is None else f"<= {target:g} ms ({'met' if ms <= target else 'missed'})"
        )
        name = f"decision step, {strategy.upper()} {n} samples, maze, {len(r.steps)} steps"
        note = "median of 5 runs' mean_step_seconds: " + ", ".join(f"{m:.2f}" for m in means)
        rows.append(Row(name, ms, "paper Table 1 (MATLAB, 2015)", paper * 1e3, verdict,
                        note))  # fmt: skip
    worlds = [world] * 64
    starts = world.random_free_positions(64, seed=1)
    cfg = ExplorationConfig(strategy="gp", samples=10, max_steps=60)
    run_trials(worlds[:2], starts[:2], ExplorationConfig(max_steps=3), [0, 1])
    t0 = time.perf_counter()
    res = run_trials(worlds, starts, cfg, list(range(64)))
    wall = time.perf_counter() - t0
    trial_steps = sum(len(r.steps) for r in res)
    per = wall / max(trial_steps, 1) * 1e3
    rows.append(Row(f"64 GP trials in lockstep, maze, {trial_steps} trial-steps", per,
                    target=f"<= 1 ms per trial-step ({'met' if per <= 1.0 else 'missed'})",
                    note="wall time / trial-steps, incl. bookkeeping"))  # fmt: skip
    return rows


if __name__ == "__main__":
    for r in run():
        print(f"{r.figure}: {r.ours_ms:.3f} ms, paper {r.peer_ms} ({r.ratio}) {r.target} {r.note}")
