"""Table 1's effect against the paper's unstated settings (issue 25, items 2-4); markdown, figure.

    python experiments/analyze_settings.py runs/settings [runs/settings_maze] [docs/fig.png]

``runs/settings/<name>`` holds the run of ``experiments/settings/<name>.yaml`` (seed-0 maps, 50
trials per case, the same starts and seeds in every case and setting); several roots are merged
per setting (for example the two maps' cases run in two folders, side by side). Per setting and
map: the mean steps (moves to the entropy threshold or the end) of each case, and the paired
differences DA - GP, DA - SVR and DA - dense with 95 % t intervals over the trials (every case of
a setting shares its starts). The oracle trials (the first 10 of each case) give the surrogates'
mean regret and RMSE against the dense oracle along the trials, and every trial its backtracking
moves. The paper's values are its unstructured map's (Table 1, 100 trials).
"""

from __future__ import annotations

import csv
import math
import statistics as st
import sys
from collections import defaultdict
from pathlib import Path

from analyze_instances import interval  # this folder's script (run as a script from it)

from torch_explore.experiments import load_experiment_config
from torch_explore.experiments.reports import PAPER_TABLE1

HERE = Path(__file__).parent

#: ``folder -> label``, in the order of the tables and the figure (the samples' file: below).
SETTINGS = {
    "base": "defaults (0.7 / 0.4, 90 %, 1 bit)",
    "sensor_hit0.9_miss0.2": "sensor 0.9 / 0.2",
    "sensor_hit0.9_miss0.12": "sensor 0.9 / 0.12",
    "sensor_hit0.97_miss0.12": "sensor 0.97 / 0.12",
    "entropy_0.8": "entropy 80 %",
    "entropy_0.95": "entropy 95 %",
    "entropy_0.99": "entropy 99 %",
    "info_0.5": "info 0.5 bit",
    "info_2.0": "info 2 bits",
    "info_5.0": "info 5 bits",
}
SAMPLES = (5, 10, 20, 40)
MAPS = ("maze", "unstructured")


def load(folder: Path) -> dict[tuple[str, str, int], dict[int, dict]]:
    """``(map, strategy, samples) -> {trial: results row}`` of one run (numbers as floats)."""
    out: dict = defaultdict(dict)
    path = folder / "results.csv"
    if not path.exists():
        return out
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            row = {}
            for k, v in r.items():
                try:
                    row[k] = float(v)
                except ValueError:
                    row[k] = v
            out[(r["map"], r["strategy"], int(r["samples"]))][int(r["trial"])] = row
    return out


def paired(data, m: str, a: tuple[str, int], b: tuple[str, int], col: str = "steps"):
    da, db = data.get((m, *a)), data.get((m, *b))
    if not da or not db:
        return None
    trials = sorted(set(da) & set(db))
    return interval([da[t][col] - db[t][col] for t in trials]) if len(trials) > 1 else None


def mean_of(data, key, col: str, oracle: bool = False) -> float:
    rows = data.get(key, {}).values()
    v = [r[col] for r in rows if (r["oracle"] == 1 or not oracle) and not math.isnan(r[col])]
    return st.mean(v) if v else math.nan


def fmt(t) -> str:
    return "-" if t is None else f"{t[0]:+.1f} [{t[1]:+.1f}, {t[2]:+.1f}]"


