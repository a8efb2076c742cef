"""Dump everything a refactor must leave unchanged, bit for bit, as one digest per case.

Refactors are held to bit-identity with the commit before them (DEVELOPERS.md). This script
runs the library's computational surface on both paths (fused and eager) and writes a JSON of
SHA-256 digests of the results' bytes, one per case:

* lockstep trials of every registered strategy on the maze (three trials, one of them from a
  continuous start), the GP and SVR on the unstructured map, the 90-degree sensor with
  headings (DA and the GP with the fitted 90-degree hyperparameters), a robot with a
  footprint, the expected beam model, the frontier fallback, and a 10-trial batch on one and
  on two threads (the kernels' parallel variants);
* teams of one, two and three robots (sequential, independent, the Burgard discount);
* the Planner's decisions called directly, single and batched;
* direct MI calls at centred, continuous, heading and continuous-heading poses, on the
  built-in grid and on a far-origin 3.7 cm grid, both dtypes and both beam models;
* ``cast_rays`` and ``RayCaster.cast`` at centred and continuous poses and headings.

Usage::

    python tests/identity_dump.py OUT.json        # ~2-3 minutes on two cores
    python tests/identity_dump.py OUT.json --quick

Two dumps are compared with ``diff`` (or ``cmp``): a refactor that changes no result leaves
the files identical. Timings are not dumped.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np
import torch

import torch_explore as te
from torch_explore.fused import use_fused
from torch_explore.simulation.teams import run_team_trials

ROOT = Path(__file__).resolve().parents[1]
FOV90 = ROOT / "experiments" / "hyperparameters_fov90.json"


def digest(obj) -> str:
    """SHA-256 of a nested structure of tensors, arrays, numbers and strings (exact bytes)."""
    h = hashlib.sha256()

    def feed(x):
        if isinstance(x, torch.Tensor):
            x = x.detach().cpu()
            h.update(f"T{x.dtype}{tuple(x.shape)}".encode())
            h.update(x.contiguous().numpy().tobytes())
        elif isinstance(x, np.ndarray):
            h.update(f"A{x.dtype}{x.shape}".encode())
            h.update(np.ascontiguousarray(x).tobytes())
        elif isinstance(x, dict):
            for k in sorted(x):
                h.update(f"K{k}".encode())
                feed(x[k])
        elif isinstance(x, (list, tuple)):
            h.update(f"L{len(x)}".encode())
            for item in x:
                feed(item)
        elif isinstance(x, float):
            h.update(b"F" + np.float64(x).tobytes())
        else:
            h.update(f"V{x!r}".encode())

    feed(obj)
    return h.hexdigest()


def trial_digest(results) -> str:
    """Every recorded value of a list of TrialResults but the timings."""
    rows = []
    for r in results:
        steps = [(s.step, s.pose, s.action, s.predicted_mi, s.computed_mi, s.entropy,
                  s.path_length, s.backtrack, s.oracle_mi, s.surrogate_rmse, s.coverage,
                  s.frontier) for s in r.steps]  # fmt: skip
        rows.append((r.seed, r.start, steps, r.termination, r.initial_entropy,
                     r.entropy_threshold, r.belief, r.initial_coverage,
                     r.observable_cells))  # fmt: skip
    return digest(rows)


def team_digest(results) -> str:
    rows = []
    for r in results:
        rows.append((r.seed, r.robots, r.trajectories, r.entropy, r.coverage, r.robot_coverage,
                     r.observed_sum, r.observed_union, r.path_length, r.termination,
                     r.entropy_threshold, r.belief))  # fmt: skip
    return digest(rows)


def lockstep_cases(quick: bool) -> dict[str, object]:
    """name -> a callable returning the case's digest."""
    steps = 8 if quick else 20
    maze = te.load_map("maze", seed=0)
    unstructured = te.load_map("unstructured", seed=0)

    def trials(world, n=3, seeds=None, oracle=False, **config):
        starts = world.random_free_positions(n, seed=5)
        starts[0] += torch.tensor([0.013, -0.007])  # a continuous start
        cfg = te.ExplorationConfig(max_steps=steps, **config)
        seeds = seeds or [11 + i for i in range(n)]
        res = te.run_trials([world] * n, starts, cfg, seeds, oracle=[oracle] * n)
        return trial_digest(res)

    cases = {}
    for s in te.available_strategies():
        cases[f"trials/maze/{s}"] = lambda s=s: trials(maze, strategy=s, samples=10)
    cases["trials/maze/gp/oracle"] = lambda: trials(maze, strategy="gp", oracle=True)
    cases["trials/maze/svr/20"] = lambda: trials(maze, strategy="svr", samples=20)
    cases["trials/unstructured/gp"] = lambda: trials(unstructured, strategy="gp")
    cases["trials/unstructured/svr"] = lambda: trials(unstructured, strategy="svr")
    cases["trials/maze/gp/expected"] = lambda: trials(maze, strategy="gp", model="expected")
    cases["trials/maze/da/frontier"] = lambda: trials(maze, strategy="da", fallback="frontier")
    cases["trials/maze/gp/footprint"] = lambda: trials(maze, strategy="gp", robot_radius=0.1)
    fov90 = te.RangeSensor(fov=math.pi / 2)
    cases["trials/maze/da/fov90"] = lambda: trials(maze, strategy="da", sensor=fov90)
    if FOV90.exists():
        hp = te.load_hyperparameters(FOV90)
        cases["trials/maze/gp/fov90"] = lambda: trials(
            maze, strategy="gp", sensor=fov90, hyperparameters=hp
        )
    for threads in (1, 2):

        def batch(threads=threads):
            before = torch.get_num_threads()
            torch.set_num_threads(threads)
            try:
                return (trials(maze, n=10, strategy="gp"), trials(maze, n=10, strategy="da"),
                        trials(unstructured, n=10, strategy="svr"))  # fmt: skip
            finally:
                torch.set_num_threads(before)

        cases[f"trials/batch10/threads{threads}"] = batch
    return cases


