"""Surrogates of MI over the action space: GPyTorch Matérn GP and epsilon-SVR."""

from torch_explore.models.base import MaternHyperparameters, Surrogate
from torch_explore.models.gp import GPSurrogate, MaternExactGP
from torch_explore.models.kernels import NU_VALUES, matern_kernel
from torch_explore.models.svr import SVRSurrogate, solve_svr_dual

__all__ = [
    "NU_VALUES",
    "GPSurrogate",
    "MaternExactGP",
    "MaternHyperparameters",
    "SVRSurrogate",
    "Surrogate",
    "solve_svr_dual",
    "matern_kernel",
]
