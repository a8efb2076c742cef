"""Acquisitions: how a strategy turns a surrogate fitted to the samples into values.

The split of BoTorch between a model and the acquisition function applied to it: a strategy
over a surrogate is a surrogate (:mod:`torch_explore.models`, built from the trainer's
hyperparameters) composed with an acquisition, so ``gp-ucb`` is :class:`UpperConfidenceBound`
over the GP and ``bki-ucb`` the same over BKI (:class:`~torch_explore.strategies.
SurrogateStrategy`).

* :class:`PosteriorMean`: the paper's regression step (eqs. 4-7): fit once to the Sobol
  samples' MI and value every action of ``C_action`` by the mean (sampled actions keep their
  computed MI);
* :class:`UpperConfidenceBound`: rounds of Bayesian optimisation (Bai et al., IROS 2016;
  BKIO-Exploration): each round evaluates the exact MI of the action maximising
  ``max(mean, 0) + beta * std`` and refits; the candidates are the evaluated actions.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import ClassVar, Protocol, runtime_checkable

import torch

from torch_explore.exceptions import ConfigurationError
from torch_explore.models.base import Surrogate
from torch_explore.strategies.base import DecisionProblem, StrategyValues

__all__ = [
    "Acquisition",
    "PosteriorMean",
    "UpperConfidenceBound",
    "regression_values",
    "ucb_rounds",
]


@runtime_checkable
class Acquisition(Protocol):
    """Values for a decision from a surrogate.

    Attributes:
        name: a short name (``"mean"``, ``"ucb"``); a strategy over surrogate ``s`` with
            acquisition ``a`` is named ``s`` for the mean and ``s-a`` otherwise.
        needs_variance: the acquisition reads the surrogate's variance.
    """

    name: ClassVar[str]
    needs_variance: ClassVar[bool]

    def __call__(
        self, problem: DecisionProblem, surrogate: Callable[[], Surrogate]
    ) -> StrategyValues:
        """The values of ``problem``'s candidates; ``surrogate()`` builds an unfitted one."""
        ...


class PosteriorMean:
    """Every action of ``C_action`` valued by the surrogate's mean, fitted once to the
    samples' MI (:func:`regression_values`)."""

    name: ClassVar[str] = "mean"
    needs_variance: ClassVar[bool] = False

    def __call__(
        self, problem: DecisionProblem, surrogate: Callable[[], Surrogate]
    ) -> StrategyValues:
        """The action space's values, `B x A`."""
        return regression_values(problem, surrogate())


class UpperConfidenceBound:
    """``rounds`` rounds of UCB over ``C_action`` (:func:`ucb_rounds`).

    Args:
        beta: the standard deviation's weight (default 1, as in the BKIO code).
        rounds: rounds per decision (default 10: the samples' 10-20 evaluations again).

    Raises:
        ConfigurationError: a negative ``beta`` or ``rounds``.
    """

    name: ClassVar[str] = "ucb"
    needs_variance: ClassVar[bool] = True

    def __init__(self, beta: float = 1.0, rounds: int = 10) -> None:
        if isinstance(rounds, bool) or not isinstance(rounds, int) or rounds < 0:
            raise ConfigurationError(f"rounds must be an int >= 0, got {rounds!r}")
        if not (isinstance(beta, int | float) and math.isfinite(beta) and beta >= 0):
            raise ConfigurationError(f"beta must be a finite number >= 0, got {beta!r}")
        self.beta, self.rounds = float(beta), int(rounds)

    def __call__(
        self, problem: DecisionProblem, surrogate: Callable[[], Surrogate]
    ) -> StrategyValues:
        """The evaluated actions, `B x (n + rounds)`, valued by their exact MI."""
        return ucb_rounds(problem, surrogate, self.rounds, self.beta)


def regression_values(problem: DecisionProblem, surrogate: Surrogate) -> StrategyValues:
    """Fit ``surrogate`` to the samples' MI and value every action by its mean.

    A sampled action keeps its computed MI (the paper's ActionSet holds the MI set and the
    predicted set). Inputs and the regression are float64; values come back in the MI's dtype.

    Args:
        problem: the :class:`DecisionProblem`.
        surrogate: an unfitted surrogate (``fit(X, y, mask, validate=False)``,
            ``predict(Xs, variance=False)``).

    Returns:
        The action space's values, `B x A`.
    """
    sample, space, mi_s = problem.sample, problem.space, problem.sample_mi
    at_once = getattr(surrogate, "fit_predict_values", None)  # the values in one call
    if at_once is not None and mi_s.ndim == 2:
        values = at_once(sample.positions, mi_s, sample.mask, sample.index, space.positions,
                         space.mask)  # fmt: skip
        if values is not None:
            return StrategyValues(values, space.positions)
    X, Xs = sample.positions.double(), space.positions.double()
    fit_predict = getattr(surrogate, "fit_predict", None)  # the fit and the mean at once
    if fit_predict is not None:
        pred = fit_predict(X, mi_s.double(), sample.mask, Xs, validate=False)
    else:
        fitted = surrogate.fit(X, mi_s.double(), sample.mask, validate=False)  # data built here
        pred, _ = fitted.predict(Xs, variance=False)
    pred = pred.to(mi_s.dtype)
    if pred.shape[-1]:  # a sampled action keeps its computed value
        keep = torch.where(sample.mask, mi_s, torch.gather(pred, 1, sample.index))
        pred = pred.scatter(1, sample.index, keep)
    return problem.over_space(pred)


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
            ``predict(Xs, variance=True) -> (mean, var)``.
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
        mean, var = surrogate().fit(X, y, mask, validate=False).predict(pos_all, variance=True)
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
