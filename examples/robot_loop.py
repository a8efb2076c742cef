"""Drive a robot with the Planner: the way to use torch_explore on a real robot or simulator.

The library does not scan the world here. The robot's own sensor does: range_libc's ray
marching when it is installed (``pip install range_libc``), otherwise an independent exact
traversal in float64 with micrometre noise, standing in for a driver's ranges. The belief is
built from those ranges with ``OccupancyGrid.integrate_scan`` (or, with ``--ros``, passes
through a ``nav_msgs/OccupancyGrid``-style message every step, as a SLAM node's ``/map``
would), and ``te.Planner`` decides every move. The robot does not reach its targets exactly:
it stops up to 40 % of a cell away, so the planner sees poses anywhere in a cell.

    python examples/robot_loop.py --steps 200 --out runs/robot_loop
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import torch

import torch_explore as te


class ExactScanner:
    """The robot's range sensor: exact float64 beams against the true map, plus noise.

    An independent implementation (not the library's caster): each beam walks the grid cell by
    cell and its range is the geometric distance to the boundary of the first obstacle cell.
    """

    def __init__(self, world: te.GridMap, sensor: te.RangeSensor, noise: float, seed: int):
        self.occ = world.occupied.numpy()
        self.res, self.origin = world.resolution, world.origin
        self.sensor = sensor
        self.noise = noise
        self.rng = np.random.default_rng(seed)
        angles = 2.0 * math.pi * np.arange(sensor.num_beams) / sensor.num_beams
        self.dirs = [(math.cos(a), math.sin(a)) for a in angles]

    def _beam(self, x: float, y: float, ca: float, sa: float) -> float:
        res, (ox, oy), h, w = self.res, self.origin, *self.occ.shape
        col, row = math.floor((x - ox) / res), math.floor((y - oy) / res)
        step_c = 1 if ca > 0 else -1
        step_r = 1 if sa > 0 else -1
        while True:
            xb = ox + (col + (step_c > 0)) * res  # the next vertical and horizontal boundary
            yb = oy + (row + (step_r > 0)) * res
            tx = (xb - x) / ca if abs(ca) > 1e-12 else math.inf
            ty = (yb - y) / sa if abs(sa) > 1e-12 else math.inf
            t = min(tx, ty)
            if t >= self.sensor.max_range:
                return self.sensor.max_range
            if tx <= ty:
                col += step_c
            if ty <= tx:
                row += step_r
            if not (0 <= row < h and 0 <= col < w) or self.occ[row, col]:
                return t

    def scan(self, pose: torch.Tensor) -> torch.Tensor:
        """`R` ranges in metres from ``pose`` (float64)."""
        x, y = (float(v) for v in pose)
        r = np.array([self._beam(x, y, ca, sa) for ca, sa in self.dirs])
        hit = r < self.sensor.max_range
        r = r + hit * self.rng.normal(0.0, self.noise, r.shape)
        return torch.from_numpy(np.clip(r, 0.0, self.sensor.max_range))


class RangeLibcScanner:
    """The robot's range sensor from range_libc's ray marching (when installed)."""

    def __init__(self, world: te.GridMap, sensor: te.RangeSensor):
        import range_libc

        omap = range_libc.PyOMap(np.ascontiguousarray(world.occupied.numpy().astype(np.uint8)))
        max_px = round(sensor.max_range / world.resolution)
        self.caster = range_libc.PyRayMarching(omap, max_px)
        self.world, self.sensor = world, sensor
        angles = 2.0 * math.pi * np.arange(sensor.num_beams) / sensor.num_beams
        self.angles = angles.astype(np.float32)

    def scan(self, pose: torch.Tensor) -> torch.Tensor:
        res, (ox, oy) = self.world.resolution, self.world.origin
        n = self.angles.size
        q = np.zeros((n, 3), dtype=np.float32)  # range_libc's frame: (col, row, angle) pixels
        q[:, 0] = (float(pose[0]) - ox) / res  # nonzero = obstacle, row 0 = y 0 (no flip)
        q[:, 1] = (float(pose[1]) - oy) / res
        q[:, 2] = self.angles
        out = np.zeros(n, dtype=np.float32)
        self.caster.calc_range_many(q, out)
        return torch.from_numpy(np.clip(out * res, 0.0, self.sensor.max_range)).double()


def make_scanner(world, sensor, noise, seed, kind="auto"):
    """``kind="auto"``: range_libc when installed, else the exact float64 scanner with noise;
    ``"exact"`` or ``"range_libc"`` to choose."""
    if kind in ("auto", "range_libc"):
        try:
            return RangeLibcScanner(world, sensor), "range_libc ray marching"
        except ImportError:
            if kind == "range_libc":
                raise
    return ExactScanner(world, sensor, noise, seed), f"exact float64 + {noise:g} m noise"


def robot_loop(
    steps: int = 200,
    seed: int = 0,
    strategy: str = "gp",
    ros: bool = False,
    noise: float = 1e-6,
    scanner: str = "auto",
) -> dict:
    """Explore the built-in maze with a scanner that is not the library's; return a summary.

    ``scanner``: ``"auto"`` (range_libc when installed), ``"exact"`` or ``"range_libc"``.
    """
    world = te.maze(seed=0)  # the real world: only the scanner reads it
    sensor = te.RangeSensor()
    scanner, source = make_scanner(world, sensor, noise, seed, scanner)
    h, w = world.shape
    # an empty map as a mapping node would publish it: every cell -1 (unknown)
    belief = te.OccupancyGrid.from_ros([-1] * (h * w), w, h, world.resolution, world.origin)
    planner = te.Planner(te.ExplorationConfig(strategy=strategy, samples=10), seed=seed)
    rng = torch.Generator().manual_seed(seed)
    pose = world.random_free_position(seed=seed, dtype=torch.float64)
    entropy = [float(belief.entropy())]
    path, moves, backtracks, poses = 0.0, 0, 0, [pose.tolist()]
    for _ in range(steps):
        ranges = scanner.scan(pose)
        belief = belief.integrate_scan(pose, ranges, sensor)
        if ros:  # the belief as a SLAM node's /map, decoded again
            msg = belief.to_ros()
            belief = te.OccupancyGrid.from_ros(msg.data, msg.width, msg.height,
                                               msg.resolution, msg.origin)  # fmt: skip
        entropy.append(float(belief.entropy()))
        decision = planner.decide(belief, pose)
        if bool(decision.exhausted):
            break
        # drive there: the robot stops up to 40 % of a cell off the target, in a free cell
        target = decision.target.double()
        for _ in range(10):
            arrived = target + (torch.rand(2, generator=rng, dtype=torch.float64) - 0.5) * (
                0.8 * world.resolution
            )
            same_cell = te.world_to_cell(arrived, world.resolution, world.origin).equal(
                te.world_to_cell(target, world.resolution, world.origin)
            )
            if same_cell and bool(world.is_free(arrived)):
                break
        else:
            arrived = target
        path += float((arrived - pose).norm())
        pose = arrived
        poses.append(pose.tolist())
        moves += 1
        backtracks += int(decision.backtracked)
    return {
        "scanner": source,
        "strategy": strategy,
        "ros": ros,
        "moves": moves,
        "backtracks": backtracks,
        "path_length": path,
        "path": poses,
        "entropy": entropy,
        "belief": belief,
        "world": world,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--strategy", default="gp", choices=te.available_strategies())
    parser.add_argument("--ros", action="store_true", help="pass the belief through to_ros")
    parser.add_argument("--scanner", default="auto", choices=["auto", "exact", "range_libc"])
    parser.add_argument("--out", default=None, help="write summary.json and belief.png here")
    args = parser.parse_args(argv)
    res = robot_loop(args.steps, args.seed, args.strategy, args.ros, scanner=args.scanner)
    gained = res["entropy"][0] - res["entropy"][-1]
    print(f"{res['moves']} moves ({res['backtracks']} back), path {res['path_length']:.1f} m, "
          f"{gained:.0f} bits gained; ranges from {res['scanner']}")  # fmt: skip
    if args.out:
        from torch_explore.plotting import belief_legend, plot_belief, plot_path, plt

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        summary = {k: v for k, v in res.items() if k not in ("belief", "world")}
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        fig, ax = plt.subplots(figsize=(8, 5.5))
        plot_belief(ax, res["belief"], f"belief after {res['moves']} moves ({res['scanner']})")
        belief_legend(ax)
        plot_path(ax, torch.tensor(res["path"]))
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "belief.png", dpi=100)
        plt.close(fig)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
