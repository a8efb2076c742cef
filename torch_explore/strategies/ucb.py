"""Upper-confidence-bound rounds over ``C_action``: the shared step of ``gp-ucb`` and
``bki-ucb`` (Bai et al., IROS 2016; BKIO-Exploration, RA-L 2023)."""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

from torch_explore.strategies.base import DecisionProblem, StrategyValues

__all__ = ["ucb_rounds"]


def ucb_rounds(
    problem: DecisionProblem, surrogate: Callable[[], object], rounds: int, beta: float
) -> StrategyValues:
    """Evaluate ``rounds`` more actions, one per round, chosen by an upper confidence bound.

    Starting from the Sobol samples and their MI, each round fits ``surrogate()`` to every
    action evaluated so far, scores every action of ``C_action`` not yet evaluated by
    ``max(mean, 0) + beta * std`` (the BKIO code clips the mean at 0), computes the exact MI of
    the best one and adds it to the data. The candidates are the evaluated actions, valued by
    their exact MI. Batched over robots; a robot whose actions are all evaluated stops early.

    Args:
        problem: the :class:`DecisionProblem`.
        surrogate: builds an unfitted surrogate with ``fit(X, y, mask, validate=False)`` and
            ``predict(Xs) -> (mean, var)``.
        rounds: the number of UCB rounds.
        beta: the weight of the standard deviation.

    Returns:
        `B x (n + rounds)` values of the evaluated actions (-inf at unused slots).
    """
    space, sample = problem.space, problem.sample
    a = space.mask.shape[1]
    X, y = sample.positions.double(), problem.sample_mi.double()
    mask, index = sample.mask, sample.index
    evaluated = torch.zeros_like(space.mask)
    if a:
        evaluated.scatter_(1, torch.where(mask, index, 0), mask)
    neg = torch.tensor(-math.inf, dtype=torch.float64, device=X.device)
    pos_all = space.positions.double()
    for _ in range(rounds if a else 0):
        open_ = space.mask & ~evaluated
        live = open_.any(dim=1)
        if not bool(live.any()):
            break
        mean, var = surrogate().fit(X, y, mask, validate=False).predict(pos_all)
        ucb = torch.where(open_, mean.clamp_min(0.0) + beta * var.clamp_min(0.0).sqrt(), neg)
        j = ucb.argmax(dim=1, keepdim=True)  # B x 1
        at = torch.gather(pos_all, 1, j.unsqueeze(-1).expand(-1, -1, pos_all.shape[-1]))
        mi = problem.information(at).double()  # B x 1
        X = torch.cat((X, at), dim=1)
        y = torch.cat((y, torch.where(live.unsqueeze(1), mi, 0.0)), dim=1)
        mask = torch.cat((mask, live.unsqueeze(1)), dim=1)
        index = torch.cat((index, j), dim=1)
        evaluated.scatter_(1, j, live.unsqueeze(1) | torch.gather(evaluated, 1, j))
    values = torch.where(mask, y, neg).to(problem.sample_mi.dtype)
    return StrategyValues(values, X.to(sample.positions.dtype), index)
