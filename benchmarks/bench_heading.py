"""Issue 16's speed figure: MI of 20 and 300 ``(x, y, theta)`` candidates with a 90-degree
sensor (90 beams) against the same positions with the 360-degree sensor (360 beams).

The belief is ``bench_information``'s exploration state; the 20 candidates are Sobol samples of
its action space, the 300 the cell centres of its 0.5 m disc; headings are drawn (seeded) from
8 evenly spaced values, as an action space over ``(x, y, theta)`` would offer them. The two
calls run in turn (``time_interleaved``); the figure is the minimum, medians in the note. A
third row times one candidate: the part of a call that does not shrink with the beams (the
checks, the crop and its entropies), which bounds the ratio a few candidates can reach.

    .venv/bin/python benchmarks/bench_heading.py
"""

from __future__ import annotations

import math

import torch
from bench_information import state
from common import Row, time_interleaved

import torch_explore as te


def _disc(pos: torch.Tensor) -> torch.Tensor:
    rc = te.world_to_cell(pos, 0.05, (0.0, 0.0))
    cells = [(int(rc[0]) + dr, int(rc[1]) + dc) for dr in range(-10, 11)
             for dc in range(-10, 11) if 0 < dr * dr + dc * dc <= 100]  # fmt: skip
    return te.cell_to_world(torch.tensor(cells[:300]), 0.05, (0.0, 0.0), torch.float32)


def run() -> list[Row]:
    grid, pos, space, full = state()
    narrow = te.RangeSensor(num_beams=90, fov=math.pi / 2)
    rows = []
    sobol = te.sample_actions(space, 20, seed=0).positions
    for name, xy in (("20", sobol), ("300", _disc(pos)), ("1", sobol[:1])):
        g = torch.Generator().manual_seed(0)
        theta = torch.randint(8, (xy.shape[0],), generator=g).float() * (math.pi / 4)
        xyt = torch.cat((xy, theta.unsqueeze(1)), dim=1)
        (ours, peer), (om, pm) = time_interleaved(
            [lambda p=xyt: te.predict_information(grid, p, narrow),
             lambda p=xy: te.predict_information(grid, p, full)], repeats=40,
        )  # fmt: skip
        s = "" if name == "1" else "s"
        rows.append(Row(f"heading: MI of {name} (x, y, theta) candidate{s}, 90-degree sensor, "
                        "8 headings", ours, peer=f"the same {name} position{s}, 360 degrees",
                        peer_ms=peer, target="-" if name == "1" else
                        f"<= 0.45x ({'met' if ours <= 0.45 * peer else 'missed'})",
                        note=f"medians {om:.2f} vs {pm:.2f} ms"))  # fmt: skip
    return rows


if __name__ == "__main__":
    for r in run():
        print(
            f"| {r.figure} | {r.ours_ms:.2f} | {r.peer} | {r.peer_ms:.2f} | {r.ratio} | {r.note} |"
        )