def team_cases(quick: bool) -> dict[str, object]:
    rounds = 6 if quick else 12
    maze = te.load_map("maze", seed=0)

    def team(k, coordination="sequential", discount=False, strategy="gp", n=2):
        starts = torch.stack([maze.random_free_positions(k, seed=40 + i) for i in range(n)])
        tc = te.TeamConfig(robots=k, coordination=coordination, discount=discount) if k > 1 \
            else 1  # fmt: skip
        cfg = te.ExplorationConfig(strategy=strategy, max_steps=rounds)
        return team_digest(run_team_trials([maze] * n, starts, cfg, tc, [3 + i for i in range(n)]))

    return {
        "teams/1": lambda: team(1),
        "teams/2/sequential": lambda: team(2),
        "teams/3/independent": lambda: team(3, "independent"),
        "teams/2/frontier-assign/discount": lambda: team(2, "frontier-assign", discount=True),
        "teams/2/frontier-assign": lambda: team(2, "frontier-assign"),
        "teams/2/frontier": lambda: team(2, strategy="frontier"),
    }


def planner_cases() -> dict[str, object]:
    maze = te.load_map("maze", seed=0)
    sensor = te.RangeSensor()

    def decisions(strategy, batch):
        starts = maze.random_free_positions(batch, seed=9)
        ranges = te.cast_rays(maze.occupied, starts.view(batch, 1, 2), sensor, maze.resolution)
        grid = maze.unknown_grid()
        beliefs = [grid.integrate_scan(starts[i], ranges[i, 0], sensor) for i in range(batch)]
        belief = te.OccupancyGrid(torch.stack([b.logodds for b in beliefs]), maze.resolution)
        planner = te.Planner(te.ExplorationConfig(strategy=strategy), (batch,), seed=4)
        out = []
        pose = starts
        for _ in range(3):
            d = planner.decide(belief, pose)
            out.append((d.target, d.value, d.informative, d.backtracked, d.exhausted, d.values))
            pose = d.target
        return digest(out)

    cases = {}
    for s in ("da", "gp", "svr", "gp-ucb", "bki"):
        cases[f"planner/{s}/batch3"] = lambda s=s: decisions(s, 3)
        cases[f"planner/{s}/single"] = lambda s=s: decisions(s, 1)
    return cases


