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
  ``0 .. j-1`` at their chosen targets (:func:`~torch_explore.information.
  integrate_predicted_scans`), so its MI is conditional on its teammates' choices: greedy
  maximisation of the team's joint MI, which is submodular, so within ``1 - 1/e`` of the best
  joint choice. One conditioning round per robot, batched over trials.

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

from torch_explore._checks import check_batch_shape, check_finite, check_poses, check_positive_int
from torch_explore.exceptions import (
    ConfigurationError,
    InvalidDtypeError,
    InvalidShapeError,
    InvalidValueError,
)
from torch_explore.information import integrate_predicted_scans
from torch_explore.planning.config import ExplorationConfig
from torch_explore.planning.planner import Decision, Planner
from torch_explore.sensing.bounds import check_poses_in_map
from torch_explore.world.grid import OccupancyGrid, world_to_cell

__all__ = ["COORDINATIONS", "TeamConfig", "TeamDecision", "TeamPlanner"]

#: The coordinations a :class:`TeamConfig` accepts.
COORDINATIONS = ("independent", "sequential")


@dataclass(frozen=True)
class TeamConfig:
    """How a team decides.

    Args:
        robots: ``k``, the robots per trial (>= 1).
        coordination: one of :data:`COORDINATIONS`.

    Raises:
        ConfigurationError: ``robots`` < 1 or an unknown coordination (named with the valid
            ones).
    """

    robots: int = 2
    coordination: str = "sequential"

    def __post_init__(self) -> None:
        check_positive_int("robots", self.robots, ConfigurationError)
        if self.coordination not in COORDINATIONS:
            raise ConfigurationError(
                f"coordination must be one of {', '.join(COORDINATIONS)}, got {self.coordination!r}"
            )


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
        cells = world_to_cell(p[..., :2], g.resolution, g.origin)  # n x k x 2
        here = torch.zeros(n, k, h, w, dtype=torch.bool)
        here[rows.view(-1, 1), torch.arange(k), cells[..., 0], cells[..., 1]] = True
        taken = torch.zeros(n, h, w, dtype=torch.bool)  # the targets of the robots so far
        cond = g
        decisions, targets = [], []
        for j in range(k):
            blocked = None
            if k > 1:  # teammates' cells and the targets chosen before j's
                blocked = taken | here[:, [i for i in range(k) if i != j]].any(dim=1)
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
