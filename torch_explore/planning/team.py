"""A team of robots sharing one belief per trial: coordinated decisions (issue 23).

``k`` robots explore one map with perfect communication: every robot's scans go into one
belief. A :class:`TeamPlanner` decides for all ``k`` robots of a batch of trials each round,
each robot with its own ActionHistory and Sobol seed stream (robot ``j`` of trial ``b`` is row
``b k + j`` of one :class:`~torch_explore.Planner`, seed ``seed + b k + j``; a team of one is
the Planner, bit for bit).

Coordination (:data:`COORDINATIONS`):

* ``independent``: each robot decides as if alone, on the shared belief (the floor that shows
  duplicated effort);
* ``sequential``: the robots decide in turn, in index order (robot 0 first). Robot ``j``'s
  candidates are valued on the belief after Algorithm 2's *predicted* scans of robots
  ``0 .. j-1`` at their chosen targets (:func:`~torch_explore.decision.information.
  integrate_predicted_scans`), so its MI is conditional on its teammates' choices: greedy
  maximisation of the team's joint MI, which is submodular, so within ``1 - 1/e`` of the best
  joint choice. One conditioning round per robot, batched over trials;
* ``frontier-assign``: the multi-robot frontier baseline. The frontiers of the shared belief
  (8-connected believed-free cells next to unknown ones, as the ``frontier`` strategy's) are
  assigned to robots by minimum total cost ``path distance - gain * size`` (metres;
  ``scipy.optimize.linear_sum_assignment``, the Hungarian method), replanned every round; each
  robot moves one ``action_radius`` of travel along its path. With ``discount=True``, Burgard
  et al. (T-RO 2005)'s coordination instead: robots take frontiers one at a time by lowest
  cost, and each assignment multiplies the gain of every frontier within sensor range of the
  taken goal by ``d / max_range`` (the chance it is not seen from there, ``d`` the goal
  distance). A robot with no reachable frontier is exhausted; one left without a frontier
  because there are fewer frontiers than robots waits. No ActionHistory is used (frontier
  robots do not backtrack); the strategy of ``ExplorationConfig`` is not consulted.

Whatever the coordination, robots never share a target cell and no target lies on a
teammate's current cell: robot ``j``'s action space leaves out its teammates' cells and the
targets of robots ``0 .. j-1``; a backtracking step or a waypoint into such a cell is not taken
(the robot waits this round). A robot with nothing left (exhausted) stays where it is while the
others continue; a team is done when every robot is exhausted (the drivers also stop at the
entropy threshold).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from torch_explore._checks import (
    check_batch_shape,
    check_finite,
    check_poses,
    check_positive_int,
    check_real,
)
from torch_explore.decision.information import integrate_predicted_scans
from torch_explore.exceptions import (
    ConfigurationError,
    InvalidDtypeError,
    InvalidShapeError,
    InvalidValueError,
)
from torch_explore.planning.config import ExplorationConfig
from torch_explore.planning.planner import Decision, Planner
from torch_explore.sensing.bounds import check_poses_in_map
from torch_explore.strategies.frontier import (
    frontier_cells,
    nearest_goals,
    travel_distances,
    waypoint,
)
from torch_explore.world.grid import OccupancyGrid, cell_to_world, world_to_cell

__all__ = [
    "COORDINATIONS",
    "TeamConfig",
    "TeamDecision",
    "TeamPlanner",
    "assign_frontiers",
    "discounted_assignment",
    "min_cost_assignment",
]

#: The coordinations a :class:`TeamConfig` accepts.
COORDINATIONS = ("independent", "sequential", "frontier-assign")


@dataclass(frozen=True)
class TeamConfig:
    """How a team decides.

    Args:
        robots: ``k``, the robots per trial (>= 1).
        coordination: one of :data:`COORDINATIONS`.
        discount: with ``frontier-assign``, Burgard et al.'s utility discount instead of the
            Hungarian assignment (see the module docstring).
        clearance: with ``frontier-assign``, metres a path keeps from believed obstacles (the
            ``frontier`` strategy's 0.1 m; the robot radius when wider).
        gain: with ``frontier-assign``, the weight of a frontier's size (explore_lite's 1).

    Raises:
        ConfigurationError: ``robots`` < 1 or an unknown coordination (named with the valid
            ones).
    """

    robots: int = 2
    coordination: str = "sequential"
    discount: bool = False
    clearance: float = 0.1
    gain: float = 1.0

    def __post_init__(self) -> None:
        check_positive_int("robots", self.robots, ConfigurationError)
        if self.coordination not in COORDINATIONS:
            raise ConfigurationError(
                f"coordination must be one of {', '.join(COORDINATIONS)}, got {self.coordination!r}"
            )
        if not isinstance(self.discount, bool):
            raise ConfigurationError(f"discount must be True or False, got {self.discount!r}")
        if self.discount and self.coordination != "frontier-assign":
            raise ConfigurationError("discount applies to coordination='frontier-assign' only")
        check_real("clearance", self.clearance, ConfigurationError, 0.0, unit="metres")
        check_real("gain", self.gain, ConfigurationError, 0.0)


@dataclass(frozen=True, eq=False)
class TeamDecision:
    """One round of decisions for the ``k`` robots of every trial of a batch.

    Attributes:
        target: `*B x k x 2` (`*B x k x 3` over headings) where each robot goes and senses.
        value: `*B x k` each robot's best value in bits (conditional on its predecessors'
            targets under ``sequential``; -inf where it had no candidate).
        informative: `*B x k` the target is a new action or waypoint.
        backtracked: `*B x k` the target is the robot's previous pose.
        waiting: `*B x k` the robot stays this round: its move (a waypoint or a step back)
            would have entered a teammate's cell or target.
        exhausted: `*B x k` nothing informative and no history left: the robot stays.
        done: `*B` every robot of the trial is exhausted.
        robots: the per-robot :class:`~torch_explore.Decision` of each robot ``j`` (each
            over the flattened trials, `prod(*B)`): its action space, samples, MI and values.
        seconds: the round's time.
    """

    target: torch.Tensor
    value: torch.Tensor
    informative: torch.Tensor
    backtracked: torch.Tensor
    waiting: torch.Tensor
    exhausted: torch.Tensor
    done: torch.Tensor
    robots: tuple[Decision, ...]
    seconds: float


class TeamPlanner:
    """Decisions for teams of ``k`` robots sharing one belief per trial.

    Args:
        config: the :class:`~torch_explore.ExplorationConfig` every robot uses (any strategy).
        team: a :class:`TeamConfig`, or ``k`` (sequential coordination).
        batch_shape: the trials' batch shape ``*B`` (``()``: one trial).
        seed: an int (robot ``j`` of flattened trial ``b`` gets ``seed + b k + j``) or one int
            per robot (``prod(*B) k``, trial-major).

    Raises:
        ConfigurationError: a bad configuration or team.
        InvalidValueError: seeds that do not match the robots.

    Example:
        >>> import torch, torch_explore as te
        >>> world = te.maze(seed=0)
        >>> team = te.TeamPlanner(te.ExplorationConfig(samples=10), 2)
        >>> poses = torch.tensor([[1.025, 0.725], [1.325, 0.725]])
        >>> scans = te.cast_rays(world.occupied, poses, te.RangeSensor(), 0.05)
        >>> belief = world.unknown_grid()
        >>> for p, r in zip(poses, scans):
        ...     belief = belief.integrate_scan(p, r, te.RangeSensor())
        >>> decision = team.decide(belief, poses)
        >>> decision.target.shape, bool(decision.informative.all())
        (torch.Size([2, 2]), True)
    """

    def __init__(
        self,
        config: ExplorationConfig | None = None,
        team: TeamConfig | int = 2,
        batch_shape: Sequence[int] | torch.Size = (),
        seed: int | Sequence[int] = 0,
    ) -> None:
        if isinstance(team, bool) or not isinstance(team, int | TeamConfig):
            raise ConfigurationError(f"team must be a TeamConfig or a robot count, got {team!r}")
        self.team = TeamConfig(robots=team) if isinstance(team, int) else team
        self.batch_shape = torch.Size(batch_shape)
        k = self.team.robots
        self.planner = Planner(config, (math.prod(self.batch_shape) * k,), seed)
        self.config = self.planner.config

    @property
    def robots(self) -> int:
        """``k``, the robots per trial."""
        return self.team.robots

    @property
    def seeds(self) -> list[int]:
        """Every robot's seed, trial-major (``b k + j``)."""
        return self.planner.seeds

    def history(self, trial: int, robot: int) -> torch.Tensor:
        """`K x 2` (or `K x 3`) robot ``robot``'s ActionHistory in flattened trial ``trial``."""
        return self.planner.history(trial * self.robots + robot)

    def reset(self, trials: Sequence[int] | None = None) -> None:
        """Forget the histories of every robot of ``trials`` (flattened; all by default)."""
        if trials is None:
            self.planner.reset()
            return
        k = self.robots
        self.planner.reset([t * k + j for t in trials for j in range(k)])

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The robots' histories, lengths, decision counts and seeds (the Planner's, rows
        trial-major ``b k + j``) and the team size."""
        return {**self.planner.state_dict(), "robots": torch.tensor(self.robots)}

    def load_state_dict(self, state: dict[str, torch.Tensor], grid: OccupancyGrid | None = None):
        """Restore a :meth:`state_dict` (checked whole first, as the Planner's).

        Raises:
            InvalidValueError: a state of another team size.
        """
        robots = state.get("robots") if isinstance(state, dict) else None
        if not isinstance(robots, torch.Tensor) or int(robots) != self.robots:
            raise InvalidValueError(
                f"the state is of a team of {robots if robots is None else int(robots)} "
                f"robots, this planner's has {self.robots}"
            )
        self.planner.load_state_dict({k: v for k, v in state.items() if k != "robots"}, grid)

    def _check(self, belief: OccupancyGrid, poses: torch.Tensor) -> None:
        if not isinstance(belief, OccupancyGrid):
            raise InvalidDtypeError(f"belief must be an OccupancyGrid, got {type(belief).__name__}")
        k = self.robots
        check_batch_shape("belief", belief.logodds, self.batch_shape, 2, "*B x H x W")
        check_poses("poses", poses, lead="*B x k")
        if poses.ndim != len(self.batch_shape) + 2 or poses.shape[-2] != k:
            raise InvalidShapeError(
                f"poses must be *B x k x 2 (or 3) with *B = {tuple(self.batch_shape)} and "
                f"k = {k} robots, got {tuple(poses.shape)}"
            )
        check_batch_shape("poses", poses, self.batch_shape, 2, "*B x k x 2 (or 3)")
        check_finite("poses", poses)
        w = belief.shape[1]
        flat = poses.reshape(-1, poses.shape[-1])
        check_poses_in_map("poses", flat, belief.shape, belief.resolution, belief.origin)
        if k == 1:  # no two robots to share a cell
            return
        rc = world_to_cell(flat[:, :2], belief.resolution, belief.origin).reshape(-1, k, 2)
        code = rc[..., 0] * w + rc[..., 1]
        same = code.unsqueeze(-1) == code.unsqueeze(-2)
        same &= ~torch.eye(k, dtype=torch.bool)
        if bool(same.any()):
            t, i, j = (int(v) for v in same.nonzero()[0])
            raise InvalidValueError(
                f"robots {i} and {j} of trial {t} stand in one cell {tuple(rc[t, i].tolist())}: "
                "a team's robots occupy distinct cells"
            )

    def decide(self, belief: OccupancyGrid, poses: torch.Tensor) -> TeamDecision:
        """Decide where every robot of every trial senses next, and record it in the robots'
        histories.

        Args:
            belief: the shared beliefs, `*B x H x W` (one per trial).
            poses: `*B x k x 2` the robots' positions (or `*B x k x 3` poses), in distinct cells.

        Returns:
            The :class:`TeamDecision`.

        Raises:
            InvalidDtypeError: ``belief`` is not an OccupancyGrid or ``poses`` not floating.
            InvalidShapeError: shapes that do not match the batch or ``k``.
            InvalidValueError: NaN or inf poses, or two robots of a trial in one cell.
            OutOfMapError: a pose outside the grid.
        """
        self._check(belief, poses)
        h, w = belief.shape
        g = OccupancyGrid.unchecked(belief.logodds.reshape(-1, h, w), belief.resolution,
                                    belief.origin)  # fmt: skip
        p = poses.reshape(g.logodds.shape[0], self.robots, -1).to(g.logodds.dtype)
        out = self.decide_unchecked(g, p)
        batch = self.batch_shape
        return TeamDecision(
            target=out.target.reshape(*batch, self.robots, -1),
            **{name: getattr(out, name).reshape(*batch, self.robots)
               for name in ("value", "informative", "backtracked", "waiting", "exhausted")},
            done=out.done.reshape(batch), robots=out.robots, seconds=out.seconds,
        )  # fmt: skip

    def decide_unchecked(
        self, g: OccupancyGrid, p: torch.Tensor, trials: torch.Tensor | None = None
    ) -> TeamDecision:
        """:meth:`decide` without the checks and reshapes (for validated drivers): beliefs
        `n x H x W` and poses `n x k x 2|3` (in the beliefs' dtype) of the flattened trials
        ``trials`` (`n` int64, distinct; default all)."""
        start = time.perf_counter()
        n, k = p.shape[0], self.robots
        h, w = g.shape
        rows = torch.arange(n)
        trials = rows if trials is None else trials
        if self.team.coordination == "frontier-assign":
            return self._assign(g, p, start)
        if k > 1:  # the robots' cells, and the targets of the robots so far
            cells = world_to_cell(p[..., :2], g.resolution, g.origin)  # n x k x 2
            taken = torch.zeros(n, h, w, dtype=torch.bool)
        cond = g
        decisions, targets = [], []
        for j in range(k):
            blocked = None
            if k > 1:  # teammates' cells and the targets chosen before j's
                blocked = taken.clone()
                for i in range(k):
                    if i != j:
                        blocked[rows, cells[:, i, 0], cells[:, i, 1]] = True
            d = self.planner.decide_unchecked(cond, p[:, j], trials * k + j, blocked, g)
            decisions.append(d)
            targets.append(d.target)
            if j < k - 1:
                tc = world_to_cell(d.target[:, :2], g.resolution, g.origin)
                taken[rows, tc[:, 0], tc[:, 1]] = True
                if self.team.coordination == "sequential":
                    cond = integrate_predicted_scans(cond, d.target, self.config.sensor)
        stack = lambda name: torch.stack([getattr(d, name) for d in decisions], dim=1)  # noqa: E731
        informative, back, exhausted = (
            stack("informative"),
            stack("backtracked"),
            stack("exhausted"),
        )
        return TeamDecision(
            target=torch.stack(targets, dim=1), value=stack("value"), informative=informative,
            backtracked=back, waiting=~informative & ~back & ~exhausted, exhausted=exhausted,
            done=exhausted.all(dim=1), robots=tuple(decisions),
            seconds=time.perf_counter() - start,
        )  # fmt: skip

    def _assign(self, g: OccupancyGrid, p: torch.Tensor, start: float) -> TeamDecision:
        """``frontier-assign``: frontiers to robots, one waypoint along each robot's path."""
        n, k = p.shape[0], self.robots
        res, origin = g.resolution, g.origin
        cells = world_to_cell(p[..., :2], res, origin).cpu().numpy()  # n x k x 2
        radius = self.config.robot_radius
        clearance = max(self.team.clearance, radius)
        step = self.config.action_radius
        target = p.clone()
        value = torch.full((n, k), -math.inf, dtype=torch.float64)
        informative = torch.zeros(n, k, dtype=torch.bool)
        exhausted = torch.zeros(n, k, dtype=torch.bool)
        for t in range(n):
            lo = g.logodds[t].detach().cpu().numpy()
            plan = assign_frontiers(lo, [tuple(int(v) for v in c) for c in cells[t]], res,
                                    clearance, self.team.gain, radius, step, self.team.discount,
                                    self.config.sensor.max_range)  # fmt: skip
            for j, (way, cost) in enumerate(plan):
                if way is None:
                    exhausted[t, j] = cost is None
                    continue
                target[t, j, :2] = cell_to_world(torch.tensor(way), res, origin, p.dtype)
                value[t, j], informative[t, j] = -cost, True
        return TeamDecision(
            target=target, value=value, informative=informative,
            backtracked=torch.zeros_like(informative),
            waiting=~informative & ~exhausted, exhausted=exhausted,
            done=exhausted.all(dim=1), robots=(), seconds=time.perf_counter() - start,
        )  # fmt: skip


def assign_frontiers(
    logodds,
    starts: list[tuple[int, int]],
    resolution: float,
    clearance: float,
    gain: float,
    footprint: float,
    step: float,
    discount: bool,
    max_range: float,
) -> list[tuple[tuple[int, int] | None, float | None]]:
    """Frontiers of one belief assigned to ``k`` robots (see the module docstring).

    Args:
        logodds: `H x W` the shared belief (numpy).
        starts: the robots' cells ``(row, col)``, distinct.
        resolution: metres per cell.
        clearance: metres a path keeps from believed obstacles.
        gain: the weight of a frontier's size.
        footprint: the robot's radius (its paths may leave through its own footprint).
        step: metres of travel to each waypoint.
        discount: Burgard et al.'s sequential discount instead of the Hungarian assignment.
        max_range: the sensor's range (the discount's reach), metres.

    Returns:
        Per robot ``(waypoint cell, cost)``; ``(None, None)`` when it reaches no frontier
        (exhausted), ``(None, inf)`` when it was left without one or its waypoint is a
        teammate's cell or target (it waits). Paths may pass teammates (they move).
    """
    import numpy as np
    from scipy import ndimage

    k = len(starts)
    frontier = frontier_cells(logodds)
    for c in starts:
        frontier[c] = False
    labels, count = ndimage.label(frontier, structure=np.ones((3, 3), dtype=bool))
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    searches, goal_of = [], []
    cost = np.full((k, count), np.inf)
    for j, c in enumerate(starts):  # teammates do not block paths; waypoints avoid them
        dist, search = travel_distances(logodds, c, resolution, clearance, footprint)
        searches.append(search)
        reach = frontier & np.isfinite(dist)
        goals, which = nearest_goals(labels, count, reach, dist)
        cost[j, which - 1] = dist.ravel()[goals] * resolution - gain * sizes[which] * resolution
        goal_of.append(dict(zip((which - 1).tolist(), goals.tolist(), strict=True)))
    reachable = np.isfinite(cost).any(axis=1)
    if discount:
        centres = np.array(ndimage.center_of_mass(frontier, labels, range(1, count + 1)))
        centres = centres.reshape(count, 2)
        chosen = discounted_assignment(cost, sizes, centres, reachable, resolution, gain,
                                       max_range)  # fmt: skip
    else:
        chosen = min_cost_assignment(cost)
    out: list[tuple[tuple[int, int] | None, float | None]] = []
    taken = set(starts)
    for j in range(k):
        f = chosen.get(j)
        if not reachable[j] or f is None:
            out.append((None, None if not reachable[j] else math.inf))
            continue
        goal = np.unravel_index(goal_of[j][f], logodds.shape)
        path = searches[j].traceback(goal)
        way = waypoint(path, resolution, step)
        if way in taken and way != starts[j]:
            out.append((None, math.inf))  # a teammate's cell or target: wait this round
            continue
        taken.add(way)
        out.append((way, float(cost[j, f])))
    return out


def min_cost_assignment(cost) -> dict[int, int]:
    """Robot -> frontier of least total cost (unreachable pairs never chosen)."""
    import numpy as np
    from scipy.optimize import linear_sum_assignment

    if cost.size == 0:
        return {}
    big = np.where(np.isfinite(cost), cost, 1e12)
    rows, cols = linear_sum_assignment(big)
    return {int(r): int(c) for r, c in zip(rows, cols, strict=True) if np.isfinite(cost[r, c])}


def discounted_assignment(cost, sizes, centres, reachable, resolution, gain, max_range):
    """Burgard et al.: robots take frontiers one at a time by lowest (discounted) cost; each
    taken frontier scales the gain of every frontier whose centre lies within sensor range of
    its centre by ``d / max_range``. ``cost`` is updated in place to the discounted costs of
    the pairs taken."""
    import numpy as np

    gains = sizes[1:].astype(np.float64) * resolution * gain
    dists = cost + gains  # the path distances, metres
    chosen: dict[int, int] = {}
    free = [j for j in range(cost.shape[0]) if reachable[j]]
    while free:
        util = dists[free] - gains
        if not np.isfinite(util).any():
            break
        r, f = np.unravel_index(int(np.argmin(np.where(np.isfinite(util), util, np.inf))),
                                util.shape)  # fmt: skip
        j = free.pop(int(r))
        chosen[j], cost[j, f] = int(f), util[r, f]
        d = np.hypot(*(centres - centres[f]).T) * resolution
        near = d < max_range
        gains[near] *= d[near] / max_range
    return chosen
