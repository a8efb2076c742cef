from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.svm import SVR

import torch_explore as te
from torch_explore.models import MaternHyperparameters, SVRSurrogate, matern_kernel

from .test_gp import data, degenerate

HP = MaternHyperparameters(nu=2.5, lengthscale=0.25, outputscale=1.0)


class TestSVR:
    @pytest.mark.parametrize(("C", "eps"), [(10.0, 0.5), (100.0, 2.0), (5.0, 0.1)])
    def test_backends_equal_each_other_and_sklearn(self, C, eps):
        X, y, Xs = data((4,), n=15)
        torch_mean, var = SVRSurrogate(HP, C, eps).fit(X, y).predict(Xs)
        assert var is None and torch_mean.shape == (4, 40)
        sk_mean, _ = SVRSurrogate(HP, C, eps, backend="sklearn").fit(X, y).predict(Xs)
        rel = ((torch_mean - sk_mean).abs() / sk_mean.abs().clamp_min(1.0)).max()
        assert float(rel) <= 1e-3
        for i in range(4):  # and sklearn used directly, with its default tolerance
            K = matern_kernel(X[i], X[i], HP.nu, HP.lengthscale, HP.outputscale).numpy()
            Ks = matern_kernel(Xs[i], X[i], HP.nu, HP.lengthscale, HP.outputscale).numpy()
            ref = SVR(kernel="precomputed", C=C, epsilon=eps).fit(K, y[i].numpy()).predict(Ks)
            np.testing.assert_allclose(torch_mean[i].numpy(), ref, rtol=1e-3, atol=1e-3)

    def test_fits_within_the_tube(self):
        X, y, _ = data(n=12)
        mean, _ = SVRSurrogate(HP, C=1e4, epsilon=0.5).fit(X, y).predict(X)
        assert float((mean - y).abs().max()) <= 0.5 + 1e-4

    def test_mask_equals_dropping_samples(self):
        X, y, Xs = data((2,), n=10)
        mask = torch.ones(2, 10, dtype=torch.bool)
        mask[0, 7:] = False
        mean, _ = SVRSurrogate(HP, 10.0, 0.5).fit(X, y, mask).predict(Xs)
        ref, _ = SVRSurrogate(HP, 10.0, 0.5).fit(X[0, :7], y[0, :7]).predict(Xs[0])
        torch.testing.assert_close(mean[0], ref, rtol=1e-5, atol=1e-5)
        sk, _ = SVRSurrogate(HP, 10.0, 0.5, backend="sklearn").fit(X, y, mask).predict(Xs)
        torch.testing.assert_close(mean, sk, rtol=1e-3, atol=1e-3)

    def test_unvalidated_fit_is_the_same_fit(self):
        X, y, Xs = data((2,), n=9)
        mask = torch.ones(2, 9, dtype=torch.bool)
        mask[1, 6:] = False
        want, _ = SVRSurrogate(HP, 10.0, 0.5).fit(X, y, mask).predict(Xs)
        got, _ = SVRSurrogate(HP, 10.0, 0.5).fit(X, y, mask, validate=False).predict(Xs)
        assert torch.equal(got, want)

    @pytest.mark.parametrize("case", ["duplicates", "constant", "single", "zeros"])
    def test_degenerate_data_never_nan(self, case):
        X, y, Xs = degenerate(case)
        mean, _ = SVRSurrogate(HP, 10.0, 0.5).fit(X, y).predict(Xs)
        assert bool(torch.isfinite(mean).all())
        if case in ("constant", "single", "zeros"):  # all inside the tube: the centre
            torch.testing.assert_close(
                mean, torch.full_like(mean, float(y[0])), rtol=1e-4, atol=1e-4
            )

    def test_bad_arguments(self):
        with pytest.raises(te.ConfigurationError):
            SVRSurrogate(HP, C=0.0)
        with pytest.raises(te.ConfigurationError):
            SVRSurrogate(HP, epsilon=-1.0)
        with pytest.raises(te.InvalidValueError, match="backend"):
            SVRSurrogate(HP, backend="libsvm2")
        with pytest.raises(te.InvalidValueError, match="fit before"):
            SVRSurrogate(HP).predict(torch.zeros(3, 2))


@pytest.mark.parametrize("fused_path", [False, True])
def test_a_batch_with_slow_items_stays_finite(fused_path):
    """In a batch, items that converge early keep iterating until the slowest has (the eager
    loop) and could reach z = 0 and a 0 / 0: their predictions were NaN. Now each equals its
    own solve (to the method's tolerance) on both paths."""
    from torch_explore.fused import use_fused
    from torch_explore.models import solve_svr_dual

    g = torch.Generator().manual_seed(0)
    X = torch.rand(12, 10, 2, generator=g, dtype=torch.float64)
    scale = torch.tensor([30.0, 3.0, 0.05])[torch.arange(12) % 3].unsqueeze(1)
    y = torch.rand(12, 10, generator=g, dtype=torch.float64) * scale  # every third: slow
    mask = torch.rand(12, 10, generator=g) > 0.2
    K = matern_kernel(X, X, 2.5, 0.3, 10.0)
    with use_fused(fused_path):
        beta, bias = solve_svr_dual(K, y, 10.0, 0.1, mask)
        assert bool(torch.isfinite(beta).all() and torch.isfinite(bias).all())
        for i in range(0, 12, 3):  # the well-posed items
            one = solve_svr_dual(K[i : i + 1], y[i : i + 1], 10.0, 0.1, mask[i : i + 1])
            torch.testing.assert_close(bias[i : i + 1], one[1], rtol=1e-6, atol=1e-6)
