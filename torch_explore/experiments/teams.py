"""Team experiments (issue 23): teams of ``k`` robots on the paper's maps, resumable and
crash-safe as the single-robot protocols (:class:`~torch_explore.experiments.ResultsFiles`).

A YAML file (``experiments/teams.yaml``)::

    maps: [maze, unstructured]         # built-in maps or packaged floor plans (train_1 ...)
    strategies: [gp, da]               # each robot's strategy (10 Sobol samples)
    samples: 10
    robots: [1, 2, 4]
    coordinations: [sequential, independent, frontier-assign]
    starts: [near, far]                # a team leaving from one place, or spread out
    trials: 20
    seed: 0
    max_steps: 1000                    # rounds
    batch_size: 20

Cases: every map x start mode x ``k`` x (strategy x ``sequential`` / ``independent``, and
``frontier-assign``). With ``k = 1`` the coordinations coincide, so one case per strategy
(``independent``) and ``frontier-assign`` (the frontier baseline) remain. Starts, drawn from
each trial's seed and shared by all cases of a map and start mode: ``far``, every robot at a
uniformly drawn free cell of the first robot's free component; ``near``, the others at free
cells within 0.5 m of the first (a team leaving from one place).

``results.csv``: one row per team trial (the key ``map, strategy, samples, trial`` with
``strategy`` the case name ``<strategy>/<coordination>/k<k>/<starts>``); ``steps.csv``: per
round the entropy, the team's coverage and the running overlap.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path

import torch

from torch_explore._checks import check_positive_int
from torch_explore.exceptions import ConfigurationError
from torch_explore.experiments.results import ResultsFiles, config_record
from torch_explore.experiments.runner import read_config_mapping, trial_seed
from torch_explore.planning.config import ExplorationConfig
from torch_explore.planning.team import COORDINATIONS, TeamConfig
from torch_explore.simulation.teams import START_MODES, TeamResult, run_team_trials, team_starts
from torch_explore.strategies import available_strategies
from torch_explore.world.maps import BUILTIN_MAPS, FLOOR_PLANS, GridMap, load_map

__all__ = [
    "TEAM_RESULT_COLUMNS",
    "TEAM_STEP_COLUMNS",
    "TeamCase",
    "TeamExperimentConfig",
    "load_team_config",
    "run_team_experiment",
    "total_trials",
]

TEAM_RESULT_COLUMNS = (
    "map", "strategy", "samples", "trial", "seed", "robots", "coordination", "starts",
    "base_strategy", "steps", "termination", "rounds_to_90", "rounds_to_99",
    "rounds_to_threshold", "total_path", "robot_paths", "overlap", "coverage_spread",
    "final_coverage", "final_entropy", "entropy_threshold", "mean_round_seconds",
)  # fmt: skip
TEAM_STEP_COLUMNS = ("map", "strategy", "samples", "trial", "round", "entropy", "coverage",
                     "overlap")  # fmt: skip


@dataclass(frozen=True)
class TeamCase:
    """One case: a map, each robot's strategy, a coordination, ``k`` and a start mode."""

    map: str
    strategy: str
    coordination: str
    robots: int
    starts: str

    @property
    def name(self) -> str:
        """``<strategy>/<coordination>/k<k>/<starts>`` (the results' ``strategy`` column)."""
        return f"{self.strategy}/{self.coordination}/k{self.robots}/{self.starts}"


@dataclass(frozen=True)
class TeamExperimentConfig:
    """A team experiment (see the module docstring); every field a YAML key."""

    maps: tuple[str, ...] = ("maze", "unstructured")
    map_seed: int = 0
    strategies: tuple[str, ...] = ("gp", "da")
    samples: int = 10
    robots: tuple[int, ...] = (1, 2, 4)
    coordinations: tuple[str, ...] = COORDINATIONS
    starts: tuple[str, ...] = START_MODES
    trials: int = 20
    seed: int = 0
    max_steps: int = 1000
    batch_size: int = 20

    def __post_init__(self) -> None:
        err = ConfigurationError
        maps = (*BUILTIN_MAPS, *FLOOR_PLANS)
        for name, valid in (("maps", maps), ("strategies", available_strategies()),
                            ("coordinations", COORDINATIONS), ("starts", START_MODES)):  # fmt: skip
            v = getattr(self, name)
            if not isinstance(v, tuple) or not v or len(set(v)) != len(v):
                raise err(f"{name} must be a non-empty list without repeats, got {v!r}")
            bad = [x for x in v if x not in valid]
            if bad:
                raise err(f"{name}: {bad[0]!r} is not one of {', '.join(map(str, valid))}")
        if not isinstance(self.robots, tuple) or not self.robots:
            raise err(f"robots must be a non-empty list, got {self.robots!r}")
        if len(set(self.robots)) != len(self.robots):  # (each trial would run twice)
            raise err(f"robots lists a team size more than once, got {self.robots!r}")
        for k in self.robots:
            check_positive_int("robots", k, err)
        for name in ("samples", "trials", "max_steps", "batch_size"):
            check_positive_int(name, getattr(self, name), err)
        for name in ("map_seed", "seed"):
            check_positive_int(name, getattr(self, name), err, minimum=0)

    def cases(self) -> list[TeamCase]:
        """Every case, maps outermost, then start modes, team sizes, coordinations."""
        out = []
        for m in self.maps:
            for st in self.starts:
                for k in self.robots:
                    for c in self.coordinations:
                        if c == "frontier-assign":
                            out.append(TeamCase(m, "frontier", c, k, st))
                            continue
                        if k == 1 and c != "independent" and "independent" in self.coordinations:
                            continue  # a team of one: the coordinations coincide
                        out.extend(TeamCase(m, s, c, k, st) for s in self.strategies)
        return out

    def exploration(self, case: TeamCase) -> ExplorationConfig:
        strategy = "da" if case.strategy == "frontier" else case.strategy
        return ExplorationConfig(strategy=strategy, samples=self.samples,
                                 max_steps=self.max_steps)  # fmt: skip


