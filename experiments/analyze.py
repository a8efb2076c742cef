"""Test the paper's claims on an experiment's results; print a markdown summary.

    python experiments/analyze.py runs/paper > runs/paper/claims.md

Differences are "DA minus regression" (positive: the regression strategy is better), with 95 %
confidence intervals from the normal approximation to the difference of means (Welch). Trials
that finished before step k keep their final entropy.
"""

from __future__ import annotations

import csv
import math
import sys
from collections import defaultdict
from pathlib import Path

from torch_explore.experiments import read_results

LABEL = {"gp": "GP", "svr": "SVR", "da": "DA", "dense": "dense"}


def mean_ci(v: list[float]) -> tuple[float, float, float]:
    n = len(v)
    m = sum(v) / n
    var = sum((x - m) ** 2 for x in v) / (n - 1) if n > 1 else 0.0
    return m, var, n


def diff(a: list[float], b: list[float]) -> str:
    """a - b with its 95 % CI."""
    ma, va, na = mean_ci(a)
    mb, vb, nb = mean_ci(b)
    half = 1.96 * math.sqrt(va / na + vb / nb)
    d = ma - mb
    verdict = "better" if d - half > 0 else ("worse" if d + half < 0 else "no clear difference")
    return f"{d:+.1f} [{d - half:+.1f}, {d + half:+.1f}] ({verdict})"


#: The paper's Table 1 (unstructured map): steps mu, sigma per (strategy, samples).
PAPER = {
    ("da", 10): (222.7, 5.65), ("gp", 10): (177.2, 4.87), ("svr", 10): (177.4, 5.06),
    ("da", 20): (199.9, 5.58), ("gp", 20): (175.3, 5.11), ("svr", 20): (174.9, 5.14),
}  # fmt: skip


def table1(rows: list[dict[str, str]]) -> None:
    """Our mean +- standard error beside the paper's mu +- sigma, and the effect sizes."""
    steps = defaultdict(list)
    for r in rows:
        steps[(r["map"], r["strategy"], int(r["samples"]))].append(float(r["steps"]))
    maps = sorted({k[0] for k in steps})
    print("## Table 1: steps per trial, mean ± standard error\n")
    print("The paper's sigma (4.9-5.7 steps over 100 starts) matches a standard error: our "
          "standard deviations are ~10x it, as sqrt(100) x sigma would be.\n")  # fmt: skip
    print("| case | " + " | ".join(maps) + " | paper (unstructured), mu ± sigma |")
    print("|---|" + "---:|" * (len(maps) + 1))
    for n in (10, 20):
        for strat in ("da", "gp", "svr"):
            cells = []
            for m in maps:
                v = steps.get((m, strat, n))
                if not v:
                    cells.append("-")
                    continue
                mu, var, k = mean_ci(v)
                cells.append(f"{mu:.1f} ± {math.sqrt(var / k):.1f} (sd {math.sqrt(var):.1f})")
            mu_p, sd_p = PAPER[(strat, n)]
            print(f"| {LABEL[strat]} {n} | " + " | ".join(cells) + f" | {mu_p} ± {sd_p} |")
    print()
    print("Effect sizes, DA minus regression with the same samples (steps; positive: regression "
          "needs fewer), 95 % intervals (Welch):\n")  # fmt: skip
    print("| comparison | " + " | ".join(maps) + " | paper |")
    print("|---|" + "---:|" * (len(maps) + 1))
    for n in (10, 20):
        for reg in ("gp", "svr"):
            paper = PAPER[("da", n)][0] - PAPER[(reg, n)][0]
            cells = [diff(steps[(m, "da", n)], steps[(m, reg, n)]) if (m, reg, n) in steps
                     else "-" for m in maps]  # fmt: skip
            print(f"| DA {n} - {LABEL[reg]} {n} | " + " | ".join(cells) + f" | {paper:+.1f} |")
    print()


def main(out: Path) -> None:
    rows = read_results(out)
    table1(rows)
    steps_by = defaultdict(list)
    for r in rows:
        steps_by[(r["map"], r["strategy"], int(r["samples"]))].append(float(r["steps"]))
    curves: dict[tuple, dict[int, list[float]]] = defaultdict(dict)
    with open(out / "steps.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            key = (r["map"], r["strategy"], int(r["samples"]))
            curves[key].setdefault(int(r["trial"]), []).append(float(r["entropy"]))

    def entropy_at(key, k):
        return [c[min(k, len(c) - 1)] for c in curves[key].values()]

    maps = sorted({k[0] for k in steps_by})
    print("# The paper's claims, tested\n")
    print(f"{len(rows)} trials from `{out}`. Differences are DA minus the regression strategy:")
    print("positive = the regression strategy needs fewer steps / leaves less entropy.\n")
    for m in maps:
        print(f"## {m}\n")
        print("| comparison | steps to the threshold | entropy after 100 actions (bits) | "
              "entropy after 200 actions (bits) |")  # fmt: skip
        print("|---|---|---|---|")
        for reg in ("gp", "svr"):
            for n_reg, n_da in ((10, 10), (20, 20), (10, 20)):
                a, b = (m, "da", n_da), (m, reg, n_reg)
                if a not in steps_by or b not in steps_by:
                    continue
                print(f"| DA {n_da} vs {LABEL[reg]} {n_reg} | {diff(steps_by[a], steps_by[b])} | "
                      f"{diff(entropy_at(a, 100), entropy_at(b, 100))} | "
                      f"{diff(entropy_at(a, 200), entropy_at(b, 200))} |")  # fmt: skip
        print()
        print("| case | trials | steps (mean ± sd) | reached threshold |")
        print("|---|---:|---:|---:|")
        for key in sorted(k for k in steps_by if k[0] == m):
            v = steps_by[key]
            mu, var, n = mean_ci(v)
            reached = sum(1 for r in rows if (r["map"], r["strategy"], int(r["samples"])) == key
                          and r["terminated"] == "entropy")  # fmt: skip
            sd = math.sqrt(var)
            print(f"| {LABEL[key[1]]} {key[2]} | {n} | {mu:.1f} ± {sd:.1f} | {reached}/{n} |")
        print()


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/paper"))
