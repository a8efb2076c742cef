"""Simulation: trials of planners against ground-truth maps.

* :mod:`~torch_explore.simulation.state`: :class:`TrialState`, the public trial state (beliefs,
  poses, entropy, coverage) and MapUpdate against the ground truth, shared by
  :func:`run_trials` and the environments;
* :mod:`~torch_explore.simulation.scans`: the true scans from cell centres, in a window;
* :mod:`~torch_explore.simulation.termination`: the entropy threshold and coverage;
* :mod:`~torch_explore.simulation.records`: :class:`StepRecord`, :class:`TrialResult` and the
  one writer of their rows (:func:`step_rows`);
* :mod:`~torch_explore.simulation.lockstep`: :func:`run_trials`, the lockstep driver.
"""

from torch_explore.simulation.lockstep import run_trial, run_trials, warm_up
from torch_explore.simulation.records import STEP_FIELDS, StepRecord, TrialResult, step_rows
from torch_explore.simulation.scans import observe_true_scans
from torch_explore.simulation.state import TrialState
from torch_explore.simulation.termination import (
    KNOWN_LOGODDS,
    component_cells,
    entropy_threshold,
    free_components,
    observable_cells,
)

__all__ = [
    "KNOWN_LOGODDS",
    "STEP_FIELDS",
    "StepRecord",
    "TrialResult",
    "TrialState",
    "component_cells",
    "entropy_threshold",
    "free_components",
    "observable_cells",
    "observe_true_scans",
    "run_trial",
    "run_trials",
    "step_rows",
    "warm_up",
]
