"""torch_explore: information-theoretic exploration of 2-D occupancy grids in PyTorch.

Implements and extends Bai, Wang, Doherty and Englot, "Inference-Enabled Information-Theoretic
Exploration of Continuous Action Spaces" (ISRR 2015). Everything that is a grid, a set of poses
or a bundle of beams is a batched torch tensor; see DESIGN.md's shape letters (``*B`` batch,
``N`` poses, ``R`` beams, ``H x W`` grid).

Example:
    >>> import torch, torch_explore as te
    >>> world = te.maze(seed=0)
    >>> sensor = te.RangeSensor()
    >>> start = world.random_free_position(seed=0)
    >>> ranges = te.cast_rays(world.occupied, start.view(1, 2), sensor, 0.05)   # 1 x 360
    >>> belief = world.unknown_grid().integrate_scan(start, ranges[0], sensor)
    >>> bool(belief.entropy() < world.unknown_grid().entropy())
    True
"""

from torch_explore import (
    decision,
    experiments,
    models,
    planning,
    sensing,
    simulation,
    strategies,
    world,
)
from torch_explore.carmen import read_carmen
from torch_explore.decision import (
    MODELS,
    ActionSample,
    ActionSpace,
    action_space,
    dense_information,
    heading_values,
    predict_information,
    sample_actions,
    with_headings,
)
from torch_explore.exceptions import (
    ConfigurationError,
    FitConvergenceWarning,
    HyperparameterFileError,
    InvalidDtypeError,
    InvalidShapeError,
    InvalidValueError,
    MapFileError,
    OutOfMapError,
    RecordingFileError,
    TorchExploreError,
)
from torch_explore.models import (
    BKISurrogate,
    GPSurrogate,
    Hyperparameters,
    MaternHyperparameters,
    SVRSurrogate,
    default_hyperparameters,
    load_hyperparameters,
    save_hyperparameters,
)
from torch_explore.planning import (
    ActionHistory,
    Decision,
    ExplorationConfig,
    Planner,
    TeamConfig,
    TeamDecision,
    TeamPlanner,
)
from torch_explore.replay import (
    BagScan,
    ReplayResult,
    read_bag,
    replay,
    replay_bag,
    write_bag,
    write_replay,
)
from torch_explore.sensing import (
    BeamTraversal,
    LaserScan,
    RangeSensor,
    RayCaster,
    cast_rays,
    clearance_tables,
    traverse_beams,
)
from torch_explore.simulation.lockstep import run_trial, run_trials
from torch_explore.simulation.records import StepRecord, TrialResult
from torch_explore.simulation.state import TrialState
from torch_explore.strategies import (
    BKIStrategy,
    BKIUCBStrategy,
    DecisionProblem,
    DenseStrategy,
    DirectStrategy,
    GPStrategy,
    GPUCBStrategy,
    RandomStrategy,
    Strategy,
    StrategyValues,
    SVRStrategy,
    available_strategies,
    make_strategy,
    register_strategy,
)
from torch_explore.training import FitResult
from torch_explore.world import (
    FLOOR_PLANS,
    GridMap,
    OccupancyGrid,
    RosOccupancyGrid,
    binary_entropy,
    cell_to_world,
    floor_plan,
    load_image_map,
    load_map,
    load_ros_belief,
    load_ros_map,
    maze,
    save_ros_map,
    unstructured,
    world_to_cell,
)

__version__ = "0.1.0"

__all__ = [
    "__version__",
    # the documented subpackages
    "decision",
    "experiments",
    "models",
    "planning",
    "sensing",
    "simulation",
    "strategies",
    "world",
    # the decision step's core (torch_explore.decision)
    "ActionSample",
    "ActionSpace",
    "action_space",
    "dense_information",
    "heading_values",
    "sample_actions",
    "with_headings",
    # grid
    "OccupancyGrid",
    "RosOccupancyGrid",
    "binary_entropy",
    "cell_to_world",
    "world_to_cell",
    # sensor
    "RangeSensor",
    "LaserScan",
    "BeamTraversal",
    "cast_rays",
    "RayCaster",
    "clearance_tables",
    "traverse_beams",
    # information
    "MODELS",
    "predict_information",
    # maps
    "GridMap",
    "maze",
    "unstructured",
    "load_image_map",
    "load_ros_map",
    "load_ros_belief",
    "save_ros_map",
    "load_map",
    "floor_plan",
    "FLOOR_PLANS",
    # the decision step and the strategies
    "ExplorationConfig",
    "StepRecord",
    "Planner",
    "TeamConfig",
    "TeamDecision",
    "TeamPlanner",
    "Decision",
    "ActionHistory",
    "Strategy",
    "DecisionProblem",
    "StrategyValues",
    "DirectStrategy",
    "GPStrategy",
    "SVRStrategy",
    "DenseStrategy",
    "RandomStrategy",
    "GPUCBStrategy",
    "BKIStrategy",
    "BKIUCBStrategy",
    "available_strategies",
    "make_strategy",
    "register_strategy",
    # lockstep trials against ground-truth maps
    "TrialResult",
    "TrialState",
    "run_trial",
    "run_trials",
    # errors
    "TorchExploreError",
    "InvalidShapeError",
    "InvalidDtypeError",
    "InvalidValueError",
    "OutOfMapError",
    "MapFileError",
    "RecordingFileError",
    "ConfigurationError",
    "HyperparameterFileError",
    "FitConvergenceWarning",
    # surrogates and the trainer
    "GPSurrogate",
    "SVRSurrogate",
    "BKISurrogate",
    "MaternHyperparameters",
    "Hyperparameters",
    "FitResult",
    "default_hyperparameters",
    "load_hyperparameters",
    "save_hyperparameters",
    # replaying recorded robots (bags: the replay extra; CARMEN logs)
    "BagScan",
    "ReplayResult",
    "read_bag",
    "read_carmen",
    "replay",
    "replay_bag",
    "write_bag",
    "write_replay",
    # figures (matplotlib, imported on first use)
    "plot_belief",
    "plot_decision",
    "plot_map",
    "plot_replay",
    "plot_trajectory",
]

#: Names loaded from torch_explore.plotting on first access, so importing the library does not
#: import matplotlib.
_PLOTTING = ("plot_belief", "plot_decision", "plot_map", "plot_replay", "plot_trajectory")


def __getattr__(name: str):
    if name in _PLOTTING:
        import torch_explore.plotting as plotting

        return getattr(plotting, name)
    raise AttributeError(f"module 'torch_explore' has no attribute {name!r}")


def _register_gymnasium_envs() -> None:
    """Register the ``torch_explore/`` Gymnasium ids when Gymnasium is installed (the ``gym``
    extra), so ``gymnasium.make("torch_explore/Maze-v0")`` works after ``import
    torch_explore``."""
    import importlib.util

    if importlib.util.find_spec("gymnasium") is not None:
        import torch_explore.envs  # noqa: F401  (registers on import)


_register_gymnasium_envs()
