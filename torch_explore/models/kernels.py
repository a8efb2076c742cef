"""The Matérn kernel of eq. (6) as a plain batched function, shared by the GP and the SVR."""

from __future__ import annotations

import math

import torch

__all__ = ["NU_VALUES", "matern_kernel", "sparse_kernel"]

#: The smoothness values with closed forms (the half-integers GPyTorch and sklearn support).
NU_VALUES = (0.5, 1.5, 2.5)


def matern_kernel(
    x1: torch.Tensor,
    x2: torch.Tensor,
    nu: float,
    lengthscale: float,
    outputscale: float = 1.0,
) -> torch.Tensor:
    """``outputscale * Matern_nu(|x1 - x2| / lengthscale)``, eq. (6) of the paper.

    With ``d = |x - x'| / lengthscale``:

    * ``nu = 0.5``: ``exp(-d)``
    * ``nu = 1.5``: ``(1 + sqrt(3) d) exp(-sqrt(3) d)``
    * ``nu = 2.5``: ``(1 + sqrt(5) d + 5 d^2 / 3) exp(-sqrt(5) d)``

    the same forms as ``gpytorch.kernels.MaternKernel`` and ``sklearn...kernels.Matern``.

    Args:
        x1: `*B x n x D` inputs.
        x2: `*B x m x D` inputs.
        nu: smoothness, one of :data:`NU_VALUES`.
        lengthscale: the length scale (same units as the inputs, metres here).
        outputscale: the kernel's variance.

    Returns:
        `*B x n x m` kernel matrix.

    Example:
        >>> x = torch.tensor([[0.0, 0.0], [0.3, 0.4]])
        >>> round(float(matern_kernel(x, x, 0.5, 0.5)[0, 1]), 6)  # exp(-0.5 / 0.5)
        0.367879
    """
    if nu not in NU_VALUES:
        raise ValueError(f"nu must be one of {NU_VALUES}, got {nu!r}")
    # exact pairwise distances (cdist's matmul shortcut would lose digits), ~30x faster here
    # than materialising the *B x n x m x D differences
    d = torch.cdist(x1, x2, compute_mode="donot_use_mm_for_euclid_dist") / lengthscale
    if nu == 0.5:
        k = torch.exp(-d)
    elif nu == 1.5:
        s = math.sqrt(3.0) * d
        k = (1.0 + s) * torch.exp(-s)
    else:
        s = math.sqrt(5.0) * d
        k = (1.0 + s + s * s / 3.0) * torch.exp(-s)
    return outputscale * k


def sparse_kernel(x1: torch.Tensor, x2: torch.Tensor, lengthscale: float) -> torch.Tensor:
    """The sparse kernel of Melkumyan and Ramos (2009), used by Bayesian kernel inference.

    With ``d = |x - x'| / lengthscale``: ``((2 + cos(2 pi d)) / 3) (1 - d) + sin(2 pi d) /
    (2 pi)`` for ``d < 1`` and 0 beyond; 1 at ``d = 0``, smooth, positive semi-definite.

    Args:
        x1: `*B x n x D` inputs.
        x2: `*B x m x D` inputs.
        lengthscale: the support radius (same units as the inputs, metres here).

    Returns:
        `*B x n x m` kernel matrix.

    Example:
        >>> x = torch.tensor([[0.0, 0.0], [0.5, 0.0], [2.0, 0.0]])
        >>> [round(float(v), 4) for v in sparse_kernel(x[:1], x, 1.0)[0]]
        [1.0, 0.1667, 0.0]
    """
    d = torch.cdist(x1, x2, compute_mode="donot_use_mm_for_euclid_dist") / lengthscale
    two_pi_d = 2.0 * math.pi * d
    k = (2.0 + torch.cos(two_pi_d)) / 3.0 * (1.0 - d) + torch.sin(two_pi_d) / (2.0 * math.pi)
    return torch.where(d < 1.0, k, torch.zeros_like(k))
