"""Strategies over a surrogate: any surrogate of :mod:`torch_explore.models` composed with any
acquisition of :mod:`torch_explore.strategies.acquisition`.

:class:`SurrogateStrategy` is the one implementation. The registered names are compositions
of it, kept as small named classes so that ``ExplorationConfig(strategy="gp-ucb")`` and the
public ``te.GPUCBStrategy(rounds, beta)`` keep working:

=========  =========  =========================  ======================================
name       surrogate  acquisition                source
=========  =========  =========================  ======================================
``gp``     GP         posterior mean             the paper (eqs. 4-6)
``svr``    SVR        prediction                 the paper (eq. 7)
``bki``    BKI        posterior mean             BKIO-Exploration (RA-L 2023)
``gp-ucb`` GP         UCB rounds                 Bai et al. (IROS 2016)
``bki-ucb`` BKI       UCB rounds                 BKIO-Exploration's optimiser
=========  =========  =========================  ======================================

A new pair needs no class: ``SurrogateStrategy("svr", UpperConfidenceBound())`` is refused
(the SVR has no variance), ``SurrogateStrategy("bki", PosteriorMean())`` is ``bki``.
"""

from __future__ import annotations

from typing import ClassVar

from torch_explore.exceptions import ConfigurationError
from torch_explore.models.surrogates import SURROGATES, make_surrogate
from torch_explore.strategies.acquisition import Acquisition, PosteriorMean, UpperConfidenceBound
from torch_explore.strategies.base import DecisionProblem, StrategyValues, register_strategy

__all__ = [
    "BKIStrategy",
    "BKIUCBStrategy",
    "GPStrategy",
    "GPUCBStrategy",
    "SVRStrategy",
    "SurrogateStrategy",
]


class SurrogateStrategy:
    """A surrogate fitted to the samples' MI, turned into values by an acquisition.

    Args:
        surrogate: a name of :data:`~torch_explore.models.SURROGATES` (``"gp"``, ``"svr"``,
            ``"bki"``), built from the decision's hyperparameters
            (:func:`~torch_explore.models.make_surrogate`).
        acquisition: the :class:`~torch_explore.strategies.acquisition.Acquisition`
            (default :class:`PosteriorMean`).
        name: the strategy's name (default ``surrogate`` for the mean, else
            ``surrogate-acquisition``: ``"gp-ucb"``).
        **options: the surrogate's own options (``backend="gpytorch"``).

    Raises:
        ConfigurationError: an unknown surrogate, or an acquisition that needs a variance the
            surrogate does not have.
    """

    exact: ClassVar[bool] = False

    def __init__(
        self,
        surrogate: str = "gp",
        acquisition: Acquisition | None = None,
        name: str | None = None,
        **options,
    ) -> None:
        if surrogate not in SURROGATES:
            raise ConfigurationError(
                f"surrogate must be one of {', '.join(SURROGATES)}, got {surrogate!r}"
            )
        acquisition = PosteriorMean() if acquisition is None else acquisition
        if acquisition.needs_variance and not SURROGATES[surrogate].has_variance:
            raise ConfigurationError(
                f"the {acquisition.name} acquisition needs a predictive variance, which the "
                f"{surrogate} surrogate does not have"
            )
        self.surrogate, self.acquisition, self.options = surrogate, acquisition, options
        if name is None:
            name = surrogate if acquisition.name == "mean" else f"{surrogate}-{acquisition.name}"
        self.name = name

    def __call__(self, problem: DecisionProblem) -> StrategyValues:
        """The acquisition's values over the surrogate fitted to ``problem``'s samples."""
        hp = problem.hyperparameters
        return self.acquisition(problem, lambda: make_surrogate(self.surrogate, hp, **self.options))


@register_strategy
class GPStrategy(SurrogateStrategy):
    """``gp``, the paper's GP strategy: a zero-mean Matérn GP (eq. 4) with the trainer's fixed
    hyperparameters, fitted to the samples' MI; every action valued by the posterior mean.

    Args:
        backend: the :class:`~torch_explore.GPSurrogate` backend (``"cholesky"``, default, or
            ``"gpytorch"``).
    """

    name: ClassVar[str] = "gp"

    def __init__(self, backend: str = "cholesky") -> None:
        super().__init__("gp", PosteriorMean(), self.name, backend=backend)
        self.backend = backend


@register_strategy
class SVRStrategy(SurrogateStrategy):
    """``svr``, the paper's SVR strategy: an epsilon-SVR with the trainer's Matérn kernel, C
    and epsilon, and eq. (7)'s bias, fitted to the samples' MI; every action valued by its
    prediction.

    Args:
        backend: the :class:`~torch_explore.SVRSurrogate` backend (``"torch"``, default, or
            ``"sklearn"``).
    """

    name: ClassVar[str] = "svr"

    def __init__(self, backend: str = "torch") -> None:
        super().__init__("svr", PosteriorMean(), self.name, backend=backend)
        self.backend = backend


@register_strategy
class BKIStrategy(SurrogateStrategy):
    """``bki``: the BKI estimate (sparse kernel of the trainer's length) fitted to the samples'
    MI values every action of ``C_action``."""

    name: ClassVar[str] = "bki"

    def __init__(self) -> None:
        super().__init__("bki", PosteriorMean(), self.name)


@register_strategy
class GPUCBStrategy(SurrogateStrategy):
    """``gp-ucb``: UCB rounds over the zero-mean GP (Bai et al., IROS 2016): from the Sobol
    samples, ``rounds`` times evaluate the exact MI of the action maximising
    ``max(mean, 0) + beta * std`` and refit; choose the best evaluated action.

    Args:
        rounds: UCB rounds per decision (default 10).
        beta: the standard deviation's weight (default 1, as in the BKIO code).
    """

    name: ClassVar[str] = "gp-ucb"

    def __init__(self, rounds: int = 10, beta: float = 1.0) -> None:
        super().__init__("gp", UpperConfidenceBound(beta, int(rounds)), self.name)
        self.rounds, self.beta = self.acquisition.rounds, self.acquisition.beta


@register_strategy
class BKIUCBStrategy(SurrogateStrategy):
    """``bki-ucb``: UCB rounds over the BKI estimate (mean ``sum k y / sum k``, variance
    ``~ 1 / sum k``): BKIO-Exploration's optimiser.

    Args:
        rounds: UCB rounds per decision (default 10).
        beta: the standard deviation's weight (default 1, as in the BKIO code).
    """

    name: ClassVar[str] = "bki-ucb"

    def __init__(self, rounds: int = 10, beta: float = 1.0) -> None:
        super().__init__("bki", UpperConfidenceBound(beta, int(rounds)), self.name)
        self.rounds, self.beta = self.acquisition.rounds, self.acquisition.beta
