"""The experiment runner: the paper's protocol (Section 5), incremental results, resume.

An experiment is a YAML file (``experiments/paper.yaml``)::

    maps: [maze, unstructured]     # built-in maps (generator seed: map_seed; maze@3: seed 3)
    map_seed: 0
    strategies: [da, gp, svr]      # cases = maps x strategies x samples (gp+frontier: the
                                   # gp strategy with fallback="frontier")
    samples: [10, 20]
    trials: 100                    # per case, from seeded random free starts
    seed: 0                        # starts and trial seeds; the same across cases
    max_steps: 1000
    batch_size: 100                # trials run in lockstep
    oracle_trials: 10              # trials per case that also record the dense oracle
    hyperparameters: null          # a file, or null for the packaged one
    info_threshold: 1.0
    entropy_fraction: 0.9

Maps from files (real floor plans, ROS maps) are named under ``map_files`` and then listed in
``maps`` like the built-in ones (``experiments/floorplans.yaml``)::

    map_files:
      train_1: {image: ../../shared/maps/dungeon/train_1.png, resolution: 0.05,
                occupied_thresh: 0.45, free_thresh: 0.45, start_color: [255, 216, 0]}
      office: {ros: maps/office.yaml}
    maps: [train_1, office]
    marker_start: true             # trial 0 starts at the map's start marker, if it has one

Paths are relative to the YAML file; ``image`` entries take :func:`load_image_map`'s
arguments, ``ros`` entries a map_server YAML (:func:`load_ros_map`).

A sensor with a limited field of view explores over ``(x, y, theta)`` (``experiments/
fov90.yaml``)::

    fov_degrees: 90                # the sensor's field of view (default 360, the paper's)
    num_beams: 90                  # its beams (default 360)
    headings: 8                    # headings per cell (default: 1 at 360 degrees, else 8)

(``steps.csv`` records the poses, with their headings over ``(x, y, theta)``.) A robot with a
footprint keeps its clearance from believed obstacles (``experiments/footprint.yaml``)::

    robot_radius: 0.15             # metres (default 0, the paper's point robot)

A sensor's range and the action radius (a real scanner's scale; the defaults are the
paper's 1 m and 0.5 m)::

    max_range: 4.0                 # metres
    action_radius: 2.0             # metres: the radius of C_action

The inverse sensor model is OctoMap's 0.7 / 0.4 unless set (a sharper one, issue 25's study:
``experiments/settings/``; the clamp stays OctoMap's 0.12 / 0.97)::

    prob_hit: 0.9                  # a cell observed occupied (default 0.7)
    prob_miss: 0.2                 # a cell observed free (default 0.4)

Trial ``t`` of every case on a map starts at the ``t``-th of ``trials`` seeded free positions
and uses seed ``seed * 100003 + t``, so all cases see the same starts and the same Sobol
streams per step. Each finished trial is appended to ``results.csv`` at once, after its
per-step rows in ``steps.csv``, each as one write of whole lines synced to disk; a rerun with
the same ``--out`` checks both files (:mod:`~torch_explore.experiments.results`: a line a
crash cut is dropped, a trial whose rows are not all there runs again, anything else is
refused naming the file and line) and runs only the trials not yet there, so no finished
trial is lost or repeated, whatever byte a crash stopped at.
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

import torch
import yaml

from torch_explore._checks import check_positive_int, check_real
from torch_explore.exceptions import ConfigurationError
from torch_explore.experiments.results import ResultsFiles, config_record
from torch_explore.models.hyperparameters import load_hyperparameters
from torch_explore.planning.config import ExplorationConfig
from torch_explore.sensing.model import RangeSensor
from torch_explore.simulation.lockstep import run_trials, warm_up
from torch_explore.simulation.records import (
    STEP_FIELDS,
    TrialResult,
    step_fields,
    step_rows,
)
from torch_explore.strategies import available_strategies
from torch_explore.world.maps import BUILTIN_MAPS, GridMap, load_image_map, load_ros_map

__all__ = [
    "FRONTIER_SUFFIX",
    "NULL_MOVE_BITS",
    "RESULT_COLUMNS",
    "STEP_COLUMNS",
    "TRIAL_KEY",
    "Case",
    "ExperimentConfig",
    "load_experiment_config",
    "map_instance",
    "read_config_mapping",
    "run_batch_rows",
    "run_experiment",
    "step_columns",
    "trial_seed",
]

RESULT_COLUMNS = (
    "map", "strategy", "samples", "trial", "seed", "start_x", "start_y", "steps",
    "final_entropy", "initial_entropy", "entropy_threshold", "mean_step_seconds",
    "path_length", "terminated", "backtracks", "oracle", "mean_regret", "mean_surrogate_rmse",
    "null_moves", "low_gain_moves", "decisions", "scans", "final_coverage",
    "mean_decision_seconds", "frontier_moves",
)  # fmt: skip
#: A move after which the map entropy fell by at most this many bits observed nothing new
#: (a ``null_moves`` entry in ``results.csv``): revisits of cells already at the clamp.
NULL_MOVE_BITS = 1e-6
#: The columns that name a trial in both files.
TRIAL_KEY = ("map", "strategy", "samples", "trial")
#: ``steps.csv``'s columns over positions: the trial, then :func:`~torch_explore.simulation.
#: step_rows`'s (over poses ``(x, y, theta)``: :func:`step_columns`).
STEP_COLUMNS = (*TRIAL_KEY, *STEP_FIELDS)


def step_columns(dims: int = 2) -> tuple[str, ...]:
    """``steps.csv``'s columns for an experiment over poses of ``dims`` coordinates."""
    return (*TRIAL_KEY, *step_fields(dims))


