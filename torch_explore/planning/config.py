"""Every parameter of an exploration run (:class:`ExplorationConfig`) and the Sobol seed of a
decision (:func:`step_seed`).

Randomness: the Sobol seed of robot ``t``'s ``k``-th decision is derived from the robot's seed
and ``k`` only, so a trial follows the same trajectory alone or in any batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from torch_explore._checks import check_positive_int, check_real
from torch_explore.decision.information import MODELS
from torch_explore.exceptions import ConfigurationError
from torch_explore.models.hyperparameters import Hyperparameters, default_hyperparameters
from torch_explore.sensing.model import RangeSensor
from torch_explore.strategies import Strategy, make_strategy

__all__ = [
    "DEFAULT_HEADINGS",
    "FALLBACKS",
    "FREE_THRESHOLD",
    "STRATEGIES",
    "ExplorationConfig",
    "step_seed",
]

#: The built-in strategies: the paper's three and the dense oracle (every registered name:
#: :func:`torch_explore.strategies.available_strategies`).
STRATEGIES = ("da", "gp", "svr", "dense")
#: What a robot does when nothing is informative (``ExplorationConfig.fallback``).
FALLBACKS = ("backtrack", "frontier")
#: Beliefs at or above this occupancy probability are not free for the action space.
FREE_THRESHOLD = 0.5
#: Headings per cell of a sensor with a limited field of view (45 degrees apart), by default.
DEFAULT_HEADINGS = 8


@dataclass(frozen=True)
class ExplorationConfig:
    """Every parameter of an exploration run.

    Args:
        strategy: a registered strategy name, ``"da"`` (best Sobol sample), ``"gp"``,
            ``"svr"`` (best predicted action over ``C_action``), ``"dense"`` (best action by
            the exact MI of every action) or any other registered one, or a strategy instance
            (:class:`~torch_explore.strategies.Strategy`).
        samples: Sobol samples per step (paper: 10 or 20).
        info_threshold: MI in bits an action must exceed to join the ActionSet. Default 1 bit:
            about 34 unknown cells observed free, or one unknown cell seen occupied and 25
            free; below it a move tells almost nothing new.
        entropy_fraction: the share of the attainable entropy reduction at which a trial is
            done (see the module docstring); default 0.9.
        max_steps: the iteration limit.
        action_radius: radius of ``C_action`` in metres (paper: 0.5 m).
        model: the beam model of the MI computation (``"deterministic"``: Algorithm 2).
        sensor: the range sensor (paper: 360 beams, 1 m).
        hyperparameters: the surrogates' hyperparameters (default: the packaged fit for the
            sensor's field of view, :func:`~torch_explore.models.default_hyperparameters`:
            360, 270, 240, 180 or 90 degrees).
        fallback: what a robot does when nothing is informative: ``"backtrack"`` (Algorithm
            1, default) or ``"frontier"`` (drive towards the best frontier, see
            :mod:`torch_explore.strategies.frontier`; exhausted when none is reachable).
        headings: the action space's headings per cell (:func:`~torch_explore.action_space`):
            None (default) for 1 with a full-circle sensor (the paper: positions only) and
            :data:`DEFAULT_HEADINGS` with a limited field of view, where the robot's poses,
            targets and history are ``(x, y, theta)`` and rotating in place is an action.
        robot_radius: the robot's footprint in metres (default 0, the paper's point robot):
            actions and the segments to them keep this clearance from believed obstacles
            (:func:`~torch_explore.action_space`), frontier paths at least this one.
    """

    strategy: str | Strategy = "gp"
    samples: int = 10
    info_threshold: float = 1.0
    entropy_fraction: float = 0.9
    max_steps: int = 1000
    action_radius: float = 0.5
    model: str = "deterministic"
    sensor: RangeSensor = field(default_factory=RangeSensor)
    hyperparameters: Hyperparameters | None = None
    fallback: str = "backtrack"
    headings: int | None = None
    robot_radius: float = 0.0

    def __post_init__(self) -> None:
        make_strategy(self.strategy)  # a known name or a strategy instance
        if self.fallback not in FALLBACKS:
            raise ConfigurationError(
                f"fallback must be one of {', '.join(FALLBACKS)}, got {self.fallback!r}"
            )
        check_positive_int("samples", self.samples, ConfigurationError)
        check_real("info_threshold", self.info_threshold, ConfigurationError, 0.0, unit="bits")
        check_real("entropy_fraction", self.entropy_fraction, ConfigurationError, 0.0, 1.0,
                   open_minimum=True)  # fmt: skip
        check_positive_int("max_steps", self.max_steps, ConfigurationError)
        check_real("action_radius", self.action_radius, ConfigurationError, 0.0,
                   open_minimum=True, unit="metres")  # fmt: skip
        if self.model not in MODELS:
            raise ConfigurationError(
                f"model must be one of {', '.join(MODELS)}, got {self.model!r}"
            )
        if not isinstance(self.sensor, RangeSensor):
            raise ConfigurationError(
                f"sensor must be a RangeSensor, got {type(self.sensor).__name__} ({self.sensor!r})"
            )
        if self.hyperparameters is not None and not isinstance(self.hyperparameters,
                                                               Hyperparameters):  # fmt: skip
            raise ConfigurationError(
                "hyperparameters must be Hyperparameters (see load_hyperparameters) or None, "
                f"got {type(self.hyperparameters).__name__} ({self.hyperparameters!r})"
            )
        if self.headings is not None:
            check_positive_int("headings", self.headings, ConfigurationError)
        check_real("robot_radius", self.robot_radius, ConfigurationError, 0.0, unit="metres")

    @property
    def num_headings(self) -> int:
        """The headings per cell in use (``headings``, or its default for the sensor)."""
        if self.headings is not None:
            return self.headings
        return 1 if self.sensor.full_circle else DEFAULT_HEADINGS

    @property
    def pose_dims(self) -> int:
        """2 (positions ``(x, y)``) or 3 (poses ``(x, y, theta)``, with several headings)."""
        return 3 if self.num_headings > 1 else 2

    @property
    def strategy_name(self) -> str:
        """The strategy's name (``config.strategy`` itself when it is a name)."""
        return self.strategy if isinstance(self.strategy, str) else self.strategy.name

    def strategy_instance(self) -> Strategy:
        """The strategy to use: a new instance of a registered name, or the instance given."""
        return make_strategy(self.strategy)

    def resolved_hyperparameters(self) -> Hyperparameters:
        """The hyperparameters to use: the given ones, else the packaged fit for the sensor's
        field of view (:func:`~torch_explore.models.default_hyperparameters`)."""
        return self.hyperparameters or default_hyperparameters(self.sensor.fov)


def step_seed(seed: int, step: int) -> int:
    """The Sobol seed of a trial at a step (a fixed mix of both; independent of batching)."""
    return (int(seed) * 1_000_003 + int(step) * 7919 + 12345) % (2**31 - 1)
