"""Hyperparameters and the common surrogate protocol."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import ClassVar, Protocol, runtime_checkable

import torch

from torch_explore.exceptions import ConfigurationError, InvalidShapeError, InvalidValueError
from torch_explore.models.kernels import NU_VALUES

__all__ = [
    "PRIOR_MEANS",
    "MaternHyperparameters",
    "Surrogate",
    "check_positive_setting",
    "check_queries",
    "check_training_data",
]

#: The GP's prior means: ``"zero"`` (eq. 4 of the paper, the default) or a fitted ``"constant"``.
PRIOR_MEANS = ("zero", "constant")


@dataclass(frozen=True)
class MaternHyperparameters:
    """Hyperparameters of the Matérn kernel and the GP's likelihood and prior mean.

    The kernel is ``outputscale * Matern_nu(|x - x'| / lengthscale)``, the same for the GP and
    the SVR; over poses ``(x, y, theta)`` it is multiplied by the Matérn kernel of the headings'
    chordal distance over ``heading_lengthscale`` (:func:`~torch_explore.models.kernels.
    matern_kernel`). The GP adds Gaussian noise of variance ``noise``. Its prior mean is zero by
    default, as in eq. (4) of the paper, ``y* = k(x*, X) [K + noise I]^-1 y``: far from the
    samples the prediction falls to 0 bits. ``prior_mean="constant"`` with a ``mean`` in bits
    is the other, explicit choice (the prediction then falls to ``mean`` far from the samples,
    which predicts information in explored space). The SVR ignores both (it has its own
    bias, eq. 7).

    Args:
        nu: smoothness, 0.5, 1.5 or 2.5.
        lengthscale: length scale in metres (> 0).
        outputscale: kernel variance, in bits^2 (> 0).
        noise: observation noise variance in bits^2 (> 0).
        mean: the constant prior mean in bits; must be 0 unless ``prior_mean="constant"``.
        prior_mean: ``"zero"`` (eq. 4, default) or ``"constant"``.
        heading_lengthscale: the headings' length scale on the chord (> 0), for surrogates
            over poses ``(x, y, theta)``; None (default) for positions only.

    Raises:
        ConfigurationError: a value out of range, an unknown ``prior_mean``, or a non-zero
            ``mean`` with the zero prior mean.

    Example:
        >>> hp = MaternHyperparameters(nu=2.5, lengthscale=0.2, outputscale=100.0, noise=1.0)
        >>> hp.prior_mean, hp.mean
        ('zero', 0.0)
        >>> MaternHyperparameters(mean=20.0, prior_mean="constant").mean
        20.0
    """

    nu: float = 2.5
    lengthscale: float = 0.2
    outputscale: float = 100.0
    noise: float = 1.0
    mean: float = 0.0
    prior_mean: str = "zero"
    heading_lengthscale: float | None = None

    def __post_init__(self) -> None:
        if self.nu not in NU_VALUES:
            raise ConfigurationError(f"nu must be one of {NU_VALUES}, got {self.nu!r}")
        for name in ("lengthscale", "outputscale", "noise"):
            check_positive_setting(name, getattr(self, name))
        if self.heading_lengthscale is not None:
            check_positive_setting("heading_lengthscale", self.heading_lengthscale)
        if not (isinstance(self.mean, int | float) and math.isfinite(self.mean)):
            raise ConfigurationError(f"mean must be a finite number, got {self.mean!r}")
        if self.prior_mean not in PRIOR_MEANS:
            raise ConfigurationError(
                f"prior_mean must be one of {PRIOR_MEANS}, got {self.prior_mean!r}"
            )
        if self.prior_mean == "zero" and self.mean != 0:
            raise ConfigurationError(
                f"mean must be 0 with prior_mean='zero' (eq. 4), got mean={self.mean!r}; "
                "pass prior_mean='constant' for a constant prior mean"
            )

    def to_dict(self) -> dict[str, float | str]:
        """The fields as a plain dict (for JSON; ``heading_lengthscale`` only when set)."""
        return {k: v if isinstance(v, str) else float(v) for k, v in asdict(self).items()
                if v is not None}  # fmt: skip


@runtime_checkable
class Surrogate(Protocol):
    """What the explorer needs of a regression model over the action space.

    Every surrogate of the library is built the same way from the trainer's hyperparameters
    (``from_hyperparameters(hp, **options)``), is fitted with ``fit(X, y, mask)`` and answers
    ``predict(Xs, variance=...)``; ``has_variance`` says whether it can give a variance (the
    SVR cannot, and raises when asked for one). A surrogate may also offer
    ``fit_predict(X, y, mask, Xs, validate=...)``, the posterior mean at ``Xs`` after the fit
    in one call (the GP's: one fused kernel on CPU), which the strategies then use, and
    ``fit_predict_values(X, y, mask, index, Xs, space_mask)``, the posterior-mean strategies'
    whole values over the action space in one call, or None where it cannot run
    (:meth:`GPSurrogate.fit_predict_values <torch_explore.models.GPSurrogate.fit_predict_values>`).
    """

    has_variance: ClassVar[bool]

    def fit(self, X: torch.Tensor, y: torch.Tensor, mask: torch.Tensor | None = None) -> Surrogate:
        """Condition on `*B x n x 2` inputs and `*B x n` targets (``mask`` `*B x n`)."""
        ...

    def predict(
        self, Xs: torch.Tensor, variance: bool = ...
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """`*B x m` predicted mean and, when ``variance``, variance (else None)."""
        ...


def check_training_data(
    X: torch.Tensor, y: torch.Tensor, mask: torch.Tensor | None, validate: bool = True
) -> torch.Tensor:
    """Check `*B x n x 2` (or `*B x n x 3` poses) inputs against `*B x n` targets; return the
    `*B x n` mask.

    With ``validate=False`` (callers that built the data themselves, such as the simulation's
    decision step) nothing is checked and only the mask is filled in.
    """
    if not validate:
        return torch.ones(y.shape, dtype=torch.bool, device=y.device) if mask is None else mask
    if not isinstance(X, torch.Tensor) or X.ndim < 2 or X.shape[-1] not in (2, 3):
        shape = tuple(X.shape) if isinstance(X, torch.Tensor) else type(X).__name__
        raise InvalidShapeError(f"X must be *B x n x 2 (or *B x n x 3 poses), got {shape}")
    if not isinstance(y, torch.Tensor) or tuple(y.shape) != tuple(X.shape[:-1]):
        shape = tuple(y.shape) if isinstance(y, torch.Tensor) else type(y).__name__
        raise InvalidShapeError(f"y must be *B x n = {tuple(X.shape[:-1])}, got {shape}")
    for name, t in (("X", X), ("y", y)):
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            raise InvalidValueError(f"{name} must be finite, got NaN or inf")
    if mask is None:
        return torch.ones(y.shape, dtype=torch.bool, device=y.device)
    if tuple(mask.shape) != tuple(y.shape) or mask.dtype != torch.bool:
        raise InvalidShapeError(f"mask must be a bool *B x n = {tuple(y.shape)} tensor")
    return mask


def check_positive_setting(name: str, value: object) -> None:
    """Raise :class:`ConfigurationError` unless ``value`` is a positive finite number (a model's
    or configuration's setting)."""
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ConfigurationError(f"{name} must be positive and finite, got {value!r}")


def check_queries(fitted: tuple | None, Xs: object) -> None:
    """Check a surrogate's ``predict`` call: fitted, and `*B x m x 2` finite queries with the
    batch of the `*B x n x 2` inputs it was fitted to (``fitted[0]``)."""
    if fitted is None:
        raise InvalidValueError("call fit before predict")
    X = fitted[0]
    if (
        not isinstance(Xs, torch.Tensor)
        or Xs.ndim != X.ndim
        or Xs.shape[-1] != X.shape[-1]
        or Xs.shape[:-2] != X.shape[:-2]
    ):
        got = tuple(Xs.shape) if isinstance(Xs, torch.Tensor) else type(Xs).__name__
        raise InvalidShapeError(
            f"Xs must be *B x m x {X.shape[-1]} with batch {tuple(X.shape[:-2])}, got {got}"
        )
    if Xs.is_floating_point() and not bool(torch.isfinite(Xs).all()):
        raise InvalidValueError("Xs must be finite queries, got NaN or inf")


def check_heading_inputs(
    X: torch.Tensor,
    heading_lengthscale: float | None,
    who: str,
    setting: str = "MaternHyperparameters.heading_lengthscale",
) -> None:
    """Raise :class:`ConfigurationError` for poses ``(x, y, theta)`` without a heading length
    scale (the surrogate ``who``'s ``setting``)."""
    if X.shape[-1] == 3 and heading_lengthscale is None:
        raise ConfigurationError(
            f"{who} over poses (x, y, theta) needs {setting} (fit it with the trainer on a "
            "limited field of view), got None"
        )
