"""Gaussian-process regression of MI over the action space (paper eqs. 4-5).

Two backends compute the same posterior of the latent function with fixed hyperparameters:

* ``"gpytorch"``: a GPyTorch ``ExactGP`` (``ZeroMean`` as in eq. (4), or ``ConstantMean`` when
  asked for, ``ScaleKernel(MaternKernel(nu))``, ``GaussianLikelihood``) with ``batch_shape``
  for many trials; the source of truth, and the model the trainer fits by marginal likelihood.
* ``"cholesky"`` (default): the same equations solved directly with one batched Cholesky
  factorisation, without GPyTorch's per-call machinery (lazy tensors, caches, settings), which
  for 10-20 samples costs more than the solve itself. Tests hold it equal to the GPyTorch model
  and to scikit-learn's ``GaussianProcessRegressor``.

Samples can be masked out per batch item (trials whose action space held fewer actions):
a masked sample gets an identity row in the kernel matrix and a zero residual, so it has no
effect. Degenerate data never produces NaN: duplicate inputs are handled by the noise term and,
should the factorisation still fail, by jitter growing from 1e-6 of the outputscale; with no
sample at all the prediction is the prior.
"""

from __future__ import annotations

from typing import ClassVar

import gpytorch
import torch

from torch_explore.exceptions import InvalidValueError
from torch_explore.fused.decision import gp_space_values
from torch_explore.fused.regression import gp_fit
from torch_explore.models.base import (
    PRIOR_MEANS,
    MaternHyperparameters,
    check_heading_inputs,
    check_queries,
    check_training_data,
)
from torch_explore.models.hyperparameters import Hyperparameters
from torch_explore.models.kernels import (
    NU_VALUES,
    fused_posterior,
    heading_features,
    kernel_inputs,
    matern_kernel,
)

__all__ = ["BACKENDS", "GPSurrogate", "MaternExactGP", "make_likelihood", "robust_cholesky"]

#: The GP backends.
BACKENDS = ("cholesky", "gpytorch")

_NO_BATCH = torch.Size()


class MaternExactGP(gpytorch.models.ExactGP):
    """The GPyTorch model: zero (eq. 4) or constant mean, scaled Matérn kernel, Gaussian
    likelihood.

    Models don't fit themselves: this module only builds its mean and covariance; the trainer
    (``torch_explore.training``) owns the optimisation.

    Args:
        train_x: `*B x n x 2` inputs (or None to set later with ``set_train_data``).
        train_y: `*B x n` targets.
        likelihood: a ``GaussianLikelihood``.
        nu: Matérn smoothness.
        batch_shape: hyperparameter batch shape; ``torch.Size()`` shares one set of
            hyperparameters across a batch of data sets (as the trainer does).
        prior_mean: ``"zero"`` (``gpytorch.means.ZeroMean``, eq. 4) or ``"constant"``
            (``gpytorch.means.ConstantMean``, a learnable constant).
        heading: inputs are poses `*B x n x 3` ``(x, y, theta)``: the kernel is the product of
            a Matérn kernel on ``(x, y)`` and one on ``(cos theta, sin theta)`` (the chordal
            distance; :func:`~torch_explore.models.kernels.matern_kernel`), one outputscale.
    """

    def __init__(
        self,
        train_x: torch.Tensor | None,
        train_y: torch.Tensor | None,
        likelihood: gpytorch.likelihoods.GaussianLikelihood,
        nu: float,
        batch_shape: torch.Size = _NO_BATCH,
        prior_mean: str = "zero",
        heading: bool = False,
    ) -> None:
        if prior_mean not in PRIOR_MEANS:
            raise InvalidValueError(f"prior_mean must be one of {PRIOR_MEANS}, got {prior_mean!r}")
        super().__init__(train_x, train_y, likelihood)
        self.prior_mean = prior_mean
        if prior_mean == "zero":
            self.mean_module = gpytorch.means.ZeroMean(batch_shape=batch_shape)
        else:
            self.mean_module = gpytorch.means.ConstantMean(batch_shape=batch_shape)
        self.heading = heading
        if heading:
            base = gpytorch.kernels.ProductKernel(
                gpytorch.kernels.MaternKernel(nu=nu, batch_shape=batch_shape, active_dims=(0, 1)),
                gpytorch.kernels.MaternKernel(nu=nu, batch_shape=batch_shape, active_dims=(2, 3)),
            )
        else:
            base = gpytorch.kernels.MaternKernel(nu=nu, batch_shape=batch_shape)
        self.covar_module = gpytorch.kernels.ScaleKernel(base, batch_shape=batch_shape)

    @property
    def position_kernel(self) -> gpytorch.kernels.MaternKernel:
        """The Matérn kernel of the positions."""
        base = self.covar_module.base_kernel
        return base.kernels[0] if self.heading else base

    @property
    def heading_kernel(self) -> gpytorch.kernels.MaternKernel:
        """The Matérn kernel of the headings on the unit circle (heading models only)."""
        return self.covar_module.base_kernel.kernels[1]

    def forward(self, x: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        if self.heading:
            x = heading_features(x)
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))

    def set_hyperparameters(self, hp: MaternHyperparameters) -> None:
        """Set the kernel, mean and likelihood to ``hp`` (its prior mean must be this model's)."""
        if hp.prior_mean != self.prior_mean:
            raise InvalidValueError(
                f"hyperparameters with prior_mean={hp.prior_mean!r} do not fit a model built "
                f"with prior_mean={self.prior_mean!r}"
            )
        self.position_kernel.lengthscale = hp.lengthscale
        if self.heading:
            if hp.heading_lengthscale is None:
                raise InvalidValueError("a heading model needs hyperparameters with a "
                                        "heading_lengthscale")  # fmt: skip
            self.heading_kernel.lengthscale = hp.heading_lengthscale
        self.covar_module.outputscale = hp.outputscale
        if self.prior_mean == "constant":
            self.mean_module.constant = hp.mean
        self.likelihood.noise = hp.noise

    def hyperparameters(self) -> MaternHyperparameters:
        """The current hyperparameters (batch-averaged if batched)."""
        with torch.no_grad():
            constant = self.prior_mean == "constant"
            heading = (float(self.heading_kernel.lengthscale.mean()) if self.heading
                       else None)  # fmt: skip
            return MaternHyperparameters(
                nu=float(self.position_kernel.nu),
                lengthscale=float(self.position_kernel.lengthscale.mean()),
                outputscale=float(self.covar_module.outputscale.mean()),
                noise=float(self.likelihood.noise.mean()),
                mean=float(self.mean_module.constant.mean()) if constant else 0.0,
                prior_mean=self.prior_mean,
                heading_lengthscale=heading,
            )


