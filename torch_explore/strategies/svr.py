"""``svr``: epsilon-SVR regression of MI over ``C_action`` (paper eq. 7)."""

from __future__ import annotations

from typing import ClassVar

from torch_explore.models.svr import SVRSurrogate
from torch_explore.strategies.base import DecisionProblem, StrategyValues, register_strategy
from torch_explore.strategies.regression import regression_values

__all__ = ["SVRStrategy"]


@register_strategy
class SVRStrategy:
    """The paper's SVR strategy: an epsilon-SVR with the trainer's Matérn kernel, C and
    epsilon, and eq. (7)'s bias ``b``, fitted to the samples' MI; every action valued by its
    prediction.

    Args:
        backend: the :class:`~torch_explore.SVRSurrogate` backend (``"torch"``, default, or
            ``"sklearn"``).
    """

    name: ClassVar[str] = "svr"
    exact: ClassVar[bool] = False

    def __init__(self, backend: str = "torch") -> None:
        self.backend = backend

    def __call__(self, problem: DecisionProblem) -> StrategyValues:
        """Every action valued by the SVR's prediction, `B x A`."""
        hp = problem.hyperparameters
        svr = SVRSurrogate(hp.gp, hp.svr_C, hp.svr_epsilon, backend=self.backend)
        return regression_values(problem, svr, lambda f, xs: f.predict(xs))
