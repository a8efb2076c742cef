"""The Matérn kernel of eq. (6) as a plain batched function, shared by the GP and the SVR."""

from __future__ import annotations

import math

import torch

from torch_explore.fused.regression import posterior

__all__ = [
    "NU_VALUES",
    "fused_posterior",
    "heading_features",
    "kernel_inputs",
    "matern_kernel",
    "sparse_kernel",
    "weighted_kernel_sum",
]

#: The smoothness values with closed forms (the half-integers GPyTorch and sklearn support).
NU_VALUES = (0.5, 1.5, 2.5)


def matern_kernel(
    x1: torch.Tensor,
    x2: torch.Tensor,
    nu: float,
    lengthscale: float,
    outputscale: float = 1.0,
    heading_lengthscale: float | None = None,
) -> torch.Tensor:
    """``outputscale * Matern_nu(|x1 - x2| / lengthscale)``, eq. (6) of the paper.

    With ``d = |x - x'| / lengthscale``:

    * ``nu = 0.5``: ``exp(-d)``
    * ``nu = 1.5``: ``(1 + sqrt(3) d) exp(-sqrt(3) d)``
    * ``nu = 2.5``: ``(1 + sqrt(5) d + 5 d^2 / 3) exp(-sqrt(5) d)``

    the same forms as ``gpytorch.kernels.MaternKernel`` and ``sklearn...kernels.Matern``.

    Poses ``(x, y, theta)`` (``D = 3``) take the product of the Matérn kernel of the positions
    and the Matérn kernel (same ``nu``) of the headings' chordal distance
    ``|(cos t, sin t) - (cos t', sin t')| = 2 |sin((t - t') / 2)|`` over
    ``heading_lengthscale``: it wraps around (``t`` and ``t + 2 pi`` are the same heading), and
    as a product of positive-definite kernels (the second a Matérn kernel restricted to the unit
    circle in the plane) it is positive definite.

    Args:
        x1: `*B x n x D` inputs (``D = 2`` positions; ``D = 3`` poses with a heading).
        x2: `*B x m x D` inputs.
        nu: smoothness, one of :data:`NU_VALUES`.
        lengthscale: the length scale (same units as the inputs, metres here).
        outputscale: the kernel's variance.
        heading_lengthscale: the headings' length scale on the chord (required when
            ``D = 3``; a chord of 1 is a turn of 60 degrees).

    Returns:
        `*B x n x m` kernel matrix.

    Example:
        >>> x = torch.tensor([[0.0, 0.0], [0.3, 0.4]])
        >>> round(float(matern_kernel(x, x, 0.5, 0.5)[0, 1]), 6)  # exp(-0.5 / 0.5)
        0.367879
        >>> p = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, 2 * math.pi]])  # the same pose
        >>> round(float(matern_kernel(p, p, 2.5, 0.5, 1.0, heading_lengthscale=1.0)[0, 1]), 6)
        1.0
    """
    if nu not in NU_VALUES:
        raise ValueError(f"nu must be one of {NU_VALUES}, got {nu!r}")
    if x1.shape[-1] == 3:
        if heading_lengthscale is None:
            raise ValueError("poses (x, y, theta) need a heading_lengthscale")
        a, b = heading_features(x1), heading_features(x2)
        return (outputscale * _matern(_distance(a[..., :2], b[..., :2]) / lengthscale, nu)
                * _matern(_distance(a[..., 2:], b[..., 2:]) / heading_lengthscale, nu))  # fmt: skip
    return outputscale * _matern(_distance(x1, x2) / lengthscale, nu)


def heading_features(x: torch.Tensor) -> torch.Tensor:
    """`... x 4` ``(x, y, cos theta, sin theta)`` of poses `... x 3`: the heading on the unit
    circle, where Euclidean distance is the chordal distance of :func:`matern_kernel`."""
    theta = x[..., 2:3]
    return torch.cat((x[..., :2], torch.cos(theta), torch.sin(theta)), dim=-1)


def kernel_inputs(x: torch.Tensor) -> torch.Tensor:
    """The fused kernels' features of `*B x n x D` inputs: ``(x, y)`` positions as they are,
    or :func:`heading_features` of poses."""
    return x if x.shape[-1] == 2 else heading_features(x)


def fused_posterior(
    x1: torch.Tensor,
    weights: torch.Tensor,
    x2: torch.Tensor,
    nu: float,
    lengthscale: float,
    outputscale: float,
    heading_lengthscale: float | None,
    mean: float = 0.0,
    mask: torch.Tensor | None = None,
    chol: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor | None] | None:
    """``mean + sum_i k(x1_i, x2_j) m_i w_i`` (`*B x m`, ``x2``'s dtype) on the fused path
    (:func:`torch_explore.fused.regression.posterior`), and with a Cholesky factor ``chol``
    (`*B x n x n`) the latent variance ``outputscale - |L^-1 k|^2`` (clamped at 0); None where
    the kernel cannot run.

    Args:
        x1: `*B x n x D` inputs, ``weights`` `*B x n`, ``x2`` `*B x m x D` queries.
        mask: `*B x n` 1.0 / 0.0 (default all 1).
    """
    return posterior(kernel_inputs(x1), weights, kernel_inputs(x2), NU_VALUES.index(nu),
                     lengthscale, outputscale, heading_lengthscale or 1.0, x2.dtype, mean, mask,
                     chol)  # fmt: skip


