"""Bayesian kernel inference (BKI) of MI over the action space (BKIO-Exploration, RA-L 2023).

The estimate at ``x`` pools the samples ``(x_i, y_i)`` with the sparse kernel of Melkumyan and
Ramos (Vega-Brown, Doniec and Roy 2014): with ``kappa(x) = sum_i k(x, x_i)``,

    mean(x) = sum_i k(x, x_i) y_i / (prior_weight + kappa(x))
    var(x)  = variance / (prior_weight + kappa(x))

a zero prior mean worth ``prior_weight`` pseudo-samples (so unsupported actions predict 0 bits,
as eq. (4)'s GP does far from its samples, and their variance is large) and ``variance`` the
spread of one sample (fitted by the trainer). Costs ``O(n m)``: no matrix to factor.
"""

from __future__ import annotations

from typing import ClassVar

import torch

from torch_explore.models.base import (
    check_heading_inputs,
    check_positive_setting,
    check_queries,
    check_training_data,
)
from torch_explore.models.hyperparameters import Hyperparameters
from torch_explore.models.kernels import sparse_kernel

__all__ = ["BKISurrogate"]


class BKISurrogate:
    """BKI regression with a sparse kernel: ``fit(X, y, mask).predict(Xs)``.

    Args:
        lengthscale: the kernel's support radius in metres (> 0; fitted by the trainer).
        variance: the variance of one sample in bits^2 (> 0): ``var = variance / (w + kappa)``.
        prior_weight: ``w``, the zero prior mean's weight in pseudo-samples (> 0; default
            1e-3, BGKOctoMap's prior pseudo-count).
        heading_lengthscale: the sparse kernel's support on the headings' chord, for poses
            ``(x, y, theta)`` (:func:`~torch_explore.models.kernels.sparse_kernel`).

    Example:
        >>> X = torch.tensor([[0.0, 0.0], [0.1, 0.0]], dtype=torch.float64)
        >>> y = torch.tensor([10.0, 10.0], dtype=torch.float64)
        >>> bki = BKISurrogate(0.5, 4.0).fit(X, y)
        >>> mean, var = bki.predict(torch.tensor([[0.0, 0.0], [5.0, 5.0]], dtype=torch.float64))
        >>> [round(float(v), 2) for v in mean]  # near the samples, and unsupported: the prior
        [9.99, 0.0]
    """

    #: BKI has a variance (``variance / (w + kappa)``): UCB applies to it
    has_variance: ClassVar[bool] = True

    def __init__(
        self,
        lengthscale: float,
        variance: float,
        prior_weight: float = 1e-3,
        heading_lengthscale: float | None = None,
    ) -> None:
        for name, v in (("lengthscale", lengthscale), ("variance", variance),
                        ("prior_weight", prior_weight)):  # fmt: skip
            check_positive_setting(name, v)
        if heading_lengthscale is not None:
            check_positive_setting("heading_lengthscale", heading_lengthscale)
        self.heading_lengthscale = heading_lengthscale
        self.lengthscale = float(lengthscale)
        self.variance = float(variance)
        self.prior_weight = float(prior_weight)
        self._fitted: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None  # X, y, mask

    @classmethod
    def from_hyperparameters(cls, hp: Hyperparameters) -> BKISurrogate:
        """The BKI estimate of the trainer's :class:`~torch_explore.models.Hyperparameters`
        (``bki_lengthscale``, ``bki_variance``, ``bki_heading_lengthscale``)."""
        return cls(hp.bki_lengthscale, hp.bki_variance,
                   heading_lengthscale=hp.bki_heading_lengthscale)  # fmt: skip

    def fit(
        self,
        X: torch.Tensor,
        y: torch.Tensor,
        mask: torch.Tensor | None = None,
        *,
        validate: bool = True,
    ) -> BKISurrogate:
        """Condition on `*B x n x 2` samples with `*B x n` MI (``mask`` `*B x n`)."""
        mask = check_training_data(X, y, mask, validate)
        check_heading_inputs(X, self.heading_lengthscale, "BKI",
                             "Hyperparameters.bki_heading_lengthscale")  # fmt: skip
        self._fitted = (X, torch.where(mask, y, torch.zeros_like(y)), mask.to(X.dtype))
        return self

    def predict(
        self, Xs: torch.Tensor, variance: bool = True
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """`*B x m` mean and variance at `*B x m x 2` queries (variance None if not asked)."""
        check_queries(self._fitted, Xs)
        X, y, m = self._fitted
        k = sparse_kernel(X, Xs, self.lengthscale, self.heading_lengthscale) * m.unsqueeze(-1)
        kappa = self.prior_weight + k.sum(dim=-2)
        mean = (k * y.unsqueeze(-1)).sum(dim=-2) / kappa
        return mean, (self.variance / kappa if variance else None)
