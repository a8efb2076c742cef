"""``ExplorationEnv``: one robot exploring an unknown map, as a Gymnasium environment.

The MDP (the same for :class:`~torch_explore.envs.ExplorationVectorEnv`):

* **Action** ``Box(-r, r, (2,), float32)``, ``r`` the action radius (0.5 m): a target offset
  ``(dx, dy)`` in metres from the robot's position. The robot goes to the *legal target*
  nearest ``pose + offset``: an action of ``C_action`` (the believed-free, visible cell
  centres within ``r``, :func:`~torch_explore.action_space`) or the previous pose of its
  ActionHistory (a step back, Algorithm 1's backtracking; the history forgets the current
  pose, any other move is recorded). So an offset into a wall or into unknown space lands
  on the nearest cell the robot can reach and see; any finite offset is accepted, also
  outside the box. A robot with no legal target (enclosed at its start) stays, and the
  episode terminates.
* **Observation** ``Dict(belief=Box(0, 1, (2, S, S), float32), pose=Box(extent, (2,),
  float32))``: an egocentric ``S x S`` crop (default ``S = 64`` cells, 3.2 m at 0.05 m) of the
  belief centred on the robot's cell (at row and column ``S // 2``; rows increase with ``y``,
  columns with ``x``, not rotated), channel 0 the occupancy probability (0.5 unknown and
  outside the map), channel 1 1 inside the map and 0 outside; and the robot's ``(x, y)`` in
  metres.
* **Reward** the map entropy's drop in bits over the step (the scan at the target,
  MapUpdate), times ``reward_scale`` (default 0.01, so rewards are mostly below 1: the GP
  planner's steps on the maze drop 27 bits on average, median 3, 90th percentile 82; the
  unscaled drop is ``info["entropy_drop"]``).
* **terminated** when the entropy reaches the trial's entropy threshold (as in
  :func:`~torch_explore.run_trials`: ``entropy_fraction`` of the attainable reduction), or
  when the robot has no legal target; **truncated** after ``max_steps`` steps.
* **info** ``coverage`` (share of observable cells out of the unknown band), ``path_length``
  (metres), ``backtrack`` (the step went back along the history), ``entropy`` (bits),
  ``entropy_drop`` (bits), ``steps``, ``moved`` (a legal target existed).

The environments act over positions (heading 0): a sensor with a limited field of view looks
along +x (exploration over ``(x, y, theta)`` is :func:`~torch_explore.run_trials`' with
``ExplorationConfig(headings=...)``).

Starts: ``reset(seed=s)`` draws the start uniformly among the map's free cells from the
environment's generator; ``options={"start": (x, y)}`` sets it. The map is fixed per
environment (``world``). Beliefs follow the lockstep simulator's MapUpdate exactly, so a
:class:`~torch_explore.envs.PlannerPolicy` on this environment retraces
:func:`~torch_explore.run_trial` (tested).

Example:
    >>> import gymnasium as gym
    >>> import torch_explore  # registers the torch_explore/ environments
    >>> env = gym.make("torch_explore/Maze-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs["belief"].shape, obs["pose"].shape
    ((2, 64, 64), (2,))
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> reward >= 0.0, 0.0 < info["coverage"] <= 1.0
    (True, True)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from torch_explore.envs._core import Episodes, StepOutcome
from torch_explore.exceptions import ConfigurationError, InvalidShapeError, InvalidValueError
from torch_explore.planning.config import ExplorationConfig
from torch_explore.world.maps import GridMap, load_map

__all__ = ["ExplorationEnv", "resolve_world"]

#: The environments' default observation crop, cells.
CROP_CELLS = 64
#: The default reward scale (reward = entropy drop in bits x scale).
REWARD_SCALE = 0.01


def resolve_world(world: GridMap | str | Path, map_seed: int = 0) -> GridMap:
    """The ground truth of an environment: a :class:`~torch_explore.GridMap`, a built-in map
    name (``"maze"``, ``"unstructured"``, generated with ``map_seed``), a packaged floor plan
    (``"train_1"`` ... ``"train_8"``) or a ROS map YAML file (:func:`~torch_explore.load_map`;
    load a plain image with :func:`~torch_explore.load_image_map` and pass the map)."""
    if isinstance(world, GridMap):
        return world
    if isinstance(world, str | Path):
        return load_map(world, seed=map_seed)
    raise ConfigurationError(
        f"world must be a GridMap, a map name or a map file, got {type(world).__name__}"
    )


def setup(
    env: Any,
    n: int,
    world: GridMap | str | Path,
    config: ExplorationConfig | None,
    map_seed: int,
    crop_cells: int,
    reward_scale: float,
    max_steps: int | None,
    render_mode: str | None,
) -> None:
    """Check the environments' shared arguments and set ``config``, ``world``, ``episodes``
    (of ``n``), ``reward_scale`` and ``render_mode`` on ``env``."""
    if render_mode is not None and render_mode != "rgb_array":
        raise ConfigurationError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
    if not (isinstance(reward_scale, int | float) and np.isfinite(reward_scale)):
        raise ConfigurationError(f"reward_scale must be a finite number, got {reward_scale!r}")
    env.config = config if config is not None else ExplorationConfig()
    env.world = resolve_world(world, map_seed)
    env.episodes = Episodes(env.world, env.config, n, crop_cells, max_steps)
    env.reward_scale = float(reward_scale)
    env.render_mode = render_mode


def observation_space(episodes: Episodes) -> spaces.Dict:
    """The observation space of one environment over ``episodes``' map."""
    s = episodes.crop_cells
    x0, x1, y0, y1 = episodes.world.extent
    return spaces.Dict(
        {
            "belief": spaces.Box(0.0, 1.0, (2, s, s), dtype=np.float32),
            "pose": spaces.Box(
                np.array([x0, y0], dtype=np.float32),
                np.array([x1, y1], dtype=np.float32),
                dtype=np.float32,
            ),
        }
    )


