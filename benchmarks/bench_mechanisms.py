"""Issue 24's mechanism comparison: one hot kernel three ways, side by side on this machine.

The kernel is the expected beam model's MI of 10 cell-centred poses on a 120 x 180 belief
(the decision step's candidate MI): (1) the library's eager path (``predict_information``
with the fused path off), (2) its core tensor program (crop gathers, beam gathers, the
summation by parts) alone, eager and (3) under ``torch.compile`` (inductor, CPU: it generates
C++ and needs a compiler at run time), (4) ``predict_information`` on the Numba kernel of
``torch_explore.fused``. For each: the first call in a fresh
process (compilation included; Numba's from an empty and from a warm on-disk cache, inductor's
from an empty and a warm cache directory) and the steady-state median. Every variant runs in
its own subprocess.

    .venv/bin/python benchmarks/bench_mechanisms.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

from common import Row

CHILD = r"""
import json, os, sys, time
import torch
torch.set_num_threads(1)
import torch_explore as te
from torch_explore import fused
from torch_explore.decision.information import _crops, _window_index, _expected_beams
from torch_explore.sensing import stencil
mode = sys.argv[1]
g = torch.Generator().manual_seed(0)
lo = torch.randn(1, 120, 180, generator=g, dtype=torch.float64).clamp(-2, 3)
lo[:, :, :60] = 0.0
cells = torch.stack((torch.randint(60, 80, (1, 10), generator=g),
                     torch.randint(50, 70, (1, 10), generator=g)), -1)
sensor = te.RangeSensor()
st = stencil(sensor, 0.05, torch.float64, torch.device("cpu"))
beams = st.beams

def chunk(prob, gf, go, start):
    off = _window_index(maps, st.half, None)
    idx = start.unsqueeze(-1) + off
    r, s = beams.shape
    o = [torch.gather(m, 1, idx.view(1, -1)).view(1, 10, -1) for m in (prob, gf, go)]
    o = [torch.gather(x, 2, beams.view(1, 1, -1).expand(1, 10, -1)).view(1, 10, r, s)
         for x in o]
    return _expected_beams(o[0], o[1].clone(), o[2].clone()).sum(-1)

maps, start = _crops(lo, cells, sensor.max_crossings(0.05), sensor, "expected")
poses = te.cell_to_world(cells[0].flip(-1), 0.05, (0.0, 0.0), torch.float64)
grid = te.OccupancyGrid(lo[0], 0.05)
if mode in ("numba", "library"):
    fused.set_fused(mode == "numba")
    fn = lambda: te.predict_information(grid, poses, sensor, "expected")
elif mode == "compile":
    compiled = torch.compile(chunk, dynamic=False)
    fn = lambda: compiled(maps.prob, maps.gain_free, maps.gain_occ, start)
else:
    fn = lambda: chunk(maps.prob, maps.gain_free, maps.gain_occ, start)
t0 = time.perf_counter(); fn(); first = time.perf_counter() - t0
ts = []
for _ in range(200):
    t = time.perf_counter(); fn(); ts.append(time.perf_counter() - t)
ts.sort()
print(json.dumps({"first_s": first, "median_ms": ts[100] * 1e3, "min_ms": ts[0] * 1e3}))
"""


def _child(mode: str, env: dict[str, str]) -> dict[str, float]:
    out = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True,
                         env={**os.environ, **env}, check=True)  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def run() -> list[Row]:
    rows = []
    with tempfile.TemporaryDirectory() as numba_dir, tempfile.TemporaryDirectory() as ind_dir:
        library = _child("library", {})
        eager = _child("eager", {})
        cold = _child("numba", {"NUMBA_CACHE_DIR": numba_dir})
        warm = _child("numba", {"NUMBA_CACHE_DIR": numba_dir})
        try:
            c_cold = _child("compile", {"TORCHINDUCTOR_CACHE_DIR": ind_dir})
            c_warm = _child("compile", {"TORCHINDUCTOR_CACHE_DIR": ind_dir})
        except subprocess.CalledProcessError as err:  # no C++ compiler, or inductor failing
            c_cold = c_warm = None
            print("torch.compile failed:", err.stderr[-500:], file=sys.stderr)
    what = "expected-model MI of 10 cell-centred poses, 120 x 180 belief, 1 thread"
    rows.append(
        Row(
            f"mechanisms: eager predict_information, {what}",
            library["median_ms"],
            note=f"min {library['min_ms']:.3f} ms",
        )
    )
    rows.append(
        Row(
            f"mechanisms: its core tensor program alone, eager, {what}",
            eager["median_ms"],
            note=f"min {eager['min_ms']:.3f} ms",
        )
    )
    rows.append(Row(f"mechanisms: Numba njit (torch_explore.fused), {what}", warm["median_ms"],
                    peer="eager predict_information", peer_ms=library["median_ms"],
                    note=f"min {warm['min_ms']:.3f} ms; first call {cold['first_s']:.2f} s "
                    f"with an empty cache, {warm['first_s']:.2f} s cached"))  # fmt: skip
    if c_warm is not None:
        rows.append(Row(f"mechanisms: the core program under torch.compile (inductor), {what}",
                        c_warm["median_ms"], peer="the same program eager",
                        peer_ms=eager["median_ms"],
                        note=f"min {c_warm['min_ms']:.3f} ms; first call {c_cold['first_s']:.1f}"
                        f" s with an empty cache, {c_warm['first_s']:.1f} s cached"))  # fmt: skip
    return rows


if __name__ == "__main__":
    for r in run():
        print(f"| {r.figure} | {r.ours_ms:.3f} | {r.peer} | {r.ratio} | {r.note} |")
