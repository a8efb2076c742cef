"""epsilon-SVR of MI over the action space with the precomputed Matérn kernel (eq. 7).

Two backends solve the same dual problem

    min_{a, a*}  1/2 (a - a*)^T K (a - a*) + eps sum (a + a*) - y^T (a - a*)
    s.t.         sum (a - a*) = 0,   0 <= a, a* <= C,

and predict ``f(x) = sum_i (a_i - a*_i) k(x_i, x) + b``:

* ``"sklearn"``: scikit-learn's ``SVR(kernel="precomputed")`` (LIBSVM), one batch item at a
  time: the reference.
* ``"torch"`` (default): a batched primal-dual interior-point method (path following with
  centring 0.1, float64), many trials in one tensor program: every iteration is one batched
  ``(2n+1) x (2n+1)`` linear solve. The bias is ``b = -nu``, the multiplier of the equality
  constraint, which equals LIBSVM's whenever a support vector lies strictly inside the box
  (when none does, LIBSVM takes the middle of an interval of optimal biases and the
  interior-point method its analytic centre).

Masked samples (trials with fewer samples) get a large linear cost and no kernel entries, so
their coefficients stay at 0. With a single sample, constant or all-zero targets, the solution
is ``a = a* = 0`` and ``b`` the centre of the targets' tube: never NaN.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import torch

from torch_explore.exceptions import ConfigurationError, InvalidValueError
from torch_explore.fused.regression import svr_dual
from torch_explore.models.base import (
    MaternHyperparameters,
    check_heading_inputs,
    check_queries,
    check_training_data,
)
from torch_explore.models.hyperparameters import Hyperparameters
from torch_explore.models.kernels import matern_kernel, weighted_kernel_sum

__all__ = ["SVR_BACKENDS", "SVRSurrogate", "solve_svr_dual"]

#: The SVR backends.
SVR_BACKENDS = ("torch", "sklearn")


def solve_svr_dual(
    K: torch.Tensor,
    y: torch.Tensor,
    C: float,
    epsilon: float,
    mask: torch.Tensor | None = None,
    iterations: int = 60,
    tol: float = 1e-10,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Solve a batch of epsilon-SVR duals with a primal-dual interior-point method.

    Args:
        K: `*B x n x n` kernel matrices (positive semi-definite).
        y: `*B x n` targets.
        C: the box bound (> 0).
        epsilon: the tube half-width (>= 0).
        mask: `*B x n` bool, False for samples to ignore.
        iterations: most interior-point iterations.
        tol: stop once every item's scaled duality gap and residuals are below this.

    Returns:
        ``(beta, b)``: `*B x n` coefficients ``a - a*`` and the `*B` bias, in ``y``'s dtype.
    """
    batch, n = y.shape[:-1], y.shape[-1]
    out_dtype = y.dtype
    Kd = K.to(torch.float64).reshape(-1, n, n)
    yd = y.to(torch.float64).reshape(-1, n)
    bf = yd.shape[0]
    m = torch.ones_like(yd, dtype=torch.bool) if mask is None else mask.reshape(-1, n).to(yd.device)
    if n == 0:
        return y.new_zeros((*batch, 0)), y.new_zeros(batch)
    md = m.to(torch.float64)
    dual = svr_dual(Kd, yd, md, C, epsilon, iterations, tol)  # the same method, item by item
    if dual is not None:
        beta, bias = dual
        return beta.reshape(*batch, n).to(out_dtype), bias.reshape(batch).to(out_dtype)
    # scale targets so the problem is O(1): beta and b scale with y
    scale = (yd.abs() * md).amax(dim=1).clamp_min(epsilon)  # Bf
    scale = torch.where(scale > 0, scale, torch.ones_like(scale))
    ys = yd * md / scale.unsqueeze(1)
    eps = epsilon / scale
    cap = C / scale  # Bf, the box
    Km = Kd * (md.unsqueeze(2) * md.unsqueeze(1))
    Q = torch.cat((torch.cat((Km, -Km), 2), torch.cat((-Km, Km), 2)), 1)  # Bf x 2n x 2n
    big = 1e3 * (1.0 + eps + cap * Km.diagonal(dim1=1, dim2=2).amax(dim=1).clamp_min(1.0))
    cost_m = torch.where(m, 0.0, big.unsqueeze(1))  # masked samples: pushed to 0
    c = torch.cat((eps.unsqueeze(1) - ys + cost_m, eps.unsqueeze(1) + ys + cost_m), 1)
    a = torch.cat((torch.ones(n, dtype=torch.float64), -torch.ones(n, dtype=torch.float64)))
    a = a.to(yd.device).expand(bf, 2 * n)
    u = cap.unsqueeze(1).expand(bf, 2 * n)
    z = 0.5 * u.clone()
    lam = torch.ones_like(z)
    mu = torch.ones_like(z)
    nu = torch.zeros(bf, dtype=torch.float64, device=yd.device)
    sigma = 0.1
    eye_pad = torch.zeros(bf, 2 * n + 1, 2 * n + 1, dtype=torch.float64, device=yd.device)
    for it in range(iterations):
        s_up = u - z
        gap = ((lam * z).sum(1) + (mu * s_up).sum(1)) / (4 * n)  # Bf, mean complementarity
        r_d = torch.einsum("bij,bj->bi", Q, z) + c - a * nu.unsqueeze(1) - lam + mu
        r_p = (a * z).sum(1)
        if it % 5 == 4 and bool(
            ((gap < tol) & (r_d.abs().amax(1) < tol) & (r_p.abs() < tol)).all()
        ):
            break
        t = (sigma * gap).unsqueeze(1)
        D = lam / z + mu / s_up
        rhs = -r_d + (t / z - lam) - (t / s_up - mu)
        M = eye_pad.clone()
        M[:, : 2 * n, : 2 * n] = Q + torch.diag_embed(D)
        M[:, : 2 * n, 2 * n] = -a
        M[:, 2 * n, : 2 * n] = a
        sol = torch.linalg.solve(M, torch.cat((rhs, -r_p.unsqueeze(1)), 1))
        dz, dnu = sol[:, : 2 * n], sol[:, 2 * n]
        dlam = (t - lam * z - lam * dz) / z
        dmu = (t - mu * s_up + mu * dz) / s_up

        def max_step(v: torch.Tensor, dv: torch.Tensor) -> torch.Tensor:
            ratio = torch.where(dv < 0, -v / dv, torch.full_like(v, math.inf))
            return ratio.amin(dim=1)

        step = torch.stack(
            (max_step(z, dz), max_step(s_up, -dz), max_step(lam, dlam), max_step(mu, dmu))
        ).amin(dim=0)
        step = (0.99 * step).clamp(max=1.0).unsqueeze(1)
        # an item whose Newton step is not finite keeps its iterate: in a batch the loop runs
        # on until every item has converged, and an item converged long before can reach
        # z = 0 and a 0 / 0 (its NaN was the prediction before this guard; the values of
        # every item whose steps stay finite are unchanged by it)
        dn = step.squeeze(1) * dnu
        moves = (step * dz, step * dlam, step * dmu)
        finite = torch.isfinite(dn) & torch.stack([torch.isfinite(d).all(1) for d in moves]).all(0)
        keep = finite.unsqueeze(1)
        z = torch.where(keep, z + moves[0], z)
        lam = torch.where(keep, lam + moves[1], lam)
        mu = torch.where(keep, mu + moves[2], mu)
        nu = torch.where(finite, nu + dn, nu)
    beta = (z[:, :n] - z[:, n:]) * md * scale.unsqueeze(1)
    b = -nu * scale
    return beta.reshape(*batch, n).to(out_dtype), b.reshape(batch).to(out_dtype)