#: A strategy name with this suffix in an experiment (``gp+frontier``) runs that strategy with
#: ``fallback="frontier"``.
FRONTIER_SUFFIX = "+frontier"


@dataclass(frozen=True)
class Case:
    """One case of an experiment: a map, a strategy and a number of Sobol samples."""

    map: str
    strategy: str
    samples: int

    @property
    def key(self) -> str:
        """``map/strategy/samples``, as ``--cases`` takes it."""
        return f"{self.map}/{self.strategy}/{self.samples}"


@dataclass(frozen=True)
class ExperimentConfig:
    """An experiment's protocol (see the module docstring for the YAML keys)."""

    maps: tuple[str, ...] = ("maze", "unstructured")
    map_seed: int = 0
    strategies: tuple[str, ...] = ("da", "gp", "svr")
    samples: tuple[int, ...] = (10, 20)
    trials: int = 100
    seed: int = 0
    max_steps: int = 1000
    batch_size: int = 100
    oracle_trials: int = 10
    hyperparameters: str | None = None
    info_threshold: float = 1.0
    entropy_fraction: float = 0.9
    map_files: dict[str, dict] = field(default_factory=dict)
    marker_start: bool = False
    fov_degrees: float = 360.0
    num_beams: int = 360
    headings: int | None = None
    robot_radius: float = 0.0
    max_range: float = 1.0
    action_radius: float = 0.5
    prob_hit: float = 0.7
    prob_miss: float = 0.4
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        where = f"{self.source}: " if self.source else ""
        self._check_types(where)
        for name, spec in self.map_files.items():
            if name in BUILTIN_MAPS:
                raise ConfigurationError(f"{where}map_files may not redefine built-in {name!r}")
            if not isinstance(spec, dict) or len({"image", "ros"} & set(spec)) != 1:
                raise ConfigurationError(
                    f"{where}map_files[{name!r}] must be a mapping with one of 'image' or "
                    f"'ros', got {spec!r}"
                )
        for m in self.maps:
            if map_instance(m) is None and m not in self.map_files:
                raise ConfigurationError(
                    f"{where}maps must be built-in maps {sorted(BUILTIN_MAPS)} (an instance of "
                    f"generator seed N as maze@N) or names in map_files "
                    f"{sorted(self.map_files)}, got {m!r}"
                )
        for s in self.strategies:
            if s.removesuffix(FRONTIER_SUFFIX) not in available_strategies():
                raise ConfigurationError(
                    f"{where}strategies must be among {available_strategies()} (optionally with "
                    f"the suffix {FRONTIER_SUFFIX!r}), got {s!r}"
                )
        try:
            ExplorationConfig(sensor=self.sensor(), headings=self.headings,
                              info_threshold=self.info_threshold,
                              entropy_fraction=self.entropy_fraction,
                              robot_radius=self.robot_radius)  # fmt: skip
        except ConfigurationError as err:
            raise ConfigurationError(f"{where}{err}") from None

    def _check_types(self, where: str) -> None:
        """Every field's type and range (the YAML file's keys), as ConfigurationError."""
        err = ConfigurationError
        for name in ("maps", "strategies", "samples"):
            v = getattr(self, name)
            if not isinstance(v, tuple) or not v:
                raise err(f"{where}{name} must be a non-empty list, got {v!r}")
            dup = sorted({x for x in v if v.count(x) > 1}, key=str)
            if dup:
                raise err(f"{where}{name} lists {', '.join(map(str, dup))} more than once")
        for name in ("maps", "strategies"):
            for v in getattr(self, name):
                if not isinstance(v, str):
                    raise err(f"{where}{name} must be names (strings), got {v!r}")
        for n in self.samples:
            check_positive_int(f"{where}samples", n, err)
        for name in ("trials", "max_steps", "batch_size", "num_beams"):
            check_positive_int(f"{where}{name}", getattr(self, name), err)
        for name in ("map_seed", "seed", "oracle_trials"):
            check_positive_int(f"{where}{name}", getattr(self, name), err, minimum=0)
        check_real(f"{where}fov_degrees", self.fov_degrees, err, 0.0, 360.0, open_minimum=True,
                   unit="degrees")  # fmt: skip
        check_real(f"{where}robot_radius", self.robot_radius, err, 0.0, unit="metres")
        for name in ("max_range", "action_radius"):
            check_real(f"{where}{name}", getattr(self, name), err, 0.0, open_minimum=True,
                       unit="metres")  # fmt: skip
        for name in ("prob_hit", "prob_miss"):
            check_real(f"{where}{name}", getattr(self, name), err, 0.0, 1.0)
        if not isinstance(self.marker_start, bool):
            raise err(f"{where}marker_start must be true or false, got {self.marker_start!r}")
        if self.hyperparameters is not None and not isinstance(self.hyperparameters, str):
            raise err(
                f"{where}hyperparameters must be the path of a hyperparameter file, got "
                f"{self.hyperparameters!r}"
            )
        if not isinstance(self.map_files, dict):
            raise err(f"{where}map_files must be a mapping of names to map files")
        for name, spec in self.map_files.items():
            for key in ("image", "ros"):
                if isinstance(spec, dict) and key in spec and not isinstance(spec[key], str):
                    raise err(f"{where}map_files[{name!r}][{key!r}] must be a path, got "
                              f"{spec[key]!r}")  # fmt: skip

    @property
    def pose_dims(self) -> int:
        """2 when the experiment explores over positions, 3 over poses ``(x, y, theta)``."""
        return ExplorationConfig(sensor=self.sensor(), headings=self.headings).pose_dims

    def sensor(self) -> RangeSensor:
        """The experiment's sensor: the paper's, with ``num_beams`` over ``fov_degrees``, the
        range ``max_range`` and the inverse model ``prob_hit`` / ``prob_miss``."""
        return RangeSensor(num_beams=self.num_beams, fov=math.radians(self.fov_degrees),
                           max_range=self.max_range, prob_hit=self.prob_hit,
                           prob_miss=self.prob_miss)  # fmt: skip

    def world(self, name: str) -> GridMap:
        """The ground truth called ``name``: a built-in map (generator seed ``map_seed``) or
        one of ``map_files``, loaded through the library's own loaders.

        Raises:
            MapFileError: a map file is missing or malformed.
            ConfigurationError: an image entry with unknown loader arguments.
        """
        instance = map_instance(name)
        if instance is not None and name not in self.map_files:
            base, seed = instance
            world = BUILTIN_MAPS[base](seed=self.map_seed if seed is None else seed)
            return world if seed is None else dataclasses.replace(world, name=name)
        spec = dict(self.map_files[name])
        if "ros" in spec:
            return load_ros_map(spec.pop("ros"), **spec)
        path = spec.pop("image")
        if "start_color" in spec and spec["start_color"] is not None:
            spec["start_color"] = tuple(spec["start_color"])
        if "origin" in spec:
            spec["origin"] = tuple(spec["origin"])
        try:
            return load_image_map(path, name=name, **spec)
        except TypeError as err:
            raise ConfigurationError(f"map_files[{name!r}]: {err}") from None

    def starts(self, world: GridMap) -> torch.Tensor:
        """`trials x 2` start positions on ``world``: seeded random free cell centres, with
        trial 0 at the map's start marker when ``marker_start`` is set and it has one."""
        starts = world.random_free_positions(self.trials, seed=self.seed)
        if self.marker_start and world.start is not None:
            starts[0] = torch.tensor(world.start, dtype=starts.dtype)
        return starts

    def cases(self) -> list[Case]:
        """Every case, maps outermost."""
        return [Case(m, s, n) for m in self.maps for s in self.strategies for n in self.samples]

    def exploration(self, case: Case) -> ExplorationConfig:
        """The :class:`ExplorationConfig` of a case."""
        hp = load_hyperparameters(self.hyperparameters) if self.hyperparameters else None
        fallback = "frontier" if case.strategy.endswith(FRONTIER_SUFFIX) else "backtrack"
        return ExplorationConfig(
            strategy=case.strategy.removesuffix(FRONTIER_SUFFIX), fallback=fallback,
            samples=case.samples, max_steps=self.max_steps,
            info_threshold=self.info_threshold, entropy_fraction=self.entropy_fraction,
            hyperparameters=hp, sensor=self.sensor(), headings=self.headings,
            robot_radius=self.robot_radius, action_radius=self.action_radius,
        )  # fmt: skip


