"""The GP 10 decision step beside a CPU-bound neighbour process (issue 24, item 3's threading row).

One maze belief (a GP trial's after 60 steps); ``Planner.decide`` timed 40 times after 5
warm-ups, median and min, with torch's intra-op threads at 1 and at the machine's default, first
alone and then while a neighbour process spins on one core (a Python busy loop, as another
user's job would). The figure that matters is the loaded median over the quiet one per thread
setting (target: within 2x).

    .venv/bin/python benchmarks/bench_contention.py
"""

from __future__ import annotations

import multiprocessing as mp
import statistics
import time

import torch
from common import Row

import torch_explore as te


def spin(stop) -> None:
    """A CPU-bound neighbour: busy until ``stop`` is set."""
    while not stop.is_set():
        sum(i * i for i in range(10_000))


def decision_times(threads: int, reps: int = 40) -> list[float]:
    torch.set_num_threads(threads)
    world = te.maze(seed=0)
    config = te.ExplorationConfig(strategy="gp", samples=10, max_steps=60)
    trial = te.run_trial(world, world.random_free_position(seed=0), config, seed=0)
    belief = te.OccupancyGrid(trial.belief, world.resolution, world.origin)
    planner = te.Planner(config, seed=0)
    pose = trial.trajectory[-1]
    out = []
    for rep in range(reps + 5):
        t0 = time.perf_counter()
        planner.decide(belief, pose)
        if rep >= 5:
            out.append(1e3 * (time.perf_counter() - t0))
    return out


def run() -> list[Row]:
    default = torch.get_num_threads()
    rows = []
    for threads in sorted({1, default}):
        quiet = decision_times(threads)
        stop = mp.Event()
        neighbour = mp.Process(target=spin, args=(stop,), daemon=True)
        neighbour.start()
        try:
            time.sleep(0.5)
            loaded = decision_times(threads)
        finally:
            stop.set()
            neighbour.join()
        q, m = statistics.median(quiet), statistics.median(loaded)
        rows.append(Row(f"GP 10 decision, maze, {threads} intra-op thread(s), alone", q,
                        note=f"min {min(quiet):.2f}"))  # fmt: skip
        rows.append(Row(f"GP 10 decision, maze, {threads} intra-op thread(s), beside a "
                        "CPU-bound process", m, peer="the same, alone", peer_ms=q,
                        target="<= 2x", note=f"min {min(loaded):.2f}"))  # fmt: skip
    return rows


if __name__ == "__main__":
    for row in run():
        print(f"{row.figure}: {row.ours_ms:.2f} ms (peer {row.peer_ms}) {row.ratio} {row.note}")
