"""Summarise a floor-plan experiment per plan and pooled; print markdown.

    python experiments/analyze_floorplans.py experiments/floorplans.yaml runs/floorplans

Per case (strategy, samples): trials that reached the entropy threshold, steps and path length
(mean with a 95 % interval, normal approximation), and exploration progress after 250 and 500
steps: the share of the attainable entropy reduction reached, ``(H_0 - H_k) / (H_0 - H_known)``
with ``H_0`` the unknown map's entropy (one bit per cell) and ``H_known`` that of the map with
every observable cell known (``entropy_threshold = H_0 - f (H_0 - H_known)``, ``f`` the config's
``entropy_fraction``), so plans of different sizes compare. A trial that finished before step k
keeps its final entropy. Stalls: moves after which the entropy did not drop (``null_moves``).
"""

from __future__ import annotations

import csv
import math
import sys
from collections import defaultdict
from pathlib import Path

from torch_explore.experiments import load_experiment_config, read_results

LABEL = {"gp": "GP", "svr": "SVR", "da": "DA", "dense": "dense"}


def ci(v: list[float]) -> str:
    """``mean [lo, hi]`` with the 95 % normal interval."""
    n = len(v)
    m = sum(v) / n
    half = 1.96 * math.sqrt(sum((x - m) ** 2 for x in v) / (n - 1) / n) if n > 1 else math.nan
    return f"{m:.1f} [{m - half:.1f}, {m + half:.1f}]"


def diff(a: list[float], b: list[float]) -> str:
    """a - b with its 95 % interval (Welch)."""
    ma, mb = sum(a) / len(a), sum(b) / len(b)
    va = sum((x - ma) ** 2 for x in a) / (len(a) - 1)
    vb = sum((x - mb) ** 2 for x in b) / (len(b) - 1)
    half = 1.96 * math.sqrt(va / len(a) + vb / len(b))
    d = ma - mb
    verdict = "better" if d - half > 0 else ("worse" if d + half < 0 else "no clear difference")
    return f"{d:+.1f} [{d - half:+.1f}, {d + half:+.1f}] ({verdict})"


def main(config_path: Path, out: Path) -> None:
    config = load_experiment_config(config_path)
    h0 = {}
    for m in config.maps:
        h, w = config.world(m).shape
        h0[m] = float(h * w)
    rows = read_results(out)
    curves: dict[tuple, list[float]] = defaultdict(list)
    with open(out / "steps.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            key = (r["map"], r["strategy"], int(r["samples"]), int(r["trial"]))
            curves[key].append(float(r["entropy"]))
    frac = config.entropy_fraction
    by_case: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        m = r["map"]
        attainable = (h0[m] - float(r["entropy_threshold"])) / frac
        c = curves[(m, r["strategy"], int(r["samples"]), int(r["trial"]))]
        rec = {
            "map": m,
            "steps": float(r["steps"]),
            "path": float(r["path_length"]),
            "reached": r["terminated"] == "entropy",
            "null": float(r["null_moves"]),
            "backtracks": float(r["backtracks"]),
            "seconds": float(r["mean_step_seconds"]),
        }
        for k in (250, 500):
            rec[f"p{k}"] = 100.0 * (h0[m] - c[min(k, len(c) - 1)]) / attainable
        by_case[(r["strategy"], int(r["samples"]))].append(rec)
    cases = sorted(by_case, key=lambda k: (k[1], ["da", "gp", "svr", "dense"].index(k[0])))
    print(f"# Floor plans: {len(rows)} trials from `{out}`\n")
    header = ("| case | trials | reached | steps | path (m) | progress @250 (%) | "
              "progress @500 (%) | null moves | backtracks |")  # fmt: skip
    rule = "|---|---:|---:|---:|---:|---:|---:|---:|---:|"

    def line(label: str, recs: list[dict]) -> str:
        return (f"| {label} | {len(recs)} | {sum(r['reached'] for r in recs)}/{len(recs)} | "
                f"{ci([r['steps'] for r in recs])} | {ci([r['path'] for r in recs])} | "
                f"{ci([r['p250'] for r in recs])} | {ci([r['p500'] for r in recs])} | "
                f"{ci([r['null'] for r in recs])} | "
                f"{ci([r['backtracks'] for r in recs])} |")  # fmt: skip

    print("## Pooled over the plans\n")
    print(header)
    print(rule)
    for key in cases:
        print(line(f"{LABEL[key[0]]} {key[1]}", by_case[key]))
    print()
    print("Differences, pooled, with 95 % intervals (Welch); positive means the regression "
          "strategy is better: steps and path are DA minus regression, progress is regression "
          "minus DA:\n")  # fmt: skip
    print("| comparison | steps | path (m) | progress @250 (%) | progress @500 (%) |")
    print("|---|---:|---:|---:|---:|")
    for n in sorted({k[1] for k in cases}):
        for reg in ("gp", "svr"):
            a, b = by_case.get(("da", n)), by_case.get((reg, n))
            if not a or not b:
                continue
            cells = [diff([r[f] for r in a], [r[f] for r in b]) for f in ("steps", "path")]
            cells += [diff([r[f] for r in b], [r[f] for r in a]) for f in ("p250", "p500")]
            print(f"| DA {n} - {LABEL[reg]} {n} | " + " | ".join(cells) + " |")
    print()
    print("## Per plan\n")
    for m in config.maps:
        print(f"### {m}\n")
        print(header)
        print(rule)
        for key in cases:
            recs = [r for r in by_case[key] if r["map"] == m]
            if recs:
                print(line(f"{LABEL[key[0]]} {key[1]}", recs))
        print()
    unfinished = [r for r in rows if r["terminated"] != "entropy"]
    print(f"## Trials that did not reach the threshold: {len(unfinished)}\n")
    for r in unfinished:
        print(f"- {r['map']} {LABEL[r['strategy']]} {r['samples']} trial {r['trial']}: "
              f"{r['terminated']} after {r['steps']} steps, entropy {float(r['final_entropy']):.0f}"
              f" (threshold {float(r['entropy_threshold']):.0f}), {r['null_moves']} null moves, "
              f"{r['backtracks']} backtracks")  # fmt: skip


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
