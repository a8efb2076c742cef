"""The surrogates by name, each built from the trainer's hyperparameters the same way."""

from __future__ import annotations

from torch_explore.exceptions import ConfigurationError
from torch_explore.models.base import Surrogate
from torch_explore.models.bki import BKISurrogate
from torch_explore.models.gp import GPSurrogate
from torch_explore.models.hyperparameters import Hyperparameters
from torch_explore.models.svr import SVRSurrogate

__all__ = ["SURROGATES", "make_surrogate"]

#: The library's surrogates by name: ``"gp"`` (zero-mean Matérn GP, eq. 4), ``"svr"``
#: (epsilon-SVR, eq. 7), ``"bki"`` (Bayesian kernel inference, BKIO-Exploration).
SURROGATES: dict[str, type] = {"gp": GPSurrogate, "svr": SVRSurrogate, "bki": BKISurrogate}


def make_surrogate(name: str, hyperparameters: Hyperparameters, **options) -> Surrogate:
    """An unfitted surrogate ``name`` of :data:`SURROGATES`, from the trainer's
    ``hyperparameters`` (``options``: the surrogate's own, such as ``backend``).

    Raises:
        ConfigurationError: an unknown name.

    Example:
        >>> from torch_explore.models import default_hyperparameters
        >>> make_surrogate("svr", default_hyperparameters()).has_variance
        False
    """
    if name not in SURROGATES:
        raise ConfigurationError(f"surrogate must be one of {', '.join(SURROGATES)}, got {name!r}")
    return SURROGATES[name].from_hyperparameters(hyperparameters, **options)