def map_instance(name: str) -> tuple[str, int | None] | None:
    """``(built-in map, generator seed)`` of ``"maze"`` (seed None: the experiment's
    ``map_seed``) or ``"maze@3"`` (seed 3); None for any other name."""
    base, at, seed = name.partition("@")
    if base not in BUILTIN_MAPS:
        return None
    if not at:
        return base, None
    return (base, int(seed)) if seed.isdigit() else None


def read_config_mapping(path: str | Path, known: set[str]) -> dict:
    """An experiment YAML file's mapping, its keys checked against ``known``.

    Raises:
        ConfigurationError: the file is missing, not UTF-8, not YAML or not a mapping, or has
            unknown keys (each named with the nearest known one); the message names the file.
    """
    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as err:
        raise ConfigurationError(
            f"{p}: cannot read the experiment file ({err.strerror or err})"
        ) from None
    except UnicodeDecodeError as err:
        raise ConfigurationError(f"{p}: not UTF-8 text (byte {err.start})") from None
    except yaml.YAMLError as err:
        raise ConfigurationError(f"{p}: malformed YAML ({' '.join(str(err).split())})") from None
    if not isinstance(doc, dict):
        raise ConfigurationError(f"{p}: expected a mapping of experiment keys")
    unknown = sorted(set(map(str, doc)) - known)
    if unknown:
        hints = []
        for key in unknown:
            near = difflib.get_close_matches(key, sorted(known), n=1)
            hints.append(f"{key} (did you mean {near[0]}?)" if near else key)
        raise ConfigurationError(
            f"{p}: unknown key(s) {', '.join(hints)}; the keys are {', '.join(sorted(known))}"
        )
    return doc


