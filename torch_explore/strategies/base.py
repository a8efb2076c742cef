"""The strategy protocol: how a strategy values the candidate actions of a decision.

A strategy is the acquisition half of the decision step (the BoTorch split between an
acquisition function and the optimiser that uses it): given a :class:`DecisionProblem` (the
belief, the local action space ``C_action``, the Sobol samples and their computed MI) it returns
:class:`StrategyValues`, a value in bits per candidate. The :class:`~torch_explore.Planner` does
the rest of Algorithm 1 for every strategy alike: the best candidate joins the ActionSet when
its value exceeds ``info_threshold``, otherwise the robot backtracks.

A strategy is a small class with a ``name``, registered with :func:`register_strategy` so that
``ExplorationConfig(strategy="name")`` finds it; an instance can also be passed directly.
Everything is batched over robots: the problem holds `B` flattened batch items.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Protocol, TypeVar, runtime_checkable

import torch

from torch_explore.decision import ActionSample, ActionSpace
from torch_explore.decision.information import predict_information_unchecked
from torch_explore.exceptions import ConfigurationError
from torch_explore.models.hyperparameters import Hyperparameters
from torch_explore.sensing.model import RangeSensor
from torch_explore.world.grid import OccupancyGrid

__all__ = [
    "DecisionProblem",
    "Strategy",
    "StrategyValues",
    "available_strategies",
    "make_strategy",
    "register_strategy",
]


@dataclass(frozen=True, eq=False)
class DecisionProblem:
    """Everything a strategy may use to value candidate actions (`B` robots, flattened).

    Attributes:
        belief: the beliefs, `B x H x W` log-odds.
        robot: `B x 2` robot positions in metres.
        space: the :class:`~torch_explore.ActionSpace` (`B x A`), the local ``C_action``.
        sample: the Sobol :class:`~torch_explore.ActionSample` (`B x n`) drawn from it.
        sample_mi: `B x n` MI of the samples in bits (Algorithm 2; 0 where masked).
        sensor: the range sensor.
        model: the beam model of the MI (``"deterministic"`` or ``"expected"``).
        hyperparameters: the surrogates' hyperparameters (from the trainer).
        info_threshold: the ActionSet's threshold in bits.
        seeds: each robot's seed for this decision (the Sobol samples' seed): strategies that
            draw random numbers seed their generators from it, so decisions stay reproducible.
        robot_radius: the robot's footprint in metres (``ExplorationConfig.robot_radius``):
            what a strategy planning paths of its own (``frontier``) keeps from obstacles.
    """

    belief: OccupancyGrid
    robot: torch.Tensor
    space: ActionSpace
    sample: ActionSample
    sample_mi: torch.Tensor
    sensor: RangeSensor
    model: str
    hyperparameters: Hyperparameters
    info_threshold: float
    seeds: tuple[int, ...] = ()
    robot_radius: float = 0.0

    def information(self, poses: torch.Tensor) -> torch.Tensor:
        """`B x m` exact MI in bits (the problem's beam model) of `B x m x 2` poses at cell
        centres of the belief, e.g. actions of the space (no checks)."""
        return predict_information_unchecked(
            self.belief, poses.to(self.belief.logodds.dtype), self.sensor, self.model
        )

    def over_samples(self, values: torch.Tensor) -> StrategyValues:
        """``values`` (`B x n`) as the samples' values (-inf at masked samples)."""
        return StrategyValues(
            torch.where(self.sample.mask, values, -math.inf), self.sample.positions,
            self.sample.index,
        )  # fmt: skip

    def over_space(self, values: torch.Tensor) -> StrategyValues:
        """``values`` (`B x A`) as the action space's values (-inf at padded slots)."""
        return StrategyValues(torch.where(self.space.mask, values, -math.inf),
                              self.space.positions)  # fmt: skip


@dataclass(frozen=True, eq=False)
class StrategyValues:
    """A strategy's values over its candidates.

    Attributes:
        values: `B x C` bits per candidate, -inf where a slot is not a candidate.
        positions: `B x C x 2` the candidates' positions in metres.
        index: `B x C` int64 index of each candidate into the action space's ``A`` actions
            (-1 for a candidate outside it, such as a frontier strategy's waypoint), or None
            when the candidates are the action space itself (``C = A``).
        informative: `B` bool, whether the best candidate is worth moving to, for strategies
            whose values are not bits (``frontier``: a frontier is reachable); None: the best
            value must exceed ``info_threshold`` (Algorithm 1).
    """

    values: torch.Tensor
    positions: torch.Tensor
    index: torch.Tensor | None = None
    informative: torch.Tensor | None = None


@runtime_checkable
class Strategy(Protocol):
    """What the planner needs of a strategy.

    Attributes:
        name: the registry name (``"gp"``).
        exact: optional (default False): True when the values are exact MI (not predictions),
            like ``dense``'s: the planner counts the strategy's time as MI time, and no
            surrogate error is recorded.
        backtracks: optional (default True): False for strategies that are done, rather than
            backtracking, when nothing is informative (``frontier``).
    """

    name: ClassVar[str]
    exact: ClassVar[bool]

    def __call__(self, problem: DecisionProblem) -> StrategyValues:
        """Value the candidates of ``problem``."""
        ...


_REGISTRY: dict[str, type] = {}
S = TypeVar("S", bound=type)


def register_strategy(cls: S) -> S:
    """Class decorator: make ``cls`` selectable by its ``name`` (``ExplorationConfig(strategy=
    cls.name)``, ``torch-explore run --strategy``). The class must build with no arguments.

    Raises:
        ConfigurationError: the name is taken by another class, or missing.
    """
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name:
        raise ConfigurationError(f"strategy class {cls.__name__} needs a string name")
    if name in _REGISTRY and _REGISTRY[name] is not cls:
        raise ConfigurationError(f"strategy name {name!r} is taken by {_REGISTRY[name].__name__}")
    _REGISTRY[name] = cls
    return cls


def available_strategies() -> tuple[str, ...]:
    """The registered strategy names, in registration order."""
    return tuple(_REGISTRY)


def make_strategy(strategy: str | Strategy) -> Strategy:
    """A strategy instance from a registered name, or ``strategy`` itself if it is one.

    Raises:
        ConfigurationError: an unknown name, or an object that is not a strategy.
    """
    if isinstance(strategy, str):
        if strategy not in _REGISTRY:
            raise ConfigurationError(
                f"strategy must be one of {', '.join(_REGISTRY)} or a Strategy instance, "
                f"got {strategy!r}"
            )
        return _REGISTRY[strategy]()
    if not (callable(strategy) and isinstance(getattr(strategy, "name", None), str)):
        raise ConfigurationError(
            f"strategy must be a registered name or an object with a name and "
            f"__call__(problem), got {type(strategy).__name__}"
        )
    return strategy
