"""``da``: the paper's direct approach, the best Sobol sample by its computed MI."""

from __future__ import annotations

from typing import ClassVar

from torch_explore.strategies.base import DecisionProblem, StrategyValues, register_strategy

__all__ = ["DirectStrategy"]


@register_strategy
class DirectStrategy:
    """The direct approach (DA, paper Section 5): the candidates are the Sobol samples, valued
    by their exact MI (Algorithm 2); no regression."""

    name: ClassVar[str] = "da"
    exact: ClassVar[bool] = False

    def __call__(self, problem: DecisionProblem) -> StrategyValues:
        """The samples valued by their MI, `B x n`."""
        return problem.over_samples(problem.sample_mi)