def weighted_kernel_sum(
    x1: torch.Tensor,
    weights: torch.Tensor,
    x2: torch.Tensor,
    nu: float,
    lengthscale: float,
    outputscale: float = 1.0,
    heading_lengthscale: float | None = None,
) -> torch.Tensor:
    """``sum_i k(x1_i, x2_j) w_i``: `*B x m` for `*B x n x D` ``x1``, `*B x n` ``weights``
    and `*B x m x D` ``x2`` (a kernel machine's prediction without its bias).

    On CPU without gradients the fused kernel evaluates it in float64 without forming the
    `n x m` matrix (the eager value to rounding); elsewhere ``(matern_kernel(x1, x2) *
    weights[..., None]).sum(-2)``.
    """
    valid = nu in NU_VALUES and (x1.shape[-1] == 2 or heading_lengthscale is not None)
    if valid:
        out = fused_posterior(x1, weights, x2, nu, lengthscale, outputscale, heading_lengthscale)
        if out is not None:
            return out[0]
    k = matern_kernel(x1, x2, nu, lengthscale, outputscale, heading_lengthscale)
    return (k * weights.unsqueeze(-1)).sum(dim=-2)


def _distance(x1: torch.Tensor, x2: torch.Tensor) -> torch.Tensor:
    # exact pairwise distances (cdist's matmul shortcut would lose digits), ~30x faster here
    # than materialising the *B x n x m x D differences
    return torch.cdist(x1, x2, compute_mode="donot_use_mm_for_euclid_dist")


def _matern(d: torch.Tensor, nu: float) -> torch.Tensor:
    """The Matérn correlation of scaled distances ``d``."""
    if nu == 0.5:
        return torch.exp(-d)
    if nu == 1.5:
        s = math.sqrt(3.0) * d
        return (1.0 + s) * torch.exp(-s)
    s = math.sqrt(5.0) * d
    return (1.0 + s + s * s / 3.0) * torch.exp(-s)


def sparse_kernel(
    x1: torch.Tensor,
    x2: torch.Tensor,
    lengthscale: float,
    heading_lengthscale: float | None = None,
) -> torch.Tensor:
    """The sparse kernel of Melkumyan and Ramos (2009), used by Bayesian kernel inference.

    With ``d = |x - x'| / lengthscale``: ``((2 + cos(2 pi d)) / 3) (1 - d) + sin(2 pi d) /
    (2 pi)`` for ``d < 1`` and 0 beyond; 1 at ``d = 0``, smooth, positive semi-definite (in up
    to three dimensions). Over poses ``(x, y, theta)`` it is the product of that kernel of the
    positions and of the headings' chordal distance over ``heading_lengthscale`` (the chord lies
    in the plane, so the factor is positive semi-definite too), as :func:`matern_kernel`.

    Args:
        x1: `*B x n x D` inputs (``D = 3``: poses with a heading).
        x2: `*B x m x D` inputs.
        lengthscale: the support radius (same units as the inputs, metres here).
        heading_lengthscale: the headings' support radius on the chord (required for poses).

    Returns:
        `*B x n x m` kernel matrix.

    Example:
        >>> x = torch.tensor([[0.0, 0.0], [0.5, 0.0], [2.0, 0.0]])
        >>> [round(float(v), 4) for v in sparse_kernel(x[:1], x, 1.0)[0]]
        [1.0, 0.1667, 0.0]
    """
    if x1.shape[-1] == 3:
        if heading_lengthscale is None:
            raise ValueError("poses (x, y, theta) need a heading_lengthscale")
        a, b = heading_features(x1), heading_features(x2)
        return (_sparse(_distance(a[..., :2], b[..., :2]) / lengthscale)
                * _sparse(_distance(a[..., 2:], b[..., 2:]) / heading_lengthscale))  # fmt: skip
    return _sparse(_distance(x1, x2) / lengthscale)


def _sparse(d: torch.Tensor) -> torch.Tensor:
    """The Melkumyan-Ramos correlation of scaled distances ``d``."""
    two_pi_d = 2.0 * math.pi * d
    k = (2.0 + torch.cos(two_pi_d)) / 3.0 * (1.0 - d) + torch.sin(two_pi_d) / (2.0 * math.pi)
    return torch.where(d < 1.0, k, torch.zeros_like(k))
