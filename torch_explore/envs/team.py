"""A team of robots as a PettingZoo ``ParallelEnv`` (the ``marl`` extra; issue 23).

``k`` agents ``robot_0 .. robot_{k-1}`` explore one map and share one belief. Each agent has
the single-robot environment's action and observation, plus its teammates' positions:

* **action**: a target offset ``Box(-r, r, (2,))`` (``r`` the action radius, metres). The robot
  goes to the legal target nearest ``pose + offset``: an action of its ``C_action`` (believed
  free, visible, within the radius) that is neither a teammate's cell nor a target already
  taken this step by a lower-numbered robot, its ActionHistory's previous pose (a step back)
  under the same rule, or its own pose (it stays; no scan). Ties go to ``C_action``'s order,
  then the step back, then staying. Agents are resolved in index order, then all move, then
  they scan in index order (the team driver's order, so a
  :class:`~torch_explore.envs.TeamPlannerPolicy` retraces
  :func:`~torch_explore.simulation.teams.run_team_trials` step for step).
* **observation**: ``belief`` (`2 x S x S`, the shared belief's egocentric crop around the
  agent, as the single environment's), ``pose`` (`2`, metres) and ``teammates`` (`k-1 x 2`,
  the others' positions in index order).
* **reward**: ``reward="shared"`` (default): every agent gets the team's entropy drop this
  step times ``reward_scale``; ``reward="own"``: each agent the drop of its own scan (scans
  integrate in index order, so a later robot's drop is given the earlier ones').
* **termination**: every agent when the team's entropy reaches the threshold; **truncation**:
  every agent after ``max_steps`` steps. Finished agents leave ``agents`` (PettingZoo's
  convention).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from gymnasium import spaces
from pettingzoo import ParallelEnv

from torch_explore._checks import check_positive_int, check_real, check_seed
from torch_explore.decision import action_space_unchecked
from torch_explore.envs._core import egocentric_crops, nearest_legal
from torch_explore.envs.exploration import CROP_CELLS, REWARD_SCALE, action_space, resolve_world
from torch_explore.exceptions import ConfigurationError, InvalidShapeError, InvalidValueError
from torch_explore.planning.config import FREE_THRESHOLD, ExplorationConfig
from torch_explore.planning.history import ActionHistory
from torch_explore.planning.team import TeamConfig, TeamPlanner
from torch_explore.simulation.state import TrialState
from torch_explore.simulation.teams import START_MODES, team_starts
from torch_explore.world.grid import OccupancyGrid, world_to_cell
from torch_explore.world.maps import GridMap

__all__ = ["REWARDS", "TeamExplorationEnv", "TeamPlannerPolicy"]

#: The reward modes.
REWARDS = ("shared", "own")


class TeamExplorationEnv(ParallelEnv):
    """``k`` robots exploring one map (the MDP is in the module docstring).

    Args:
        world: the ground truth (a GridMap, a built-in map name or a map file).
        config: sensor, action radius and entropy fraction (its strategy is not used).
        robots: ``k``.
        map_seed: a built-in map's generator seed.
        crop_cells: the observation crop's side in cells (even, >= 2).
        reward_scale: reward = entropy drop in bits x this.
        reward: ``"shared"`` or ``"own"``.
        starts: how ``reset`` draws starts without ``options["starts"]`` (``"far"`` or
            ``"near"``, :func:`~torch_explore.simulation.teams.team_starts`).
        max_steps: steps before truncation (default ``config.max_steps``).
        render_mode: None or ``"rgb_array"``.
    """

    metadata: ClassVar[dict] = {
        "name": "torch_explore_team_v0",
        "render_modes": ["rgb_array"],
        "is_parallelizable": True,
    }

    def __init__(
        self,
        world: GridMap | str | Path = "maze",
        config: ExplorationConfig | None = None,
        robots: int = 2,
        *,
        map_seed: int = 0,
        crop_cells: int = CROP_CELLS,
        reward_scale: float = REWARD_SCALE,
        reward: str = "shared",
        starts: str = "far",
        max_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        check_positive_int("robots", robots, ConfigurationError)
        if reward not in REWARDS:
            raise ConfigurationError(f"reward must be one of {', '.join(REWARDS)}, got {reward!r}")
        if starts not in START_MODES:
            raise ConfigurationError(f"starts must be one of {START_MODES}, got {starts!r}")
        if render_mode not in (None, "rgb_array"):
            raise ConfigurationError(
                f"render_mode must be None or 'rgb_array', got {render_mode!r}"
            )
        even = isinstance(crop_cells, int) and not isinstance(crop_cells, bool)
        if not even or crop_cells < 2 or crop_cells % 2:
            raise ConfigurationError(f"crop_cells must be an even int >= 2, got {crop_cells!r}")
        self.config = config if config is not None else ExplorationConfig()
        if self.config.pose_dims != 2:
            raise ConfigurationError("the team environment explores over positions (x, y)")
        self.world = resolve_world(world, map_seed)
        self.k, self.crop_cells = robots, crop_cells
        self.reward_scale = check_real("reward_scale", reward_scale, ConfigurationError)
        self.reward, self.starts = reward, starts
        self.max_steps = self.config.max_steps if max_steps is None else max_steps
        check_positive_int("max_steps", self.max_steps, ConfigurationError)
        self.render_mode = render_mode
        self.possible_agents = [f"robot_{j}" for j in range(robots)]
        self.agents: list[str] = []
        x0, x1, y0, y1 = self.world.extent
        lo, hi = np.array([x0, y0], np.float32), np.array([x1, y1], np.float32)
        self._obs_space = spaces.Dict({
            "belief": spaces.Box(0.0, 1.0, (2, crop_cells, crop_cells), dtype=np.float32),
            "pose": spaces.Box(lo, hi, dtype=np.float32),
            "teammates": spaces.Box(np.tile(lo, (robots - 1, 1)), np.tile(hi, (robots - 1, 1)),
                                    dtype=np.float32),
        })  # fmt: skip
        self._act_space = action_space(self.config)
        self.state: TrialState | None = None

    def observation_space(self, agent: str) -> spaces.Dict:
        """Every agent's observation space (the same object each call)."""
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        """Every agent's action space (the same object each call)."""
        return self._act_space

    # ------------------------------------------------------------------ episodes
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode: ``options["starts"]`` (`k x 2` metres, distinct free cells) or
        starts drawn from ``seed`` (:func:`~torch_explore.simulation.teams.team_starts`)."""
        if seed is None:
            seed = int(np.random.default_rng().integers(0, 2**31))
        check_seed("seed", seed)  # (1.5 or "abc" is no seed: refused, not truncated)
        options = options or {}
        if "starts" in options:
            starts = torch.as_tensor(np.asarray(options["starts"], dtype=np.float32))
            if starts.shape != (self.k, 2):
                raise InvalidShapeError(f"options['starts'] must be k x 2 = {self.k} x 2, got "
                                        f"{tuple(starts.shape)}")  # fmt: skip
        else:
            starts = team_starts(self.world, self.k, seed, self.starts)
        res, org = self.world.resolution, self.world.origin
        cells = [tuple(c) for c in world_to_cell(starts, res, org).tolist()]
        if len(set(cells)) < self.k:
            raise InvalidValueError(f"two robots start in one cell: {cells}")
        for j in range(self.k):
            self.world.check_free(f"options['starts'][{j}]", starts[j])
        cfg = self.config
        self.state = TrialState([self.world], starts[:1], cfg.sensor, cfg.entropy_fraction)
        self.poses = starts.clone()
        for j in range(1, self.k):
            self.state.move(torch.tensor([0]), starts[j : j + 1])
        self.history = ActionHistory(self.k, 2)
        self.history.allocate(torch.float32)
        self.history.start(torch.arange(self.k), self.poses)
        self.steps = 0
        self.trajectories = [[tuple(p)] for p in self.poses.tolist()]
        self.agents = self.possible_agents[:]
        obs = self._observations()
        return obs, {a: self._info(j) for j, a in enumerate(self.possible_agents)}

    def _legal_targets(self, offsets: torch.Tensor) -> torch.Tensor:
        """`k x 2` each robot's target (module docstring's rule)."""
        st, cfg, k = self.state, self.config, self.k
        res, org = st.resolution, st.origin
        h, w = st.logodds.shape[1:]
        g = OccupancyGrid.unchecked(st.logodds[:1], res, org)
        cells = world_to_cell(self.poses, res, org)
        taken = torch.zeros(1, h, w, dtype=torch.bool)
        targets = self.poses.clone()
        prev, has_prev = self.history.previous(torch.arange(k), self.poses)
        for j in range(k):
            blocked = taken.clone()
            for i in range(k):
                if i != j:
                    blocked[0, cells[i, 0], cells[i, 1]] = True
            space = action_space_unchecked(
                g,
                self.poses[j : j + 1],
                cfg.sensor,
                cfg.action_radius,
                FREE_THRESHOLD,
                cfg.robot_radius,
            )
            space = space.without_cells(blocked) if k > 1 else space  # fmt: skip
            pc = world_to_cell(prev[j : j + 1], res, org)[0]
            back_ok = bool(has_prev[j]) and not bool(blocked[0, pc[0], pc[1]])
            cand = torch.cat((space.positions[0], prev[j : j + 1], self.poses[j : j + 1]))
            mask = torch.cat((space.mask[0], torch.tensor([back_ok, True])))
            want = self.poses[j : j + 1].double() + offsets[j : j + 1]
            targets[j] = cand[int(nearest_legal(cand[None], mask[None], want)[0])]
            if j < k - 1:
                tc = world_to_cell(targets[j : j + 1], res, org)[0]
                taken[0, tc[0], tc[1]] = True
        return targets

    def step(self, actions: dict[str, Any]):
        """One step of every live agent (PettingZoo's parallel API)."""
        if self.state is None or not self.agents:
            raise ConfigurationError("call reset() before step() (and after the episode ends)")
        offsets = torch.zeros(self.k, 2, dtype=torch.float64)
        for j, agent in enumerate(self.possible_agents):
            if agent not in self.agents:
                continue
            if agent not in actions:
                raise InvalidValueError(f"no action for live agent {agent!r}")
            a = np.asarray(actions[agent], dtype=np.float64)
            if a.shape != (2,) or not np.isfinite(a).all():
                raise InvalidValueError(f"{agent}'s action must be 2 finite offsets, got {a}")
            offsets[j] = torch.from_numpy(a)
        targets = self._legal_targets(offsets)
        prev, has_prev = self.history.previous(torch.arange(self.k), self.poses)
        st = self.state
        drops = torch.zeros(self.k, dtype=torch.float64)
        moved = ~(targets == self.poses).all(dim=1)
        back = moved & has_prev & (targets == prev).all(dim=1)
        self.history.update(torch.arange(self.k), targets, moved & ~back, back)
        before_all = float(st.entropy[0])
        for j in range(self.k):
            if bool(moved[j]):
                before = float(st.entropy[0])
                st.move(torch.tensor([0]), targets[j : j + 1])
                drops[j] = before - float(st.entropy[0])
        self.poses = targets
        for j, p in enumerate(self.poses.tolist()):
            self.trajectories[j].append(tuple(p))
        self.steps += 1
        team_drop = before_all - float(st.entropy[0])
        done = float(st.entropy[0]) <= float(st.thresholds[0])
        cut = self.steps >= self.max_steps and not done
        live = list(self.agents)
        gain = [team_drop if self.reward == "shared" else float(d) for d in drops]
        rewards = {a: gain[j] * self.reward_scale
                   for j, a in enumerate(self.possible_agents) if a in live}  # fmt: skip
        obs = self._observations()
        infos = {a: self._info(j) for j, a in enumerate(self.possible_agents) if a in live}
        terminations = {a: done for a in live}
        truncations = {a: cut for a in live}
        if done or cut:
            self.agents = []
        return ({a: obs[a] for a in live}, rewards, terminations, truncations, infos)

    # ------------------------------------------------------------------ observations
    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        st = self.state
        rows = torch.zeros(self.k, dtype=torch.long)  # one shared belief
        crops = egocentric_crops(st.logodds, rows, self.poses, st.resolution, st.origin,
                                 self.crop_cells).numpy()  # fmt: skip
        poses = self.poses.numpy().astype(np.float32)
        return {a: {"belief": crops[j], "pose": poses[j].copy(),
                    "teammates": np.delete(poses, j, axis=0)}
                for j, a in enumerate(self.possible_agents)}  # fmt: skip

    def _info(self, j: int) -> dict[str, Any]:
        st = self.state
        return {"coverage": float(st.coverage(torch.tensor([0]))[0]),
                "entropy": float(st.entropy[0]), "steps": self.steps}  # fmt: skip

    def render(self) -> np.ndarray | None:
        """The shared belief and the robots as an `H x W x 3` uint8 image (``rgb_array``)."""
        if self.render_mode != "rgb_array" or self.state is None:
            return None
        p = torch.sigmoid(self.state.logodds[0].float()).numpy()
        img = np.repeat(np.round(255.0 * (1.0 - p)).astype(np.uint8)[:, :, None], 3, axis=2)
        colours = [(220, 30, 30), (30, 120, 220), (30, 170, 60), (230, 150, 20)]
        cells = world_to_cell(self.poses, self.state.resolution, self.state.origin).tolist()
        for j, (r, c) in enumerate(cells):
            img[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2] = colours[j % len(colours)]
        return np.ascontiguousarray(img[::-1])

    def close(self) -> None:
        self.state = None


class TeamPlannerPolicy:
    """A :class:`~torch_explore.TeamPlanner` acting in a :class:`TeamExplorationEnv`: each
    agent's action is its decision's target minus its pose (0: stay, when it waits or is
    exhausted). With the driver's seeds it retraces
    :func:`~torch_explore.simulation.teams.run_team_trial` step for step.

    Args:
        env: the environment (its ``config`` and ``k``).
        team: the coordination (its ``robots`` must be ``env.k``).
        seed: the trial's seed (robot ``j`` decides with ``seed k + j``, as the driver's).
    """

    def __init__(self, env: TeamExplorationEnv, team: TeamConfig, seed: int = 0) -> None:
        if team.robots != env.k:
            raise ConfigurationError(f"the team has {team.robots} robots, the env {env.k}")
        self.env = env
        self.planner = TeamPlanner(env.config, team, (1,), [seed * env.k + j
                                                             for j in range(env.k)])  # fmt: skip

    def __call__(self) -> dict[str, np.ndarray]:
        env = self.env
        st = env.state
        g = OccupancyGrid.unchecked(st.logodds[:1], st.resolution, st.origin)
        d = self.planner.decide_unchecked(g, env.poses.unsqueeze(0).to(g.logodds.dtype))
        stay = d.waiting[0] | d.exhausted[0]
        offsets = torch.where(stay.unsqueeze(1), 0.0, d.target[0, :, :2] - env.poses)
        return {a: offsets[j].numpy().astype(np.float64)
                for j, a in enumerate(env.possible_agents) if a in env.agents}  # fmt: skip
