"""The fused regression operations, typed wrappers of the Matérn GP's and the SVR's kernels
for :mod:`torch_explore.models`: the GP's Cholesky fit (and its posterior mean at queries in
the same call), a kernel machine's posterior mean and the GP's latent variance, and the SVR's
interior-point dual.

The kernels compute in float64; the inputs are passed as kernel features (``(x, y)``, or
``(x, y, cos theta, sin theta)`` of poses: ``models.kernels.kernel_inputs``) and the Matérn
smoothness as its index in ``models.kernels.NU_VALUES``."""

from __future__ import annotations

import math

import numpy as np
import torch

from torch_explore.fused.registry import array, fused_operation, launch, runs_fused

__all__ = ["gp_fit", "posterior", "svr_dual"]


def _f64(t: torch.Tensor, bf: int, *shape: int) -> np.ndarray:
    """`Bf x shape` float64 C-ordered copy (or view) of ``t``'s values."""
    return t.detach().to(torch.float64).reshape(bf, *shape).contiguous().numpy()


def _features(f: torch.Tensor, bf: int) -> np.ndarray:
    """`Bf x n x F` float64 kernel features of `*B x n x F` ``f``."""
    return _f64(f, bf, *f.shape[-2:])


@fused_operation("gp_fit", "gp_fit_predict", reference="torch_explore.models.gp:GPSurrogate.fit",
                 owner="torch_explore.models.gp", exact=False)  # fmt: skip
def gp_fit(
    features: torch.Tensor,
    y: torch.Tensor,
    m: torch.Tensor,
    nu_code: int,
    lengthscale: float,
    outputscale: float,
    heading_lengthscale: float,
    noise: float,
    mean: float,
    queries: torch.Tensor | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, bool] | None:
    """The GP's fit by the ``gp_fit`` kernel (float64 inside) and, with ``queries``, the
    posterior mean there in the same call (``gp_fit_predict``).

    Args:
        features: `*B x n x F` kernel features of the samples; ``y`` `*B x n` targets;
            ``m`` `*B x n` mask as 1.0 / 0.0.
        nu_code: the index of the Matérn smoothness; the other hyperparameters as numbers
            (``heading_lengthscale`` 1.0 for positions).
        queries: `*B x q x F` kernel features of the queries, or None.

    Returns:
        ``(chol, alpha, mean, ok)``: NumPy `Bf x n x n` and `Bf x n` float64, the `Bf x q`
        mean (None without queries), and False where the kernel matrix is not positive
        definite even with jitter; None where the kernel cannot run on these tensors.
    """
    if not runs_fused(features, y) or (queries is not None and not runs_fused(queries)):
        return None
    n = features.shape[-2]
    bf = math.prod(features.shape[:-2])
    chol = np.zeros((bf, n, n))
    alpha = np.zeros((bf, n))
    q = () if queries is None else (_features(queries, bf),)
    out = () if queries is None else (np.empty((bf, queries.shape[-2])),)
    args = (_features(features, bf), _f64(y, bf, n), _f64(m, bf, n), *q, nu_code,
            float(lengthscale), float(outputscale), float(heading_lengthscale), float(noise),
            float(mean), chol, alpha, *out)  # fmt: skip
    name = "gp_fit" if queries is None else "gp_fit_predict"
    ran, ok = launch(name, args, batch=bf if out else 1)
    if not ran:
        return None
    return chol, alpha, out[0] if out else None, bool(ok)


@fused_operation("gp_predict", reference="torch_explore.models.gp:GPSurrogate.predict",
                 owner="torch_explore.models.kernels", exact=False)  # fmt: skip
def posterior(
    features: torch.Tensor,
    weights: torch.Tensor,
    queries: torch.Tensor,
    nu_code: int,
    lengthscale: float,
    outputscale: float,
    heading_lengthscale: float,
    dtype: torch.dtype,
    mean: float = 0.0,
    mask: torch.Tensor | None = None,
    chol: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor | None] | None:
    """``mean + sum_i k(x1_i, x2_j) m_i w_i`` by the ``gp_predict`` kernel, without forming
    the kernel matrix, and with a Cholesky factor ``chol`` the latent variance
    ``outputscale - |L^-1 k|^2`` (clamped at 0).

    Args:
        features: `*B x n x F` kernel features of the inputs; ``weights`` `*B x n`;
            ``queries`` `*B x q x F` kernel features of the queries.
        nu_code, lengthscale, outputscale, heading_lengthscale: the Matérn kernel.
        dtype: the results' dtype.
        mean: the prior mean added.
        mask: `*B x n` 1.0 / 0.0 (default all 1).
        chol: `*B x n x n`, or None for no variance.

    Returns:
        ``(mean, variance)`` `*B x q` each (variance None without ``chol``), or None where
        the kernel cannot run on these tensors.
    """
    if not runs_fused(features, weights, queries):
        return None
    batch, n, q = features.shape[:-2], features.shape[-2], queries.shape[-2]
    bf = math.prod(batch)
    variance = chol is not None
    out = np.empty((bf, q))
    var = np.empty((bf, q) if variance else (0, 0))
    args = (_features(features, bf), np.ones((bf, n)) if mask is None else _f64(mask, bf, n),
            _f64(chol, bf, n, n) if variance else np.empty((bf, 1, 1)), _f64(weights, bf, n),
            _features(queries, bf), nu_code, float(lengthscale), float(outputscale),
            float(heading_lengthscale), float(mean), variance, out, var)  # fmt: skip
    if not launch("gp_predict", args, batch=bf)[0]:
        return None
    out_mean = torch.from_numpy(out).to(dtype).reshape(*batch, q)
    return out_mean, torch.from_numpy(var).to(dtype).reshape(*batch, q) if variance else None


@fused_operation("svr_dual", reference="torch_explore.models.svr:solve_svr_dual",
                 owner="torch_explore.models.svr", exact=False)  # fmt: skip
def svr_dual(
    K: torch.Tensor,
    y: torch.Tensor,
    m: torch.Tensor,
    C: float,
    epsilon: float,
    iterations: int,
    tol: float,
) -> tuple[torch.Tensor, torch.Tensor] | None:
    """The SVR's interior-point dual, item by item, by the ``svr_dual`` kernel (to the
    method's tolerance).

    Args:
        K: `Bf x n x n` float64 kernel matrices; ``y`` `Bf x n` float64 targets; ``m``
            `Bf x n` float64 mask.
        C, epsilon, iterations, tol: as ``models.svr.solve_svr_dual``.

    Returns:
        ``(beta, bias)``: `Bf x n` and `Bf` float64, or None where the kernel cannot run.
    """
    if not runs_fused(K, y):
        return None
    bf, n = y.shape
    beta, bias = y.new_empty(bf, n), y.new_empty(bf)
    args = (array(K), array(y), array(m), float(C), float(epsilon), int(iterations),
            float(tol), beta.numpy(), bias.numpy())  # fmt: skip
    if not launch("svr_dual", args, batch=bf)[0]:
        return None
    return beta, bias