def load_experiment_config(path: str | Path) -> ExperimentConfig:
    """Read an experiment YAML file.

    Raises:
        ConfigurationError: the file is missing, not YAML, or has unknown or invalid keys; the
            message names the file.
    """
    p = Path(path)
    doc = read_config_mapping(p, {f.name for f in fields(ExperimentConfig)} - {"source"})
    for key in ("maps", "strategies", "samples"):
        if key in doc:
            v = doc[key]
            doc[key] = tuple(v) if isinstance(v, list) else (v,)
    if isinstance(doc.get("hyperparameters"), str) and doc["hyperparameters"]:
        hp = Path(doc["hyperparameters"])
        doc["hyperparameters"] = str(hp if hp.is_absolute() else p.parent / hp)
    files = doc.get("map_files") or {}
    if not isinstance(files, dict):
        raise ConfigurationError(f"{p}: map_files must be a mapping of names to map files")
    resolved = {}
    for name, spec in files.items():
        if isinstance(spec, dict):
            spec = dict(spec)
            for key in ("image", "ros"):
                if isinstance(spec.get(key), str):
                    f = Path(spec[key])
                    spec[key] = str(f if f.is_absolute() else p.parent / f)
        resolved[str(name)] = spec
    doc["map_files"] = resolved
    return ExperimentConfig(**doc, source=str(p))


