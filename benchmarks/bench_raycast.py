"""Ray casting: ``cast_rays`` for 300 poses x 360 beams on a 640 x 480 dungeon floor plan.

0.05 m cells, 1 m range, poses at random free cell centres of ``shared/maps/dungeon/train_1.png``.
"""

from __future__ import annotations

from pathlib import Path

import torch
from common import Row, time_call

import torch_explore as te

DUNGEON = Path(__file__).resolve().parents[2] / "shared" / "maps" / "dungeon" / "train_1.png"


def dungeon_setup(num_poses: int = 300, seed: int = 0):
    """The map, poses and sensor used by the ray-casting benchmarks."""
    gmap = te.load_image_map(DUNGEON, 0.05, occupied_thresh=0.45, free_thresh=0.45)
    poses = gmap.random_free_positions(num_poses, seed=seed)
    return gmap, poses, te.RangeSensor(num_beams=360, max_range=1.0)


def run() -> list[Row]:
    """Time ``cast_rays`` in float32 and float64."""
    if not DUNGEON.exists():
        return [Row("cast_rays 300 poses x 360 beams", float("nan"), note=f"{DUNGEON} missing")]
    gmap, centres, sensor = dungeon_setup()
    # continuous poses: the same cells, each pose moved off its centre by up to +-0.4 cells
    g = torch.Generator().manual_seed(1)
    jitter = (torch.rand(centres.shape, generator=g) - 0.5) * 0.8 * gmap.resolution
    rows = []
    for kind, poses in (
        ("cell centres (shared stencil)", centres),
        ("continuous", centres + jitter),
    ):
        for dtype in (torch.float32, torch.float64):
            p = poses.to(dtype)
            ms = time_call(lambda p=p: te.cast_rays(gmap.occupied, p, sensor, 0.05), repeats=15)
            rows.append(
                Row(
                    f"cast_rays, 300 poses x 360 beams, dungeon train_1 640x480, {kind}, {dtype}",
                    ms,
                    target="<= range_libc ray marching (issue 7)",
                    note=f"{300 * 360 / ms / 1e3:.2f} M rays/s",
                )
            )
    return rows


if __name__ == "__main__":
    for r in run():
        print(f"{r.figure}: {r.ours_ms:.2f} ms ({r.note})")