def load_team_config(path: str | Path) -> TeamExperimentConfig:
    """Read a team experiment YAML file (keys checked, with the nearest valid one named)."""
    doc = read_config_mapping(path, {f.name for f in fields(TeamExperimentConfig)})
    for key in ("maps", "strategies", "robots", "coordinations", "starts"):
        if key in doc:
            v = doc[key]
            doc[key] = tuple(v) if isinstance(v, list) else (v,)
    try:
        return TeamExperimentConfig(**doc)
    except ConfigurationError as e:
        raise ConfigurationError(f"{path}: {e}") from None


def _rows(case: TeamCase, trial: int, seed: int, res: TeamResult) -> tuple[dict, list[dict]]:
    key = {"map": case.map, "strategy": case.name, "samples": 0, "trial": trial}
    paths = ";".join(f"{v:.4f}" for v in res.path_length.tolist())
    row = {**key, "seed": seed, "robots": case.robots, "coordination": case.coordination,
           "starts": case.starts, "base_strategy": case.strategy, "steps": res.rounds,
           "termination": res.termination, "rounds_to_90": res.rounds_to_coverage(0.9),
           "rounds_to_99": res.rounds_to_coverage(0.99),
           "rounds_to_threshold": res.rounds_to_threshold, "total_path": res.total_path,
           "robot_paths": paths, "overlap": res.overlap, "coverage_spread": res.coverage_spread,
           "final_coverage": float(res.coverage[-1]), "final_entropy": float(res.entropy[-1]),
           "entropy_threshold": res.entropy_threshold,
           "mean_round_seconds": res.mean_round_seconds}  # fmt: skip
    union = res.observed_union.clamp_min(1.0)
    overlap = (res.observed_sum / union - 1.0).tolist()
    steps = [{**key, "round": t, "entropy": float(res.entropy[t]),
              "coverage": float(res.coverage[t]), "overlap": overlap[t]}
             for t in range(res.rounds + 1)]  # fmt: skip
    return row, steps


def run_team_experiment(
    config: TeamExperimentConfig,
    out: str | Path,
    progress: Callable[[int], None] | None = None,
    extend: bool = False,
    on_open: Callable[[int], None] | None = None,
) -> int:
    """Run (or resume) every pending team trial; the number run now.

    ``on_open`` is called with the number of trials already finished once the folder is
    checked and repaired. Trials run in lockstep batches of ``batch_size`` per case; each
    finished batch's trials are
    appended to ``results.csv`` and ``steps.csv`` (crash-safe, checked on resume), one
    process at a time, and a resume with another configuration is refused (``extend``: more
    maps, strategies, team sizes, coordinations, start modes or trials allowed), as
    :func:`~torch_explore.experiments.run_experiment`.
    """
    with ResultsFiles(out, TEAM_RESULT_COLUMNS, TEAM_STEP_COLUMNS) as files:
        done = files.open(config_record(config), extend)
        if on_open is not None:  # the finished trials of this config (checked, repaired)
            names = {(c.map, c.name) for c in config.cases()}
            on_open(sum((m, s) in names and t < config.trials for m, s, _, t in done))
        return _run_pending_teams(config, files, done, progress)


def _run_pending_teams(
    config: TeamExperimentConfig,
    files: ResultsFiles,
    done: set,
    progress: Callable[[int], None] | None,
) -> int:
    """:func:`run_team_experiment`'s pending trials."""
    ran = 0
    worlds: dict[str, GridMap] = {}
    for case in config.cases():
        world = worlds.setdefault(case.map, load_map(case.map, seed=config.map_seed))
        pending = [t for t in range(config.trials)
                   if (case.map, case.name, 0, t) not in done]  # fmt: skip
        team = TeamConfig(case.robots, case.coordination)
        for i in range(0, len(pending), config.batch_size):
            batch = pending[i : i + config.batch_size]
            seeds = [trial_seed(config.seed, t) for t in batch]
            starts = torch.stack([team_starts(world, case.robots, s, case.starts)
                                  for s in seeds])  # fmt: skip
            results = run_team_trials([world] * len(batch), starts, config.exploration(case),
                                      team, seeds)  # fmt: skip
            for t, s, res in zip(batch, seeds, results, strict=True):
                row, steps = _rows(case, t, s, res)
                files.append(row, steps)
                ran += 1
                if progress is not None:
                    progress(1)
    return ran


def total_trials(config: TeamExperimentConfig) -> int:
    """Every trial of the experiment."""
    return len(config.cases()) * config.trials
