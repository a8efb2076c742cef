"""Range (issue 43): the MI of 20 cell-centred candidates as the sensor's range grows at 5 cm
cells, and a decision with a real scanner's range and action radius.

- MI: ``predict_information`` of 20 cell-centred poses (seeded, within 2 m of the map's
  centre) with a 360-beam sensor of 1, 4, 8, 16 and 30 m on a random 70 x 70 m belief at 5 cm
  (1400 x 1400 cells: half the cells known, 0.2 % of them occupied), the fused path (the
  default on CPU); the figure is the median of 7 calls after the stencils are built (their
  one-off build is its own row). Also as ns per beam-cell: ``time / (20 poses x 360 beams x
  range / 0.05 m)``, which should stay roughly flat.
- Decision: ``Planner.decide`` of DA 10 and GP 10 with a 30 m, 360-beam sensor at 5 cm and an
  action radius of 0.5 m and of 5 m on the same belief, the median of 5 decisions after a
  first (which builds the stencils).

    .venv/bin/python benchmarks/bench_range.py
"""

from __future__ import annotations

import time

import torch
from common import Row, time_call

import torch_explore as te

RES = 0.05
CELLS = 1400
RANGES = (1.0, 4.0, 8.0, 16.0, 30.0)


def belief() -> te.OccupancyGrid:
    g = torch.Generator().manual_seed(0)
    known = torch.rand(CELLS, CELLS, generator=g) < 0.5
    occ = torch.rand(CELLS, CELLS, generator=g) < 0.002
    return te.OccupancyGrid(torch.where(known, torch.where(occ, 2.0, -1.5), 0.0), RES)


def candidates(n: int = 20) -> torch.Tensor:
    g = torch.Generator().manual_seed(1)
    cells = CELLS // 2 + torch.randint(-40, 40, (n, 2), generator=g)
    return te.cell_to_world(cells, RES, (0.0, 0.0), torch.float32)


def mi_rows() -> list[Row]:
    grid, poses = belief(), candidates()
    rows = []
    for r in RANGES:
        sensor = te.RangeSensor(max_range=r)
        t0 = time.perf_counter()
        te.predict_information(grid, poses, sensor)  # builds the stencil and its tries
        build = (time.perf_counter() - t0) * 1e3
        ms = time_call(lambda s=sensor: te.predict_information(grid, poses, s), repeats=7,
                       warmup=1)  # fmt: skip
        ns = ms * 1e6 / (20 * 360 * r / RES)
        rows.append(Row(f"range: MI of 20 centred poses, 360 beams, {r:g} m at 5 cm", ms,
                        note=f"{ns:.2f} ns a beam-cell; first call (stencil built) "
                             f"{build:.0f} ms"))  # fmt: skip
    return rows


def decision_rows() -> list[Row]:
    grid = belief()
    start = candidates(1)[0]
    sensor = te.RangeSensor(max_range=30.0)
    rows = []
    for strategy in ("da", "gp"):
        for radius in (0.5, 5.0):
            cfg = te.ExplorationConfig(strategy=strategy, samples=10, sensor=sensor,
                                       action_radius=radius)  # fmt: skip
            planner = te.Planner(cfg, seed=0)
            t0 = time.perf_counter()
            planner.decide(grid, start)
            first = (time.perf_counter() - t0) * 1e3
            ms = time_call(lambda p=planner: p.decide(grid, start), repeats=5, warmup=0)
            rows.append(Row(f"range: {strategy.upper()} 10 decision, 30 m sensor, "
                            f"{radius:g} m radius, 5 cm", ms,
                            note=f"first decision {first:.0f} ms"))  # fmt: skip
    return rows


def run() -> list[Row]:
    return [*mi_rows(), *decision_rows()]


if __name__ == "__main__":
    for row in run():
        print(f"| {row.figure} | {row.ours_ms:.2f} | {row.note} |", flush=True)