def direct_cases() -> dict[str, object]:
    maze = te.load_map("maze", seed=0)
    g = torch.Generator().manual_seed(0)

    def grids(dtype):
        lo = (torch.rand(2, *maze.shape, generator=g, dtype=torch.float64) * 6 - 3).to(dtype)
        far = (torch.rand(2, 64, 80, generator=g, dtype=torch.float64) * 6 - 3).to(dtype)
        return (te.OccupancyGrid(lo, maze.resolution),
                te.OccupancyGrid(far, 0.037, origin=(-50.31, 33.7)))  # fmt: skip

    def poses(grid, n, centred, heading, dtype):
        h, w = grid.logodds.shape[-2:]
        res = grid.resolution
        rows = torch.randint(8, h - 8, (2, n), generator=g)
        cols = torch.randint(8, w - 8, (2, n), generator=g)
        xy = torch.stack([grid.origin[0] + (cols + 0.5) * res,
                          grid.origin[1] + (rows + 0.5) * res], -1).to(dtype)  # fmt: skip
        if not centred:
            xy = xy + ((torch.rand(2, n, 2, generator=g) - 0.5) * 0.8 * res).to(dtype)
        if heading:
            th = (torch.rand(2, n, 1, generator=g) * 6.283 - 3.14).to(dtype)
            xy = torch.cat([xy, th], -1)
        return xy

    def mi():
        out = []
        for dtype in (torch.float32, torch.float64):
            for grid in grids(dtype):
                for sensor in (te.RangeSensor(), te.RangeSensor(fov=math.pi / 2, num_beams=90)):
                    for centred in (True, False):
                        for heading in (False, True):
                            p = poses(grid, 12, centred, heading, dtype)
                            for model in te.MODELS:
                                out.append(te.predict_information(grid, p, sensor, model))
        return digest(out)

    def casting():
        out = []
        for dtype in (torch.float32, torch.float64):
            grid = te.OccupancyGrid(maze.occupied.to(dtype) * 4 - 2, maze.resolution)
            caster = te.RayCaster(maze.occupied, te.RangeSensor(), maze.resolution)
            for centred in (True, False):
                for heading in (False, True):
                    p = poses(grid, 16, centred, heading, dtype)
                    out.append(te.cast_rays(maze.occupied, p, te.RangeSensor(), maze.resolution))
                    out.append(caster.cast(p))
        return digest(out)

    def dense():
        out = []
        sensor = te.RangeSensor()
        for dtype in (torch.float32, torch.float64):
            grid = grids(dtype)[0]
            for centred in (True, False):
                p = poses(grid, 1, centred, False, dtype)[:, 0]
                for extra in ({}, {"robot_radius": 0.1}, {"headings": 4}):
                    space = te.action_space(grid, p, sensor, 0.5, **extra)
                    sample = te.sample_actions(space, 10, seed=[3, 4])
                    out += [space.positions, space.mask, sample.positions, sample.mask,
                            te.dense_information(grid, space, sensor)]  # fmt: skip
        return digest(out)

    return {"direct/mi": mi, "direct/casting": casting, "direct/actions": dense}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--quick", action="store_true", help="fewer steps and rounds")
    parser.add_argument("--only", nargs="*", default=None, help="case name prefixes")
    args = parser.parse_args()
    cases = {**direct_cases(), **planner_cases(), **lockstep_cases(args.quick),
             **team_cases(args.quick)}  # fmt: skip
    out = {}
    for fused in (True, False):
        for name, fn in cases.items():
            if args.only and not any(name.startswith(p) for p in args.only):
                continue
            torch.manual_seed(0)
            g_state = torch.get_rng_state()
            with use_fused(fused), torch.inference_mode():
                key = f"{'fused' if fused else 'eager'}:{name}"
                try:
                    out[key] = fn()
                except Exception as err:  # a case that raises is recorded, not hidden
                    out[key] = f"raised {type(err).__name__}: {err}"
            torch.set_rng_state(g_state)
            print(key, out[key][:16], file=sys.stderr, flush=True)
    args.out.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
