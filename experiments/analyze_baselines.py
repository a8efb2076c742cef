"""Rank exploration strategies per metric, per map family; print markdown.

    python experiments/analyze_baselines.py experiments/baselines.yaml runs/baselines \\
        experiments/baselines_floorplans.yaml runs/baselines_floorplans

Arguments come in (config, output folder) pairs; each pair is one map family (the floor plans
are pooled into one). Per strategy: trials that reached the entropy threshold, decisions, path
length, final coverage, coverage after a fixed distance travelled and entropy progress after a
fixed number of scans (so strategies that move differently compare on the same axes), and the
compute time per decision. Means with 95 % intervals (normal approximation); each table is
sorted best first by its metric.

Coverage is the share of a trial's observable cells out of the unknown band
(``torch_explore.simulation.KNOWN_LOGODDS``); progress the share of the attainable entropy
reduction (``analyze_floorplans.py``). A trial that finished before the fixed distance or scan
count keeps its final value.
"""

from __future__ import annotations

import csv
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from torch_explore.experiments import load_experiment_config, read_results

#: The fixed distance (m) and scan count at which strategies are compared, per family: about
#: a third of what DA needs to reach the threshold there.
AT = {"maze": (30.0, 100), "unstructured": (30.0, 100), "floor plans": (90.0, 250)}


def ci(v: list[float], scale: float = 1.0, digits: int = 1) -> tuple[float, str]:
    """``(mean, "mean [lo, hi]")`` with the 95 % normal interval, scaled for display."""
    n = len(v)
    m = sum(v) / n
    half = 1.96 * math.sqrt(sum((x - m) ** 2 for x in v) / (n - 1) / n) if n > 1 else math.nan
    lo, mid, hi = ((m - half) * scale, m * scale, (m + half) * scale)
    return m, f"{mid:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def family(config_path: Path, out: Path) -> dict[str, tuple[str, dict[str, list[dict]]]]:
    """Per family name: per strategy, one record per trial."""
    config = load_experiment_config(config_path)
    h0 = {m: float(np.prod(config.world(m).shape)) for m in config.maps}
    curves: dict[tuple, list[tuple[float, float, float]]] = defaultdict(list)
    with open(out / "steps.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            key = (r["map"], r["strategy"], r["trial"])
            curves[key].append((float(r["path_length"]), float(r["coverage"]),
                                float(r["entropy"])))  # fmt: skip
    fams: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for r in read_results(out):
        m = r["map"]
        name = m if m in ("maze", "unstructured") else "floor plans"
        dist, scans = AT[name]
        c = curves[(m, r["strategy"], r["trial"])]
        attainable = (h0[m] - float(r["entropy_threshold"])) / config.entropy_fraction
        path = np.array([p for p, _, _ in c])
        cov = np.array([v for _, v, _ in c])
        fams[name][r["strategy"]].append({
            "reached": r["terminated"] == "entropy",
            "decisions": float(r["decisions"]),
            "path": float(r["path_length"]),
            "coverage": float(r["final_coverage"]),
            "cov_at": float(np.interp(dist, path, cov)),
            "progress_at": (h0[m] - c[min(scans - 1, len(c) - 1)][2]) / attainable,
            "ms": 1e3 * float(r["mean_decision_seconds"]),
        })  # fmt: skip
    return fams


def main(args: list[str]) -> None:
    fams: dict[str, dict[str, list[dict]]] = {}
    for cfg, out in zip(args[::2], args[1::2], strict=True):
        fams.update(family(Path(cfg), Path(out)))
    metrics = [
        ("decisions", "decisions to the threshold (or the end)", 1.0, 1, False),
        ("path", "path length (m)", 1.0, 1, False),
        ("coverage", "final coverage (%)", 100.0, 1, True),
        ("cov_at", "coverage after {dist:g} m of travel (%)", 100.0, 1, True),
        ("progress_at", "entropy progress after {scans} scans (%)", 100.0, 1, True),
        ("ms", "compute per decision (ms, batch share)", 1.0, 2, False),
    ]
    for name, strategies in fams.items():
        dist, scans = AT[name]
        n = {s: len(v) for s, v in strategies.items()}
        print(f"## {name} ({', '.join(f'{s}: {k}' for s, k in n.items())} trials)\n")
        print("| strategy | reached the threshold | " + " | ".join(
            m[1].format(dist=dist, scans=scans) for m in metrics) + " |")  # fmt: skip
        print("|---|---:|" + "---:|" * len(metrics))
        for s, recs in sorted(strategies.items(), key=lambda kv: -ci([r["cov_at"] for r in
                                                                     kv[1]])[0]):  # fmt: skip
            cells = [ci([r[k] for r in recs], scale, digits)[1] for k, _, scale, digits, _ in
                     metrics]  # fmt: skip
            print(f"| {s} | {sum(r['reached'] for r in recs)}/{len(recs)} | " + " | ".join(cells)
                  + " |")  # fmt: skip
        print()
        print("Ranks (1 = best by the mean; ties within the intervals are not resolved):\n")
        print("| metric | " + " | ".join(f"{i + 1}" for i in range(len(strategies))) + " |")
        print("|---|" + "---|" * len(strategies))
        for key, label, _, _, higher in metrics:
            order = sorted(strategies, key=lambda s: sum(r[key] for r in strategies[s])
                           / len(strategies[s]), reverse=higher)  # fmt: skip
            print(f"| {label.format(dist=dist, scans=scans)} | " + " | ".join(order) + " |")
        print()


if __name__ == "__main__":
    main(sys.argv[1:])