def trial_seed(seed: int, trial: int) -> int:
    """The seed of trial ``trial`` (the same in every case)."""
    return int(seed) * 100_003 + int(trial)


def _mean(values: Sequence[float]) -> float:
    vals = [v for v in values if not math.isnan(v)]
    return sum(vals) / len(vals) if vals else math.nan


def _result_row(
    case: Case, trial: int, res: TrialResult, oracle: bool, info_threshold: float
) -> dict:
    steps = res.steps
    ent = res.entropies()
    drops = [a - b for a, b in itertools.pairwise(ent)]
    return {
        "map": case.map, "strategy": case.strategy, "samples": case.samples, "trial": trial,
        "seed": res.seed, "start_x": res.start[0], "start_y": res.start[1], "steps": len(steps),
        "final_entropy": res.final_entropy, "initial_entropy": res.initial_entropy,
        "entropy_threshold": res.entropy_threshold, "mean_step_seconds": res.mean_step_seconds,
        "path_length": res.path_length, "terminated": res.termination,
        "backtracks": sum(s.backtrack for s in steps), "oracle": int(oracle),
        "mean_regret": _mean([s.regret for s in steps]) if oracle else math.nan,
        "mean_surrogate_rmse": _mean([s.surrogate_rmse for s in steps]) if oracle else math.nan,
        "null_moves": sum(d <= NULL_MOVE_BITS for d in drops),
        "low_gain_moves": sum(d < info_threshold for d in drops),
        "decisions": res.decisions, "scans": res.scans, "final_coverage": res.final_coverage,
        "mean_decision_seconds": res.mean_decision_seconds,
        "frontier_moves": sum(s.frontier for s in steps),
    }  # fmt: skip


def _step_rows(case: Case, trial: int, res: TrialResult, dims: int) -> list[dict]:
    head = {"map": case.map, "strategy": case.strategy, "samples": case.samples, "trial": trial}
    return [{**head, **row} for row in step_rows(res, dims)]


def run_batch_rows(
    config: ExperimentConfig, case: Case, trials: Sequence[int]
) -> list[tuple[dict, list[dict]]]:
    """Run trials of one case in lockstep; return ``(result row, step rows)`` per trial.

    The unit of work of distributed sweeps (:mod:`torch_explore.experiments.distributed`): it
    depends on its arguments only, so any worker computes the same rows.
    """
    world = config.world(case.map)
    starts = config.starts(world)
    warm_up(world, starts[trials[0]], config.exploration(case), len(trials))
    results = run_trials(
        [world] * len(trials), starts[list(trials)], config.exploration(case),
        [trial_seed(config.seed, t) for t in trials],
        oracle=[t < config.oracle_trials for t in trials],
    )  # fmt: skip
    return [
        (
            _result_row(case, t, r, t < config.oracle_trials, config.info_threshold),
            _step_rows(case, t, r, config.pose_dims),
        )
        for t, r in zip(trials, results, strict=True)
    ]


def _key(row: dict[str, str]) -> tuple[str, str, int, int]:
    return (row["map"], row["strategy"], int(row["samples"]), int(row["trial"]))


def _pending(
    config: ExperimentConfig, cases: Sequence[Case], n_trials: int, done: set
) -> list[tuple[Case, list[int]]]:
    """The unfinished trials of each case, in lockstep batches of ``config.batch_size``."""
    out = []
    for case in cases:
        todo = [t for t in range(n_trials) if (case.map, case.strategy, case.samples, t)
                not in done]  # fmt: skip
        out += [(case, todo[i : i + config.batch_size])
                for i in range(0, len(todo), config.batch_size)]  # fmt: skip
    return out


