"""The library's strategies as policies on the environments.

:class:`PlannerPolicy` drives a :class:`~torch_explore.Planner` (any strategy: DA, GP, SVR,
the baselines) from an environment's underlying state (the whole belief and the pose, which
the strategies need; the frontier search reads the whole map) and returns the environment's
action: the offset to the planner's target. The environment snaps it back onto that very
target, so an episode retraces :func:`~torch_explore.run_trial` from the same start with the
same seed, step for step and bit for bit (tested), and an RL policy can be compared with the
paper's strategies on the same seeds and maps. :func:`evaluate_planner` runs one episode per
seed, in lockstep on a vector environment.

Example:
    >>> import gymnasium as gym
    >>> import torch_explore as te
    >>> from torch_explore.envs import evaluate_planner
    >>> env = gym.make("torch_explore/Maze-v0", max_steps=5)
    >>> episodes = evaluate_planner(env, te.ExplorationConfig(strategy="gp"), seeds=[0, 1])
    >>> [e.length for e in episodes], all(e.episode_return > 0 for e in episodes)
    ([5, 5], True)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch

from torch_explore.envs.exploration import ExplorationEnv
from torch_explore.envs.vector import ExplorationVectorEnv
from torch_explore.exceptions import ConfigurationError, InvalidValueError
from torch_explore.planning.config import ExplorationConfig
from torch_explore.planning.planner import Planner
from torch_explore.world.grid import OccupancyGrid

__all__ = ["Episode", "PlannerPolicy", "evaluate_planner"]


def _base(env: object) -> ExplorationEnv | ExplorationVectorEnv:
    base = getattr(env, "unwrapped", env)
    if not isinstance(base, ExplorationEnv | ExplorationVectorEnv):
        raise ConfigurationError(
            "the environment must be a torch_explore ExplorationEnv or ExplorationVectorEnv "
            f"(possibly wrapped), got {type(base).__name__}"
        )
    return base


class PlannerPolicy:
    """A :class:`~torch_explore.Planner` as a policy: ``policy(env)`` is the next action.

    Args:
        config: the planner's configuration (strategy, samples, threshold, ...); its sensor,
            action radius and beam model should be the environment's (checked at the first
            call).
        seed: the planner's seed: an int (robot ``i`` of a vector environment gets
            ``seed + i``) or one per environment, as :class:`~torch_explore.Planner`'s.

    The planner is built at the first call for the environment's number of robots; a robot
    whose episode restarted (a reset, or a vector environment's autoreset) starts a new
    ActionHistory. After each call, :attr:`exhausted` says which robots' planners had
    nothing informative and no history left: Algorithm 1 stops there, and the action given
    is 0 (the environment then goes to the legal target nearest the pose), and
    :attr:`last_decision` holds the planner's :class:`~torch_explore.Decision` of that call.
    """

    def __init__(self, config: ExplorationConfig | None = None,
                 seed: int | Sequence[int] = 0) -> None:  # fmt: skip
        self.config = config if config is not None else ExplorationConfig()
        self.seed = seed
        self.planner: Planner | None = None
        self.exhausted = np.zeros(0, dtype=bool)
        self.last_decision = None
        self._episode: torch.Tensor | None = None

    def _setup(self, base: ExplorationEnv | ExplorationVectorEnv) -> None:
        env_cfg = base.config
        for name in ("sensor", "action_radius", "model"):
            if getattr(env_cfg, name) != getattr(self.config, name):
                raise ConfigurationError(
                    f"the policy's {name} ({getattr(self.config, name)!r}) differs from the "
                    f"environment's ({getattr(env_cfg, name)!r})"
                )
        if self.config.num_headings > 1:
            raise ConfigurationError(
                "the environments act over positions (x, y): give the policy's config "
                f"headings=1 (it has {self.config.num_headings})"
            )
        n = base.episodes.n
        self.planner = Planner(self.config, (n,), self.seed)
        self._episode = base.episodes.episode.clone()
        self.exhausted = np.zeros(n, dtype=bool)

    def __call__(self, env: gym.Env | gym.vector.VectorEnv) -> np.ndarray:
        """The action for the environment's current state.

        Returns:
            `2` float32 offset (a single environment) or `num_envs x 2` (a vector one; 0 for
            environments about to be autoreset, whose action is ignored).
        """
        base = _base(env)
        if self.planner is None:
            self._setup(base)
        eps = base.episodes
        if self.planner.num_robots != eps.n:
            raise ConfigurationError(
                f"this policy drives {self.planner.num_robots} robots, the environment has {eps.n}"
            )
        fresh = torch.nonzero(eps.episode != self._episode).squeeze(1)
        if fresh.numel():
            self.planner.reset(fresh)
            self._episode = eps.episode.clone()
        skip = getattr(base, "pending_reset", np.zeros(eps.n, dtype=bool))
        robots = torch.from_numpy(np.nonzero(~skip)[0])
        offsets = torch.zeros(eps.n, 2, dtype=torch.float32)
        self.exhausted = np.zeros(eps.n, dtype=bool)
        if robots.numel():
            st = eps.state
            with torch.inference_mode():
                g = OccupancyGrid.unchecked(st.logodds[robots], st.resolution, st.origin)
                pose = st.pose[robots]
                dec = self.planner.decide_unchecked(g, pose, robots)
                offsets[robots] = torch.where(dec.exhausted.unsqueeze(1), 0.0, dec.target - pose)
            self.exhausted[robots.numpy()] = dec.exhausted.numpy()
            self.last_decision = dec
        out = offsets.numpy()
        return out[0] if isinstance(base, ExplorationEnv) else out


@dataclass(frozen=True)
class Episode:
    """One episode of a policy.

    Attributes:
        seed: the reset seed.
        episode_return: the sum of rewards.
        length: steps taken.
        termination: ``"entropy"`` (threshold reached), ``"exhausted"`` (the planner had
            nothing left, or the robot no legal target), ``"max_steps"`` (truncated).
        coverage: the final coverage.
        path_length: metres travelled.
        entropy: the final map entropy, bits.
        trajectory: ``(x, y)`` of the start and of every target.
        rewards: the reward of every step.

    An undiscounted return of an episode that reaches the entropy threshold is about the
    threshold's drop whatever the strategy (the map's information is the same); the lengths,
    and :meth:`discounted_return`, tell strategies apart.
    """

    seed: int
    episode_return: float
    length: int
    termination: str
    coverage: float
    path_length: float
    entropy: float
    trajectory: tuple[tuple[float, float], ...]
    rewards: tuple[float, ...] = ()

    def discounted_return(self, gamma: float) -> float:
        """``sum_t gamma^t r_t`` over the episode's rewards."""
        return float(sum(r * gamma**t for t, r in enumerate(self.rewards)))


