"""The hot paths of this tree against another commit's, measured in one run, in turn.

A refactor must not slow the decision step, the lockstep driver or ray casting. This script
checks out ``--base`` (default ``HEAD~1``) into a temporary git worktree and times the same
public-API workloads there and here, alternating processes (``--rounds`` times each) so that
a neighbour's load on the machine falls on both alike; it prints the median of each figure
for both trees and their ratio (this tree over the base; below 1 is faster).

    python benchmarks/compare_commits.py --base 08a90e6 --rounds 5

Workloads (only ``torch_explore`` names both trees export):

* ``gp10_step_ms``: ``mean_step_seconds`` of a GP, 10-sample trial on the maze (seed-0 start,
  150 steps at most), the median of 3 runs in the process;
* ``lockstep_ms``: 64 GP trials in lockstep on the maze (60 steps at most), wall time per
  trial-step;
* ``cast_rays_ms`` / ``raycaster_ms``: 300 cell-centred poses x 360 beams on the 640 x 480
  dungeon floor plan ``train_1`` (the packaged copy), dense casting and the clearance-table
  caster (tables built outside the timing), the median of 7 calls.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def measure(only: str = "") -> dict[str, float]:
    """The workloads' figures in milliseconds, with whatever ``torch_explore`` is imported
    (``only``: ``"lockstep"`` measures that workload alone)."""
    import time

    import torch_explore as te

    world = te.maze(seed=0)
    start = world.random_free_position(seed=0)
    out = {}
    if not only:
        cfg = te.ExplorationConfig(strategy="gp", samples=10, max_steps=150)
        te.run_trial(world, start, te.ExplorationConfig(strategy="gp", max_steps=5))
        runs = [te.run_trial(world, start, cfg, seed=0).mean_step_seconds for _ in range(3)]
        out["gp10_step_ms"] = sorted(runs)[1] * 1e3
    starts = world.random_free_positions(64, seed=1)
    cfg = te.ExplorationConfig(strategy="gp", samples=10, max_steps=60)
    te.run_trials([world] * 2, starts[:2], te.ExplorationConfig(max_steps=3), [0, 1])
    t0 = time.perf_counter()
    res = te.run_trials([world] * 64, starts, cfg, list(range(64)))
    wall = time.perf_counter() - t0
    out["lockstep_ms"] = wall / max(1, sum(len(r.steps) for r in res)) * 1e3
    if only:
        return out
    plan = te.floor_plan("train_1")
    poses = plan.random_free_positions(300, seed=0).float().unsqueeze(0)
    sensor = te.RangeSensor()
    caster = te.RayCaster(plan.occupied, sensor, plan.resolution, plan.origin)
    for name, cast in (
        ("cast_rays_ms", lambda: te.cast_rays(plan.occupied, poses, sensor, plan.resolution,
                                              plan.origin)),
        ("raycaster_ms", lambda: caster.cast(poses)),
    ):  # fmt: skip
        cast()
        times = []
        for _ in range(7):
            t0 = time.perf_counter()
            cast()
            times.append(time.perf_counter() - t0)
        out[name] = statistics.median(times) * 1e3
    return out


def run_in(tree: Path, only: str = "") -> dict[str, float]:
    """:func:`measure` in a fresh process importing ``torch_explore`` from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    code = f"import sys; sys.path.insert(0, {str(HERE)!r}); import compare_commits, json; " \
           f"print(json.dumps(compare_commits.measure({only!r})))"  # fmt: skip
    done = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, check=True,
                          capture_output=True, text=True)  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="HEAD~1", help="the commit to compare against")
    parser.add_argument("--rounds", type=int, default=3, help="processes per tree")
    parser.add_argument("--only", default="", choices=["", "lockstep"],
                        help="measure one workload alone")  # fmt: skip
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", str(base), args.base], cwd=ROOT,
                       check=True, capture_output=True)  # fmt: skip
        try:
            runs: dict[str, list[dict[str, float]]] = {"base": [], "this": []}
            for _ in range(args.rounds):
                runs["base"].append(run_in(base, args.only))
                runs["this"].append(run_in(ROOT, args.only))
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT,
                           check=False, capture_output=True)  # fmt: skip
    print(f"| figure | {args.base} (ms) | this tree (ms) | ratio |")
    print("|---|---:|---:|---:|")
    for key in runs["base"][0]:
        b = statistics.median(r[key] for r in runs["base"])
        t = statistics.median(r[key] for r in runs["this"])
        print(f"| {key} | {b:.3f} | {t:.3f} | {t / b:.3f}x |")


if __name__ == "__main__":
    main()
