from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern

import torch_explore as te
from torch_explore.models import GPSurrogate, MaternHyperparameters, matern_kernel


def data(batch=(), n=12, m=40, seed=0):
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(*batch, n, 2, generator=g, dtype=torch.float64) - 0.5
    y = 30 * torch.sin(4 * X[..., 0]) * torch.cos(3 * X[..., 1]) + 40
    y = y + torch.randn(y.shape, generator=g, dtype=torch.float64)
    Xs = torch.rand(*batch, m, 2, generator=g, dtype=torch.float64) - 0.5
    return X, y, Xs


def degenerate(case):
    """Training data that breaks naive solvers, and queries."""
    X, y, Xs = data(n=6)
    if case == "duplicates":
        X, y = torch.cat((X, X)), torch.cat((y, y + 1.0))
    elif case == "constant":
        y = torch.full_like(y, 7.0)
    elif case == "single":
        X, y = X[:1], y[:1]
    elif case == "zeros":
        y = torch.zeros_like(y)
    elif case == "none":
        X, y = X[:0], y[:0]
    return X, y, Xs


def sklearn_gp(hp, X, y, Xs):
    kernel = ConstantKernel(hp.outputscale, "fixed") * Matern(hp.lengthscale, "fixed", nu=hp.nu)
    model = GaussianProcessRegressor(kernel, alpha=hp.noise, optimizer=None, normalize_y=False)
    model.fit(X.numpy(), (y - hp.mean).numpy())
    mean, std = model.predict(Xs.numpy(), return_std=True)
    return mean + hp.mean, std**2


class TestKernel:
    @pytest.mark.parametrize("nu", [0.5, 1.5, 2.5])
    def test_equals_sklearn_matern(self, nu):
        X, _, Xs = data(n=7)
        k = matern_kernel(X, Xs, nu, 0.3, 2.5)
        ref = 2.5 * Matern(length_scale=0.3, nu=nu)(X.numpy(), Xs.numpy())
        np.testing.assert_allclose(k.numpy(), ref, rtol=1e-12)

    def test_batched(self):
        X, _, Xs = data((3,), n=5)
        k = matern_kernel(X, Xs, 1.5, 0.2)
        assert torch.equal(k[1], matern_kernel(X[1], Xs[1], 1.5, 0.2))


def constant(nu=2.5, lengthscale=0.2, outputscale=50.0, noise=0.5, mean=10.0):
    """Hyperparameters with an explicit constant prior mean."""
    return MaternHyperparameters(nu, lengthscale, outputscale, noise, mean, "constant")


def zero(nu=2.5, lengthscale=0.2, outputscale=50.0, noise=0.5):
    """Hyperparameters with eq. (4)'s zero prior mean."""
    return MaternHyperparameters(nu, lengthscale, outputscale, noise)


