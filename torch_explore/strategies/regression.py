"""The shared step of the regression strategies: fit to the samples, predict over ``C_action``."""

from __future__ import annotations

import torch

from torch_explore.strategies.base import DecisionProblem, StrategyValues

__all__ = ["regression_values"]


def regression_values(problem: DecisionProblem, surrogate, predict) -> StrategyValues:
    """Fit ``surrogate`` to the samples' MI and value every action by ``predict``'s mean.

    A sampled action keeps its computed MI (the paper's ActionSet holds the MI set and the
    predicted set). Inputs and the regression are float64; values come back in the MI's dtype.

    Args:
        problem: the :class:`DecisionProblem`.
        surrogate: an unfitted surrogate (``fit(X, y, mask, validate=False)``).
        predict: ``fitted -> Xs -> (mean, var)``, the prediction call to use.

    Returns:
        The action space's values, `B x A`.
    """
    sample, space, mi_s = problem.sample, problem.space, problem.sample_mi
    X = sample.positions.double()
    fitted = surrogate.fit(X, mi_s.double(), sample.mask, validate=False)  # data built here
    pred, _ = predict(fitted, space.positions.double())
    pred = pred.to(mi_s.dtype)
    if pred.shape[-1]:  # a sampled action keeps its computed value
        keep = torch.where(sample.mask, mi_s, torch.gather(pred, 1, sample.index))
        pred = pred.scatter(1, sample.index, keep)
    return problem.over_space(pred)
