"""``bki`` and ``bki-ucb``: Bayesian kernel inference of MI over ``C_action``
(BKIO-Exploration, RA-L 2023)."""

from __future__ import annotations

from typing import ClassVar

from torch_explore.models.bki import BKISurrogate
from torch_explore.strategies.base import DecisionProblem, StrategyValues, register_strategy
from torch_explore.strategies.regression import regression_values
from torch_explore.strategies.ucb import ucb_rounds

__all__ = ["BKIStrategy", "BKIUCBStrategy"]


def _bki(problem: DecisionProblem) -> BKISurrogate:
    hp = problem.hyperparameters
    return BKISurrogate(hp.bki_lengthscale, hp.bki_variance,
                        heading_lengthscale=hp.bki_heading_lengthscale)  # fmt: skip


@register_strategy
class BKIStrategy:
    """A regression strategy like ``gp``: the BKI estimate (sparse kernel of the trainer's
    length) fitted to the samples' MI values every action of ``C_action``."""

    name: ClassVar[str] = "bki"
    exact: ClassVar[bool] = False

    def __call__(self, problem: DecisionProblem) -> StrategyValues:
        """Every action valued by the BKI mean, `B x A`."""
        return regression_values(problem, _bki(problem), lambda f, xs: f.predict(xs, False))


@register_strategy
class BKIUCBStrategy:
    """UCB rounds as ``gp-ucb``'s, with the BKI estimate (mean ``sum k y / sum k``, variance
    ``~ 1 / sum k``) in place of the GP: BKIO-Exploration's optimiser.

    Args:
        rounds: UCB rounds per decision (default 10).
        beta: the standard deviation's weight (default 1, as in the BKIO code).
    """

    name: ClassVar[str] = "bki-ucb"
    exact: ClassVar[bool] = False

    def __init__(self, rounds: int = 10, beta: float = 1.0) -> None:
        self.rounds, self.beta = int(rounds), float(beta)

    def __call__(self, problem: DecisionProblem) -> StrategyValues:
        """The evaluated actions, `B x (n + rounds)`, valued by their exact MI."""
        return ucb_rounds(problem, lambda: _bki(problem), self.rounds, self.beta)
