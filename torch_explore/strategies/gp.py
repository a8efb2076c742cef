"""``gp``: Gaussian-process regression of MI over ``C_action`` (paper eqs. 4-6)."""

from __future__ import annotations

from typing import ClassVar

from torch_explore.models.gp import GPSurrogate
from torch_explore.strategies.base import DecisionProblem, StrategyValues, register_strategy
from torch_explore.strategies.regression import regression_values

__all__ = ["GPStrategy"]


@register_strategy
class GPStrategy:
    """The paper's GP strategy: a zero-mean Matérn GP (eq. 4) with the trainer's fixed
    hyperparameters, fitted to the samples' MI; every action valued by the posterior mean.

    Args:
        backend: the :class:`~torch_explore.GPSurrogate` backend (``"cholesky"``, default, or
            ``"gpytorch"``).
    """

    name: ClassVar[str] = "gp"
    exact: ClassVar[bool] = False

    def __init__(self, backend: str = "cholesky") -> None:
        self.backend = backend

    def __call__(self, problem: DecisionProblem) -> StrategyValues:
        """Every action valued by the GP's posterior mean, `B x A`."""
        gp = GPSurrogate(problem.hyperparameters.gp, self.backend)
        return regression_values(problem, gp, lambda f, xs: f.predict(xs, variance=False))
