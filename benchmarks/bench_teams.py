"""Teams (issue 23, item 6): a team's decision per round against k single-robot decisions,
and teams in lockstep per robot-round against the single-robot lockstep per trial-step.

Per round: one maze belief (a GP trial's after 60 steps) and k distinct cells of its path;
``TeamPlanner.decide`` for k = 1, 2, 4 with ``independent`` and ``sequential`` coordination,
and ``Planner.decide`` of one robot on the same belief, timed interleaved (median of 15
rounds each after 3 warm-up). Targets: independent at most 1.3 k, sequential at most 2 k times
the single robot's decision.

Lockstep: 64 maze trials x 4 robots (``run_team_trials``, 20 rounds, GP 10) wall time per
robot-round, against 64 single-robot trials (``run_trials``, 20 steps) per trial-step, each
path warmed up first (the kernels loaded, the parallel variants included). Target: at most
1.5x.

    .venv/bin/python benchmarks/bench_teams.py
"""

from __future__ import annotations

import statistics
import time

import torch
from common import Row

import torch_explore as te
from torch_explore.simulation.teams import run_team_trials, team_starts


def per_round() -> list[Row]:
    world = te.maze(seed=0)
    config = te.ExplorationConfig(strategy="gp", samples=10, max_steps=60)
    trial = te.run_trial(world, world.random_free_position(seed=0), config, seed=0)
    belief = te.OccupancyGrid(trial.belief, world.resolution, world.origin)
    cells, picks = set(), []
    for p in trial.trajectory.flip(0):
        c = tuple(te.world_to_cell(p, world.resolution, world.origin).tolist())
        if c not in cells:
            cells.add(c)
            picks.append(p)
        if len(picks) == 4:
            break
    poses = torch.stack(picks)
    single = te.Planner(config, seed=0)
    teams = {(k, c): te.TeamPlanner(config, te.TeamConfig(k, c), seed=0)
             for k in (1, 2, 4) for c in ("independent", "sequential")}  # fmt: skip
    times: dict[object, list[float]] = {key: [] for key in teams}
    times["single"] = []
    for rep in range(18):
        for key in ["single", *teams]:
            t0 = time.perf_counter()
            if key == "single":
                single.decide(belief, poses[0])
            else:
                teams[key].decide(belief, poses[: key[0]])
            if rep >= 3:
                times[key].append(1e3 * (time.perf_counter() - t0))
    one = statistics.median(times["single"])
    rows = [Row("team decision per round: one robot's Planner.decide (GP 10, maze belief)", one)]
    for (k, c), ts in ((key, times[key]) for key in teams):
        ms = statistics.median(ts)
        target = "<= 1.3x" if c == "independent" else "<= 2x"  # of k single decisions
        rows.append(Row(f"team decision per round, k = {k}, {c} (GP 10, maze)", ms,
                        peer=f"{k} x one robot's decision", peer_ms=k * one, target=target,
                        note=f"min {min(ts):.2f}; {ms / one:.2f}x one robot's"))  # fmt: skip
    return rows


def lockstep() -> list[Row]:
    world = te.maze(seed=0)
    config = te.ExplorationConfig(strategy="gp", samples=10, max_steps=20)
    starts1 = world.random_free_positions(64, seed=1)
    te.run_trials([world] * 4, starts1[:4], te.ExplorationConfig(max_steps=2), list(range(4)))
    t0 = time.perf_counter()
    res = te.run_trials([world] * 64, starts1, config, list(range(64)))
    single = 1e3 * (time.perf_counter() - t0) / sum(len(r.steps) for r in res)
    rows = [Row("lockstep, 64 single-robot trials, GP 10, per trial-step", single)]
    starts = torch.stack([team_starts(world, 4, s, "far") for s in range(64)])
    for c in ("independent", "sequential"):  # warmed up as the single-robot run is
        run_team_trials([world] * 8, starts[:8], te.ExplorationConfig(max_steps=2),
                        te.TeamConfig(4, c), list(range(8)))  # fmt: skip
    for c in ("independent", "sequential"):
        t0 = time.perf_counter()
        out = run_team_trials([world] * 64, starts, config, te.TeamConfig(4, c), list(range(64)))
        ms = 1e3 * (time.perf_counter() - t0) / sum(4 * r.rounds for r in out)
        rows.append(Row(f"lockstep, 64 trials x 4 robots, {c}, GP 10, per robot-round", ms,
                        peer="single-robot lockstep per trial-step", peer_ms=single,
                        target="<= 1.5x"))  # fmt: skip
    return rows


def run() -> list[Row]:
    return per_round() + lockstep()


if __name__ == "__main__":
    for row in run():
        print(f"{row.figure}: {row.ours_ms:.2f} ms (peer {row.peer_ms}) {row.ratio} "
              f"target {row.target} {row.note}")  # fmt: skip