def evaluate_planner(
    env: gym.Env | gym.vector.VectorEnv,
    config: ExplorationConfig | None = None,
    seeds: Sequence[int] = (0,),
    planner_seeds: Sequence[int] | None = None,
) -> list[Episode]:
    """Run a strategy for one episode per seed and return the episodes.

    On a single environment the episodes run one after the other; on an
    :class:`ExplorationVectorEnv` with ``num_envs == len(seeds)`` they run in lockstep. An
    episode ends at termination, truncation, or when the planner is exhausted (where
    :func:`~torch_explore.run_trial` stops too).

    Args:
        env: an :class:`ExplorationEnv` or :class:`ExplorationVectorEnv` (possibly wrapped).
        config: the strategy's configuration (default ``ExplorationConfig()``, GP 10).
        seeds: the environment's reset seeds, one per episode.
        planner_seeds: the planner's seed for each episode (default ``seeds``: episode ``s``
            then retraces ``run_trial(world, start, config, seed=s)``).

    Raises:
        InvalidValueError: seeds and planner seeds of different lengths, or a vector
            environment with ``num_envs != len(seeds)``.
    """
    seeds = [int(s) for s in seeds]
    p_seeds = seeds if planner_seeds is None else [int(s) for s in planner_seeds]
    if len(p_seeds) != len(seeds) or not seeds:
        raise InvalidValueError(
            f"seeds and planner_seeds must be equally long and not empty, got {len(seeds)} "
            f"and {len(p_seeds)}"
        )
    base = _base(env)
    if isinstance(base, ExplorationEnv):
        return [_run(env, base, config, [s], [p])[0] for s, p in zip(seeds, p_seeds, strict=True)]
    if base.num_envs != len(seeds):
        raise InvalidValueError(
            f"a vector environment of {base.num_envs} runs {base.num_envs} seeds, got {len(seeds)}"
        )
    return _run(env, base, config, seeds, p_seeds)


def _run(env, base, config, seeds: list[int], p_seeds: list[int]) -> list[Episode]:
    n = len(seeds)
    policy = PlannerPolicy(config, p_seeds)
    single = isinstance(base, ExplorationEnv)
    env.reset(seed=seeds[0] if single else seeds)
    eps = base.episodes
    rewards: list[list[float]] = [[] for _ in range(n)]
    ended: dict[int, Episode] = {}

    def _end(i: int, why: str) -> None:  # record episode i now (an autoreset may follow)
        st = eps.state
        ended[i] = Episode(
            seed=seeds[i], episode_return=float(sum(rewards[i])), length=int(eps.steps[i]),
            termination=why, coverage=float(st.coverage(torch.tensor([i]))[0]),
            path_length=float(st.path[i]), entropy=float(st.entropy[i]),
            trajectory=tuple(eps.trajectory[i]), rewards=tuple(rewards[i]),
        )  # fmt: skip

    for i in np.nonzero(eps.done_at_start(torch.arange(n)).numpy())[0]:
        _end(int(i), "entropy")
    while len(ended) < n:
        action = policy(env)
        for i in np.nonzero(policy.exhausted)[0]:
            if int(i) not in ended:
                _end(int(i), "exhausted")
        if len(ended) == n:
            break
        _, reward, term, trunc, info = env.step(action)
        reward, term, trunc = np.atleast_1d(reward), np.atleast_1d(term), np.atleast_1d(trunc)
        moved = np.atleast_1d(info["moved"])
        for i in range(n):
            if i in ended:
                continue
            rewards[i].append(float(reward[i]))
            if term[i] or trunc[i]:
                _end(i, "max_steps" if trunc[i] else ("entropy" if moved[i] else "exhausted"))
    return [ended[i] for i in range(n)]
