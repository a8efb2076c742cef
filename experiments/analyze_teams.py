"""Tables and the coverage figure of the team experiment; print markdown.

    python experiments/analyze_teams.py runs/teams [docs/teams_coverage.png]
    python experiments/analyze_teams.py --pooled runs/teams_floorplans

``--pooled`` (many maps, few trials each: the floor plans) pools over maps instead of one table
per map: each metric's per-map mean, then the mean over maps with a 95 % t interval from their
spread (maps as blocks, as the instances' analysis does); speed-up per map, then averaged.

Means with 95 % normal intervals over trials (a metric a trial never reached, such as rounds
to 99 % coverage, is counted over the trials that reached it, with the count). Speed-up: the
team of one's mean rounds to 90 % coverage over the team's, for the same strategy, map and
start mode; efficiency: speed-up / k. Paired differences are per trial (same seeds, same
starts).
"""

from __future__ import annotations

import csv
import math
import statistics as st
import sys
from collections import defaultdict
from pathlib import Path

from analyze_instances import interval  # this folder's script (run as a script from it)


def ci(v: list[float], digits: int = 1) -> str:
    v = [x for x in v if not math.isnan(x)]
    if not v:
        return "n/a"
    m = st.mean(v)
    if len(v) < 2:
        return f"{m:.{digits}f}"
    h = 1.96 * st.stdev(v) / math.sqrt(len(v))
    return f"{m:.{digits}f} [{m - h:.{digits}f}, {m + h:.{digits}f}]"


def mean(v: list[float]) -> float:
    v = [x for x in v if not math.isnan(x)]
    return st.mean(v) if v else math.nan


