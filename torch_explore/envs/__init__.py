"""Gymnasium environments on the lockstep engine (the ``gym`` extra: ``pip install
"torch-explore[gym]"``).

Importing :mod:`torch_explore` registers the ids below when Gymnasium is installed, so
``gymnasium.make("torch_explore/Maze-v0")`` works after ``import torch_explore`` (or, without
the import, ``gymnasium.make("torch_explore.envs:torch_explore/Maze-v0")``):

* ``torch_explore/Maze-v0``: the paper's maze (``te.maze(seed=0)``, 6 x 9 m);
* ``torch_explore/Unstructured-v0``: the paper's unstructured map (``te.unstructured(seed=0)``);
* ``torch_explore/FloorPlan-v0``: a real floor plan, ``world="train_1"`` by default (any of
  :data:`~torch_explore.FLOOR_PLANS`, a ROS map YAML file, or a
  :class:`~torch_explore.GridMap`).

Every keyword of :class:`ExplorationEnv` passes through ``gymnasium.make`` (``config``,
``crop_cells``, ``reward_scale``, ``max_steps``, ``render_mode``, ``world``, ``map_seed``);
``gymnasium.make_vec(id, num_envs=n)`` builds an :class:`ExplorationVectorEnv`.

Teams of robots are a PettingZoo ``ParallelEnv``, :class:`torch_explore.envs.team.
TeamExplorationEnv` (the ``marl`` extra; imported from its module, so this package needs no
PettingZoo).
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as err:  # pragma: no cover - exercised without the extra
    raise ImportError(
        'torch_explore.envs needs Gymnasium: pip install "torch-explore[gym]"'
    ) from err

from torch_explore.envs._core import CHANNELS
from torch_explore.envs.exploration import ExplorationEnv
from torch_explore.envs.policy import Episode, PlannerPolicy, evaluate_planner
from torch_explore.envs.vector import ExplorationVectorEnv

__all__ = [
    "CHANNELS",
    "ENV_IDS",
    "Episode",
    "ExplorationEnv",
    "ExplorationVectorEnv",
    "PlannerPolicy",
    "evaluate_planner",
    "register_envs",
]

#: The registered ids and the map each one explores.
ENV_IDS = {
    "torch_explore/Maze-v0": {"world": "maze"},
    "torch_explore/Unstructured-v0": {"world": "unstructured"},
    "torch_explore/FloorPlan-v0": {"world": "train_1"},
}


def register_envs() -> None:
    """Register :data:`ENV_IDS` with Gymnasium (done on import; repeated calls do nothing)."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="torch_explore.envs.exploration:ExplorationEnv",
            vector_entry_point="torch_explore.envs.vector:ExplorationVectorEnv",
            kwargs=dict(kwargs),
        )


register_envs()
