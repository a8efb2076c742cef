"""Experiments: configured sweeps of trials, their results files and reports.

* :mod:`~torch_explore.experiments.runner`: experiment configurations (YAML), the resumable
  runner writing ``results.csv`` / ``steps.csv``;
* :mod:`~torch_explore.experiments.results`: the results files, crash-safe, checked on
  resume;
* :mod:`~torch_explore.experiments.reports`: Table 1, Fig. 5 and the other tables and figures
  from those files;
* :mod:`~torch_explore.experiments.distributed`: the same sweeps on a Dask cluster (the
  ``distributed`` extra).
"""

from torch_explore.experiments.results import (
    RepairedResultsWarning,
    ResultsFiles,
    ResultsLockedError,
    read_results,
)
from torch_explore.experiments.runner import (
    FRONTIER_SUFFIX,
    NULL_MOVE_BITS,
    RESULT_COLUMNS,
    STEP_COLUMNS,
    TRIAL_KEY,
    Case,
    ExperimentConfig,
    load_experiment_config,
    run_batch_rows,
    run_experiment,
    step_columns,
    trial_seed,
)

__all__ = [
    "FRONTIER_SUFFIX",
    "NULL_MOVE_BITS",
    "RESULT_COLUMNS",
    "STEP_COLUMNS",
    "TRIAL_KEY",
    "Case",
    "RepairedResultsWarning",
    "ResultsFiles",
    "ResultsLockedError",
    "ExperimentConfig",
    "load_experiment_config",
    "read_results",
    "run_batch_rows",
    "run_experiment",
    "step_columns",
    "trial_seed",
]