class SVRSurrogate:
    """epsilon-SVR with the Matérn kernel: ``fit(X, y).predict(Xs)`` returns ``(mean, None)``.

    Args:
        hyperparameters: the kernel's :class:`MaternHyperparameters` (``noise`` and ``mean``
            are not used by the SVR).
        C: the regularisation bound (> 0), in bits.
        epsilon: the tube half-width (>= 0), in bits.
        backend: ``"torch"`` (batched interior point, default) or ``"sklearn"`` (LIBSVM).

    Example:
        >>> hp = MaternHyperparameters(nu=2.5, lengthscale=0.2, outputscale=1.0)
        >>> X = torch.tensor([[0.0, 0.0], [0.1, 0.0], [0.0, 0.2], [0.2, 0.2]], dtype=torch.float64)
        >>> y = torch.tensor([1.0, 2.0, 0.5, 1.5], dtype=torch.float64)
        >>> mean, var = SVRSurrogate(hp, C=10.0, epsilon=0.1).fit(X, y).predict(X)
        >>> bool((mean - y).abs().max() <= 0.1 + 1e-6), var is None
        (True, True)
    """

    #: the SVR has no predictive variance: ``predict(Xs, variance=True)`` raises
    has_variance: ClassVar[bool] = False

    def __init__(
        self,
        hyperparameters: MaternHyperparameters,
        C: float = 10.0,
        epsilon: float = 0.1,
        backend: str = "torch",
    ) -> None:
        if not (math.isfinite(C) and C > 0):
            raise ConfigurationError(f"C must be a positive number, got {C!r}")
        if not (math.isfinite(epsilon) and epsilon >= 0):
            raise ConfigurationError(f"epsilon must be a non-negative number, got {epsilon!r}")
        if backend not in SVR_BACKENDS:
            raise InvalidValueError(f"backend must be one of {SVR_BACKENDS}, got {backend!r}")
        self.hyperparameters = hyperparameters
        self.C = float(C)
        self.epsilon = float(epsilon)
        self.backend = backend
        self._fitted: tuple | None = None

    @classmethod
    def from_hyperparameters(cls, hp: Hyperparameters, backend: str = "torch") -> SVRSurrogate:
        """The SVR of the trainer's :class:`~torch_explore.models.Hyperparameters`: the GP's
        Matérn kernel (``hp.gp``), ``hp.svr_C`` and ``hp.svr_epsilon``."""
        return cls(hp.gp, hp.svr_C, hp.svr_epsilon, backend=backend)

    def _kernel(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        hp = self.hyperparameters
        return matern_kernel(a, b, hp.nu, hp.lengthscale, hp.outputscale, hp.heading_lengthscale)

    def fit(
        self,
        X: torch.Tensor,
        y: torch.Tensor,
        mask: torch.Tensor | None = None,
        *,
        validate: bool = True,
    ) -> SVRSurrogate:
        """Fit the SVR to `*B x n x 2` inputs and `*B x n` targets (``mask`` `*B x n`).

        ``validate=False`` skips the input checks (for callers that built the data).
        """
        mask = check_training_data(X, y, mask, validate)
        check_heading_inputs(X, self.hyperparameters.heading_lengthscale, "the SVR")
        K = self._kernel(X, X)
        if y.shape[-1] == 0:  # no sample: the prediction is 0 bits everywhere (as the GP's prior)
            self._fitted = (X, y.new_zeros(y.shape), y.new_zeros(y.shape[:-1]))
            return self
        if self.backend == "torch":
            beta, b = solve_svr_dual(K, y, self.C, self.epsilon, mask)
        else:
            beta, b = self._fit_sklearn(K, y, mask)
        self._fitted = (X, beta * mask.to(beta.dtype), b)
        return self

    def _fit_sklearn(self, K: torch.Tensor, y: torch.Tensor, mask: torch.Tensor):
        from sklearn.svm import SVR

        n = y.shape[-1]
        Kf = K.reshape(-1, n, n).detach().cpu().double().numpy()
        yf = y.reshape(-1, n).detach().cpu().double().numpy()
        mf = mask.reshape(-1, n).cpu().numpy()
        beta = np.zeros_like(yf)
        b = np.zeros(yf.shape[0])
        for i in range(yf.shape[0]):  # the reference: one LIBSVM problem per batch item
            keep = np.nonzero(mf[i])[0]
            if keep.size == 0:
                continue
            model = SVR(kernel="precomputed", C=self.C, epsilon=self.epsilon, tol=1e-8)
            model.fit(Kf[i][np.ix_(keep, keep)], yf[i, keep])
            beta[i, keep[model.support_]] = model.dual_coef_[0]
            b[i] = model.intercept_[0]
        return (
            torch.from_numpy(beta).to(y).reshape(y.shape),
            torch.from_numpy(b).to(y).reshape(y.shape[:-1]),
        )

    def predict(self, Xs: torch.Tensor, variance: bool = False) -> tuple[torch.Tensor, None]:
        """`*B x m` predictions at `*B x m x 2` positions, and None (no variance).

        Args:
            Xs: `*B x m x 2` query positions (or `*B x m x 3` poses).
            variance: must be False: the SVR has no predictive variance (the argument is
                every surrogate's, so that code written against the GP or BKI says what it
                needs).

        Raises:
            InvalidValueError: ``variance=True``.
        """
        if variance:
            raise InvalidValueError(
                "the SVR has no predictive variance: call predict(Xs, variance=False), or use "
                "a surrogate with one (GP, BKI) for an acquisition that needs it (UCB)"
            )
        check_queries(self._fitted, Xs)
        X, beta, b = self._fitted
        hp = self.hyperparameters
        mean = weighted_kernel_sum(X, beta, Xs, hp.nu, hp.lengthscale, hp.outputscale,
                                   hp.heading_lengthscale)  # fmt: skip
        return mean + b.unsqueeze(-1), None
