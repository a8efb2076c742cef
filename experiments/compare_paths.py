"""The same protocol run on the eager and on the fused path: where the trajectories part, and
whether the results agree within their intervals (issue 24).

    TORCH_EXPLORE_FUSED=0 torch-explore experiment --config C --out runs/protocol_eager
    TORCH_EXPLORE_FUSED=1 torch-explore experiment --config C --out runs/protocol_fused
    python experiments/compare_paths.py runs/protocol_eager runs/protocol_fused

The two paths compute the same MI to rounding; a trajectory parts where that rounding flips a
near-tie (the best of a few candidates, an InfoThreshold test, the entropy threshold). The
report gives, over all trials, how many are identical step for step and, for the others, the
first step where the positions differ; per case, each path's mean steps with its 95 % t
interval and the paired difference; and Fig. 5's mean entropy curves: at every step, the
difference of the two paths' means against the eager curve's interval half-width.
"""

from __future__ import annotations

import csv
import statistics as st
import sys
from collections import defaultdict
from pathlib import Path

from analyze_instances import interval


def trajectories(root: Path) -> dict[tuple, list[tuple[str, str, float]]]:
    """``(map, strategy, samples, trial) -> [(x, y, entropy) per step]``."""
    out: dict[tuple, list] = defaultdict(list)
    with open(root / "steps.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            key = (r["map"], r["strategy"], int(r["samples"]), int(r["trial"]))
            out[key].append((int(r["step"]), r["x"], r["y"], float(r["entropy"])))
    return {k: [v[1:] for v in sorted(rows)] for k, rows in out.items()}


def first_parting(a: list, b: list) -> int | None:
    """The first step whose position differs (or where one trial has ended), None if none."""
    for k in range(max(len(a), len(b))):
        if k >= len(a) or k >= len(b) or a[k][:2] != b[k][:2]:
            return k
    return None


def curve_at(trials: list[list], k: int) -> list[float]:
    """Each trial's entropy after step ``k`` (a finished trial keeps its final entropy)."""
    return [t[min(k, len(t) - 1)][2] for t in trials]


def main(eager_root: Path, fused_root: Path) -> None:
    eager, fused = trajectories(eager_root), trajectories(fused_root)
    if set(eager) != set(fused):
        raise SystemExit("the two runs hold different trials")
    parts = {k: first_parting(eager[k], fused[k]) for k in eager}
    split = sorted(v for v in parts.values() if v is not None)
    n = len(parts)
    print("## Eager and fused paths on the same protocol\n")
    print(f"- trials identical step for step: {n - len(split)} of {n}")
    if split:
        q = st.quantiles(split, n=4) if len(split) > 1 else [split[0]] * 3
        print(f"- the others part at step {split[0]} at the earliest; quartiles of the "
              f"first differing step {q[0]:.0f} / {q[1]:.0f} / {q[2]:.0f}, latest "
              f"{split[-1]}")  # fmt: skip
    print()
    cases = sorted({k[:3] for k in eager})
    print("| case | trials identical | steps, eager | steps, fused | fused - eager (paired) | "
          "Fig. 5: largest gap / eager half-width |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    worst = 0.0
    for case in cases:
        keys = sorted(k for k in eager if k[:3] == case)
        se = [len(eager[k]) - 1 for k in keys]  # steps (row 0 is the start)
        sf = [len(fused[k]) - 1 for k in keys]
        ie, i_f = interval(se), interval(sf)
        d = interval([b - a for a, b in zip(se, sf, strict=True)])
        same = sum(parts[k] is None for k in keys)
        te, tf = [eager[k] for k in keys], [fused[k] for k in keys]
        gap = 0.0
        for k in range(max(max(len(t) for t in te), max(len(t) for t in tf))):
            m, lo, hi = interval(curve_at(te, k))
            half = (hi - lo) / 2
            diff = abs(st.mean(curve_at(tf, k)) - m)
            if half > 0:
                gap = max(gap, diff / half)
            elif diff > 0:
                gap = float("inf")
        worst = max(worst, gap)
        agree = ie[1] <= i_f[0] <= ie[2] and i_f[1] <= ie[0] <= i_f[2]
        print(f"| {'/'.join(map(str, case))} | {same} of {len(keys)} | {ie[0]:.1f} "
              f"[{ie[1]:.1f}, {ie[2]:.1f}] | {i_f[0]:.1f} [{i_f[1]:.1f}, {i_f[2]:.1f}]"
              f"{'' if agree else ' (outside)'} | {d[0]:+.1f} [{d[1]:+.1f}, {d[2]:+.1f}] | "
              f"{gap:.2f} |")  # fmt: skip
    print(f"\nLargest Fig. 5 gap over every case and step: {worst:.2f} of the eager curve's "
          "95 % half-width (below 1: the fused mean lies inside the eager interval).")  # fmt: skip


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
