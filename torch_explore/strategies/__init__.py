"""Exploration strategies, one per module, behind one protocol (:mod:`.base`).

Every module of this package is imported here, so a strategy module that registers its class
(``@register_strategy``) is available by name without touching anything else. The built-ins:
``da``, ``gp``, ``svr`` (the paper's three), ``dense`` (the exact-MI upper reference), and the
field's baselines ``random``, ``gp-ucb`` (Bai et al. 2016), ``bki`` and ``bki-ucb``
(BKIO-Exploration, 2023), ``frontier`` and ``nearest-unknown``.

Strategies over a surrogate are compositions (:mod:`.surrogate`): a surrogate of
:mod:`torch_explore.models` with an acquisition of :mod:`.acquisition` (the posterior mean or
UCB rounds), so ``gp-ucb`` is UCB over the GP and ``bki-ucb`` UCB over BKI.
"""

from __future__ import annotations

import importlib
import pkgutil

from torch_explore.strategies.acquisition import (
    Acquisition,
    PosteriorMean,
    UpperConfidenceBound,
)
from torch_explore.strategies.base import (
    DecisionProblem,
    Strategy,
    StrategyValues,
    available_strategies,
    make_strategy,
    register_strategy,
)
from torch_explore.strategies.da import DirectStrategy
from torch_explore.strategies.dense import DenseStrategy
from torch_explore.strategies.random import RandomStrategy
from torch_explore.strategies.surrogate import (
    BKIStrategy,
    BKIUCBStrategy,
    GPStrategy,
    GPUCBStrategy,
    SurrogateStrategy,
    SVRStrategy,
)

for _module in pkgutil.iter_modules(__path__):
    importlib.import_module(f"{__name__}.{_module.name}")

__all__ = [
    "Acquisition",
    "PosteriorMean",
    "SurrogateStrategy",
    "UpperConfidenceBound",
    "BKIStrategy",
    "BKIUCBStrategy",
    "DecisionProblem",
    "DenseStrategy",
    "DirectStrategy",
    "GPStrategy",
    "GPUCBStrategy",
    "RandomStrategy",
    "SVRStrategy",
    "Strategy",
    "StrategyValues",
    "available_strategies",
    "make_strategy",
    "register_strategy",
]