def load(out: Path) -> dict[tuple, dict[int, dict]]:
    cases: dict[tuple, dict[int, dict]] = defaultdict(dict)
    with open(out / "results.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            key = (r["map"], r["starts"], r["base_strategy"], r["coordination"], int(r["robots"]))
            cases[key][int(r["trial"])] = r
    return cases


def f(r: dict, name: str) -> float:
    return float(r[name])


def tables(cases) -> str:
    lines = []
    maps = sorted({k[0] for k in cases})
    for m in maps:
        for starts in ("near", "far"):
            keys = sorted((k for k in cases if k[0] == m and k[1] == starts),
                          key=lambda k: (k[2] != "gp", k[2], k[3], k[4]))  # fmt: skip
            if not keys:
                continue
            lines += [f"**{m}, {starts} starts** ({len(cases[keys[0]])} trials per case)", "",
                      "| robots' strategy | coordination | k | rounds to 90 % | rounds to 99 % "
                      "(reached) | rounds to threshold (reached) | total path (m) | overlap | "
                      "coverage spread | speed-up (eff.) | ms / round |",
                      "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
            for k in keys:
                rows = list(cases[k].values())
                r90 = [f(r, "rounds_to_90") for r in rows]
                r99 = [f(r, "rounds_to_99") for r in rows]
                thr = [f(r, "rounds_to_threshold") for r in rows]
                one = (m, starts, k[2], "independent" if k[2] != "frontier" else k[3], 1)
                base = mean([f(r, "rounds_to_90") for r in cases.get(one, {}).values()])
                up = base / mean(r90) if k[4] > 1 and not math.isnan(base) else math.nan
                sp = "" if math.isnan(up) else f"{up:.2f} ({up / k[4]:.2f})"
                n99 = sum(not math.isnan(x) for x in r99)
                nth = sum(not math.isnan(x) for x in thr)
                ms = 1e3 * mean([f(r, "mean_round_seconds") for r in rows])
                lines.append(
                    f"| {k[2]} | {k[3]} | {k[4]} | {ci(r90)} | {ci(r99)} ({n99}) | "
                    f"{ci(thr)} ({nth}) | {ci([f(r, 'total_path') for r in rows])} | "
                    f"{ci([f(r, 'overlap') for r in rows], 2)} | "
                    f"{ci([f(r, 'coverage_spread') for r in rows], 3)} | {sp} | {ms:.1f} |"
                )
            lines.append("")
    return "\n".join(lines)


def paired(cases) -> str:
    """Sequential minus independent (per strategy) and sequential GP minus frontier-assign."""
    lines = ["**Paired differences** (per trial, same starts): rounds to 90 % coverage and "
             "overlap", "",
             "| map | starts | k | comparison | rounds to 90 % | overlap |",
             "|---|---|---:|---|---:|---:|"]  # fmt: skip
    for m, starts, s, c, k in sorted(cases):
        if c != "sequential" or k == 1:
            continue
        pairs = [(f"{s} sequential - {s} independent", (m, starts, s, "independent", k))]
        if s == "gp":
            pairs.append(("gp sequential - frontier-assign", (m, starts, "frontier",
                                                               "frontier-assign", k)))  # fmt: skip
        a = cases[(m, starts, s, c, k)]
        for name, other in pairs:
            b = cases.get(other)
            if not b:
                continue
            trials = sorted(set(a) & set(b))
            d90 = [f(a[t], "rounds_to_90") - f(b[t], "rounds_to_90") for t in trials]
            dov = [f(a[t], "overlap") - f(b[t], "overlap") for t in trials]
            lines.append(f"| {m} | {starts} | {k} | {name} | {ci(d90)} | {ci(dov, 3)} |")
    return "\n".join(lines)


def figure(out: Path, path: Path, cases) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves: dict[str, dict[int, list[float]]] = defaultdict(dict)
    with open(out / "steps.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            curves[(r["map"], r["strategy"])].setdefault(int(r["trial"]), []).append(
                float(r["coverage"])
            )
    maps = sorted({k[0] for k in cases})
    fig, axes = plt.subplots(len(maps), 2, figsize=(11, 4 * len(maps)), squeeze=False)
    colours = {1: "tab:blue", 2: "tab:orange", 4: "tab:green"}
    for i, m in enumerate(maps):
        for jx, starts in enumerate(("near", "far")):
            ax = axes[i, jx]
            for k in (1, 2, 4):
                for strat, style in (("gp/sequential", "-"), ("frontier/frontier-assign", ":")):
                    name = (f"gp/independent/k1/{starts}" if k == 1 and strat.startswith("gp")
                            else f"{strat}/k{k}/{starts}")  # fmt: skip
                    runs = curves.get((m, name))
                    if not runs:
                        continue
                    n = max(len(c) for c in runs.values())
                    padded = [c + [c[-1]] * (n - len(c)) for c in runs.values()]
                    avg = [100 * st.mean(col) for col in zip(*padded, strict=True)]
                    what = (
                        ("GP" if k == 1 else "GP sequential")
                        if "gp" in strat
                        else "frontier-assign"
                    )
                    label = f"k={k}, {what}"
                    ax.plot(range(n), avg, style, color=colours[k], label=label)
            ax.set_title(f"{m}, {starts} starts")
            ax.set_xlabel("round")
            ax.set_ylabel("observable cells seen [%] (mean over trials)")
            ax.set_xlim(0, 400)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def t_ci(v: list[float], digits: int = 1) -> str:
    """Mean and 95 % t interval (for the few per-map means)."""
    v = [x for x in v if not math.isnan(x)]
    if len(v) < 2:
        return f"{st.mean(v):.{digits}f}" if v else "n/a"
    m, lo, hi = interval(v)
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def pooled(cases) -> str:
    """Per (starts, strategy, coordination, k): the mean over maps of the per-map means; paired
    differences as :func:`paired`'s, per map, then over maps."""
    maps = sorted({k[0] for k in cases})
    groups = sorted({k[1:] for k in cases}, key=lambda k: (k[0] != "near", k[1] != "gp", k[1],
                                                          k[2], k[3]))  # fmt: skip
    lines = [f"**Pooled over {len(maps)} maps** (per-map means, then the mean over maps with a "
             "95 % t interval over maps)", "",
             "| starts | robots' strategy | coordination | k | rounds to 90 % | total path (m) "
             "| overlap | speed-up (eff.) | ms / round |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    for g in groups:
        starts, strat, coord, k = g
        per = {m: list(cases[(m, *g)].values()) for m in maps if (m, *g) in cases}
        r90 = [mean([f(r, "rounds_to_90") for r in rows]) for rows in per.values()]
        path = [mean([f(r, "total_path") for r in rows]) for rows in per.values()]
        over = [mean([f(r, "overlap") for r in rows]) for rows in per.values()]
        ms = [1e3 * mean([f(r, "mean_round_seconds") for r in rows]) for rows in per.values()]
        ups = []
        for m, rows in per.items():
            one = cases.get((m, starts, strat, "independent" if strat != "frontier" else coord, 1))
            if k > 1 and one:
                ups.append(mean([f(r, "rounds_to_90") for r in one.values()])
                           / mean([f(r, "rounds_to_90") for r in rows]))  # fmt: skip
        sp = f"{st.mean(ups):.2f} ({st.mean(ups) / k:.2f})" if ups else ""
        lines.append(f"| {starts} | {strat} | {coord} | {k} | {t_ci(r90)} | {t_ci(path)} | "
                     f"{t_ci(over, 2)} | {sp} | {st.mean(ms):.1f} |")  # fmt: skip
    lines += ["", "**Paired differences pooled over maps** (per map the mean over its trials of "
              "the per-trial difference, then over maps): rounds to 90 % coverage and overlap", "",
              "| starts | k | comparison | rounds to 90 % | overlap |",
              "|---|---:|---|---:|---:|"]  # fmt: skip
    for starts in ("near", "far"):
        for k in (2, 4):
            for s, other, name in (
                ("gp", ("gp", "independent"), "gp sequential - gp independent"),
                ("da", ("da", "independent"), "da sequential - da independent"),
                ("gp", ("frontier", "frontier-assign"), "gp sequential - frontier-assign"),
            ):  # fmt: skip
                d90, dov = [], []
                for m in maps:
                    a, b = (
                        cases.get((m, starts, s, "sequential", k)),
                        cases.get((m, starts, *other, k)),
                    )
                    if not a or not b:
                        continue
                    trials = sorted(set(a) & set(b))
                    d90.append(mean([f(a[t], "rounds_to_90") - f(b[t], "rounds_to_90")
                                     for t in trials]))  # fmt: skip
                    dov.append(mean([f(a[t], "overlap") - f(b[t], "overlap") for t in trials]))
                if d90:
                    lines.append(f"| {starts} | {k} | {name} | {t_ci(d90)} | {t_ci(dov, 3)} |")
    return "\n".join(lines)


def main(argv: list[str]) -> None:
    if argv[0] == "--pooled":
        print(pooled(load(Path(argv[1]))))
        return
    out = Path(argv[0])
    cases = load(out)
    print(tables(cases))
    print(paired(cases))
    if len(argv) > 1:
        figure(out, Path(argv[1]), cases)


if __name__ == "__main__":
    main(sys.argv[1:])
