"""Run every benchmark and rewrite benchmarks/BENCHMARKS.md (``make bench``)."""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_contention  # noqa: E402
import bench_envs  # noqa: E402
import bench_experiment  # noqa: E402
import bench_explorer  # noqa: E402
import bench_fused  # noqa: E402
import bench_heading  # noqa: E402
import bench_information  # noqa: E402
import bench_mechanisms  # noqa: E402
import bench_models  # noqa: E402
import bench_raycast  # noqa: E402
import bench_scale  # noqa: E402
import bench_scaling  # noqa: E402
import bench_strategies  # noqa: E402
import bench_teams  # noqa: E402
from common import machine  # noqa: E402

MODULES = [bench_raycast, bench_information, bench_scaling, bench_scale, bench_heading,
           bench_models, bench_explorer, bench_strategies, bench_teams, bench_envs,
           bench_contention, bench_fused, bench_mechanisms, bench_experiment]  # fmt: skip


def main() -> None:
    rows = [row for mod in MODULES for row in mod.run()]
    lines = [
        "# Benchmarks",
        "",
        "Written by `make bench` (`benchmarks/run.py`); every figure below was measured in that",
        "run, on this machine. `ratio` is our time over the peer's (below 1: we are faster).",
        "",
        f"**Machine:** {machine()}",
        "",
        "| figure | ours (ms, unless marked) | peer | peer (ms) | ratio | target | note |",
        "|---|---:|---|---:|---:|---|---|",
    ]
    for r in rows:
        peer_ms = "-" if r.peer_ms is None else f"{r.peer_ms:.2f}"
        ours = f"{r.ours_ms:.2f}" if r.unit == "ms" else f"{r.ours_ms:.1f} {r.unit}"
        lines.append(
            f"| {r.figure} | {ours} | {r.peer} | {peer_ms} | {r.ratio} | {r.target} | {r.note} |"
        )
    notes = HERE / "NOTES.md"
    if notes.exists():
        lines += ["", notes.read_text().strip()]
    (HERE / "BENCHMARKS.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