def action_space(config: ExplorationConfig) -> spaces.Box:
    """The action space of one environment: offsets within the action radius's box."""
    r = float(config.action_radius)
    return spaces.Box(-r, r, (2,), dtype=np.float32)


def check_offsets(actions: Any, n: int | None) -> torch.Tensor:
    """Actions as `n x 2` float64 offsets (``n=None``: one action of shape `2`)."""
    try:
        a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidValueError(
            f"action must be numbers (x, y offsets in metres), got {actions!r}"
        ) from None
    want = (2,) if n is None else (n, 2)
    if a.shape != want:
        raise InvalidShapeError(f"action must have shape {want}, got {a.shape}")
    if not np.isfinite(a).all():
        raise InvalidValueError(f"action must be finite, got {a.tolist()}")
    return torch.from_numpy(a.reshape(-1, 2))


def infos(
    episodes: Episodes, ids: torch.Tensor, outcome: StepOutcome | None = None
) -> dict[str, np.ndarray]:
    """The info arrays of episodes ``ids`` (after a step, or after a reset)."""
    st = episodes.state
    k = ids.numel()
    if outcome is None:
        drop, back, moved = np.zeros(k), np.zeros(k, dtype=bool), np.ones(k, dtype=bool)
    else:
        drop = outcome.entropy_drop.numpy()
        back, moved = outcome.backtrack.numpy(), outcome.moved.numpy()
    return {
        "coverage": st.coverage(ids).numpy(),
        "path_length": st.path[ids].numpy(),
        "backtrack": back,
        "entropy": st.entropy[ids].numpy(),
        "entropy_drop": drop,
        "steps": episodes.steps[ids].numpy(),
        "moved": moved,
    }


class ExplorationEnv(gym.Env):
    """One robot exploring an unknown map (the MDP is in the module docstring).

    Args:
        world: the ground truth (see :func:`resolve_world`); default the paper's maze.
        config: the :class:`~torch_explore.ExplorationConfig` whose sensor, action radius,
            entropy fraction and ``max_steps`` define the MDP (its strategy is not used).
        map_seed: the generator seed of a built-in map.
        crop_cells: the observation crop's side in cells (even).
        reward_scale: reward per bit of entropy drop.
        max_steps: the truncation limit (default ``config.max_steps``, 1000).
        render_mode: ``None`` or ``"rgb_array"``.

    Raises:
        ConfigurationError: a bad map, crop size, step limit, reward scale or render mode.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        world: GridMap | str | Path = "maze",
        config: ExplorationConfig | None = None,
        *,
        map_seed: int = 0,
        crop_cells: int = CROP_CELLS,
        reward_scale: float = REWARD_SCALE,
        max_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        setup(self, 1, world, config, map_seed, crop_cells, reward_scale, max_steps, render_mode)
        self.observation_space = observation_space(self.episodes)
        self.action_space = action_space(self.config)
        self._ids = torch.zeros(1, dtype=torch.long)
        self._started = False

    @property
    def belief(self) -> torch.Tensor:
        """`H x W` the current belief, log-odds (a view of the engine's state)."""
        return self.episodes.state.logodds[0]

    @property
    def pose(self) -> torch.Tensor:
        """`2` the robot's position in metres."""
        return self.episodes.state.pose[0]

    def _obs(self) -> dict[str, np.ndarray]:
        crop = self.episodes.crops(self._ids)[0].numpy()
        return {"belief": crop, "pose": self.pose.numpy().copy()}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode: a new start (drawn, or ``options["start"]``), an unknown belief
        and the first scan.

        Raises:
            InvalidValueError, InvalidShapeError, OutOfMapError: a bad ``options["start"]``.
        """
        super().reset(seed=seed)
        options = options or {}
        if options.get("start") is not None:
            start = self.episodes.check_start(options["start"]).view(1, 2)
        else:
            index = torch.tensor([int(self.np_random.integers(self.episodes.num_free))])
            start = self.episodes.start_from_index(index)
        with torch.inference_mode():
            self.episodes.reset(self._ids, start)
        self._started = True
        return self._obs(), {k: v[0].item() for k, v in infos(self.episodes, self._ids).items()}

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Go to the legal target nearest ``pose + action``, scan, integrate.

        Raises:
            InvalidShapeError, InvalidValueError: an action that is not 2 finite numbers
                (nothing changes).
            ConfigurationError: ``step`` before ``reset``.
        """
        if not self._started:
            raise ConfigurationError("call reset() before step()")
        offsets = check_offsets(action, None)
        with torch.inference_mode():
            out = self.episodes.step(self._ids, offsets)
        info = {k: v[0].item() for k, v in infos(self.episodes, self._ids, out).items()}
        reward = float(out.entropy_drop[0]) * self.reward_scale
        return self._obs(), reward, bool(out.terminated[0]), bool(out.truncated[0]), info

    def render(self) -> np.ndarray | None:
        """The belief, trajectory and robot as an `H' x W' x 3` uint8 image (``rgb_array``)."""
        if self.render_mode != "rgb_array":
            return None
        return self.episodes.frame(0)
