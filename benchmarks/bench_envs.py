"""The Gymnasium environments: steps per second of the lockstep vector environment against
Gymnasium's ``SyncVectorEnv`` over single environments, and the Planner as a policy.

Workload: the paper's maze, the default MDP (64-cell crops, max_steps 1000), uniformly random
offsets in the action box from one seeded stream, the same for both sides; each timed call is
25 vector steps continuing the episodes (next-step autoreset included), the two sides called
in turn (``time_interleaved``); the figure is the minimum over rounds, the medians in the note.
The peer is what a user gets without our vector environment:
``gym.vector.SyncVectorEnv([lambda: gym.make("torch_explore/Maze-v0")] * n)`` (``gym.make``'s
default wrappers included, as for any registered environment).

    .venv/bin/python benchmarks/bench_envs.py
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
from common import Row, time_interleaved

import torch_explore as te
from torch_explore.envs import evaluate_planner

ENV_ID = "torch_explore/Maze-v0"
STEPS = 25  # vector steps per timed call


def _stepper(env, n: int | None, seed: int):
    """25 steps of ``env`` per call (``n`` environments; ``None``: a single one)."""
    env.reset(seed=seed)
    shape = (2000, 2) if n is None else (2000, n, 2)
    actions = np.random.default_rng(seed).uniform(-0.5, 0.5, shape).astype(np.float32)
    at = [0]

    def run() -> None:
        for _ in range(STEPS):
            env.step(actions[at[0]])
            at[0] += 1

    return run


def _vector_rows(n: int, repeats: int) -> list[Row]:
    vec = gym.make_vec(ENV_ID, num_envs=n)
    sync = gym.vector.SyncVectorEnv([lambda: gym.make(ENV_ID) for _ in range(n)])
    (ours, peer), (ours_med, peer_med) = time_interleaved(
        [_stepper(vec, n, 0), _stepper(sync, n, 0)], repeats=repeats
    )
    ours, peer = ours / STEPS, peer / STEPS
    speed = peer / ours
    return [
        Row(
            f"vector env, {n} maze envs in lockstep, random actions: one vector step",
            ours,
            peer=f"SyncVectorEnv over {n} gym.make envs",
            peer_ms=peer,
            target=">= 5x steps/s at 16 envs" if n == 16 else "-",
            note=f"{speed:.1f}x the steps per second ({n * 1e3 / ours:.0f} vs "
            f"{n * 1e3 / peer:.0f}); medians {ours_med / STEPS:.2f} vs {peer_med / STEPS:.2f} ms",
        )
    ]


def _single_row() -> Row:
    env = te.envs.ExplorationEnv()
    (ms,), (med,) = time_interleaved([_stepper(env, None, 0)], repeats=20)
    return Row(
        "ExplorationEnv.step, maze, random actions (unwrapped)",
        ms / STEPS,
        note=f"median {med / STEPS:.2f} ms",
    )


def _policy_rows() -> list[Row]:
    cfg = te.ExplorationConfig(strategy="gp", max_steps=100)
    seeds = list(range(16))
    evaluate_planner(te.envs.ExplorationEnv(config=cfg), cfg, seeds=[0])  # warm-up
    t0 = time.perf_counter()
    one = evaluate_planner(te.envs.ExplorationEnv(config=cfg), cfg, seeds=seeds)
    t_one = time.perf_counter() - t0
    t0 = time.perf_counter()
    lock = evaluate_planner(te.envs.ExplorationVectorEnv(16, config=cfg), cfg, seeds=seeds)
    t_lock = time.perf_counter() - t0
    steps = sum(e.length for e in lock)
    assert [e.trajectory for e in one] == [e.trajectory for e in lock]
    return [
        Row(
            f"evaluate_planner, GP 10, 16 maze episodes of 100 steps in lockstep ({steps} steps)",
            t_lock / steps * 1e3,
            peer="the same 16 one by one on ExplorationEnv",
            peer_ms=t_one / steps * 1e3,
            note="wall time per episode-step, policy and environment; equal trajectories",
        )
    ]


def run() -> list[Row]:
    import torch_explore.envs  # noqa: F401  (registers the ids)

    return [_single_row(), *_vector_rows(16, 12), *_vector_rows(64, 6), *_policy_rows()]


if __name__ == "__main__":
    for r in run():
        print(f"| {r.figure} | {r.ours_ms:.2f} | {r.peer} | {r.peer_ms} | {r.ratio} | {r.note} |")
