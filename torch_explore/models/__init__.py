"""Surrogates of MI over the action space: GPyTorch Matérn GP, epsilon-SVR, and Bayesian
kernel inference, with their hyperparameter types and file (:mod:`.hyperparameters`).

Models import nothing of the maps, the sensor or the trainer: the trainer
(:mod:`torch_explore.training`) fits their hyperparameters.
"""

from torch_explore.models.base import PRIOR_MEANS, MaternHyperparameters, Surrogate
from torch_explore.models.bki import BKISurrogate
from torch_explore.models.gp import GPSurrogate, MaternExactGP
from torch_explore.models.hyperparameters import (
    FILE_FORMAT,
    FILE_VERSION,
    PACKAGED_FIELDS_OF_VIEW,
    DefaultHyperparametersWarning,
    FitRecord,
    Hyperparameters,
    LegacyHyperparameterWarning,
    default_hyperparameters,
    load_hyperparameters,
    save_hyperparameters,
)
from torch_explore.models.kernels import NU_VALUES, matern_kernel, sparse_kernel
from torch_explore.models.surrogates import SURROGATES, make_surrogate
from torch_explore.models.svr import SVRSurrogate, solve_svr_dual

__all__ = [
    "FILE_FORMAT",
    "FILE_VERSION",
    "PACKAGED_FIELDS_OF_VIEW",
    "DefaultHyperparametersWarning",
    "FitRecord",
    "Hyperparameters",
    "LegacyHyperparameterWarning",
    "default_hyperparameters",
    "load_hyperparameters",
    "save_hyperparameters",
    "NU_VALUES",
    "PRIOR_MEANS",
    "SURROGATES",
    "BKISurrogate",
    "GPSurrogate",
    "MaternExactGP",
    "MaternHyperparameters",
    "SVRSurrogate",
    "Surrogate",
    "solve_svr_dual",
    "make_surrogate",
    "matern_kernel",
    "sparse_kernel",
]
