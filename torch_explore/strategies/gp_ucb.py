"""``gp-ucb``: Bayesian-optimisation exploration, GP upper confidence bound rounds (Bai et al.,
IROS 2016)."""

from __future__ import annotations

from typing import ClassVar

from torch_explore.models.gp import GPSurrogate
from torch_explore.strategies.base import DecisionProblem, StrategyValues, register_strategy
from torch_explore.strategies.ucb import ucb_rounds

__all__ = ["GPUCBStrategy"]


@register_strategy
class GPUCBStrategy:
    """Start from the Sobol samples; for ``rounds`` rounds evaluate the exact MI of the action
    maximising ``mean + beta * std`` of the zero-mean GP (the trainer's hyperparameters) over
    ``C_action``, add it and refit; choose the best evaluated action. Algorithm 1's threshold
    and backtracking apply as to every strategy.

    Args:
        rounds: UCB rounds per decision (default 10: the samples' 10-20 evaluations again).
        beta: the standard deviation's weight (default 1, as in the BKIO code).
    """

    name: ClassVar[str] = "gp-ucb"
    exact: ClassVar[bool] = False

    def __init__(self, rounds: int = 10, beta: float = 1.0) -> None:
        self.rounds, self.beta = int(rounds), float(beta)

    def __call__(self, problem: DecisionProblem) -> StrategyValues:
        """The evaluated actions, `B x (n + rounds)`, valued by their exact MI."""
        hp = problem.hyperparameters.gp
        return ucb_rounds(problem, lambda: GPSurrogate(hp), self.rounds, self.beta)
