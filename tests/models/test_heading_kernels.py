"""Kernels over position and heading (issue 16): the product of a Matérn kernel on ``(x, y)``
and one on the headings' chordal distance, in the plain kernel, both GP backends and the SVR,
against slow references; wrap-around and positive definiteness."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from sklearn.svm import SVR

from torch_explore.models.base import MaternHyperparameters
from torch_explore.models.gp import GPSurrogate
from torch_explore.models.kernels import NU_VALUES, matern_kernel, sparse_kernel
from torch_explore.models.svr import SVRSurrogate


def ref_matern(d: float, nu: float) -> float:
    if nu == 0.5:
        return math.exp(-d)
    if nu == 1.5:
        return (1 + math.sqrt(3) * d) * math.exp(-math.sqrt(3) * d)
    return (1 + math.sqrt(5) * d + 5 * d * d / 3) * math.exp(-math.sqrt(5) * d)


def ref_kernel(a, b, hp: MaternHyperparameters) -> np.ndarray:
    """Element by element: Matérn of the distance times Matérn of the chord 2|sin(dt / 2)|."""
    out = np.zeros((len(a), len(b)))
    for i, p in enumerate(a):
        for j, q in enumerate(b):
            d = math.hypot(p[0] - q[0], p[1] - q[1]) / hp.lengthscale
            chord = 2 * abs(math.sin((p[2] - q[2]) / 2)) / hp.heading_lengthscale
            out[i, j] = hp.outputscale * ref_matern(d, hp.nu) * ref_matern(chord, hp.nu)
    return out


def poses(n: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    xy = torch.rand(n, 2, generator=g, dtype=torch.float64) * 0.8
    th = (torch.rand(n, 1, generator=g, dtype=torch.float64) - 0.5) * 4 * math.pi
    return torch.cat((xy, th), dim=1)


HP = {nu: MaternHyperparameters(nu=nu, lengthscale=0.3, outputscale=40.0, noise=0.5,
                                heading_lengthscale=0.8) for nu in NU_VALUES}  # fmt: skip


@pytest.mark.parametrize("nu", NU_VALUES)
def test_kernel_matches_the_reference_and_wraps(nu):
    hp = HP[nu]
    a, b = poses(7, 0), poses(5, 1)
    got = matern_kernel(a, b, nu, hp.lengthscale, hp.outputscale, hp.heading_lengthscale)
    np.testing.assert_allclose(got.numpy(), ref_kernel(a.tolist(), b.tolist(), hp), rtol=1e-12,
                               atol=1e-12)  # fmt: skip
    turned = a.clone()
    turned[:, 2] += 2 * math.pi
    again = matern_kernel(turned, b, nu, hp.lengthscale, hp.outputscale, hp.heading_lengthscale)
    torch.testing.assert_close(again, got, rtol=1e-12, atol=1e-12)
    big = poses(60, 2)
    K = matern_kernel(big, big, nu, hp.lengthscale, hp.outputscale, hp.heading_lengthscale)
    assert float(torch.linalg.eigvalsh(K).min()) > -1e-9 * hp.outputscale  # PSD
    with pytest.raises(ValueError, match="heading_lengthscale"):
        matern_kernel(a, b, nu, hp.lengthscale)


def ref_gp(X, y, Xs, hp):
    K = ref_kernel(X, X, hp) + hp.noise * np.eye(len(X))
    Ks = ref_kernel(X, Xs, hp)
    mean = Ks.T @ np.linalg.solve(K, np.asarray(y))
    var = hp.outputscale - np.einsum("ij,ij->j", Ks, np.linalg.solve(K, Ks))
    return mean, var


@pytest.mark.parametrize("nu", NU_VALUES)
@pytest.mark.parametrize("backend", ["cholesky", "gpytorch"])
def test_gp_over_poses_matches_a_direct_solve(nu, backend):
    hp = HP[nu]
    X, Xs = poses(12, 3), poses(9, 4)
    y = torch.sin(3 * X[:, 0]) * 10 + torch.cos(X[:, 2]) * 5
    mean, var = GPSurrogate(hp, backend).fit(X, y).predict(Xs)
    ref_mean, ref_var = ref_gp(X.tolist(), y.tolist(), Xs.tolist(), hp)
    np.testing.assert_allclose(mean.detach().numpy(), ref_mean, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(var.detach().numpy(), ref_var, rtol=1e-5, atol=1e-6)


def test_gp_batched_poses_equal_stacked():
    hp = HP[2.5]
    X = torch.stack((poses(8, 5), poses(8, 6)))
    y = X[..., 0] * 3 + torch.sin(X[..., 2])
    Xs = torch.stack((poses(4, 7), poses(4, 8)))
    mean, var = GPSurrogate(hp).fit(X, y).predict(Xs)
    for i in range(2):
        m, v = GPSurrogate(hp).fit(X[i], y[i]).predict(Xs[i])
        torch.testing.assert_close(mean[i], m, rtol=1e-12, atol=1e-12)
        torch.testing.assert_close(var[i], v, rtol=1e-12, atol=1e-12)


def test_gpytorch_model_reports_both_lengthscales():
    from torch_explore.models.gp import MaternExactGP, make_likelihood

    hp = HP[1.5]
    X = poses(6, 9)
    model = MaternExactGP(X, X[:, 0], make_likelihood(), 1.5, heading=True).double()
    model.set_hyperparameters(hp)
    got = model.hyperparameters()
    assert got.heading_lengthscale == pytest.approx(0.8) and got.lengthscale == pytest.approx(0.3)


def test_svr_over_poses_matches_sklearn_on_the_reference_kernel():
    hp = HP[2.5]
    X, Xs = poses(15, 10), poses(6, 11)
    y = torch.sin(4 * X[:, 1]) * 8 + torch.cos(X[:, 2]) * 4
    ours = SVRSurrogate(hp, C=10.0, epsilon=0.1).fit(X, y).predict(Xs)[0]
    ref = SVR(kernel="precomputed", C=10.0, epsilon=0.1, tol=1e-10)
    ref.fit(ref_kernel(X.tolist(), X.tolist(), hp), y.numpy())
    want = ref.predict(ref_kernel(Xs.tolist(), X.tolist(), hp))
    np.testing.assert_allclose(ours.numpy(), want, rtol=1e-3, atol=2e-3)


def test_hyperparameters_round_trip_with_a_heading_scale(tmp_path):
    from torch_explore.models.hyperparameters import (
        Hyperparameters,
        load_hyperparameters,
        save_hyperparameters,
    )

    hp = Hyperparameters(HP[1.5], 1.0, 0.01)
    save_hyperparameters(tmp_path / "h.json", hp)
    assert load_hyperparameters(tmp_path / "h.json").gp.heading_lengthscale == 0.8
    plain = Hyperparameters(MaternHyperparameters(), 1.0, 0.01)
    save_hyperparameters(tmp_path / "p.json", plain)
    assert "heading" not in (tmp_path / "p.json").read_text()
    assert load_hyperparameters(tmp_path / "p.json").gp.heading_lengthscale is None
    with pytest.raises(Exception, match="heading_lengthscale"):
        MaternHyperparameters(heading_lengthscale=0.0)


def ref_sparse(d: float) -> float:
    if d >= 1:
        return 0.0
    return (2 + math.cos(2 * math.pi * d)) / 3 * (1 - d) + math.sin(2 * math.pi * d) / (2 * math.pi)


def test_sparse_kernel_over_poses_matches_the_reference_and_bki_uses_it():
    from torch_explore.models.bki import BKISurrogate

    a, b = poses(8, 12), poses(6, 13)
    got = sparse_kernel(a, b, 0.5, 1.2)
    want = [[ref_sparse(math.hypot(p[0] - q[0], p[1] - q[1]) / 0.5)
             * ref_sparse(2 * abs(math.sin((p[2] - q[2]) / 2)) / 1.2) for q in b.tolist()]
            for p in a.tolist()]  # fmt: skip
    np.testing.assert_allclose(got.numpy(), np.array(want), rtol=1e-12, atol=1e-12)
    big = poses(50, 14)
    assert float(torch.linalg.eigvalsh(sparse_kernel(big, big, 0.5, 1.2)).min()) > -1e-9
    y = torch.sin(a[:, 2]) * 5
    mean, _ = BKISurrogate(0.5, 4.0, heading_lengthscale=1.2).fit(a, y).predict(b)
    k = torch.tensor(want, dtype=torch.float64)
    ref = (k * y.unsqueeze(1)).sum(0) / (1e-3 + k.sum(0))
    torch.testing.assert_close(mean, ref, rtol=1e-10, atol=1e-10)
    with pytest.raises(ValueError, match="heading_lengthscale"):
        sparse_kernel(a, b, 0.5)
