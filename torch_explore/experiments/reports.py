"""Tables and figures of an experiment's results (Table 1, Fig. 5, Figs. 1/2/6, the oracle).

Everything here reads ``results.csv`` and ``steps.csv`` written by
:func:`torch_explore.experiments.run_experiment`; nothing is computed that those files do not
hold, except the decision-step figure, which replays one decision.
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path

import torch

from torch_explore.experiments.results import read_results

__all__ = [
    "PAPER_TABLE1",
    "summarise",
    "write_coverage_figures",
    "write_decision_figure",
    "write_fig5",
    "write_oracle",
    "write_reports",
    "write_table1",
]

#: The paper's Table 1 (unstructured map, 100 trials per case): (mean, sd) per case.
PAPER_TABLE1 = {
    "time": {("gp", 10): (2.18, 0.03), ("svr", 10): (2.18, 0.02), ("da", 10): (2.19, 0.03),
             ("gp", 20): (3.83, 0.04), ("svr", 20): (3.79, 0.04), ("da", 20): (3.79, 0.04)},
    "steps": {("gp", 10): (177.2, 4.87), ("svr", 10): (177.4, 5.06), ("da", 10): (222.7, 5.65),
              ("gp", 20): (175.3, 5.11), ("svr", 20): (174.9, 5.14), ("da", 20): (199.9, 5.58)},
}  # fmt: skip
_LABEL = {"gp": "GP", "svr": "SV", "da": "DA", "dense": "dense"}


def _label(strategy: str) -> str:
    """A strategy's short label in tables and legends (its name when it has none)."""
    return _LABEL.get(strategy, strategy)


def _stats(values: list[float]) -> tuple[float, float, float, int]:
    """(mean, sd, 95 % half-width, n) of the finite values (normal approximation)."""
    v = [x for x in values if not math.isnan(x)]
    n = len(v)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    mean = sum(v) / n
    sd = math.sqrt(sum((x - mean) ** 2 for x in v) / (n - 1)) if n > 1 else 0.0
    return mean, sd, 1.96 * sd / math.sqrt(n) if n > 1 else math.nan, n


