"""Surrogates of MI over the action space: GPyTorch Matérn GP, epsilon-SVR, and Bayesian
kernel inference."""

from torch_explore.models.base import PRIOR_MEANS, MaternHyperparameters, Surrogate
from torch_explore.models.bki import BKISurrogate
from torch_explore.models.gp import GPSurrogate, MaternExactGP
from torch_explore.models.kernels import NU_VALUES, matern_kernel, sparse_kernel
from torch_explore.models.svr import SVRSurrogate, solve_svr_dual

__all__ = [
    "NU_VALUES",
    "PRIOR_MEANS",
    "BKISurrogate",
    "GPSurrogate",
    "MaternExactGP",
    "MaternHyperparameters",
    "SVRSurrogate",
    "Surrogate",
    "solve_svr_dual",
    "matern_kernel",
    "sparse_kernel",
]
