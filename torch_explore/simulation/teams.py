"""Teams of robots exploring one map, in lockstep over trials (issue 23).

Each round every robot of every running trial decides (:class:`~torch_explore.TeamPlanner`),
moves to its target and scans the true world there; all scans go into the trial's one belief.
A trial ends when its entropy reaches the threshold (as a single robot's,
:mod:`~torch_explore.simulation.termination`), when every robot is exhausted, or after
``max_steps`` rounds. The metrics are Explore-Bench's, counted in rounds rather than seconds.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from torch_explore._checks import check_positive_int, check_seed
from torch_explore.exceptions import ConfigurationError, InvalidShapeError, InvalidValueError
from torch_explore.planning.config import ExplorationConfig
from torch_explore.planning.team import TeamConfig, TeamPlanner
from torch_explore.simulation.state import TrialState
from torch_explore.simulation.termination import free_components
from torch_explore.world.grid import OccupancyGrid, world_to_cell
from torch_explore.world.maps import GridMap

__all__ = [
    "NEAR_RADIUS",
    "START_MODES",
    "TeamResult",
    "run_team_trial",
    "run_team_trials",
    "team_starts",
]

#: How a team's starts are drawn (:func:`team_starts`).
START_MODES = ("near", "far")
#: Within this distance of the first robot, metres, for ``near`` starts.
NEAR_RADIUS = 0.5


@dataclass(frozen=True, eq=False)
class TeamResult:
    """One team trial.

    Attributes:
        seed: the trial's seed (robot ``j`` decides with seed ``seed k + j``).
        robots: ``k``.
        trajectories: `k` tensors `K_j x 2|3`, each robot's poses from its start (a robot that
            waits or is exhausted repeats its pose).
        entropy: `T + 1` the belief's entropy after the starts' scans and after each round, bits.
        coverage: `T + 1` the share of the observable cells out of the unknown band (the team's).
        robot_coverage: `T + 1 x k` the share of the observable cells each robot's own scans
            observed (at least once).
        observed_sum: `T + 1` the sum over robots of the observable cells each has observed.
        observed_union: `T + 1` the observable cells the team has observed.
        path_length: `k` metres each robot travelled.
        termination: ``"entropy"``, ``"exhausted"`` (every robot) or ``"max_steps"``.
        entropy_threshold: bits.
        round_seconds: `T` each round's decision time (every robot's), seconds.
        belief: `H x W` the final belief's log-odds.
        map_name: the world's name.
    """

    seed: int
    robots: int
    trajectories: tuple[torch.Tensor, ...]
    entropy: torch.Tensor
    coverage: torch.Tensor
    robot_coverage: torch.Tensor
    observed_sum: torch.Tensor
    observed_union: torch.Tensor
    path_length: torch.Tensor
    termination: str
    entropy_threshold: float
    round_seconds: torch.Tensor
    belief: torch.Tensor
    map_name: str

    @property
    def rounds(self) -> int:
        """``T``, the rounds played."""
        return int(self.round_seconds.numel())

    def rounds_to_coverage(self, share: float) -> float:
        """The first round after which the team's coverage is at least ``share`` (NaN if never;
        0 if the starts' scans reach it)."""
        hit = (self.coverage >= share).nonzero()
        return float(hit[0, 0]) if hit.numel() else math.nan

    @property
    def rounds_to_threshold(self) -> float:
        """The round the entropy threshold was reached (NaN if it was not)."""
        hit = (self.entropy <= self.entropy_threshold).nonzero()
        return float(hit[0, 0]) if hit.numel() else math.nan

    @property
    def total_path(self) -> float:
        """Metres, all robots together."""
        return float(self.path_length.sum())

    @property
    def overlap(self) -> float:
        """Explore-Bench's overlap at the end: the sum over robots of the observable cells each
        has observed, over the cells the team has observed, minus 1 (0: no cell seen by two
        robots; ``k - 1``: every robot saw every cell)."""
        return float(self.observed_sum[-1]) / max(float(self.observed_union[-1]), 1.0) - 1.0

    @property
    def coverage_spread(self) -> float:
        """The standard deviation of the robots' final coverage (0 for a team of one)."""
        final = self.robot_coverage[-1].tolist()
        return statistics.pstdev(final) if len(final) > 1 else 0.0

    @property
    def mean_round_seconds(self) -> float:
        """Decision time per round, seconds."""
        return float(self.round_seconds.mean()) if self.rounds else math.nan


def run_team_trial(
    world: GridMap, starts: torch.Tensor, config: ExplorationConfig, team: TeamConfig | int,
    seed: int = 0,
) -> TeamResult:  # fmt: skip
    """One team trial: :func:`run_team_trials` with a batch of one (``starts`` `k x 2`)."""
    if not isinstance(starts, torch.Tensor) or starts.ndim != 2:
        raise InvalidShapeError(
            f"starts must be k x 2 (or 3), got {getattr(starts, 'shape', starts)}"
        )
    return run_team_trials([world], starts.unsqueeze(0), config, team, [seed])[0]