class TestGP:
    @pytest.mark.parametrize("nu", [0.5, 1.5, 2.5])
    @pytest.mark.parametrize("backend", ["cholesky", "gpytorch"])
    @pytest.mark.parametrize("prior", ["zero", "constant"])
    def test_equals_sklearn(self, nu, backend, prior):
        # the zero mean against sklearn with normalize_y=False: a zero-mean GP, eq. (4)
        hp = zero(nu, 0.25, 80.0, 0.7) if prior == "zero" else constant(nu, 0.25, 80.0, 0.7, 35.0)
        X, y, Xs = data((3,))
        mean, var = GPSurrogate(hp, backend).fit(X, y).predict(Xs)
        assert mean.shape == var.shape == (3, 40)
        for i in range(3):
            ref_mean, ref_var = sklearn_gp(hp, X[i], y[i], Xs[i])
            np.testing.assert_allclose(mean[i].numpy(), ref_mean, rtol=1e-4)
            np.testing.assert_allclose(
                var[i].numpy(), ref_var, rtol=1e-4, atol=1e-6 * hp.outputscale
            )
        # unbatched
        m1, v1 = GPSurrogate(hp, backend).fit(X[0], y[0]).predict(Xs[0])
        torch.testing.assert_close(m1, mean[0], rtol=1e-6, atol=1e-6)
        torch.testing.assert_close(v1, var[0], rtol=1e-6, atol=1e-6)
        # the mean alone (what the explorer asks for) is the same mean
        m_only, none = GPSurrogate(hp, backend).fit(X, y).predict(Xs, variance=False)
        assert none is None
        assert torch.equal(m_only, mean)

    @pytest.mark.parametrize("prior", ["zero", "constant"])
    def test_backends_agree(self, prior):
        hp = zero(1.5, 0.3, 60.0, 0.4) if prior == "zero" else constant(1.5, 0.3, 60.0, 0.4, 25.0)
        X, y, Xs = data((4,), n=15)
        got = GPSurrogate(hp, "cholesky").fit(X, y).predict(Xs)
        want = GPSurrogate(hp, "gpytorch").fit(X, y).predict(Xs)
        torch.testing.assert_close(got[0], want[0], rtol=1e-6, atol=1e-6)
        torch.testing.assert_close(got[1], want[1], rtol=1e-5, atol=1e-6 * hp.outputscale)

    def test_zero_mean_is_gpytorch_zero_mean(self):
        import gpytorch

        gp = GPSurrogate(zero(), "gpytorch")
        X, y, _ = data((2,), n=6)
        gp.fit(X, y)
        assert isinstance(gp._model.mean_module, gpytorch.means.ZeroMean)
        gp = GPSurrogate(constant(), "gpytorch").fit(X, y)
        assert isinstance(gp._model.mean_module, gpytorch.means.ConstantMean)
        assert bool((gp._model.mean_module.constant.detach() == 10.0).all())

    @pytest.mark.parametrize("backend", ["cholesky", "gpytorch"])
    def test_all_zero_samples_predict_zero_everywhere(self, backend):
        """Eq. (4): samples without information predict none anywhere in the action space,
        however far from the samples; a constant mean predicts it back far away."""
        hp = MaternHyperparameters(nu=1.5, lengthscale=1.6, outputscale=2800.0, noise=2.7)
        g = torch.Generator().manual_seed(1)
        X = 0.5 * torch.rand(3, 10, 2, generator=g, dtype=torch.float64)
        y = torch.zeros(3, 10, dtype=torch.float64)
        space = torch.cartesian_prod(*(torch.linspace(-5.0, 5.0, 41, dtype=torch.float64),) * 2)
        Xs = space.expand(3, -1, -1).contiguous()
        mean, var = GPSurrogate(hp, backend).fit(X, y).predict(Xs)
        assert float(mean.abs().max()) == 0.0
        assert bool((var <= hp.outputscale + 1e-9).all())
        c = MaternHyperparameters(1.5, 1.6, 2800.0, 2.7, mean=38.0, prior_mean="constant")
        far, _ = GPSurrogate(c, backend).fit(X, y).predict(Xs)
        assert float(far.max()) > 30.0  # the stall the zero mean removes

    def test_gpytorch_module_is_reused(self):
        hp = MaternHyperparameters()
        gp = GPSurrogate(hp, "gpytorch")
        X, y, Xs = data((2,))
        gp.fit(X, y)
        model = gp._model
        gp.fit(X, y + 1.0)
        assert gp._model is model
        m2, _ = gp.predict(Xs)
        m_ref, _ = GPSurrogate(hp).fit(X, y + 1.0).predict(Xs)
        torch.testing.assert_close(m2, m_ref, rtol=1e-5, atol=1e-5)

    @pytest.mark.parametrize("hp", [zero(), constant()], ids=["zero", "constant"])
    def test_mask_equals_dropping_samples(self, hp):
        X, y, Xs = data((2,), n=10)
        mask = torch.ones(2, 10, dtype=torch.bool)
        mask[1, 6:] = False
        mean, var = GPSurrogate(hp).fit(X, y, mask).predict(Xs)
        m_ref, v_ref = GPSurrogate(hp).fit(X[1, :6], y[1, :6]).predict(Xs[1])
        torch.testing.assert_close(mean[1], m_ref, rtol=1e-10, atol=1e-10)
        torch.testing.assert_close(var[1], v_ref, rtol=1e-10, atol=1e-10)
        with pytest.raises(te.InvalidValueError, match="mask"):
            GPSurrogate(hp, "gpytorch").fit(X, y, mask)

    def test_unvalidated_fit_is_the_same_fit(self):
        hp = constant(1.5, 0.3, 20.0, 0.5, 5.0)
        X, y, Xs = data((3,), n=8)
        mask = torch.ones(3, 8, dtype=torch.bool)
        mask[2, 5:] = False
        for m in (None, mask):
            want = GPSurrogate(hp).fit(X, y, m).predict(Xs)
            got = GPSurrogate(hp).fit(X, y, m, validate=False).predict(Xs)
            assert torch.equal(got[0], want[0]) and torch.equal(got[1], want[1])
        with pytest.raises(te.InvalidShapeError):  # validation is on by default
            GPSurrogate(hp).fit(X, y[..., :3])

    @pytest.mark.parametrize("case", ["duplicates", "constant", "single", "zeros", "none"])
    @pytest.mark.parametrize("prior", ["zero", "constant"])
    def test_degenerate_data_never_nan(self, case, prior):
        prior_mean = 0.0 if prior == "zero" else 5.0
        hp = zero(noise=1e-8) if prior == "zero" else constant(noise=1e-8, mean=5.0)
        X, y, Xs = degenerate(case)
        mean, var = GPSurrogate(hp).fit(X, y).predict(Xs)
        assert bool(torch.isfinite(mean).all() and torch.isfinite(var).all())
        assert bool((var >= 0).all())
        if case == "none":  # the prior
            assert torch.allclose(mean, torch.full_like(mean, prior_mean))
            assert torch.allclose(var, torch.full_like(var, 50.0))
        if case == "constant":  # pulled towards the data from the prior mean
            assert float((mean - 7.0).abs().max()) < 7.0

    def test_bad_input(self):
        hp = MaternHyperparameters()
        with pytest.raises(te.InvalidShapeError, match="X must be"):
            GPSurrogate(hp).fit(torch.zeros(3, 4), torch.zeros(3))
        with pytest.raises(te.ConfigurationError, match="heading_lengthscale"):
            GPSurrogate(hp).fit(torch.zeros(3, 3), torch.zeros(3))  # poses, no heading scale
        with pytest.raises(te.InvalidShapeError, match="y must be"):
            GPSurrogate(hp).fit(torch.zeros(3, 2), torch.zeros(4))
        with pytest.raises(te.InvalidValueError, match="finite"):
            GPSurrogate(hp).fit(torch.zeros(3, 2), torch.tensor([1.0, math.nan, 0.0]))
        with pytest.raises(te.InvalidValueError, match="fit before"):
            GPSurrogate(hp).predict(torch.zeros(3, 2))
        with pytest.raises(te.InvalidShapeError, match="Xs must be"):
            GPSurrogate(hp).fit(torch.zeros(3, 2), torch.zeros(3)).predict(torch.zeros(2, 3, 2))
        with pytest.raises(te.InvalidValueError, match="backend"):
            GPSurrogate(hp, "magic")

    @pytest.mark.parametrize(
        "kwargs",
        [
            {"nu": 1.0},
            {"lengthscale": 0.0},
            {"outputscale": -1.0},
            {"noise": math.nan},
            {"mean": math.inf, "prior_mean": "constant"},
            {"mean": 3.0},  # a non-zero mean needs prior_mean="constant"
            {"prior_mean": "linear"},
        ],
    )
    def test_bad_hyperparameters(self, kwargs):
        with pytest.raises(te.ConfigurationError):
            MaternHyperparameters(**kwargs)

    def test_model_and_hyperparameters_must_agree(self):
        from torch_explore.models.gp import MaternExactGP, make_likelihood

        X, y, _ = data(n=5)
        model = MaternExactGP(X, y, make_likelihood(), 2.5)  # zero mean
        with pytest.raises(te.InvalidValueError, match="prior_mean"):
            model.set_hyperparameters(constant())
        with pytest.raises(te.InvalidValueError, match="prior_mean"):
            MaternExactGP(X, y, make_likelihood(), 2.5, prior_mean="linear")
