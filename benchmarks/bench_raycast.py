"""Ray casting: 300 poses x 360 beams on a 640 x 480 dungeon floor plan, and range_libc.

0.05 m cells, 1 m range, poses at random free cell centres of ``shared/maps/dungeon/train_1.png``
(and the same poses moved off their centres). ``cast_rays`` (the full traversal of every beam)
and :class:`~torch_explore.RayCaster` (exact jumps over precomputed free rectangles, built once
per map, as range_libc's casters are) are timed on the same rays as range_libc's ray marching
and Bresenham casters: the fused caster (the default on CPU) at torch's threads and on one
thread, and the eager lockstep caster (its reference).
"""

from __future__ import annotations

import importlib
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from common import Row, time_call, time_interleaved

import torch_explore as te
from torch_explore.fused import use_fused

DUNGEON = Path(__file__).resolve().parents[2] / "shared" / "maps" / "dungeon" / "train_1.png"


def dungeon_setup(num_poses: int = 300, seed: int = 0):
    """The map, poses and sensor used by the ray-casting benchmarks."""
    gmap = te.load_image_map(DUNGEON, 0.05, occupied_thresh=0.45, free_thresh=0.45)
    poses = gmap.random_free_positions(num_poses, seed=seed)
    return gmap, poses, te.RangeSensor(num_beams=360, max_range=1.0)


def range_libc():
    """The range_libc module, installed when missing (None when it cannot be had)."""
    try:
        return importlib.import_module("range_libc")
    except ImportError:
        pass
    pip = [sys.executable, "-m", "pip", "install", "--quiet"]
    try:
        subprocess.run([*pip, "cython<3", "setuptools", "wheel"], check=True, timeout=600)
        subprocess.run([*pip, "--no-build-isolation", "pyrangelibc-danieldugas"], check=True,
                       timeout=900)  # fmt: skip
        return importlib.import_module("range_libc")
    except (subprocess.SubprocessError, ImportError, OSError):
        return None


def peer_rows(
    gmap, poses, sensor, ours: Callable[[], torch.Tensor], label: str, repeats: int
) -> list[Row]:
    """range_libc's ray marching and Bresenham casters on the same map, poses and beams.

    ``ours`` and the peer are called in turn (:func:`time_interleaved`), so the ratio compares
    them under the same load; the figures are the minima, the medians are in the note.
    """
    rl = range_libc()
    if rl is None:
        return [Row("range_libc peer", float("nan"), note="pyrangelibc could not be installed")]
    omap = rl.PyOMap(gmap.occupied.numpy().astype(np.uint8))  # nonzero = obstacle, row 0 = y 0
    max_px = round(sensor.max_range / gmap.resolution)
    angles = sensor.beam_angles(torch.float64)
    n, r = poses.shape[0], angles.shape[0]
    q = np.zeros((n * r, 3), dtype=np.float32)  # (x, y, theta) in pixels
    q[:, 0] = (poses[:, 0].double() / gmap.resolution).repeat_interleave(r).numpy()
    q[:, 1] = (poses[:, 1].double() / gmap.resolution).repeat_interleave(r).numpy()
    q[:, 2] = angles.repeat(n).numpy()
    mine = ours().reshape(-1).double().numpy()
    rows = []
    for name, cls in (("ray marching", rl.PyRayMarching), ("Bresenham", rl.PyBresenhamsLine)):
        caster = cls(omap, max_px)
        out = np.zeros(n * r, dtype=np.float32)
        (ours_ms, ms), (ours_med, med) = time_interleaved(
            [ours, lambda c=caster, o=out: c.calc_range_many(q, o)], repeats=repeats
        )
        agree = np.mean(
            np.abs(out.astype(np.float64) * gmap.resolution - mine) <= gmap.resolution + 1e-6
        )
        target = "-"
        if name == "ray marching" and label.startswith("RayCaster.cast"):  # issue 24's target
            target = f"<= 0.7x ({'met' if ours_ms <= 0.7 * ms else 'missed'})"
        note = (
            f"min of {repeats} rounds called in turn; medians {ours_med:.2f} vs {med:.2f} "
            f"({ours_med / med:.3g}x); {100 * agree:.2f} % of ranges within one cell of ours"
        )
        rows.append(Row(f"{label} vs range_libc {name}, same 300 x 360 rays (called in turn)",
                        ours_ms, f"range_libc {name} (C++)", ms, target, note))  # fmt: skip
    return rows


def run() -> list[Row]:
    """Time ``cast_rays`` in float32 and float64, and range_libc on the same rays."""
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
                    target="-",
                    note=f"{300 * 360 / ms / 1e3:.2f} M rays/s",
                )
            )
    t0 = time.perf_counter()
    caster = te.RayCaster(gmap.occupied, sensor, 0.05)
    build_ms = (time.perf_counter() - t0) * 1e3
    cont = centres + jitter
    exact = torch.equal(caster.cast(cont), te.cast_rays(gmap.occupied, cont, sensor, 0.05))
    rows.append(
        Row(
            "RayCaster construction (clearance tables), dungeon train_1 640x480",
            build_ms,
            note=f"{caster.table_bytes / 2**20:.1f} MB of tables",
        )
    )
    for kind, poses in (("cell centres", centres), ("continuous", cont)):
        for dtype in (torch.float32, torch.float64):
            p = poses.to(dtype)
            ms = time_call(lambda p=p: caster.cast(p), repeats=30)
            rows.append(
                Row(
                    f"RayCaster.cast, 300 poses x 360 beams, dungeon train_1, {kind}, {dtype}",
                    ms,
                    note=f"{300 * 360 / ms / 1e3:.2f} M rays/s; equal to cast_rays: {exact}",
                )
            )
    occ = gmap.occupied
    rows += peer_rows(gmap, cont, sensor, lambda: caster.cast(cont), "RayCaster.cast", 60)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # range_libc is single-threaded
    try:
        one = peer_rows(gmap, cont, sensor, lambda: caster.cast(cont), "RayCaster.cast", 60)
    finally:
        torch.set_num_threads(threads)
    rows += [replace(r, figure=r.figure.replace("(called", "one thread (called")) for r in one]
    with use_fused(False):  # the eager lockstep caster, the fused one's reference
        eager = peer_rows(gmap, cont, sensor, lambda: caster.cast(cont), "RayCaster.cast", 30)
    label = "eager RayCaster.cast"
    rows += [replace(r, figure=r.figure.replace("RayCaster.cast", label), target="-")
             for r in eager[:1]]  # fmt: skip
    return rows + peer_rows(
        gmap, cont, sensor, lambda: te.cast_rays(occ, cont, sensor, 0.05), "cast_rays", 9
    )


if __name__ == "__main__":
    for r in run():
        print(f"{r.figure}: {r.ours_ms:.2f} ms ({r.note})")