def make_likelihood(batch_shape: torch.Size = _NO_BATCH) -> gpytorch.likelihoods.GaussianLikelihood:
    """A Gaussian likelihood whose noise may go down to 1e-8 (GPyTorch's default floor is 1e-4)."""
    return gpytorch.likelihoods.GaussianLikelihood(
        batch_shape=batch_shape, noise_constraint=gpytorch.constraints.GreaterThan(1e-8)
    )


def robust_cholesky(K: torch.Tensor, scale: float) -> torch.Tensor:
    """Batched Cholesky factor of `*B x n x n` SPD matrices, adding jitter where needed.

    Jitter starts at ``1e-6 * scale`` and grows tenfold up to ``scale`` (only the failing
    batch items get it).
    """
    L, info = torch.linalg.cholesky_ex(K)
    jitter = 1e-6 * scale
    eye = torch.eye(K.shape[-1], dtype=K.dtype, device=K.device)
    while bool((info > 0).any()):
        if jitter > scale:
            raise InvalidValueError("kernel matrix is not positive definite even with jitter")
        bad = (info > 0).view(*info.shape, 1, 1)
        K = torch.where(bad, K + jitter * eye, K)
        L, info = torch.linalg.cholesky_ex(K)
        jitter *= 10.0
    return L


def _fused_fit(
    X: torch.Tensor,
    y: torch.Tensor,
    m: torch.Tensor,
    hp: MaternHyperparameters,
    Xs: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None] | None:
    """``(L, alpha, mean)`` of :meth:`GPSurrogate.fit` on the fused path (float64 inside, the
    inputs' dtype out: :func:`torch_explore.fused.regression.gp_fit`) and, with queries
    ``Xs``, the posterior mean there in the same call (None without them); None where the
    kernel cannot run."""
    batch, n = X.shape[:-2], X.shape[-2]
    fitted = gp_fit(kernel_inputs(X), y, m, NU_VALUES.index(hp.nu), hp.lengthscale,
                    hp.outputscale, hp.heading_lengthscale or 1.0, hp.noise, hp.mean,
                    None if Xs is None else kernel_inputs(Xs))  # fmt: skip
    if fitted is None:
        return None
    chol, alpha, mean, ok = fitted
    if not ok:
        raise InvalidValueError("kernel matrix is not positive definite even with jitter")
    L = torch.from_numpy(chol).to(X.dtype).reshape(*batch, n, n)
    a = torch.from_numpy(alpha).to(X.dtype).reshape(*batch, n, 1)
    return L, a, None if mean is None else torch.from_numpy(mean).reshape(*batch, -1)


