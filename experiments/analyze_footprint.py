"""The footprint experiment against the point robot, paired by trial; print markdown.

    python experiments/analyze_footprint.py runs/baselines_point/results.csv \\
        runs/footprint/results.csv

The first file: ``experiments/baselines.yaml``'s cases of the strategies in
``experiments/footprint.yaml`` (``--cases``), the second: ``footprint.yaml``'s. Means with 95 %
normal intervals over trials; the paired rows are per-trial differences (footprint minus point).
"""

from __future__ import annotations

import csv
import math
import statistics as st
import sys


def load(path: str) -> dict[tuple[str, str, int], dict]:
    return {(r["map"], r["strategy"], int(r["trial"])): r for r in csv.DictReader(open(path))}


def ci(v: list[float]) -> str:
    m = st.mean(v)
    h = 1.96 * st.stdev(v) / math.sqrt(len(v))
    return f"{m:.1f} [{m - h:.1f}, {m + h:.1f}]"


def main(point_csv: str, wide_csv: str) -> None:
    point, wide = load(point_csv), load(wide_csv)
    cols = ("decisions", "path_length", "final_coverage")
    scale = {"decisions": 1.0, "path_length": 1.0, "final_coverage": 100.0}
    print("| map | strategy | robot radius | reached threshold | decisions | path (m) |"
          " final coverage (%) |")  # fmt: skip
    print("|---|---|---:|---:|---:|---:|---:|")
    cases = sorted({k[:2] for k in wide}, key=lambda c: (c[0], c[1]))
    for m, s in cases:
        keys = sorted(k for k in wide if k[:2] == (m, s) and k in point)
        for name, d in (("0 (point)", point), ("0.15 m", wide)):
            rows = [d[k] for k in keys]
            reached = sum(r["terminated"] == "entropy" for r in rows)
            vals = [ci([scale[c] * float(r[c]) for r in rows]) for c in cols]
            print(f"| {m} | {s} | {name} | {reached}/{len(rows)} | " + " | ".join(vals) + " |")
        diff = [ci([scale[c] * (float(wide[k][c]) - float(point[k][c])) for k in keys])
                for c in cols]  # fmt: skip
        print(f"| {m} | {s} | paired difference | | " + " | ".join(diff) + " |")


if __name__ == "__main__":
    main(*sys.argv[1:3])