def run_team_trials(
    worlds: Sequence[GridMap],
    starts: torch.Tensor,
    config: ExplorationConfig,
    team: TeamConfig | int,
    seeds: Sequence[int],
) -> list[TeamResult]:
    """Teams of ``k`` robots in lockstep, one shared belief per trial.

    Args:
        worlds: one ground truth per trial (same shape, resolution and origin).
        starts: `B x k x 2` the robots' starts in metres (free cells, distinct per trial),
            or `B x k x 3` poses.
        config: every robot's :class:`~torch_explore.ExplorationConfig` (``max_steps``
            bounds the rounds).
        team: a :class:`~torch_explore.TeamConfig` or ``k``.
        seeds: one seed per trial; robot ``j`` of trial ``b`` decides with
            ``seeds[b] * k + j`` (a team of one: the single robot's seed).

    Returns:
        One :class:`TeamResult` per trial.

    Raises:
        InvalidShapeError: ``starts`` not `B x k x 2|3` for ``B`` worlds and seeds.
        InvalidValueError: two robots of a trial in one cell.
        OutOfMapError: a start outside its map or in an obstacle.
    """
    team = TeamConfig(robots=team) if isinstance(team, int) else team
    k, b = team.robots, len(worlds)
    shape = tuple(starts.shape) if isinstance(starts, torch.Tensor) else ()
    if len(shape) != 3 or shape[:2] != (b, k) or shape[2] not in (2, 3) or len(seeds) != b:
        raise InvalidShapeError(
            f"starts must be B x k x 2 (or 3) with B = {b} worlds (and {b} seeds, got "
            f"{len(seeds)}) and k = {k} robots, got {shape}"
        )
    dims = config.pose_dims
    flat = starts.reshape(b * k, -1).float()
    ref = worlds[0]
    h, w = ref.shape
    rc = world_to_cell(flat[:, :2], ref.resolution, ref.origin).reshape(b, k, 2)
    for t in range(b):
        cells = [tuple(c) for c in rc[t].tolist()]
        if len(set(cells)) < k:
            raise InvalidValueError(f"two robots of trial {t} start in one cell: {cells}")
        for j in range(k):
            worlds[t].check_free(f"starts[{t}, {j}]", flat[t * k + j, :2])
    # the beliefs, entropies and team coverage; robot 0's start scan integrated here
    state = TrialState(list(worlds), flat[::k], config.sensor, config.entropy_fraction, dims)
    poses = flat.reshape(b, k, -1)
    if poses.shape[-1] < dims:
        poses = torch.cat((poses, poses.new_zeros(b, k, 1)), dim=-1)
    poses = poses[..., :dims].clone()
    # the observable cells each robot (row t k + j), and the team (row B k + t), has observed,
    # and their counts
    flags = torch.zeros(b * k + b, h, w, dtype=torch.bool)
    per_robot = torch.zeros(b, k, dtype=torch.long)
    union = torch.zeros(b, dtype=torch.long)
    rows = torch.arange(b)

    def count(robot: int, ids: torch.Tensor, new: torch.Tensor) -> None:
        """Add robot ``robot``'s newly observed cells in trials ``ids`` (`n x 2`: its own,
        the team's) to the counts."""
        per_robot[ids, robot] += new[:, 0]
        union[ids] += new[:, 1]

    def marks(robot: int, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The flags' rows of robot ``robot`` of trials ``ids``: its own, the team's."""
        return flags, torch.stack((ids * k + robot, b * k + ids), dim=1)

    def scan(robot: int, at: torch.Tensor, ids: torch.Tensor) -> None:
        """Robot ``robot`` of trials ``ids`` scans the truth at `n x d` ``at``: MapUpdate of
        the shared beliefs (entropy, team coverage), its observed cells recorded."""
        count(robot, ids, state.move(ids, at, marks(robot, ids)))

    count(0, rows, state.mark_scans(rows, poses[:, 0], marks(0, rows)))  # integrated above
    for j in range(1, k):
        scan(j, poses[:, j], rows)
    for s in seeds:  # (not truncated: 1.5 is no seed)
        check_seed("seeds", s)
    planner = TeamPlanner(config, team, (b,), [int(s) * k + j for s in seeds for j in range(k)])
    trajectories = [[[poses[t, j].clone()] for j in range(k)] for t in range(b)]
    path = torch.zeros(b, k, dtype=torch.float64)
    log = {name: [[] for _ in range(b)] for name in ("entropy", "coverage", "robot", "sum",
                                                       "union", "seconds")}  # fmt: skip

    def record(ids: list[int]) -> None:
        at = torch.tensor(ids)
        entropy, coverage = state.entropy[at].tolist(), state.coverage(at).tolist()
        shares = (per_robot[at].double() / state.n_obs[at].double().unsqueeze(1)).tolist()
        sums, unions = per_robot[at].sum(dim=1).tolist(), union[at].tolist()
        for r, t in enumerate(ids):
            log["entropy"][t].append(entropy[r])
            log["coverage"][t].append(coverage[r])
            log["robot"][t].append(shares[r])
            log["sum"][t].append(float(sums[r]))
            log["union"][t].append(float(unions[r]))

    record(list(range(b)))
    ending = ["" for _ in range(b)]
    running = [t for t in range(b) if float(state.entropy[t]) > float(state.thresholds[t])]
    for t in range(b):
        if t not in running:
            ending[t] = "entropy"
    for _ in range(config.max_steps):
        if not running:
            break
        ids = torch.tensor(running)
        grid = OccupancyGrid.unchecked(state.logodds[ids], ref.resolution, ref.origin)
        decision = planner.decide_unchecked(grid, poses[ids].to(grid.logodds.dtype), ids)
        targets = decision.target
        for j in range(k):
            moving = ~decision.exhausted[:, j] & ~decision.waiting[:, j]
            go = ids[moving]
            if go.numel():
                step = (targets[moving, j, :2].double() - poses[go, j, :2].double()).norm(dim=1)
                path[go, j] += step
                poses[go, j] = targets[moving, j].to(poses.dtype)
                scan(j, poses[go, j], go)
        for t in running:
            log["seconds"][t].append(decision.seconds / len(running))
            for j in range(k):
                trajectories[t][j].append(poses[t, j].clone())
        record(running)
        still = []
        for r, t in enumerate(running):
            if float(state.entropy[t]) <= float(state.thresholds[t]):
                ending[t] = "entropy"
            elif bool(decision.done[r]):
                ending[t] = "exhausted"
            else:
                still.append(t)
        running = still
    for t in running:
        ending[t] = "max_steps"
    return [_result(t, k, seeds, trajectories, log, path, ending, state, worlds) for t in range(b)]


def _result(t, k, seeds, trajectories, log, path, ending, state, worlds) -> TeamResult:
    """Trial ``t``'s :class:`TeamResult` from the driver's records."""

    def series(name: str) -> torch.Tensor:
        return torch.tensor(log[name][t], dtype=torch.float64)

    return TeamResult(
        seed=int(seeds[t]), robots=k,
        trajectories=tuple(torch.stack(tr) for tr in trajectories[t]),
        entropy=series("entropy"), coverage=series("coverage"), robot_coverage=series("robot"),
        observed_sum=series("sum"), observed_union=series("union"),
        path_length=path[t].clone(), termination=ending[t],
        entropy_threshold=float(state.thresholds[t]), round_seconds=series("seconds"),
        belief=state.logodds[t].clone(), map_name=worlds[t].name,
    )  # fmt: skip


def team_starts(world: GridMap, k: int, seed: int, mode: str) -> torch.Tensor:
    """`k x 2` distinct free starts in one free component, drawn from ``seed``: robot 0 at a
    uniform free cell (``world.random_free_position(seed)``), the others uniform over the
    free cells of its component (``far``) or over those within :data:`NEAR_RADIUS` of it
    (``near``; a team leaving from one place).

    Raises:
        ConfigurationError: too few free cells for ``k`` starts, ``k < 1`` or an unknown
            ``mode`` (:data:`START_MODES`).
        InvalidValueError: ``seed`` is not an int seed.
    """
    check_positive_int("k", k, ConfigurationError)
    if mode not in START_MODES:
        raise ConfigurationError(f"mode must be one of {', '.join(START_MODES)}, got {mode!r}")
    check_seed("seed", seed)
    rng = np.random.default_rng(seed)
    first = world.random_free_position(seed=seed)
    labels = free_components(world)
    r0, c0 = (int(v) for v in world_to_cell(first, world.resolution, world.origin))
    same = labels == labels[r0, c0]
    if mode == "near":
        rows, cols = np.ogrid[: same.shape[0], : same.shape[1]]
        near = ((rows - r0) ** 2 + (cols - c0) ** 2) * world.resolution**2 <= NEAR_RADIUS**2
        same = same & near
    same[r0, c0] = False
    cells = np.argwhere(same)
    if len(cells) < k - 1:
        raise ConfigurationError(f"{world.name}: too few free cells for {k} {mode} starts")
    pick = cells[rng.choice(len(cells), size=k - 1, replace=False)] if k > 1 else cells[:0]
    out = [first.double()]
    for r, c in pick.tolist():
        out.append(torch.tensor([world.origin[0] + (c + 0.5) * world.resolution,
                                 world.origin[1] + (r + 0.5) * world.resolution],
                                dtype=torch.float64))  # fmt: skip
    return torch.stack(out).float()
