"""Table 1's effects across map instances (issue 25, item 1); print markdown, draw a figure.

    python experiments/analyze_instances.py runs/instances runs/instances_dense \\
        [docs/instances_effect.png]

Per instance: the paired difference in steps (moves to the entropy threshold or the end) of
two cases over the instance's trials (every case of a map shares its starts), mean with a 95 %
t interval. Pooled per family: the mean over instances of the per-instance means, its 95 %
interval from the spread between instances (t with ``instances - 1`` degrees of freedom): the
instance-blocked estimate with instances as random effects (equal trials per instance), which
is what a new instance of the family would show on average. The paper's values (its one
unstructured map, 100 trials) are shown beside the unstructured family.
"""

from __future__ import annotations

import csv
import math
import statistics as st
import sys
from collections import defaultdict
from pathlib import Path

from scipy import stats

from torch_explore.experiments.reports import PAPER_TABLE1

COMPARISONS = (
    ("DA 10 - GP 10", ("da", 10), ("gp", 10)),
    ("DA 10 - SVR 10", ("da", 10), ("svr", 10)),
    ("DA 20 - GP 20", ("da", 20), ("gp", 20)),
    ("DA 20 - SVR 20", ("da", 20), ("svr", 20)),
    ("DA 10 - dense", ("da", 10), ("dense", 10)),
)


def paper_effect(a, b) -> float | None:
    steps = PAPER_TABLE1["steps"]
    if a in steps and b in steps:
        return steps[a][0] - steps[b][0]
    return None


def load(*outs: Path) -> dict[tuple[str, str, int], dict[int, float]]:
    """``(map, strategy, samples) -> {trial: steps}``."""
    out: dict[tuple[str, str, int], dict[int, float]] = defaultdict(dict)
    for d in outs:
        with open(Path(d) / "results.csv", newline="") as fh:
            for r in csv.DictReader(fh):
                out[(r["map"], r["strategy"], int(r["samples"]))][int(r["trial"])] = float(
                    r["steps"]
                )
    return out


def interval(v: list[float]) -> tuple[float, float, float]:
    m = st.mean(v)
    if len(v) < 2:
        return m, math.nan, math.nan
    h = stats.t.ppf(0.975, len(v) - 1) * st.stdev(v) / math.sqrt(len(v))
    return m, m - h, m + h


def fmt(t: tuple[float, float, float]) -> str:
    return f"{t[0]:+.1f} [{t[1]:+.1f}, {t[2]:+.1f}]"


def effects(data):
    """``{family: {comparison: ([(instance, interval)], pooled interval)}}``."""
    maps = sorted({k[0] for k in data}, key=lambda m: (m.split("@")[0], int(m.split("@")[1])))
    families = sorted({m.split("@")[0] for m in maps})
    out = {}
    for fam in families:
        out[fam] = {}
        for name, a, b in COMPARISONS:
            per = []
            for m in (m for m in maps if m.split("@")[0] == fam):
                da, db = data.get((m, *a)), data.get((m, *b))
                if not da or not db:
                    continue
                trials = sorted(set(da) & set(db))
                per.append((m, interval([da[t] - db[t] for t in trials])))
            if per:
                out[fam][name] = (per, interval([p[1][0] for p in per]))
    return out


def tables(data, eff) -> str:
    lines = []
    for fam, comps in eff.items():
        names = list(comps)
        lines += [f"**{fam}**: steps, per instance (paired over its trials) and pooled over "
                  "instances", "", "| instance | " + " | ".join(names) + " |",
                  "|---|" + "---:|" * len(names)]  # fmt: skip
        instances = [m for m, _ in comps[names[0]][0]]
        for i, m in enumerate(instances):
            lines.append(f"| {m} | " + " | ".join(fmt(comps[n][0][i][1]) for n in names) + " |")
        lines.append("| **pooled (instances as blocks)** | "
                     + " | ".join(f"**{fmt(comps[n][1])}**" for n in names) + " |")  # fmt: skip
        if fam == "unstructured":
            paper = [paper_effect(a, b) for _, a, b in COMPARISONS if _ in names]
            lines.append("| paper (its one map) | " + " | ".join(
                "-" if p is None else f"{p:+.1f}" for p in paper) + " |")  # fmt: skip
        spread = [f"{n} {min(c[1][0] for c in comps[n][0]):+.1f} to "
                  f"{max(c[1][0] for c in comps[n][0]):+.1f}" for n in names]  # fmt: skip
        lines += ["", f"Range of the per-instance means: {'; '.join(spread)}.", ""]
        means = defaultdict(list)
        for (m, s, k), v in data.items():
            if m.split("@")[0] == fam:
                means[(s, k)].append(st.mean(v.values()))
        lines += ["Mean steps per case (over instances of the per-instance means): "
                  + ", ".join(f"{s.upper()} {k} {st.mean(v):.1f}"
                              for (s, k), v in sorted(means.items())), ""]  # fmt: skip
    return "\n".join(lines)


def figure(eff, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fams = list(eff)
    fig, axes = plt.subplots(1, len(fams), figsize=(6 * len(fams), 4.5), squeeze=False)
    for ax, fam in zip(axes[0], fams, strict=True):
        per, pooled = eff[fam]["DA 10 - GP 10"]
        xs = list(range(len(per)))
        for x, (_, (m, lo, hi)) in zip(xs, per, strict=True):
            ax.errorbar(x, m, yerr=[[m - lo], [hi - m]], fmt="o", color="tab:blue", capsize=3)
        x = len(per) + 1
        m, lo, hi = pooled
        ax.errorbar(x, m, yerr=[[m - lo], [hi - m]], fmt="s", color="k", capsize=4)
        ax.axhline(0, color="grey", lw=0.8)
        if fam == "unstructured":
            ax.axhline(paper_effect(("da", 10), ("gp", 10)), color="tab:red", ls="--",
                       label="the paper (+45.5, its one map)")  # fmt: skip
            ax.legend(fontsize=8)
        ax.set_xticks([*xs, x], [p[0].split("@")[1] for p in per] + ["pooled"])
        ax.set_xlabel("generator seed of the instance")
        ax.set_ylabel("DA 10 - GP 10, steps (95 % interval)")
        ax.set_title(f"{fam}: 20 trials per instance")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str]) -> None:
    figs = [a for a in argv if a.endswith(".png")]
    data = load(*[Path(a) for a in argv if not a.endswith(".png")])
    eff = effects(data)
    print(tables(data, eff))
    if figs:
        figure(eff, Path(figs[0]))


if __name__ == "__main__":
    main(sys.argv[1:])