class GPSurrogate:
    """GP regression with fixed Matérn hyperparameters: ``fit(X, y).predict(Xs)``.

    The prior mean is the hyperparameters' (``prior_mean``): zero by default, as eq. (4), so
    that far from the samples the prediction is 0 bits; a constant when asked for.

    Args:
        hyperparameters: the :class:`MaternHyperparameters` (fitted by the trainer).
        backend: ``"cholesky"`` (default, fast; on CPU its fit and posterior run as fused
            kernels, :mod:`torch_explore.fused`) or ``"gpytorch"`` (the ExactGP itself).

    Example:
        >>> hp = MaternHyperparameters(nu=2.5, lengthscale=0.2, outputscale=4.0, noise=0.01)
        >>> X = torch.tensor([[0.0, 0.0], [0.1, 0.0], [0.0, 0.2]], dtype=torch.float64)
        >>> y = torch.tensor([1.0, 2.0, 0.5], dtype=torch.float64)
        >>> mean, var = GPSurrogate(hp).fit(X, y).predict(X)
        >>> bool((mean - y).abs().max() < 0.05) and bool((var < 0.02).all())
        True
    """

    #: the GP has a predictive variance (eq. 5): UCB applies to it
    has_variance: ClassVar[bool] = True

    def __init__(self, hyperparameters: MaternHyperparameters, backend: str = "cholesky") -> None:
        if backend not in BACKENDS:
            raise InvalidValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.hyperparameters = hyperparameters
        self.backend = backend
        self._model: MaternExactGP | None = None
        self._fitted: tuple | None = None

    @classmethod
    def from_hyperparameters(cls, hp: Hyperparameters, backend: str = "cholesky") -> GPSurrogate:
        """The GP of the trainer's :class:`~torch_explore.models.Hyperparameters` (``hp.gp``)."""
        return cls(hp.gp, backend)

    # ------------------------------------------------------------------ fit
    def fit(
        self,
        X: torch.Tensor,
        y: torch.Tensor,
        mask: torch.Tensor | None = None,
        *,
        validate: bool = True,
    ) -> GPSurrogate:
        """Condition on samples.

        Args:
            X: `*B x n x 2` sample positions in metres.
            y: `*B x n` MI at the samples, in bits.
            mask: `*B x n` bool, False for samples to ignore (``cholesky`` backend only).
            validate: check the inputs' shapes and finiteness (False: the caller built
                them, e.g. the simulation's decision step).

        Returns:
            ``self``.
        """
        mask = check_training_data(X, y, mask, validate)
        if self.backend == "gpytorch":
            if not bool(mask.all()):
                raise InvalidValueError("the gpytorch backend takes no mask; use 'cholesky'")
            self._fit_gpytorch(X, y)
            return self
        hp = self.hyperparameters
        n = X.shape[-2]
        m = mask.to(X.dtype)
        check_heading_inputs(X, hp.heading_lengthscale, "the GP")
        fitted = _fused_fit(X, y, m, hp)
        if fitted is not None:
            self._fitted = (X, m, *fitted[:2])
            return self
        K = matern_kernel(X, X, hp.nu, hp.lengthscale, hp.outputscale, hp.heading_lengthscale)
        K = K * (m.unsqueeze(-1) * m.unsqueeze(-2))
        eye = torch.eye(n, dtype=X.dtype, device=X.device)
        # observed samples: + noise on the diagonal; masked ones: an identity row
        K = K + eye * (hp.noise * m + (1.0 - m)).unsqueeze(-1)
        L = robust_cholesky(K, hp.outputscale)
        resid = ((y - hp.mean) * m).unsqueeze(-1)
        alpha = torch.cholesky_solve(resid, L)  # *B x n x 1
        self._fitted = (X, m, L, alpha)
        return self

    def fit_predict(
        self,
        X: torch.Tensor,
        y: torch.Tensor,
        mask: torch.Tensor | None,
        Xs: torch.Tensor,
        *,
        validate: bool = True,
    ) -> torch.Tensor:
        """``fit(X, y, mask, validate=validate).predict(Xs, variance=False)[0]``: the posterior
        mean (`*B x m`) at queries ``Xs`` after conditioning; the surrogate stays fitted. On
        CPU, for float64 inputs, the fit and the mean run as one kernel call (the same values
        as the two calls)."""
        if not (self.backend == "cholesky" and X.dtype == y.dtype == Xs.dtype == torch.float64):
            return self.fit(X, y, mask, validate=validate).predict(Xs, variance=False)[0]
        mask = check_training_data(X, y, mask, validate)
        if validate:
            check_queries((X,), Xs)
        hp = self.hyperparameters
        check_heading_inputs(X, hp.heading_lengthscale, "the GP")
        m = mask.to(X.dtype)
        fitted = _fused_fit(X, y, m, hp, Xs)
        if fitted is None:
            return self.fit(X, y, mask, validate=False).predict(Xs, variance=False)[0]
        self._fitted = (X, m, *fitted[:2])
        return fitted[2]

    def fit_predict_values(
        self,
        X: torch.Tensor,
        y: torch.Tensor,
        mask: torch.Tensor,
        index: torch.Tensor,
        Xs: torch.Tensor,
        space_mask: torch.Tensor,
    ) -> torch.Tensor | None:
        """The values over an action space that ``regression_values`` makes of this GP, in one
        fused call, or None where it cannot run here (the caller computes them from
        :meth:`fit_predict`): the posterior mean at `B x A x 2` positions ``Xs`` after the fit
        to `B x n x 2` positions ``X``, `B x n` MI ``y`` and mask ``mask`` (in float64),
        rounded to ``y``'s dtype; each sample's action ``index`` (`B x n` int64 into ``A``)
        then valued by its MI where it is not masked, and -inf where ``space_mask`` (`B x A`
        bool) is False. One-shot: the surrogate is not left fitted. Inputs are not checked.

        Raises:
            InvalidValueError: the kernel matrix is not positive definite even with jitter.
        """
        if self.backend != "cholesky":
            return None
        hp = self.hyperparameters
        got = gp_space_values(X, y, mask, index, Xs, space_mask, NU_VALUES.index(hp.nu),
                              hp.lengthscale, hp.outputscale, hp.heading_lengthscale or 1.0,
                              hp.noise, hp.mean)  # fmt: skip
        if got is None:
            return None
        out, ok = got
        if not ok:
            raise InvalidValueError("kernel matrix is not positive definite even with jitter")
        return out

    def _fit_gpytorch(self, X: torch.Tensor, y: torch.Tensor) -> None:
        batch = X.shape[:-2]
        model = self._model
        reuse = (
            model is not None
            and model.train_inputs[0].shape == X.shape
            and model.train_inputs[0].dtype == X.dtype
        )
        if not reuse:
            lik = make_likelihood(batch)
            hp = self.hyperparameters
            check_heading_inputs(X, hp.heading_lengthscale, "the GP")
            heading = X.shape[-1] == 3
            model = MaternExactGP(X, y, lik, hp.nu, batch, hp.prior_mean, heading).to(X)
            model.set_hyperparameters(self.hyperparameters)
            model.eval()
            lik.eval()
            self._model = model
        else:
            model.set_train_data(X, y, strict=False)  # clears GPyTorch's prediction caches
        self._fitted = (X,)

    # ------------------------------------------------------------------ predict
    def predict(
        self, Xs: torch.Tensor, variance: bool = True
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Posterior mean and variance of the latent MI (eqs. 4 and 5, diagonal).

        Args:
            Xs: `*B x m x 2` query positions in metres (the action space).
            variance: compute the variance (False: only the mean, the variance is None; the
                explorer needs only the mean, and the triangular solve is most of the cost).

        Returns:
            ``(mean, variance)``, each `*B x m`; the variance excludes the noise and is >= 0.
        """
        check_queries(self._fitted, Xs)
        X = self._fitted[0]
        hp = self.hyperparameters
        if self.backend == "gpytorch":
            assert self._model is not None
            with (
                torch.no_grad(),
                gpytorch.settings.fast_pred_var(False),
                gpytorch.settings.skip_posterior_variances(False),
            ):
                post = self._model(Xs)
                return post.mean, post.variance.clamp_min(0.0) if variance else None
        _, m, L, alpha = self._fitted
        chol = L if variance else None
        out = fused_posterior(X, alpha.squeeze(-1), Xs, hp.nu, hp.lengthscale, hp.outputscale,
                              hp.heading_lengthscale, hp.mean, m, chol)  # fmt: skip
        if out is not None:
            return out
        Ks = matern_kernel(X, Xs, hp.nu, hp.lengthscale, hp.outputscale, hp.heading_lengthscale)
        Ks = Ks * m.unsqueeze(-1)
        mean = hp.mean + (Ks * alpha).sum(dim=-2)
        if not variance:
            return mean, None
        v = torch.linalg.solve_triangular(L, Ks, upper=False)
        var = (hp.outputscale - v.pow(2).sum(dim=-2)).clamp_min(0.0)
        return mean, var