def setting_tables(runs: dict[str, dict]) -> str:
    lines = []
    for m in MAPS:
        if not any(key[0] == m for data in runs.values() for key in data):
            continue
        lines += [f"**{m}**: mean steps (50 trials per case) and paired differences, 95 % "
                  "intervals", "",
                  "| setting | DA 10 | GP 10 | SVR 10 | dense | DA - GP | DA - SVR | DA - dense |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
        for name, label in SETTINGS.items():
            data = runs.get(name)
            if not data or not any(key[0] == m for key in data):
                continue
            means = [mean_of(data, (m, s, 10), "steps") for s in ("da", "gp", "svr", "dense")]
            comps = [paired(data, m, ("da", 10), (s, 10)) for s in ("gp", "svr", "dense")]
            lines.append(f"| {label} | " + " | ".join(f"{x:.1f}" for x in means) + " | "
                         + " | ".join(fmt(c) for c in comps) + " |")  # fmt: skip
        if m == "unstructured":
            p = PAPER_TABLE1["steps"]
            lines.append(f"| paper (its map, 100 trials) | {p[('da', 10)][0]} | "
                         f"{p[('gp', 10)][0]} | {p[('svr', 10)][0]} | - | "
                         f"{p[('da', 10)][0] - p[('gp', 10)][0]:+.1f} | "
                         f"{p[('da', 10)][0] - p[('svr', 10)][0]:+.1f} | - |")  # fmt: skip
        lines.append("")
    return "\n".join(lines)


def median_p90(v: list[float]) -> str:
    """``median / 90th percentile`` (linear interpolation, as numpy's default)."""
    return f"{st.median(v):.0f} / {st.quantiles(v, n=10, method='inclusive')[8]:.0f}"


def spread_table(runs: dict[str, dict]) -> str:
    """Per setting and map: the median and 90th percentile of the steps of DA, GP, SVR and
    dense (a few very long trials move a mean), and the median of the paired DA - GP and DA -
    SVR differences."""
    lines = ["**Spread of the steps** (all 50 trials per case): median / 90th percentile, and "
             "the median of the paired differences", "",
             "| setting | map | DA | GP | SVR | dense | median DA - GP | median DA - SVR |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    for name, label in SETTINGS.items():
        data = runs.get(name, {})
        for m in (m for m in MAPS if any(key[0] == m for key in data)):
            steps = {s: data.get((m, s, 10), {}) for s in ("da", "gp", "svr", "dense")}
            cells = [median_p90([r["steps"] for r in v.values()]) if v else "-"
                     for v in steps.values()]  # fmt: skip
            med = []
            for s in ("gp", "svr"):
                both = sorted(set(steps["da"]) & set(steps[s]))
                d = [steps["da"][t]["steps"] - steps[s][t]["steps"] for t in both]
                med.append(f"{st.median(d):+.1f}" if d else "-")
            lines.append(f"| {label} | {m} | " + " | ".join(cells) + " | " + " | ".join(med)
                         + " |")  # fmt: skip
    return "\n".join([*lines, ""])


def samples_table(runs: dict[str, dict]) -> str:
    """DA - GP and DA - SVR against the number of samples: the defaults (``base`` with
    ``samples``) and every setting whose folders hold other sample counts than 10 (for example
    ``runs/settings_sensor_samples`` beside ``runs/settings``)."""
    groups = {"defaults": {**runs.get("base", {}), **runs.get("samples", {})}}
    for name, label in SETTINGS.items():
        if name != "base" and any(key[2] != 10 for key in runs.get(name, {})):
            groups[label] = runs[name]
    lines = ["**Sobol samples** (the same 50 starts in every row of a setting): DA - GP and DA - "
             "SVR, steps", "", "| setting | map | samples | DA | GP | SVR | DA - GP | DA - SVR |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    for label, merged in groups.items():
        for m in MAPS:
            for n in SAMPLES:
                if (m, "da", n) not in merged:
                    continue
                means = [mean_of(merged, (m, s, n), "steps") for s in ("da", "gp", "svr")]
                comps = [paired(merged, m, ("da", n), (s, n)) for s in ("gp", "svr")]
                lines.append(f"| {label} | {m} | {n} | "
                             + " | ".join(f"{x:.1f}" for x in means) + " | "
                             + " | ".join(fmt(c) for c in comps) + " |")  # fmt: skip
    p = PAPER_TABLE1["steps"]
    for n in (10, 20):
        lines.append(f"| paper | its unstructured map | {n} | {p[('da', n)][0]} | "
                     f"{p[('gp', n)][0]} | {p[('svr', n)][0]} | "
                     f"{p[('da', n)][0] - p[('gp', n)][0]:+.1f} | "
                     f"{p[('da', n)][0] - p[('svr', n)][0]:+.1f} |")  # fmt: skip
    return "\n".join([*lines, ""])


def step_diagnostics(folders: list[Path], threshold: float) -> dict[tuple[str, str, int], dict]:
    """Per case, from ``steps.csv``: forward moves whose entropy drop was below ``threshold``
    (the ActionSet's bits: the move was predicted informative but observed little), and, over
    the oracle trials, the backtracking moves taken while the dense oracle's best action was
    above ``threshold`` (a backtrack the exact MI would not have made), with all their
    backtracks."""
    trials: dict = defaultdict(list)
    for folder in folders:  # the folders of one setting hold different cases
        if not (folder / "steps.csv").exists():
            continue
        with open(folder / "steps.csv", newline="") as fh:
            for r in csv.DictReader(fh):
                trials[(r["map"], r["strategy"], int(r["samples"]), int(r["trial"]))].append(r)
    out: dict = defaultdict(lambda: {"low_gain": [], "false_back": [], "oracle_back": []})
    for (m, s, n, _), steps in trials.items():
        steps.sort(key=lambda r: int(r["step"]))
        ent = [float(r["entropy"]) for r in steps]
        d = out[(m, s, n)]
        fwd = [i for i in range(1, len(steps)) if steps[i]["backtrack"] == "0"]
        d["low_gain"].append(sum(ent[i - 1] - ent[i] < threshold for i in fwd))
        back = [float(steps[i]["oracle_mi"]) for i in range(1, len(steps))
                if steps[i]["backtrack"] == "1"]  # fmt: skip
        if back and not math.isnan(back[0]):
            d["false_back"].append(sum(v > threshold for v in back))
            d["oracle_back"].append(len(back))
    return out


def setting_threshold(name: str) -> float:
    """The ``info_threshold`` of ``experiments/settings/<name>.yaml``."""
    return load_experiment_config(HERE / "settings" / f"{name}.yaml").info_threshold


def diagnostics_table(runs: dict[str, dict], folders: dict[str, list[Path]]) -> str:
    """Along the oracle trials: the strategies' mean regret (bits, against the dense oracle's
    best action) and the surrogates' RMSE; backtracks the oracle would not have made; over all
    trials, backtracking moves and forward moves that observed less than the threshold."""
    lines = ["**Along the trials**: mean regret per step in bits against the dense oracle's "
             "best action and the surrogates' RMSE of the dense MI (the 10 oracle trials per "
             "case); backtracking moves per trial, of them those taken while the oracle's best "
             "action exceeded `info_threshold` (oracle trials: *false backtracks*); forward "
             "moves per trial that observed less than `info_threshold` (all 50 trials)", "",
             "| setting | map | regret DA / GP / SVR | RMSE GP / SVR | backtracks DA / GP / "
             "SVR / dense | false backtracks DA / GP / SVR (of their backtracks) | low-gain "
             "moves DA / GP / SVR / dense |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    strategies = ("da", "gp", "svr", "dense")
    for name, label in SETTINGS.items():
        data = runs.get(name)
        if not data:
            continue
        steps = step_diagnostics(folders[name], setting_threshold(name))
        for m in (m for m in MAPS if any(key[0] == m for key in data)):
            reg = [mean_of(data, (m, s, 10), "mean_regret", True) for s in strategies[:3]]
            rmse = [mean_of(data, (m, s, 10), "mean_surrogate_rmse", True) for s in ("gp", "svr")]
            back = [mean_of(data, (m, s, 10), "backtracks") for s in strategies]
            false = []
            for s in strategies[:3]:
                d = steps.get((m, s, 10))
                false.append(f"{st.mean(d['false_back']):.1f} ({st.mean(d['oracle_back']):.1f})"
                             if d and d["false_back"] else "-")  # fmt: skip
            low = [st.mean(steps[(m, s, 10)]["low_gain"]) if (m, s, 10) in steps else math.nan
                   for s in strategies]  # fmt: skip
            lines.append(f"| {label} | {m} | " + " / ".join(f"{x:.2f}" for x in reg) + " | "
                         + " / ".join(f"{x:.2f}" for x in rmse) + " | "
                         + " / ".join(f"{x:.1f}" for x in back) + " | " + " / ".join(false)
                         + " | " + " / ".join(f"{x:.1f}" for x in low) + " |")  # fmt: skip
    return "\n".join([*lines, ""])


def figure(runs: dict[str, dict], path: Path) -> None:
    """DA n - GP n, DA n - SVR n and DA n - dense per setting and map (n = 10 but in the
    samples' entries), 95 % intervals; the paper's DA 10 - GP 10 as a line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    defaults = {**runs.get("base", {}), **runs.get("samples", {})}
    entries = [(SETTINGS[n], runs[n], 10) for n in SETTINGS if runs.get(n)]
    entries += [(f"{k} samples (defaults)", defaults, k) for k in SAMPLES
                if k != 10 and any(key[2] == k for key in defaults)]  # fmt: skip
    maps = [m for m in MAPS if any(key[0] == m for _, d, _ in entries for key in d)]
    fig, axes = plt.subplots(1, len(maps), figsize=(7 * len(maps), 5.2), squeeze=False,
                             sharey=True)  # fmt: skip
    paper = PAPER_TABLE1["steps"][("da", 10)][0] - PAPER_TABLE1["steps"][("gp", 10)][0]
    for ax, m in zip(axes[0], maps, strict=True):
        for off, (s, colour, lab) in zip(
            (-0.2, 0.0, 0.2),
            (("gp", "tab:blue", "DA - GP"), ("svr", "tab:green", "DA - SVR"),
             ("dense", "grey", "DA - dense (the oracle's room)")),
            strict=True,
        ):  # fmt: skip
            shown = False
            for x, (_, data, n) in enumerate(entries):
                c = paired(data, m, ("da", n), (s, n))
                if c is None:
                    continue
                ax.errorbar(x + off, c[0], yerr=[[c[0] - c[1]], [c[2] - c[0]]], fmt="o",
                            color=colour, capsize=3, label=None if shown else lab)  # fmt: skip
                shown = True
        ax.axhline(0, color="k", lw=0.8)
        if m == "unstructured":
            ax.axhline(paper, color="tab:red", ls="--", label=f"the paper, DA 10 - GP 10 "
                       f"({paper:+.1f})")  # fmt: skip
        ax.set_xticks(range(len(entries)), [e[0] for e in entries], rotation=35, ha="right",
                      fontsize=8)  # fmt: skip
        ax.set_ylabel("steps saved against DA (95 % interval)")
        ax.set_title(f"{m}: 50 trials per case")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str]) -> None:
    figs = [a for a in argv if a.endswith(".png")]
    folders: dict[str, list[Path]] = defaultdict(list)
    for root in (Path(a) for a in argv if not a.endswith(".png")):
        for p in sorted(root.iterdir()):
            if p.is_dir():
                folders[p.name].append(p)
    runs: dict[str, dict] = {}
    for name, paths in folders.items():
        merged: dict = defaultdict(dict)
        for p in paths:
            for key, rows in load(p).items():
                merged[key].update(rows)
        runs[name] = merged
    print(setting_tables(runs))
    print(spread_table(runs))
    print(samples_table(runs))
    print(diagnostics_table(runs, folders))
    if figs:
        figure(runs, Path(figs[0]))


if __name__ == "__main__":
    main(sys.argv[1:])
