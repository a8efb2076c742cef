"""``ExplorationVectorEnv``: ``num_envs`` exploration environments stepped as one tensor program.

The sub-environments are :class:`~torch_explore.envs.ExplorationEnv`'s MDP on one map; the
batch is the lockstep engine's (one action space, one MapUpdate and one crop gather for every
environment at once), so a step of 16 costs a few single steps (``benchmarks/bench_envs.py``).
It behaves as ``gymnasium.vector.SyncVectorEnv`` over ``num_envs`` single environments with
the same arguments, bit for bit (tested): seeds ``seed + i`` (or a list), next-step autoreset
(``metadata["autoreset_mode"]``: the step after an episode ends resets that environment,
ignores its action and returns reward 0), ``options["reset_mask"]``, infos as arrays with
``_key`` masks.

Example:
    >>> import gymnasium as gym
    >>> import torch_explore
    >>> envs = gym.make_vec("torch_explore/Maze-v0", num_envs=4)
    >>> obs, info = envs.reset(seed=0)
    >>> obs["belief"].shape
    (4, 2, 64, 64)
    >>> obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    >>> reward.shape, info["coverage"].shape
    ((4,), (4,))
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from torch_explore.envs.exploration import (
    CROP_CELLS,
    REWARD_SCALE,
    action_space,
    check_offsets,
    infos,
    observation_space,
    setup,
)
from torch_explore.exceptions import ConfigurationError, InvalidShapeError, InvalidValueError
from torch_explore.planning.config import ExplorationConfig
from torch_explore.world.maps import GridMap

__all__ = ["ExplorationVectorEnv"]


class ExplorationVectorEnv(VectorEnv):
    """``num_envs`` robots exploring copies of one map, in lockstep.

    Args:
        num_envs: the number of environments.
        world, config, map_seed, crop_cells, reward_scale, max_steps, render_mode: as
            :class:`~torch_explore.envs.ExplorationEnv`'s.

    Raises:
        ConfigurationError: as :class:`ExplorationEnv`, or ``num_envs < 1``.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": 10,
    }

    def __init__(
        self,
        num_envs: int = 16,
        world: GridMap | str | Path = "maze",
        config: ExplorationConfig | None = None,
        *,
        map_seed: int = 0,
        crop_cells: int = CROP_CELLS,
        reward_scale: float = REWARD_SCALE,
        max_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        setup(self, num_envs, world, config, map_seed, crop_cells, reward_scale, max_steps,
              render_mode)  # fmt: skip
        self.num_envs = num_envs
        self.single_observation_space = observation_space(self.episodes)
        self.single_action_space = action_space(self.config)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._started = False

    @property
    def belief(self) -> torch.Tensor:
        """`num_envs x H x W` the current beliefs, log-odds (a view of the engine's state)."""
        return self.episodes.state.logodds

    @property
    def pose(self) -> torch.Tensor:
        """`num_envs x 2` the robots' positions in metres."""
        return self.episodes.state.pose

    @property
    def pending_reset(self) -> np.ndarray:
        """`num_envs` bool: the environments the next step resets (their episode ended)."""
        return self._autoreset.copy()

    def _rng(self, i: int, seed: int | None) -> np.random.Generator:
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
        return self._rngs[i]

    def _obs(self) -> dict[str, np.ndarray]:
        crops = self.episodes.crops(torch.arange(self.num_envs)).numpy()
        return {"belief": crops, "pose": self.pose.numpy().copy()}

    def _restart(self, ids: list[int], seeds: list[int | None], options: dict) -> None:
        if options.get("start") is not None:
            start = options["start"]
            if np.ndim(start) == 2:  # one start per environment
                if np.shape(start) != (self.num_envs, 2):
                    raise InvalidShapeError(
                        f"options['start'] must be (x, y) or num_envs x 2 = {self.num_envs} x 2, "
                        f"got shape {np.shape(start)}"
                    )
                starts = torch.stack([self.episodes.check_start(start[i]) for i in ids])
            else:
                one = self.episodes.check_start(start)
                starts = one.expand(len(ids), 2)
            for i in ids:  # the generator is seeded all the same, as a single env's
                self._rng(i, seeds[i])
        else:
            index = [int(self._rng(i, seeds[i]).integers(self.episodes.num_free)) for i in ids]
            starts = self.episodes.start_from_index(torch.tensor(index, dtype=torch.long))
        with torch.inference_mode():
            self.episodes.reset(torch.tensor(ids, dtype=torch.long), starts)

    def _infos(self, arrays: list[tuple[np.ndarray, dict[str, np.ndarray]]]) -> dict[str, Any]:
        """Info arrays over all environments, with ``_key`` masks, from ``(ids, values)``."""
        out: dict[str, Any] = {}
        for ids, values in arrays:
            for key, val in values.items():
                if key not in out:
                    out[key] = np.zeros(self.num_envs, dtype=val.dtype)
                    out[f"_{key}"] = np.zeros(self.num_envs, dtype=bool)
                out[key][ids] = val
                out[f"_{key}"][ids] = True
        return out

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset every environment (or those of ``options["reset_mask"]``).

        Args:
            seed: ``None``, an int (environment ``i`` gets ``seed + i``) or one per environment.
            options: ``{"start": (x, y)}`` (every environment) or a ``num_envs x 2`` array;
                ``{"reset_mask": bool array}`` resets only those environments.

        Raises:
            InvalidValueError, InvalidShapeError, OutOfMapError: bad seeds, mask or start.
        """
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise InvalidValueError(f"seed must be one per environment ({n}), got {len(seeds)}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            ids = list(range(n))
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise InvalidValueError(
                    f"options['reset_mask'] must be a bool array of {n} with a True, got {mask!r}"
                )
            ids = np.nonzero(mask)[0].tolist()
        self._restart(ids, seeds, options)
        self._autoreset[ids] = False
        self._started = True
        t = torch.tensor(ids, dtype=torch.long)
        return self._obs(), self._infos([(np.asarray(ids), infos(self.episodes, t))])

    def step(
        self, actions: Any
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every environment; those whose episode ended at the last step are reset
        instead (their action ignored, reward 0, not terminated nor truncated).

        Raises:
            InvalidShapeError, InvalidValueError: actions that are not ``num_envs x 2`` finite
                numbers (nothing changes).
            ConfigurationError: ``step`` before ``reset``.
        """
        if not self._started:
            raise ConfigurationError("call reset() before step()")
        n = self.num_envs
        offsets = check_offsets(actions, n)
        again = np.nonzero(self._autoreset)[0]
        run = np.nonzero(~self._autoreset)[0]
        reward = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        parts = []
        if again.size:
            self._restart(again.tolist(), [None] * n, {})
            t = torch.from_numpy(again)
            parts.append((again, infos(self.episodes, t)))
        if run.size:
            t = torch.from_numpy(run)
            with torch.inference_mode():
                out = self.episodes.step(t, offsets[t])
            reward[run] = out.entropy_drop.numpy() * self.reward_scale
            terminated[run] = out.terminated.numpy()
            truncated[run] = out.truncated.numpy()
            parts.append((run, infos(self.episodes, t, out)))
        self._autoreset = terminated | truncated
        return self._obs(), reward, terminated, truncated, self._infos(parts)

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One ``rgb_array`` frame per environment (see :meth:`ExplorationEnv.render`)."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(self.episodes.frame(i) for i in range(self.num_envs))
