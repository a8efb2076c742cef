"""Decision time of every built-in strategy: one trial, and 64 trials in lockstep.

One trial: ``mean_step_seconds`` of a maze trial from the seed-0 start (at most 150 steps), the
median of three identical runs. Lockstep: 64 maze trials from 64 seeded starts, 40 steps,
wall time per trial-step (bookkeeping and the map update included). 10 Sobol samples.

    .venv/bin/python benchmarks/bench_strategies.py
"""

from __future__ import annotations

import time

from common import Row

import torch_explore as te

#: (strategy, fallback) pairs: every built-in, and the GP with the frontier fallback
_BUILT_IN = ("da", "gp", "svr", "dense", "random", "gp-ucb", "bki", "bki-ucb", "frontier")
STRATEGIES = (*((s, "backtrack") for s in _BUILT_IN), ("gp", "frontier"))


def run() -> list[Row]:
    world = te.maze(seed=0)
    start = world.random_free_position(seed=0)
    starts = world.random_free_positions(64, seed=1)
    rows = []
    for strategy, fallback in STRATEGIES:
        name = strategy if fallback == "backtrack" else f"{strategy}+{fallback}"
        cfg = te.ExplorationConfig(strategy=strategy, samples=10, max_steps=150, fallback=fallback)
        te.run_trial(world, start, te.ExplorationConfig(strategy=strategy, max_steps=3))
        runs = [te.run_trial(world, start, cfg, seed=0) for _ in range(3)]
        means = sorted(r.mean_step_seconds * 1e3 for r in runs)
        rows.append(Row(f"decision step, {name} 10 samples, one maze trial, "
                        f"{len(runs[0].steps)} steps", means[1],
                        note="median of 3 runs' mean_step_seconds: "
                        + ", ".join(f"{m:.2f}" for m in means)))  # fmt: skip
        lock = te.ExplorationConfig(strategy=strategy, samples=10, max_steps=40, fallback=fallback)
        t0 = time.perf_counter()
        res = te.run_trials([world] * 64, starts, lock, list(range(64)))
        wall = time.perf_counter() - t0
        steps = sum(len(r.steps) for r in res)
        rows.append(Row(f"{name}, 64 maze trials in lockstep, {steps} trial-steps",
                        wall / max(steps, 1) * 1e3,
                        note="wall time / trial-steps, incl. set-up and bookkeeping"))  # fmt: skip
    return rows


if __name__ == "__main__":
    import sys

    if len(sys.argv) > 1:  # only these names, e.g. frontier gp+frontier
        STRATEGIES = tuple(
            p
            for p in STRATEGIES
            if (p[0] if p[1] == "backtrack" else f"{p[0]}+{p[1]}") in sys.argv[1:]
        )
    for r in run():
        print(f"| {r.figure} | {r.ours_ms:.2f} | {r.note} |")
