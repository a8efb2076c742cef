"""Planning: Algorithm 1's decision step as a part any robot or simulator can call.

* :mod:`~torch_explore.planning.config`: :class:`ExplorationConfig`, every parameter of a run,
  and the Sobol seed of a decision (:func:`step_seed`);
* :mod:`~torch_explore.planning.history`: :class:`ActionHistory`, the robots' histories and
  backtracking;
* :mod:`~torch_explore.planning.planner`: :class:`Planner` and its :class:`Decision`.
"""

from torch_explore.planning.config import (
    DEFAULT_HEADINGS,
    FALLBACKS,
    FREE_THRESHOLD,
    STRATEGIES,
    ExplorationConfig,
    step_seed,
)
from torch_explore.planning.history import ActionHistory
from torch_explore.planning.planner import Decision, Planner
from torch_explore.planning.team import COORDINATIONS, TeamConfig, TeamDecision, TeamPlanner

__all__ = [
    "DEFAULT_HEADINGS",
    "FALLBACKS",
    "FREE_THRESHOLD",
    "STRATEGIES",
    "COORDINATIONS",
    "ActionHistory",
    "Decision",
    "ExplorationConfig",
    "Planner",
    "TeamConfig",
    "TeamDecision",
    "TeamPlanner",
    "step_seed",
]
