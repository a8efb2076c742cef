"""The ``torch-explore`` command line.

Sub-commands:

* ``run --map {maze,unstructured,PATH} --strategy {da,gp,svr,dense} --samples N --seed S
  [--start X Y] [--max-steps K] [--hyperparameters FILE] --out DIR``: one exploration
  (Algorithm 1), writing ``summary.json``, ``steps.csv`` and ``trajectory.png``.
* ``experiment --config FILE [--trials N] [--cases ...] [--scheduler ADDRESS | --workers N]
  --out DIR``: run (or resume) an experiment with batched trials, here or on Dask; write
  ``results.csv``, ``steps.csv``, ``table1.md``, ``oracle.md``, ``fig5_<map>.png`` and
  ``decision_<map>.png``.
* ``fit --out FILE [--maps ...] [--states N] [--seed S]``: collect exploration states on
  training maps and fit the surrogates' hyperparameters (``torch_explore.training``).
* ``demo --out DIR``: render the built-in maze and unstructured maps, take one simulated scan in
  each from a seeded random free start, integrate it into an unknown belief, and write
  ``demo.png`` and ``summary.json`` (a quick look at the maps; ``make demo`` runs ``run``).

Errors in the arguments end with a one-line message on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import torch

from torch_explore import __version__
from torch_explore.exceptions import (
    ConfigurationError,
    FitConvergenceWarning,
    InvalidValueError,
    TorchExploreError,
)
from torch_explore.planning.team import COORDINATIONS
from torch_explore.sensing.casting import cast_rays
from torch_explore.sensing.model import RangeSensor
from torch_explore.simulation.teams import START_MODES
from torch_explore.strategies import available_strategies
from torch_explore.world.maps import BUILTIN_MAPS, load_map

__all__ = ["main", "build_parser"]


def _cmd_demo(args: argparse.Namespace) -> int:
    from torch_explore.plotting import plot_belief, plot_map, plot_scan, plt

    out = _out_folder(args.out, ("demo.png", "summary.json"))
    sensor = RangeSensor()
    names = args.maps or sorted(BUILTIN_MAPS)
    fig, axes = plt.subplots(len(names), 2, figsize=(11, 4.2 * len(names)), squeeze=False)
    summary: dict[str, object] = {"sensor": sensor.__dict__, "maps": {}}
    for row, name in enumerate(names):
        gmap = load_map(name, resolution=args.resolution, seed=args.seed)
        start = gmap.random_free_position(seed=args.seed, dtype=torch.float64)
        t0 = time.perf_counter()
        ranges = cast_rays(gmap.occupied, start.view(1, 2), sensor, gmap.resolution, gmap.origin)
        cast_s = time.perf_counter() - t0
        belief = gmap.unknown_grid(torch.float64)
        after = belief.integrate_scan(start, ranges[0], sensor)
        plot_map(axes[row, 0], gmap, f"{gmap.name}: ground truth and one scan")
        plot_scan(axes[row, 0], start, ranges[0], sensor)
        plot_belief(axes[row, 1], after, f"{gmap.name}: belief after the scan")
        h0, h1 = float(belief.entropy()), float(after.entropy())
        summary["maps"][gmap.name] = {  # type: ignore[index]
            "shape_cells": list(gmap.shape),
            "size_m": [gmap.extent[1] - gmap.extent[0], gmap.extent[3] - gmap.extent[2]],
            "resolution": gmap.resolution,
            "occupied_fraction": float(gmap.occupied.float().mean()),
            "start": start.tolist(),
            "beams_hit": int((ranges < sensor.max_range).sum()),
            "entropy_before_bits": h0,
            "entropy_after_bits": h1,
            "information_gained_bits": h0 - h1,
            "cast_seconds": cast_s,
        }
    fig.tight_layout()
    fig.savefig(out / "demo.png", dpi=110)
    plt.close(fig)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if not args.quiet:
        print(f"wrote {out / 'demo.png'} and {out / 'summary.json'}")
    return 0


def _out_folder(path: str, files: tuple[str, ...] = ()) -> Path:
    """The output folder ``--out``, created and checked writable (before any computation); a
    clear error when it cannot be one, or when one of ``files`` it will write is a folder."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InvalidValueError(f"--out must be a folder, but {out} is an existing file")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as err:
        raise InvalidValueError(
            f"--out {out}: cannot write in the folder ({err.strerror or err})"
        ) from None
    for name in files:
        if (out / name).is_dir():
            raise InvalidValueError(f"--out {out}: {name} would be written there, but is a folder")
    return out