def summarise(rows: list[dict[str, str]]) -> dict[tuple[str, str, int], dict]:
    """Per (map, strategy, samples): stats of steps, time per step, final entropy, regret."""
    groups: dict[tuple[str, str, int], list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        groups[(r["map"], r["strategy"], int(r["samples"]))].append(r)
    out = {}
    for key, rs in groups.items():
        out[key] = {
            "steps": _stats([float(r["steps"]) for r in rs]),
            "time": _stats([float(r["mean_step_seconds"]) for r in rs]),
            "final_entropy": _stats([float(r["final_entropy"]) for r in rs]),
            "path": _stats([float(r["path_length"]) for r in rs]),
            "regret": _stats([float(r["mean_regret"]) for r in rs if r["oracle"] == "1"]),
            "rmse": _stats([float(r["mean_surrogate_rmse"]) for r in rs if r["oracle"] == "1"]),
            "reached": sum(r["terminated"] == "entropy" for r in rs),
            "n": len(rs),
        }
    return out


def _cases(summary, map_name):
    order = {"gp": 0, "svr": 1, "da": 2, "dense": 3}
    return sorted(
        (k for k in summary if k[0] == map_name), key=lambda k: (k[2], order.get(k[1], 9), k[1])
    )


def write_table1(out: Path, summary: dict) -> Path:
    """``table1.md``: time per step and steps per trial per case and map, beside the paper's."""
    lines = ["# Table 1: time per step and steps per trial", "",
             "Mean and standard deviation over the trials of each case (95 % confidence "
             "half-width of the mean in brackets). The paper's figures (MATLAB, 2015, "
             "unstructured map only) are shown beside ours.", ""]  # fmt: skip
    for m in sorted({k[0] for k in summary}):
        keys = _cases(summary, m)
        head = [f"{k[2]} {_label(k[1])}" for k in keys]
        lines += [f"## {m}", "", "| | " + " | ".join(head) + " |",
                  "|---|" + "---:|" * len(keys)]  # fmt: skip
        for what, scale, unit in (("time", 1e3, "ms"), ("steps", 1.0, "")):
            mu = [f"{summary[k][what][0] * scale:.3g}" for k in keys]
            sd = [
                f"{summary[k][what][1] * scale:.3g} (±{summary[k][what][2] * scale:.2g})"
                for k in keys
            ]
            name = (
                "time per step" + (f" ({unit})" if unit else "")
                if what == "time"
                else "steps per trial"
            )
            lines.append(f"| {name} μ | " + " | ".join(mu) + " |")
            lines.append(f"| {name} σ (CI) | " + " | ".join(sd) + " |")
            paper = [PAPER_TABLE1[what].get((k[1], k[2])) for k in keys]
            if m == "unstructured" and any(paper):
                conv = 1e3 if what == "time" else 1.0
                cells = [
                    "-" if p is None else f"{p[0] * conv:.2f} ± {p[1] * conv:.2f}" for p in paper
                ]
                lines.append(f"| paper {name} | " + " | ".join(cells) + " |")
        reached = [f"{summary[k]['reached']}/{summary[k]['n']}" for k in keys]
        lines += ["| reached the entropy threshold | " + " | ".join(reached) + " |", ""]
    path = out / "table1.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _entropy_curves(out: Path) -> dict[tuple[str, str, int], list[list[float]]]:
    curves: dict[tuple[str, str, int], dict[int, list[float]]] = defaultdict(dict)
    with open(out / "steps.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            key = (r["map"], r["strategy"], int(r["samples"]))
            curves[key].setdefault(int(r["trial"]), []).append(float(r["entropy"]))
    return {k: list(v.values()) for k, v in curves.items()}


def write_fig5(out: Path) -> list[Path]:
    """``fig5_<map>.png``: mean entropy vs sensing actions per case, band = ±1 sd.

    A trial that has finished keeps its final entropy for the rest of the curve.
    """
    from torch_explore.plotting import plt

    curves = _entropy_curves(out)
    paths = []
    for m in sorted({k[0] for k in curves}):
        fig, ax = plt.subplots(figsize=(7, 4.5))
        keys = [k for k in curves if k[0] == m]
        for key in sorted(keys, key=lambda k: (k[2], k[1])):
            runs = curves[key]
            length = max(len(c) for c in runs)
            t = torch.tensor([c + [c[-1]] * (length - len(c)) for c in runs], dtype=torch.float64)
            mean, sd = t.mean(0), t.std(0) if t.shape[0] > 1 else torch.zeros(length)
            x = torch.arange(length)
            style = "-" if key[2] == max(k[2] for k in keys) else "--"
            line = ax.plot(x, mean, style, label=f"{_label(key[1])} {key[2]}")[0]
            ax.fill_between(x, mean - sd, mean + sd, color=line.get_color(), alpha=0.12)
        ax.set_xlabel("sensing actions")
        ax.set_ylabel("map entropy [bits]")
        ax.set_title(f"{m}: mean entropy over {len(next(iter(curves.values())))} trials per case")
        ax.legend(fontsize=8)
        paths.append(_save(fig, out / f"fig5_{m}.png", 110))
    return paths


def _save(fig, path: Path, dpi: int) -> Path:
    """Lay out, write and close a figure; return its path."""
    from torch_explore.plotting import plt

    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def write_coverage_figures(out: Path) -> list[Path]:
    """``coverage_<map>.png``: mean coverage and mean entropy per case, each against path
    length and against scans: the axes on which strategies that move differently (a frontier
    explorer's half-metre hops, a local strategy's backtracking) compare fairly.

    Against path length each trial's curve is interpolated onto a common grid; a trial that has
    finished keeps its final value.
    """
    import numpy as np

    from torch_explore.plotting import plt

    runs: dict[tuple, dict[int, list[tuple[float, float, float]]]] = defaultdict(dict)
    with open(out / "steps.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            if r.get("coverage", "") in ("", "nan"):
                continue
            key = (r["map"], r["strategy"], int(r["samples"]))
            runs[key].setdefault(int(r["trial"]), []).append(
                (float(r["path_length"]), 100.0 * float(r["coverage"]), float(r["entropy"]))
            )
    paths = []
    for m in sorted({k[0] for k in runs}):
        keys = sorted((k for k in runs if k[0] == m), key=lambda k: (k[2], k[1]))
        longest = max(rec[-1][0] for k in keys for rec in runs[k].values())
        grid = np.linspace(0.0, longest, 200)
        fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
        for key in keys:
            trials = list(runs[key].values())
            label = f"{_label(key[1])} {key[2]}"
            n = max(len(t) for t in trials)
            for row, col in ((0, 1), (1, 2)):  # coverage, entropy
                by_path = np.mean([np.interp(grid, [v[0] for v in t], [v[col] for v in t])
                                   for t in trials], axis=0)  # fmt: skip
                by_scan = np.mean([[t[min(i, len(t) - 1)][col] for i in range(n)]
                                   for t in trials], axis=0)  # fmt: skip
                axes[row, 0].plot(grid, by_path, label=label)
                axes[row, 1].plot(np.arange(1, n + 1), by_scan, label=label)
        for row, name in ((0, "coverage of observable cells [%]"), (1, "map entropy [bits]")):
            axes[row, 0].set_ylabel(name)
            axes[row, 0].set_xlabel("path length [m]")
            axes[row, 1].set_xlabel("scans")
        axes[0, 0].set_title(f"{m}: against distance travelled")
        axes[0, 1].set_title(f"{m}: against scans")
        axes[0, 0].legend(fontsize=7)
        paths.append(_save(fig, out / f"coverage_{m}.png", 90))
    return paths


def write_oracle(out: Path, summary: dict) -> Path:
    """``oracle.md``: regret against the dense oracle and surrogate RMSE, per case and map."""
    lines = ["# Beyond the paper: judged against the dense oracle", "",
             "For the oracle trials of each case, the dense exact MI of the whole action space "
             "was computed at every step. Regret: the oracle's best MI minus the computed MI "
             "of the chosen action (bits, mean over steps, then over trials). RMSE: the "
             "surrogate's values over C_action against the oracle (samples keep their exact "
             "value).", "",
             "| map | case | trials | mean regret (bits) | 95 % CI | surrogate RMSE (bits) |",
             "|---|---|---:|---:|---:|---:|"]  # fmt: skip
    for m in sorted({k[0] for k in summary}):
        for k in _cases(summary, m):
            reg, rmse = summary[k]["regret"], summary[k]["rmse"]
            if reg[3] == 0:
                continue
            rm = "-" if math.isnan(rmse[0]) else f"{rmse[0]:.2f}"
            lines.append(
                f"| {m} | {_label(k[1])} {k[2]} | {reg[3]} | {reg[0]:.2f} | ±{reg[2]:.2f} | {rm} |"
            )
    path = out / "oracle.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def write_reports(out: str | Path) -> list[Path]:
    """Write ``table1.md``, ``oracle.md``, ``fig5_<map>.png`` and ``coverage_<map>.png`` from an
    output folder."""
    out = Path(out)
    summary = summarise(read_results(out))
    if not summary:
        return []
    return [write_table1(out, summary), write_oracle(out, summary), *write_fig5(out),
            *write_coverage_figures(out)]  # fmt: skip


def write_decision_figure(
    out: str | Path, map_name: str, steps: int = 15, seed: int = 0, world=None
) -> Path:
    """``decision_<map>.png`` (Figs. 1, 2, 6): one GP decision after ``steps`` GP steps.

    The state comes from a GP trial from the map's first seeded start; the decision is the
    :class:`~torch_explore.Planner`'s at the end of it (its decision count restored, so the
    Sobol samples are those the trial's next step would draw), and the figure shows its
    samples' MI and values over C_action, the GP's variance there, and the dense exact MI with
    the decision's target against the best sample. ``world`` is the map (default: the
    built-in map ``map_name`` with generator seed 0).
    """
    from torch_explore.decision import dense_information
    from torch_explore.models import GPSurrogate
    from torch_explore.planning import ExplorationConfig, Planner
    from torch_explore.plotting import plot_decision, plt
    from torch_explore.simulation.lockstep import run_trial
    from torch_explore.world import BUILTIN_MAPS, OccupancyGrid

    world = world if world is not None else BUILTIN_MAPS[map_name](seed=0)
    start = world.random_free_positions(1, seed=seed)[0]
    config = ExplorationConfig(strategy="gp", samples=10, max_steps=steps)
    res = run_trial(world, start, config, seed=seed)
    grid = OccupancyGrid(res.belief, world.resolution, world.origin)
    robot = torch.tensor(res.steps[-1].action if res.steps else res.start, dtype=torch.float32)
    planner = Planner(config, seed=seed)
    state = planner.state_dict()
    planner.load_state_dict({**state, "steps": torch.tensor([steps])})
    decision = planner.decide(grid, robot)
    sample = decision.sample
    gp = GPSurrogate.from_hyperparameters(planner.hyperparameters)
    gp.fit(sample.positions.double(), decision.sample_mi.double(), sample.mask)
    _, var = gp.predict(decision.space.positions.double(), variance=True)
    dense = dense_information(grid, decision.space, config.sensor)
    title = f"{map_name}: one decision step after {len(res.steps)} GP steps"
    fig = plot_decision(grid, decision, var, dense, title)
    path = Path(out) / f"decision_{map_name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
