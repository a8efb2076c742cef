"""The decision step of Algorithm 1 as a part any robot or simulator can call.

``Planner.decide(belief, pose)`` answers "given this belief and this pose, where should the
robot sense next?" for a batch of robots at once:

1. ``C_action`` is built at each pose (:func:`~torch_explore.action_space`; the pose may lie
   anywhere in its cell) and ``samples`` scrambled Sobol actions are drawn from it, seeded by the
   robot's seed and its decision count (:func:`~torch_explore.planning.step_seed`); their MI is
   computed (Algorithm 2).
2. The configured strategy values its candidates (:mod:`torch_explore.strategies`).
3. If the best value exceeds ``info_threshold`` the robot is sent there and the target joins
   its ActionHistory; otherwise it is sent back to the previous pose of its history, which
   forgets the current one (backtracking); with no history left it is ``exhausted``. With
   ``ExplorationConfig(fallback="frontier")`` a robot with nothing informative nearby drives
   towards the best frontier instead (the hybrid most deployed systems use), and is exhausted
   when no frontier is reachable either.

The planner keeps each robot's ActionHistory as tensors (``state_dict`` / ``load_state_dict``
save and restore it, ``reset`` clears it). It assumes the robot reaches the target it was
given (the history records targets, as Algorithm 1 does); the next call's ``pose`` is wherever
the robot actually is. :func:`~torch_explore.run_trials` is a driver of planners against
ground-truth maps; a real robot's loop is ``examples/robot_loop.py``.

Example:
    >>> import torch, torch_explore as te
    >>> world = te.maze(seed=0)
    >>> sensor = te.RangeSensor()
    >>> pose = world.random_free_position(seed=0)
    >>> belief = world.unknown_grid()
    >>> planner = te.Planner(te.ExplorationConfig(strategy="gp"), seed=0)
    >>> for _ in range(3):
    ...     ranges = te.cast_rays(world.occupied, pose.view(1, 2), sensor, 0.05)[0]
    ...     belief = belief.integrate_scan(pose, ranges, sensor)
    ...     decision = planner.decide(belief, pose)
    ...     pose = decision.target
    >>> decision.target.shape, bool(decision.informative)
    (torch.Size([2]), True)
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
    check_instance,
    check_poses,
    shape_str,
)
from torch_explore.decision import (
    ActionSample,
    ActionSpace,
    action_space_unchecked,
    sample_actions,
    sampled_space_information,
    with_headings,
)
from torch_explore.decision.information import predict_information_unchecked
from torch_explore.exceptions import (
    ConfigurationError,
    InvalidDtypeError,
    InvalidShapeError,
    InvalidValueError,
)
from torch_explore.fused.decision import choose_best
from torch_explore.planning.config import FREE_THRESHOLD, ExplorationConfig, step_seed
from torch_explore.planning.history import ActionHistory
from torch_explore.sensing.bounds import check_poses_in_map
from torch_explore.strategies import DecisionProblem, StrategyValues
from torch_explore.world.grid import OccupancyGrid

__all__ = ["SEED_RANGE", "Decision", "Planner"]

#: The seeds a planner takes: those of a signed 64-bit integer (its ``state_dict`` holds them
#: as an int64 tensor).
SEED_RANGE = (-(2**63), 2**63)


@dataclass(frozen=True, eq=False)
class Decision:
    """One decision for every robot of a batch (``*B`` is the planner's batch shape).

    Attributes:
        target: `*B x 2` where to go and sense next, metres: the best action, the previous
            pose of the history when backtracking, or the pose itself when exhausted; `*B x 3`
            poses ``(x, y, theta)`` over headings (``ExplorationConfig.num_headings > 1``).
        value: `*B` the best candidate's value in bits (-inf where there was no candidate).
        informative: `*B` bool, the best value exceeds ``info_threshold`` (the ActionSet was
            not empty and the target is a new action).
        backtracked: `*B` bool, the target is the previous pose of the history.
        exhausted: `*B` bool, nothing informative and no history left: exploration is over.
        space: the action space ``C_action`` at the pose (`*B x A`).
        sample: the Sobol samples drawn from it (`*B x n`).
        sample_mi: `*B x n` their MI in bits (Algorithm 2; 0 where masked).
        values: the strategy's :class:`~torch_explore.strategies.StrategyValues` over its
            candidates (`*B x C`: the samples for ``da``, the action space for the others).
        mi_seconds: time of the action space, the sampling and the samples' MI (plus the
            strategy's for strategies whose values are exact MI, such as ``dense``).
        strategy_seconds: time of the strategy and the choice (0 for exact-MI strategies,
            whose time is MI time).
        seconds: the whole decision.
        info_threshold: the ActionSet's threshold in bits (the configuration's).
        frontier: `*B` bool, the target is a waypoint outside the action space: a frontier
            strategy's move, or ``fallback="frontier"``'s when nothing local was informative.
    """

    target: torch.Tensor
    value: torch.Tensor
    informative: torch.Tensor
    backtracked: torch.Tensor
    exhausted: torch.Tensor
    space: ActionSpace
    sample: ActionSample
    sample_mi: torch.Tensor
    values: StrategyValues
    mi_seconds: float
    strategy_seconds: float
    seconds: float
    info_threshold: float = 1.0
    frontier: torch.Tensor | None = None  # always set by the planner

    @property
    def action_values(self) -> torch.Tensor:
        """`*B x A` the strategy's values over the action space (-inf where an action is not
        a candidate: for ``da`` every action that was not sampled)."""
        v = self.values
        if v.index is None:
            return v.values
        a = self.space.mask.shape[-1]
        batch = v.values.shape[:-1]
        flat = v.values.reshape(-1, v.values.shape[-1])
        out = flat.new_full((flat.shape[0], a), -math.inf)
        if a and flat.shape[-1]:
            idx = v.index.reshape(flat.shape)
            inside = idx >= 0  # candidates outside the space (waypoints) have no slot
            vals = torch.where(inside, flat, -math.inf)
            out.scatter_reduce_(1, idx.clamp_min(0), vals, "amax")
        return out.reshape(*batch, a)

    @property
    def action_set(self) -> torch.Tensor:
        """`*B x A` bool, the ActionSet: actions whose value exceeds the threshold (sampled
        actions by their MI, predicted ones by their prediction)."""
        return self.action_values > self.info_threshold


def _reshape_space(space: ActionSpace, batch: torch.Size) -> ActionSpace:
    a, d = space.mask.shape[-1], space.positions.shape[-1]
    return ActionSpace(space.positions.reshape(*batch, a, d), space.cells.reshape(*batch, a, 2),
                       space.mask.reshape(*batch, a), space.robot.reshape(*batch, -1),
                       space.radius, space.headings)  # fmt: skip


def _reshape_sample(sample: ActionSample, batch: torch.Size) -> ActionSample:
    n, d = sample.mask.shape[-1], sample.positions.shape[-1]
    return ActionSample(
        sample.index.reshape(*batch, n), sample.positions.reshape(*batch, n, d),
        sample.mask.reshape(*batch, n), sample.exhausted.reshape(batch),
    )  # fmt: skip


class Planner:
    """Algorithm 1's decision step for a batch of robots, with their ActionHistories.

    Args:
        config: the :class:`~torch_explore.ExplorationConfig` (strategy, samples, threshold,
            action radius, sensor, beam model, hyperparameters).
        batch_shape: the robots' batch shape ``*B`` (``()``: one robot).
        seed: an int (robot ``i`` of the flattened batch gets ``seed + i``) or one int per
            robot; the same seeds give the same decisions, bit for bit.
        history_capacity: poses of history to allocate per robot at first (it grows as
            needed).

    Raises:
        ConfigurationError: a bad configuration.
        InvalidValueError: the number of seeds does not match the batch.
    """

    def __init__(
        self,
        config: ExplorationConfig | None = None,
        batch_shape: Sequence[int] | torch.Size = (),
        seed: int | Sequence[int] = 0,
        history_capacity: int = 64,
    ) -> None:
        self.config = config if config is not None else ExplorationConfig()
        check_instance("config", self.config, ExplorationConfig, ConfigurationError)
        self.batch_shape = torch.Size(batch_shape)
        n = math.prod(self.batch_shape)
        if isinstance(seed, bool) or not isinstance(seed, int | Sequence | torch.Tensor):
            raise InvalidValueError(f"seed must be an int or one int per robot, got {seed!r}")
        if isinstance(seed, torch.Tensor):
            seed = seed.tolist()
        seeds = [int(seed) + i for i in range(n)] if isinstance(seed, int) else list(seed)
        if (
            len(seeds) != n
            or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds)
            or not all(SEED_RANGE[0] <= s < SEED_RANGE[1] for s in seeds)
        ):
            raise InvalidValueError(
                f"seed must be an int or {n} ints in [-2^63, 2^63) (one per robot of batch shape "
                f"{shape_str(self.batch_shape)}), got {seed!r}"
            )
        self.seeds = seeds
        self.strategy = self.config.strategy_instance()
        self._backtracks = bool(getattr(self.strategy, "backtracks", True))
        #: the strategy's values are exact MI (``Strategy.exact``): its time counts as MI time
        #: and no surrogate error applies
        self.exact = bool(getattr(self.strategy, "exact", False))
        self._fallback = None
        if self.config.fallback == "frontier":
            from torch_explore.strategies.frontier import FrontierStrategy

            self._fallback = FrontierStrategy()
        self.hyperparameters = self.config.resolved_hyperparameters()
        #: the robots' :class:`~torch_explore.planning.ActionHistory` (rows: flattened robots)
        self.action_history = ActionHistory(n, self.config.pose_dims, history_capacity)
        self._steps = torch.zeros(n, dtype=torch.long)
        #: ((map geometry, history version), robots whose histories were checked to lie in
        #: that map): :meth:`decide` checks a history once per map and change from outside
        self._fits: tuple = (None, set())

    @property
    def num_robots(self) -> int:
        """The number of robots (``prod(*B)``)."""
        return len(self.seeds)

    # ------------------------------------------------------------------ state
    def history(self, robot: int = 0) -> torch.Tensor:
        """`K x 2` the ActionHistory of robot ``robot`` (flattened index), oldest first (`K x 3`
        poses over headings).

        Raises:
            InvalidValueError: ``robot`` is not an index of the Planner's robots.
        """
        n = math.prod(self.batch_shape)
        if isinstance(robot, bool) or not isinstance(robot, int) or not 0 <= robot < n:
            raise InvalidValueError(
                f"robot must be a robot index in [0, {n}) (flattened batch), got {robot!r}"
            )
        return self.action_history.of(robot)

    @property
    def decisions(self) -> torch.Tensor:
        """`*B` int64, decisions made per robot since its last reset."""
        return self._steps.reshape(self.batch_shape).clone()

    def reset(self, robots: torch.Tensor | Sequence[int] | None = None) -> None:
        """Forget the histories and decision counts of ``robots`` (flattened indices; all by
        default): their next decision starts a new exploration."""
        idx = slice(None) if robots is None else self._robot_indices(robots)
        self.action_history.clear(idx)
        self._steps[idx] = 0

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The planner's state as tensors: ``history`` `n x L x 2`, ``length`` `n`, ``steps``
        `n`, ``seeds`` `n` (``n`` robots)."""
        return {**self.action_history.state_dict(), "steps": self._steps.clone(),
                "seeds": torch.tensor(self.seeds, dtype=torch.long)}  # fmt: skip

    def load_state_dict(
        self, state: dict[str, torch.Tensor], grid: OccupancyGrid | None = None
    ) -> None:
        """Restore a :meth:`state_dict` (of a planner with the same number of robots).

        Everything is checked before anything is changed: the tensors' shapes and dtypes
        (floating history, integer lengths, counts and seeds), a finite history, lengths in
        ``[0, L]``, counts >= 0, seeds in ``[-2^63, 2^63)``, and, with ``grid``, every pose of
        every history inside the grid.

        Args:
            state: what :meth:`state_dict` returned.
            grid: a belief (or ground truth) of the map the robots explore, to check the
                histories against (optional).

        Raises:
            InvalidShapeError: the state does not fit this planner.
            InvalidDtypeError: a value is not a tensor of the expected dtype.
            InvalidValueError: a missing key, a NaN or inf pose, or a length, count or seed
                out of range.
            OutOfMapError: with ``grid``, a history pose outside it.
        """
        n = self.num_robots
        if not isinstance(state, dict):
            raise InvalidDtypeError(f"state must be a dict of tensors, got {type(state).__name__}")
        try:
            hist, length = state["history"], state["length"]
            steps, seeds = state["steps"], state["seeds"]
        except KeyError as err:
            raise InvalidValueError(f"state is missing {err}") from None
        for name, value, kind in (("history", hist, "float"), ("length", length, "int"),
                                  ("steps", steps, "int"), ("seeds", seeds, "int")):  # fmt: skip
            if not isinstance(value, torch.Tensor):
                raise InvalidDtypeError(
                    f"state[{name!r}] must be a torch.Tensor, got {type(value).__name__}"
                )
            ok = value.is_floating_point() if kind == "float" else (
                not value.is_floating_point() and not value.is_complex()
                and value.dtype != torch.bool)  # fmt: skip
            if not ok:
                want = "a floating" if kind == "float" else "an integer"
                raise InvalidDtypeError(
                    f"state[{name!r}] must have {want} dtype, got {value.dtype}"
                )
        if (
            hist.ndim != 3
            or hist.shape[0] != n
            or hist.shape[2] != self.config.pose_dims
            or length.shape != (n,)
            or steps.shape != (n,)
            or seeds.shape != (n,)
        ):
            raise InvalidShapeError(
                f"state must hold history n x L x {self.config.pose_dims}, length, steps and seeds "
                f"of n = {n} robots, "
                f"got history {shape_str(hist.shape)}, length {shape_str(length.shape)}"
            )
        check_finite("state['history']", hist)
        if bool((steps < 0).any()):
            raise InvalidValueError(f"state['steps'] must be >= 0, got {steps.tolist()}")
        if bool(((seeds < SEED_RANGE[0]) | (seeds > SEED_RANGE[1] - 1)).any()):
            raise InvalidValueError("state['seeds'] must lie in [-2^63, 2^63)")
        if bool((length > hist.shape[1]).any()) or bool((length < 0).any()):
            raise InvalidValueError("state length must lie in [0, L]")
        if grid is not None:
            used = torch.arange(hist.shape[1]).unsqueeze(0) < length.unsqueeze(1)  # n x L
            check_poses_in_map("state['history']", hist[used][:, :2].to(torch.float64),
                               grid.shape, grid.resolution, grid.origin)  # fmt: skip
        self.action_history.load_state_dict({"history": hist, "length": length})
        self._steps = steps.clone().long()
        self.seeds = [int(s) for s in seeds.tolist()]

    def _robot_indices(self, robots: object) -> torch.Tensor:
        """`k` int64 distinct flattened robot indices, checked."""
        try:
            idx = torch.as_tensor(robots)
        except (TypeError, ValueError, RuntimeError):
            idx = None
        if idx is not None and idx.numel() == 0:
            return torch.zeros(0, dtype=torch.long)
        if idx is None or idx.is_floating_point() or idx.dtype == torch.bool or idx.ndim > 1:
            raise InvalidValueError(
                f"robots must be a sequence of robot indices (ints), got {robots!r}"
            )
        idx = idx.reshape(-1).long()
        if idx.numel() and (int(idx.min()) < 0 or int(idx.max()) >= self.num_robots):
            raise InvalidValueError(
                f"robots must be indices in [0, {self.num_robots}), got {idx.tolist()}"
            )
        if idx.unique().numel() != idx.numel():
            raise InvalidValueError(f"robots must be distinct, got {idx.tolist()}")
        return idx

    # ------------------------------------------------------------------ deciding
    def decide(
        self,
        belief: OccupancyGrid,
        pose: torch.Tensor,
        robots: torch.Tensor | Sequence[int] | None = None,
    ) -> Decision:
        """Decide where each robot senses next, and record it in its history.

        Args:
            belief: the robots' beliefs, `*B x H x W` log-odds (an
                :class:`~torch_explore.OccupancyGrid`; see ``OccupancyGrid.from_ros``).
            pose: `*B x 2` the robots' positions in metres, anywhere in a cell of the grid.
            robots: decide only for these robots (`n` flattened indices; ``belief`` and
                ``pose`` then hold those `n` robots, `n x H x W` and `n x 2`). Default: all.

        Returns:
            The :class:`Decision`.

        Raises:
            InvalidDtypeError: ``belief`` is not an OccupancyGrid or ``pose`` not floating.
            InvalidShapeError: shapes do not match the planner's batch (or ``robots``).
            InvalidValueError: NaN or inf in the pose, or bad robot indices.
            OutOfMapError: a pose lies outside the grid.
        """
        if not isinstance(belief, OccupancyGrid):
            raise InvalidDtypeError(f"belief must be an OccupancyGrid, got {type(belief).__name__}")
        if robots is None:
            batch = self.batch_shape
            idx = torch.arange(self.num_robots)
        else:
            idx = self._robot_indices(robots)
            if idx.numel() == 0:
                raise InvalidValueError("robots must name at least one robot, got none")
            batch = torch.Size((idx.numel(),))
        check_batch_shape("belief", belief.logodds, batch, 2, "*B x H x W")
        check_poses("pose", pose, lead="*B")
        check_batch_shape("pose", pose, batch, 1, "*B x 2 (or 3)")
        check_finite("pose", pose)
        check_poses_in_map("pose", pose, belief.shape, belief.resolution, belief.origin)
        history = self.action_history
        geometry = (belief.shape, belief.resolution, tuple(belief.origin))
        fits = self._fits[1] if self._fits[0] == (geometry, history.version) else set()
        todo = [i for i in idx.tolist() if i not in fits]
        if todo and history.poses is not None and history.poses.shape[1]:
            # a restored history must fit this map (checked once per robot and map: the
            # planner's own moves stay in it)
            rows = torch.tensor(todo, dtype=torch.long)
            hl = history.length[rows]
            used = torch.arange(history.poses.shape[1]).unsqueeze(0) < hl.unsqueeze(1)
            check_poses_in_map("the ActionHistory (a restored state of another map?)",
                               history.poses[rows][used][:, :2], belief.shape, belief.resolution,
                               belief.origin)  # fmt: skip
        h, w = belief.shape
        flat = OccupancyGrid.unchecked(belief.logodds.reshape(-1, h, w), belief.resolution,
                                     belief.origin)  # fmt: skip
        p = pose.reshape(-1, pose.shape[-1]).to(belief.logodds.dtype)
        d = self.decide_unchecked(flat, p, idx)
        self._fits = ((geometry, history.version), fits | set(todo))
        if batch == torch.Size((len(idx),)):  # already flat: the Decision as it is
            return d
        return Decision(
            target=d.target.reshape(*batch, -1), value=d.value.reshape(batch),
            informative=d.informative.reshape(batch), backtracked=d.backtracked.reshape(batch),
            exhausted=d.exhausted.reshape(batch), space=_reshape_space(d.space, batch),
            sample=_reshape_sample(d.sample, batch),
            sample_mi=d.sample_mi.reshape(*batch, -1),
            values=StrategyValues(
                d.values.values.reshape(*batch, -1),
                d.values.positions.reshape(*batch, -1, d.values.positions.shape[-1]),
                None if d.values.index is None else d.values.index.reshape(*batch, -1),
                None if d.values.informative is None else d.values.informative.reshape(batch),
            ),
            mi_seconds=d.mi_seconds, strategy_seconds=d.strategy_seconds, seconds=d.seconds,
            info_threshold=self.config.info_threshold,
            frontier=d.frontier.reshape(batch),
        )  # fmt: skip

    def decide_unchecked(
        self,
        g: OccupancyGrid,
        p: torch.Tensor,
        act: torch.Tensor,
        blocked: torch.Tensor | None = None,
        known: OccupancyGrid | None = None,
    ) -> Decision:
        """:meth:`decide` without the checks and reshapes, for drivers that validated their
        inputs (the lockstep simulation, the environments' policy, the team planner).

        Args:
            g: flattened beliefs `n x H x W` of robots ``act``.
            p: `n x 2` (or `n x 3`) poses inside the grid, in the beliefs' dtype.
            act: `n` int64 flattened indices of the robots deciding (distinct).
            blocked: `n x H x W` bool, cells no target may lie in (a team's: its teammates'
                cells and targets), or None. Blocked cells leave the action space (and so
                the samples); a waypoint or a backtracking target in a blocked cell is not
                taken: the robot waits where it is this time (not informative, not
                backtracked, not exhausted; its history unchanged).
            known: the beliefs the action space is built on (believed-free, visible cells),
                when ``g`` is a belief to value the actions on that holds more than is known
                (a team's, with its teammates' predicted scans); default ``g``.

        Returns:
            The flattened :class:`Decision` (`n`).
        """
        config = self.config
        sensor = config.sensor
        t_start = time.perf_counter()
        headings = config.num_headings
        if headings > 1 and p.shape[-1] == 2:  # positions of a robot with poses: heading 0
            p = torch.cat((p, p.new_zeros(p.shape[0], 1)), dim=1)
        elif headings == 1:
            p = p[:, :2]
        history = self.action_history
        # nothing is changed until every stage has run: a failure leaves the planner as it was
        steps = self._steps[act] + 1
        # --- MI of the Sobol samples (Algorithm 2)
        t0 = time.perf_counter()
        base = g if known is None else known
        seeds = [step_seed(self.seeds[i], s) for i, s in zip(act.tolist(), steps.tolist(),
                                                             strict=True)]  # fmt: skip
        if headings == 1 and config.robot_radius == 0:
            # the space, its sample and their MI in one call where it can (the same values)
            space, sample, mi_s = sampled_space_information(
                g, p, sensor, config.action_radius, FREE_THRESHOLD, config.samples, seeds,
                config.model, known, blocked,
            )  # fmt: skip
        else:
            space = action_space_unchecked(base, p[:, :2], sensor, config.action_radius,
                                           FREE_THRESHOLD, config.robot_radius)  # fmt: skip
            if headings > 1:  # each cell with each heading (rotating in place included)
                space = with_headings(space, headings, p, base)
            if blocked is not None:
                space = space.without_cells(blocked)
            sample = sample_actions(space, config.samples, seeds)
            mi_s = predict_information_unchecked(g, sample.positions, sensor, config.model)
            mi_s = torch.where(sample.mask, mi_s, torch.zeros_like(mi_s))
        t_mi = time.perf_counter() - t0
        # --- the strategy and the choice
        t0 = time.perf_counter()
        problem = DecisionProblem(g, p, space, sample, mi_s, sensor, config.model,
                                  self.hyperparameters, config.info_threshold,
                                  tuple(seeds), config.robot_radius)  # fmt: skip
        values = self.strategy(problem)
        v, positions = values.values, values.positions
        chosen = None
        if v.shape[-1] and values.informative is None:  # the choice in one kernel on CPU
            chosen = choose_best(v, positions, values.index, config.info_threshold)
        if chosen is not None:
            best, target, ok, frontier = chosen
        else:
            if v.shape[-1] == 0:
                best = torch.full(v.shape[:-1], -math.inf, dtype=v.dtype, device=v.device)
                target = positions.new_zeros((*v.shape[:-1], positions.shape[-1]))
            else:
                best, j = v.max(dim=-1)
                at = j.view(-1, 1, 1).expand(-1, 1, positions.shape[-1])
                target = torch.gather(positions, 1, at).squeeze(1)
            ok = best > config.info_threshold if values.informative is None else values.informative
            if values.index is not None and v.shape[-1]:  # a waypoint outside the action space
                frontier = ok & (torch.gather(values.index, 1, j.view(-1, 1)).squeeze(1) < 0)
            else:
                frontier = torch.zeros_like(ok)
        if target.shape[-1] < p.shape[-1]:  # a waypoint (x, y): keep the heading
            target = torch.cat((target, p[:, 2:].to(target.dtype)), dim=1)
        if self._fallback is not None and bool((~ok).any()):  # drive to the best frontier
            idx = torch.nonzero(~ok).squeeze(1)
            sub = DecisionProblem(
                OccupancyGrid.unchecked(g.logodds[idx], g.resolution, g.origin), p[idx],
                space.select(idx), sample.select(idx), mi_s[idx], sensor, config.model,
                self.hyperparameters, config.info_threshold, tuple(seeds[i] for i in idx.tolist()),
                config.robot_radius,
            )  # fmt: skip
            way = self._fallback(sub)
            go = way.informative
            frontier[idx[go]] = True
            target[idx[go], :2] = way.positions[go, 0, :2].to(target.dtype)
            target[idx[go], 2:] = p[idx[go], 2:].to(target.dtype)  # a waypoint keeps the heading
            best[idx[go]] = way.values[go, 0].to(best.dtype)
            ok = ok | frontier
        t_strategy = time.perf_counter() - t0
        if self.exact:
            t_mi, t_strategy = t_mi + t_strategy, 0.0
        # --- backtracking on the history, the move and its record (a team's blocked cells:
        # a target or a step back onto a teammate's cell is not taken, the robot waits)
        new, moved, back, stuck = history.move(act, p, target, ok, self._backtracks,
                                                 blocked, g)  # fmt: skip
        if blocked is not None:
            frontier = frontier & moved  # (a frontier waypoint is a target: ok)
        self._steps[act] = steps
        return Decision(new, best, moved, back, stuck, space, sample, mi_s, values, t_mi,
                        t_strategy, time.perf_counter() - t_start, config.info_threshold,
                        frontier)  # fmt: skip