def _out_file(path: str) -> Path:
    """The output file ``--out``, checked writable before any computation."""
    out = Path(path)
    if out.is_dir():
        raise InvalidValueError(f"--out must be a file, but {out} is a folder")
    _out_folder(str(out.parent))
    if out.exists() and not os.access(out, os.W_OK):
        raise InvalidValueError(f"--out {out}: the file cannot be written (permission denied)")
    return out


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``torch-explore: error: ...``), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _cmd_fit(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from torch_explore.models.hyperparameters import save_hyperparameters
    from torch_explore.training import NU_VALUES, collect_training_data, fit_hyperparameters

    _out_file(args.out)
    if args.states < 8:
        raise InvalidValueError(f"--states must be at least 8, got {args.states}")
    disable = args.quiet
    with tqdm(total=args.states, desc="collecting states", disable=disable, file=sys.stderr) as bar:
        sensor = RangeSensor(num_beams=args.beams, fov=math.radians(args.fov),
                             prob_hit=args.prob_hit, prob_miss=args.prob_miss)  # fmt: skip
        data = collect_training_data(maps=args.maps, states=args.states, seed=args.seed,
                                     samples=args.samples, progress=bar.update, sensor=sensor,
                                     headings=args.headings)  # fmt: skip
    with (
        tqdm(total=len(NU_VALUES) + 2, desc="fitting", disable=disable, file=sys.stderr) as bar,
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore", FitConvergenceWarning)  # said below, in one line each
        result = fit_hyperparameters(data, seed=args.seed, progress=bar.update,
                                     prior_mean=args.prior_mean,
                                     stage=bar.set_description)  # fmt: skip
    command = "torch-explore fit " + " ".join(
        f"--{k} {' '.join(v) if isinstance(v, list) else v}"
        for k, v in (("out", args.out), ("maps", args.maps), ("states", args.states),
                     ("seed", args.seed), ("samples", args.samples),
                     ("prior-mean", args.prior_mean), ("fov", f"{args.fov:g}"),
                     ("beams", args.beams), ("headings", args.headings),
                     ("prob-hit", f"{args.prob_hit:g}"), ("prob-miss", f"{args.prob_miss:g}"))
    )  # fmt: skip
    save_hyperparameters(args.out, result, command=command)
    for nu, ok in result.converged.items():
        if not ok:
            print(f"warning: the nu = {nu:g} fit stopped at the iteration cap without converging "
                  f"(see {args.out}; more --states may help)", file=sys.stderr)  # fmt: skip
    if not args.quiet:
        hp = result.hyperparameters
        rmse = ", ".join(f"nu={k:g}: {v:.2f}" for k, v in result.heldout_rmse.items())
        print(f"wrote {args.out}: {hp.gp}, SVR C={hp.svr_C:g} epsilon={hp.svr_epsilon:g}")
        svr = result.svr_heldout_rmse
        print(f"held-out RMSE of the dense oracle (bits): GP {rmse}; SVR {svr:.2f}")
    return 0


def _run_summary(args: argparse.Namespace, config, result) -> dict:
    """``summary.json`` of ``torch-explore run``: the trial's figures and its configuration."""
    steps = result.steps
    return {
        "map": result.map_name,
        "strategy": args.strategy,
        "samples": args.samples,
        "seed": args.seed,
        "start": list(result.start),
        "steps": len(steps),
        "termination": result.termination,
        "entropy": result.entropies(),
        "initial_entropy": result.initial_entropy,
        "final_entropy": result.final_entropy,
        "entropy_threshold": result.entropy_threshold,
        "path_length": result.path_length,
        "mean_step_seconds": result.mean_step_seconds,
        "backtracks": sum(s.backtrack for s in steps),
        "decisions": result.decisions,
        "scans": result.scans,
        "coverage": result.coverages(),
        "final_coverage": result.final_coverage,
        "mean_decision_seconds": result.mean_decision_seconds,
        "frontier_moves": sum(s.frontier for s in steps),
        "fallback": config.fallback,
        "config": {"info_threshold": config.info_threshold,
                   "entropy_fraction": config.entropy_fraction,
                   "max_steps": config.max_steps, "action_radius": config.action_radius,
                   "fov_degrees": args.fov, "num_beams": args.beams,
                   "max_range": config.sensor.max_range, "headings": config.num_headings},
    }  # fmt: skip


#: How a figure names the built-in strategies (no internal names in titles).
STRATEGY_LABELS = {
    "da": "direct sampling (best of {n} Sobol samples)",
    "gp": "GP regression on {n} Sobol samples",
    "svr": "SVR regression on {n} Sobol samples",
    "bki": "BKI regression on {n} Sobol samples",
    "gp-ucb": "GP-UCB on {n} Sobol samples",
    "bki-ucb": "BKI-UCB on {n} Sobol samples",
    "dense": "exact MI of every action",
    "random": "a random action",
    "frontier": "nearest frontier",
}
#: How a figure names the reasons a trial ends.
TERMINATION_LABELS = {
    "entropy": "entropy threshold reached",
    "exhausted": "nothing informative left",
    "max_steps": "iteration limit",
}


def strategy_label(strategy: str, samples: int) -> str:
    """A figure's name for a strategy (the registered name for one without a label)."""
    return STRATEGY_LABELS.get(strategy, strategy).format(n=samples)


def _cmd_run(args: argparse.Namespace) -> int:
    import csv

    from tqdm import tqdm

    from torch_explore.models.hyperparameters import load_hyperparameters
    from torch_explore.planning.config import ExplorationConfig
    from torch_explore.plotting import plot_trajectory, plt
    from torch_explore.simulation.lockstep import run_trial, warm_up
    from torch_explore.simulation.records import step_fields, step_rows

    world = load_map(args.map, resolution=args.resolution, seed=args.map_seed,
                     occupied_thresh=args.occupied_thresh, free_thresh=args.free_thresh,
                     start_color=tuple(args.start_color) if args.start_color else None)  # fmt: skip
    hp = load_hyperparameters(args.hyperparameters) if args.hyperparameters else None
    sensor = RangeSensor(num_beams=args.beams, fov=math.radians(args.fov),
                         max_range=args.range)  # fmt: skip
    config = ExplorationConfig(strategy=args.strategy, samples=args.samples,
                               max_steps=args.max_steps, hyperparameters=hp,
                               info_threshold=args.info_threshold,
                               fallback=args.fallback, sensor=sensor,
                               headings=args.headings,
                               action_radius=args.action_radius)  # fmt: skip
    if args.robots > 1 or args.coordination is not None:
        return _run_team(args, world, config)
    if args.start is not None:
        start = torch.tensor(args.start, dtype=torch.float32)
        world.check_free("--start", start)
    elif world.start is not None:
        start = torch.tensor(world.start, dtype=torch.float32)
    else:
        start = world.random_free_position(seed=args.seed)
    out = _out_folder(args.out, ("summary.json", "steps.csv", "trajectory.png"))
    warm_up(world, start, config)  # the fused kernels compiled before the timed steps
    # the bar counts what the run works towards: the share of the attainable entropy
    # reduction (the trial ends at 100 %), with the steps taken beside it
    fmt = "{l_bar}{bar}| {n:.1f}/100 % of the entropy reduction [{elapsed}{postfix}]"
    with tqdm(total=100, desc=f"{world.name} {args.strategy}", bar_format=fmt,
              disable=args.quiet, file=sys.stderr) as bar:  # fmt: skip
        steps = iter(range(1, config.max_steps + 1))

        def show(share: float) -> None:
            bar.n = 100.0 * share
            bar.set_postfix_str(f"step {next(steps)}", refresh=False)
            bar.update(0)  # redrawn at tqdm's own pace (mininterval), not every step

        result = run_trial(world, start, config, seed=args.seed, on_progress=show)
        ending = TERMINATION_LABELS.get(result.termination, result.termination)
        bar.set_postfix_str(f"{len(result.steps)} steps, {ending}")
    steps = result.steps
    (out / "summary.json").write_text(json.dumps(_run_summary(args, config, result), indent=2))
    with open(out / "steps.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=step_fields(config.pose_dims))
        writer.writeheader()
        writer.writerows(step_rows(result, config.pose_dims))
    title = f"{world.name}: {strategy_label(args.strategy, args.samples)}, {len(steps)} steps"
    fig = plot_trajectory(world, result, f"{title} ({ending})", sensor)
    fig.savefig(out / "trajectory.png", dpi=110)
    plt.close(fig)
    if not args.quiet:
        print(
            f"{world.name} / {args.strategy}: {len(steps)} steps, terminated by "
            f"{result.termination}, entropy {result.initial_entropy:.0f} -> "
            f"{result.final_entropy:.0f} bits (threshold {result.entropy_threshold:.0f}), "
            f"coverage {100 * result.final_coverage:.1f} %, path {result.path_length:.1f} m, "
            f"{result.mean_step_seconds * 1e3:.2f} ms/step; "
            f"wrote {out}/summary.json, steps.csv, trajectory.png"
        )
    return 0


def _run_team(args: argparse.Namespace, world, config) -> int:
    """``run --robots K``: one team trial, its summary, rounds and figure."""
    import csv

    from torch_explore.planning.team import TeamConfig
    from torch_explore.plotting import plot_team_trajectory, plt
    from torch_explore.simulation.teams import run_team_trial, team_starts

    team = TeamConfig(args.robots, args.coordination or "sequential")
    if args.start is not None:
        raise InvalidValueError("--start places one robot; a team's starts come from --team-starts")
    starts = team_starts(world, team.robots, args.seed, args.team_starts)
    out = _out_folder(args.out, ("summary.json", "steps.csv", "trajectory.png"))
    res = run_team_trial(world, starts, config, team, seed=args.seed)
    ending = TERMINATION_LABELS.get(res.termination, res.termination)
    summary = {
        "map": world.name, "strategy": args.strategy, "samples": args.samples,
        "robots": team.robots, "coordination": team.coordination, "starts": starts.tolist(),
        "team_starts": args.team_starts, "seed": args.seed, "rounds": res.rounds,
        "termination": res.termination, "rounds_to_90": res.rounds_to_coverage(0.9),
        "rounds_to_99": res.rounds_to_coverage(0.99),
        "rounds_to_threshold": res.rounds_to_threshold, "total_path": res.total_path,
        "robot_paths": res.path_length.tolist(), "overlap": res.overlap,
        "coverage_spread": res.coverage_spread, "final_coverage": float(res.coverage[-1]),
        "entropy": res.entropy.tolist(), "coverage": res.coverage.tolist(),
        "entropy_threshold": res.entropy_threshold,
        "mean_round_seconds": res.mean_round_seconds,
    }  # fmt: skip
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    with open(out / "steps.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(
            ["round", "entropy", "coverage", "overlap"]
            + [f"robot{j}_{a}" for j in range(team.robots) for a in ("x", "y")]
        )
        union = res.observed_union.clamp_min(1.0)
        for t in range(res.rounds + 1):
            writer.writerow(
                [
                    t,
                    float(res.entropy[t]),
                    float(res.coverage[t]),
                    float(res.observed_sum[t] / union[t] - 1.0),
                ]
                + [float(v) for tr in res.trajectories for v in tr[t, :2]]
            )
    title = (
        f"{world.name}: {team.robots} robots, {team.coordination}, "
        f"{strategy_label(args.strategy, args.samples)}: {res.rounds} rounds ({ending})"
    )
    fig = plot_team_trajectory(world, res, title)
    fig.savefig(out / "trajectory.png", dpi=100)
    plt.close(fig)
    if not args.quiet:
        print(
            f"{world.name} / {team.robots} robots {team.coordination}: {res.rounds} rounds, "
            f"{ending}; coverage {100 * float(res.coverage[-1]):.1f} %, path "
            f"{res.total_path:.1f} m in all, overlap {res.overlap:.2f}; wrote {out}/"
            "summary.json, steps.csv, trajectory.png"
        )
    return 0


class _ResumedBar:
    """A tqdm progress bar that starts when a resumed run knows how much is done
    (:meth:`opened`, the library's ``on_open``), so it never shows a count the run then
    corrects; keyword arguments go to ``tqdm``."""

    def __init__(self, **kwargs) -> None:
        self.kwargs, self.bar, self.start = kwargs, None, 0

    def opened(self, done: int) -> None:
        from tqdm import tqdm

        self.start = done
        self.bar = tqdm(initial=done, **self.kwargs)

    def update(self, n: int = 1) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def __enter__(self) -> _ResumedBar:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()


def _cmd_team_experiment(args: argparse.Namespace) -> int:
    from torch_explore.experiments.teams import load_team_config, run_team_experiment, total_trials

    given = [name for name, value in (("--trials", args.trials), ("--cases", args.cases),
                                      ("--workers", args.workers),
                                      ("--scheduler", args.scheduler)) if value]  # fmt: skip
    if given:  # a team experiment runs every case and trial of its config, here
        raise ConfigurationError(
            f"{', '.join(given)}: a team experiment runs every case and trial of its config in "
            "this process; set trials, maps, strategies, robots, coordinations and starts in "
            f"{args.config} instead"
        )
    config = load_team_config(args.config)
    _out_folder(args.out, ("results.csv", "steps.csv"))
    with _ResumedBar(total=total_trials(config), unit="trial", desc="team experiment",
                    disable=args.quiet, file=sys.stderr) as bar:  # fmt: skip
        ran = run_team_experiment(config, args.out, progress=bar.update, extend=args.extend,
                                  on_open=bar.opened)  # fmt: skip
    if not args.quiet:
        print(f"{ran} new team trials; wrote {args.out}/results.csv and steps.csv")
    return 0


def _cmd_experiment(args: argparse.Namespace) -> int:

    if _is_team_config(args.config):
        return _cmd_team_experiment(args)

    from torch_explore.experiments import (
        load_experiment_config,
        run_experiment,
    )
    from torch_explore.experiments.reports import write_decision_figure, write_reports

    config = load_experiment_config(args.config)
    _out_folder(args.out, ("results.csv", "steps.csv", "table1.md"))
    cases = args.cases or [c.key for c in config.cases()]
    trials = config.trials if args.trials is None else args.trials
    if trials < 1:
        raise InvalidValueError(f"--trials must be at least 1, got {trials}")
    n = min(trials, config.trials)
    client = cluster = None
    if args.scheduler or args.workers:
        from torch_explore.experiments.distributed import connect

        client, cluster = connect(args.scheduler, args.workers)
    try:
        # (the bar starts at the finished trials once the library has checked and repaired
        # the folder: every cut it repairs, the command line repairs)
        with _ResumedBar(total=len(cases) * n, unit="trial", desc="experiment",
                        disable=args.quiet, file=sys.stderr) as bar:  # fmt: skip
            info = run_experiment(config, args.out, cases=cases, trials=trials,
                                  progress=bar.update, client=client, extend=args.extend,
                                  on_open=bar.opened)  # fmt: skip
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    written = write_reports(args.out)
    if not args.no_figures:
        for m in sorted({c.split("/")[0] for c in cases}):
            written.append(write_decision_figure(args.out, m, world=config.world(m)))
    if not args.quiet:
        names = ", ".join(p.name for p in written)
        print(f"{info['new_trials']} new trials ({bar.start} already there) in "
              f"{info['wall_seconds']:.1f} s; wrote {names} in {args.out}")  # fmt: skip
    return 0


def _is_team_config(path: str) -> bool:
    """A team experiment's YAML has a ``robots`` key."""
    import yaml

    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False  # the single-robot loader says what is wrong
    return isinstance(doc, dict) and "robots" in doc


def _cmd_replay(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from torch_explore.carmen import is_carmen_log, read_carmen
    from torch_explore.models.hyperparameters import load_hyperparameters
    from torch_explore.planning.config import ExplorationConfig
    from torch_explore.replay import read_bag, replay, write_replay

    hp = load_hyperparameters(args.hyperparameters) if args.hyperparameters else None
    config = ExplorationConfig(strategy=args.strategy, samples=args.samples,
                               hyperparameters=hp, info_threshold=args.info_threshold,
                               fallback=args.fallback, headings=args.headings,
                               action_radius=args.action_radius)  # fmt: skip
    out = _out_folder(args.out, ("summary.json", "steps.csv", "map.yaml", "replay.png"))
    if is_carmen_log(args.bag):  # the laser's pose, or --pose odometry
        scans = read_carmen(args.bag, pose="laser" if args.pose == "/odom" else args.pose)
    else:
        scans = list(read_bag(args.bag, args.scan, args.pose, args.frame))
    with tqdm(total=len(scans), desc=f"replay {Path(args.bag).name}", unit="scan",
              disable=args.quiet, file=sys.stderr) as bar:  # fmt: skip
        result = replay(scans, config, resolution=args.resolution, every=args.every,
                        seed=args.seed, on_scan=lambda _: bar.update(),
                        max_usable_range=args.max_range)  # fmt: skip
        bar.total = bar.n
    write_replay(result, out)
    if not args.quiet:
        print(
            f"replayed {result.num_scans} scans ({result.skipped} without a pose skipped), "
            f"{int(result.decided.sum())} decisions ({int(result.backtracked.sum())} backtracks), "
            f"entropy {float(result.entropy[0]):.0f} -> {float(result.entropy[-1]):.0f} bits; "
            f"wrote {out}/map.yaml, map.pgm, steps.csv, summary.json, replay.png"
        )
    return 0


def _positive_int(text: str) -> int:
    """An argparse type: an int >= 1 (``--robots 0`` or ``--workers -1`` is a usage error)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an int >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an int >= 1, got {value}")
    return value


def _seed(text: str) -> int:
    """An argparse type: an int seed in ``[0, 2^63)`` (a fraction or a negative is refused)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be an int seed in [0, 2^63), got {text!r}"
        ) from None
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"must be an int seed in [0, 2^63), got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``torch-explore``."""
    parser = _Parser(
        prog="torch-explore",
        description="Information-theoretic exploration of 2-D occupancy grids (Bai et al. 2015).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="render the built-in maps with one simulated scan")
    demo.add_argument("--out", required=True, help="output folder")
    demo.add_argument("--seed", type=_seed, default=0, help="map and start seed (default 0)")
    demo.add_argument("--resolution", type=float, default=0.05, help="cell size in metres")
    demo.add_argument("--maps", nargs="*", choices=sorted(BUILTIN_MAPS), help="maps to draw")
    demo.add_argument("--quiet", action="store_true", help="print nothing on success")
    demo.set_defaults(func=_cmd_demo)
    run = sub.add_parser("run", help="explore a map (Algorithm 1) and write summary, steps, figure")
    run.add_argument("--map", default="maze", help="maze, unstructured, a packaged floor plan "
                     "(train_1 ... train_8), or a ROS YAML / image file")  # fmt: skip
    run.add_argument("--strategy", default="gp", choices=available_strategies(),
                     help="the exploration strategy (default gp)")  # fmt: skip
    run.add_argument("--samples", type=int, default=10, help="Sobol samples per step")
    run.add_argument("--fallback", default="backtrack", choices=["backtrack", "frontier"],
                     help="when nothing is informative: backtrack (Algorithm 1, default) or "
                          "drive to the best frontier")  # fmt: skip
    run.add_argument("--fov", type=float, default=360.0,
                     help="the sensor's field of view in degrees (default 360)")  # fmt: skip
    run.add_argument("--beams", type=int, default=360, help="the sensor's beams (default 360)")
    run.add_argument("--range", type=float, default=1.0,
                     help="the sensor's range in metres (default 1, the paper's)")  # fmt: skip
    run.add_argument("--action-radius", type=float, default=0.5,
                     help="the radius of C_action, metres (default 0.5, the paper's)")  # fmt: skip
    run.add_argument("--headings", type=int, default=None,
                     help="headings per cell (default 1 at 360 degrees, else 8)")  # fmt: skip
    run.add_argument("--seed", type=_seed, default=0, help="trial seed (start and Sobol samples)")
    run.add_argument("--map-seed", type=_seed, default=0, help="generator seed of a built-in map")
    run.add_argument("--start", type=float, nargs=2, metavar=("X", "Y"), help="start in metres")
    run.add_argument("--max-steps", type=int, default=1000, help="iteration limit")
    run.add_argument("--info-threshold", type=float, default=1.0, help="bits (default 1)")
    run.add_argument("--hyperparameters", help="a hyperparameter JSON file (default: packaged)")
    run.add_argument("--resolution", type=float, default=None,
                     help="metres per pixel of an image map (built-in maps: 0.05)")  # fmt: skip
    run.add_argument("--occupied-thresh", type=float, default=0.65,
                     help="an image map's occupancy threshold (map_server's 0.65)")  # fmt: skip
    run.add_argument("--free-thresh", type=float, default=0.196,
                     help="an image map's free threshold (map_server's 0.196)")  # fmt: skip
    run.add_argument(
        "--start-color",
        type=int,
        nargs=3,
        metavar=("R", "G", "B"),
        help="an image map's start-marker colour (the start unless --start)",
    )
    run.add_argument("--robots", type=_positive_int, default=1,
                     help="robots sharing one map (default 1; > 1: a team)")  # fmt: skip
    run.add_argument("--coordination", default=None, choices=list(COORDINATIONS),
                     help="how a team decides (default sequential)")  # fmt: skip
    run.add_argument("--team-starts", default="far", choices=list(START_MODES),
                     help="a team's starts: spread out (far) or from one place (near)")  # fmt: skip
    run.add_argument("--out", required=True, help="output folder")
    run.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
    run.set_defaults(func=_cmd_run)
    exp = sub.add_parser("experiment", help="run an experiment config (resumable) and report")
    exp.add_argument("--config", required=True, help="the experiment YAML (experiments/paper.yaml)")
    exp.add_argument("--trials", type=int, default=None, help="first N trials of each case")
    exp.add_argument("--cases", nargs="+", help="map/strategy/samples keys, e.g. maze/gp/10")
    exp.add_argument("--out", required=True, help="output folder (rerun it to resume)")
    exp.add_argument("--extend", action="store_true",
                     help="resume a folder with more maps, strategies, samples or trials than "
                          "it was started with (the rest as recorded)")  # fmt: skip
    exp.add_argument("--no-figures", action="store_true", help="skip the decision-step figures")
    where = exp.add_mutually_exclusive_group()
    where.add_argument("--scheduler", help="run on a Dask cluster, e.g. tcp://host:8786")
    where.add_argument("--workers", type=_positive_int,
                       help="run on a local Dask cluster of N processes")  # fmt: skip
    exp.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
    exp.set_defaults(func=_cmd_experiment)
    fit = sub.add_parser("fit", help="fit the GP and SVR hyperparameters on training maps")
    fit.add_argument("--out", required=True, help="the JSON file to write")
    fit.add_argument("--maps", nargs="+", default=["maze", "unstructured"],
                     choices=sorted(BUILTIN_MAPS), help="training map kinds")  # fmt: skip
    fit.add_argument("--states", type=int, default=240, help="exploration states to record")
    fit.add_argument("--seed", type=_seed, default=0, help="collection and split seed")
    fit.add_argument("--samples", type=int, default=20, help="Sobol samples per state")
    fit.add_argument("--prior-mean", choices=["zero", "constant"], default="zero",
                     help="the GP's prior mean: zero (eq. 4 of the paper, default) or a "
                          "fitted constant")  # fmt: skip
    fit.add_argument("--fov", type=float, default=360.0,
                     help="the sensor's field of view in degrees (default 360)")  # fmt: skip
    fit.add_argument("--beams", type=int, default=360, help="the sensor's beams (default 360)")
    fit.add_argument("--headings", type=int, default=1,
                     help="headings per cell (> 1: fit a heading length scale)")  # fmt: skip
    fit.add_argument(
        "--prob-hit",
        type=float,
        default=0.7,
        help="the inverse sensor model's occupancy of a hit cell (default 0.7)",
    )
    fit.add_argument(
        "--prob-miss",
        type=float,
        default=0.4,
        help="its occupancy of a cell a beam passes through (default 0.4)",
    )
    fit.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    fit.set_defaults(func=_cmd_fit)
    rep = sub.add_parser("replay", help="replay a ROS 1 / ROS 2 bag (the replay extra) or "
                         "a CARMEN log: the map and the Planner's decision at every "
                         "scan")  # fmt: skip
    rep.add_argument("bag", help="a ROS 1 .bag file, a ROS 2 bag folder, or a CARMEN log "
                                 "(plain or gzip-compressed text)")  # fmt: skip
    rep.add_argument("--scan", default="/scan", help="the LaserScan topic (default /scan)")
    rep.add_argument("--pose", default="/odom",
                     help="a pose topic (Odometry, PoseStamped, PoseWithCovarianceStamped) or "
                          "'tf' (/tf and /tf_static); default /odom. For a CARMEN log: "
                          "'laser' (the default: its corrected pose in a corrected log) or "
                          "'odometry'")  # fmt: skip
    rep.add_argument("--max-range", type=float, default=None,
                     help="the usable range in metres: returns past it clear free space to it "
                          "and mark no hit (gmapping's maxUrange; default: the scans' "
                          "range_max)")  # fmt: skip
    rep.add_argument("--frame", default="map", help="with --pose tf: the fixed frame")
    rep.add_argument("--resolution", type=float, default=0.05, help="cell size in metres")
    rep.add_argument("--every", type=int, default=1, help="decide at every N-th scan")
    rep.add_argument("--strategy", default="gp", choices=available_strategies(),
                     help="the exploration strategy (default gp)")  # fmt: skip
    rep.add_argument("--samples", type=int, default=10, help="Sobol samples per decision")
    rep.add_argument("--fallback", default="backtrack", choices=["backtrack", "frontier"],
                     help="when nothing is informative (default backtrack)")  # fmt: skip
    rep.add_argument("--headings", type=int, default=None,
                     help="headings per cell (default 1 for a full circle, else 8)")  # fmt: skip
    rep.add_argument("--info-threshold", type=float, default=1.0, help="bits (default 1)")
    rep.add_argument("--action-radius", type=float, default=0.5,
                     help="the radius of C_action in metres (default 0.5: the paper's, for its "
                          "1 m sensor; metres suit a long-range scanner)")  # fmt: skip
    rep.add_argument("--hyperparameters", help="a hyperparameter JSON file (default: packaged)")
    rep.add_argument("--seed", type=_seed, default=0, help="the Planner's seed")
    rep.add_argument("--out", required=True, help="output folder")
    rep.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
    rep.set_defaults(func=_cmd_replay)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code (2 on bad arguments or input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")  # the command line only saves figures (no display needed)
    try:
        return int(args.func(args))
    except TorchExploreError as err:
        message = " ".join(str(err).split())  # one line, whatever the cause's formatting
        print(f"torch-explore: error: {type(err).__name__}: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