def run_experiment(
    config: ExperimentConfig,
    out: str | Path,
    cases: Sequence[str] | None = None,
    trials: int | None = None,
    progress: Callable[[int], None] | None = None,
    stop_after: int | None = None,
    client=None,
    extend: bool = False,
    on_open: Callable[[int], None] | None = None,
) -> dict:
    """Run (or resume) an experiment, writing each finished trial at once.

    Args:
        config: the :class:`ExperimentConfig`.
        out: the output folder (``results.csv``, ``steps.csv``).
        cases: ``map/strategy/samples`` keys to run (default: all).
        trials: run only the first ``trials`` trials of each case (default: the config's).
        progress: called with 1 per finished trial.
        stop_after: stop after this many newly finished trials (for tests of resuming; the
            batch's remaining trials are discarded, as if the process had been killed).
        client: a ``dask.distributed.Client``: batches of trials run on its workers and are
            written as they arrive (see :mod:`torch_explore.experiments.distributed`); None runs
            here.
        extend: a folder started with this protocol may be resumed with more maps,
            strategies, sample counts or trials (every other field as recorded).
        on_open: called, once the folder is checked and repaired, with the number of the
            chosen trials already finished (a progress bar's start).

    Returns:
        ``{"new_trials": ..., "wall_seconds": ...}``.

    Raises:
        ConfigurationError: an unknown case key, or a folder started with another
            configuration (the first differing field named; :data:`~torch_explore.
            experiments.results.RECORD_FILE`).
        ResultsLockedError: another process writes the folder (one at a time).
    """
    out = Path(out)
    all_cases = {c.key: c for c in config.cases()}
    if cases:
        unknown = [c for c in cases if c not in all_cases]
        repeated = sorted({c for c in cases if list(cases).count(c) > 1})
        if repeated:
            raise ConfigurationError(f"cases lists {', '.join(repeated)} more than once")
        if unknown:
            raise ConfigurationError(
                f"unknown case(s) {', '.join(unknown)}; cases are {', '.join(all_cases)}"
            )
        chosen = [all_cases[c] for c in cases]
    else:
        chosen = list(all_cases.values())
    n_trials = config.trials if trials is None else min(int(trials), config.trials)
    dims = config.pose_dims
    cols = step_columns(dims)
    files = ResultsFiles(out, RESULT_COLUMNS, cols)
    done = files.open(config_record(config), extend)
    try:
        if on_open is not None:
            keys = {c.key for c in chosen}
            on_open(sum(f"{m}/{s}/{n}" in keys and t < n_trials for m, s, n, t in done))
        return _run_pending(config, files, done, chosen, n_trials, dims, progress, stop_after,
                            client)  # fmt: skip
    finally:
        files.close()


def _run_pending(
    config: ExperimentConfig,
    files: ResultsFiles,
    done: set,
    chosen: list,
    n_trials: int,
    dims: int,
    progress: Callable[[int], None] | None,
    stop_after: int | None,
    client,
) -> dict:
    """:func:`run_experiment`'s trials that are not ``done``, appended to ``files``."""
    t0 = time.perf_counter()
    if client is not None:
        from torch_explore.experiments.distributed import run_on_client

        pending = _pending(config, chosen, n_trials, done)
        batches = [(config, case, batch) for case, batch in pending]
        new = run_on_client(
            client, run_batch_rows, batches,
            files.append,
            _key, done, progress,
        )  # fmt: skip
        return {"new_trials": new, "wall_seconds": time.perf_counter() - t0}
    new = 0
    worlds = {m: config.world(m) for m in dict.fromkeys(c.map for c in chosen)}
    starts = {m: config.starts(w) for m, w in worlds.items()}

    class _StopError(Exception):
        pass

    explore = {c.key: config.exploration(c) for c in chosen}
    warmed: set = set()
    for case, batch in _pending(config, chosen, n_trials, done):

        def finish(j: int, res: TrialResult, batch=batch, case=case) -> None:
            nonlocal new
            trial = batch[j]
            oracle = trial < config.oracle_trials
            row = _result_row(case, trial, res, oracle, config.info_threshold)
            files.append(row, _step_rows(case, trial, res, dims))
            done.add((case.map, case.strategy, case.samples, trial))
            new += 1
            if progress is not None:
                progress(1)
            if stop_after is not None and new >= stop_after:
                raise _StopError

        if case.key not in warmed:  # the fused kernels compiled before any timed step
            warm_up(worlds[case.map], starts[case.map][batch[0]], explore[case.key], len(batch))
            warmed.add(case.key)
        try:
            run_trials(
                [worlds[case.map]] * len(batch),
                starts[case.map][batch],
                explore[case.key],
                [trial_seed(config.seed, t) for t in batch],
                oracle=[t < config.oracle_trials for t in batch],
                on_finish=finish,
            )
        except _StopError:
            return {"new_trials": new, "wall_seconds": time.perf_counter() - t0}
    return {"new_trials": new, "wall_seconds": time.perf_counter() - t0}
