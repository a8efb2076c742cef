"""``dense``: the exact MI of every action of ``C_action`` (an upper reference, beyond the
paper)."""

from __future__ import annotations

from typing import ClassVar

from torch_explore.decision import dense_information
from torch_explore.strategies.base import DecisionProblem, StrategyValues, register_strategy

__all__ = ["DenseStrategy"]


@register_strategy
class DenseStrategy:
    """The dense oracle as a strategy: every action valued by its exact MI (Algorithm 2 at
    each of the ~300 actions), so the choice is the most informative action exactly."""

    name: ClassVar[str] = "dense"
    exact: ClassVar[bool] = True

    def __call__(self, problem: DecisionProblem) -> StrategyValues:
        """Every action valued by its exact MI, `B x A`."""
        mi = dense_information(problem.belief, problem.space, problem.sensor, problem.model)
        return problem.over_space(mi)
