"""Surrogates: fit + predict time, one trial (n = 10, 20 samples, m = 300 queries) and 64 trials.

Data: recorded exploration states (``collect_training_data``): their Sobol samples and MI as
training data, 300 query positions in the 0.5 m disc around each state's samples; float64;
hyperparameters from the packaged file. Peers: scikit-learn's GaussianProcessRegressor (fixed
kernel, optimizer=None) and SVR(kernel="precomputed") on the same data, 64 trials as a loop.
"""

from __future__ import annotations

import math
import time

import torch
from common import Row, time_call
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern
from sklearn.svm import SVR

from torch_explore.models import GPSurrogate, SVRSurrogate, matern_kernel
from torch_explore.models.hyperparameters import default_hyperparameters
from torch_explore.training import collect_training_data, fit_hyperparameters


def _data(n: int, trials: int):
    d = collect_training_data(states=trials, seed=7, samples=n, steps_per_episode=8)
    g = torch.Generator().manual_seed(0)
    r = 0.5 * torch.rand(trials, 300, generator=g, dtype=torch.float64).sqrt()
    a = 2 * math.pi * torch.rand(trials, 300, generator=g, dtype=torch.float64)
    Xs = d.X.mean(dim=1, keepdim=True) + torch.stack((r * a.cos(), r * a.sin()), -1)
    return d.X, d.y, Xs


def _sk_gp(hp, X, y, Xs) -> None:
    k = ConstantKernel(hp.outputscale, "fixed") * Matern(hp.lengthscale, "fixed", nu=hp.nu)
    for i in range(X.shape[0]):
        m = GaussianProcessRegressor(k, alpha=hp.noise, optimizer=None).fit(X[i], y[i] - hp.mean)
        m.predict(Xs[i], return_std=True)


def _sk_svr(hp, C, eps, X, y, Xs) -> None:
    for i in range(X.shape[0]):
        K = matern_kernel(X[i], X[i], hp.nu, hp.lengthscale, hp.outputscale).numpy()
        Ks = matern_kernel(Xs[i], X[i], hp.nu, hp.lengthscale, hp.outputscale).numpy()
        SVR(kernel="precomputed", C=C, epsilon=eps).fit(K, y[i].numpy()).predict(Ks)


def _case(n: int, trials: int) -> list[Row]:
    hps = default_hyperparameters()
    hp, C, eps = hps.gp, hps.svr_C, hps.svr_epsilon
    Xb, yb, Xsb = _data(n, trials)  # batched: trials x ...
    X, y, Xs = (Xb[0], yb[0], Xsb[0]) if trials == 1 else (Xb, yb, Xsb)
    what = f"n={n}, m=300, {trials} trial{'s' if trials > 1 else ''}"
    few = 5 if trials > 1 else 20
    sk_gp = time_call(lambda: _sk_gp(hp, Xb.numpy(), yb.numpy(), Xsb.numpy()), repeats=few)
    sk_svr = time_call(lambda: _sk_svr(hp, C, eps, Xb, yb, Xsb), repeats=few)
    target = 1.0 if trials == 1 else 20.0
    rows = []
    fast = GPSurrogate(hp)
    ms = time_call(lambda: fast.fit(X, y).predict(Xs), repeats=30)
    verdict = f"<= {target:g} ms ({'met' if ms <= target else 'missed'})"
    rows.append(Row(f"GP fit+predict (cholesky), {what}", ms, "sklearn GPR", sk_gp, verdict))
    exact = GPSurrogate(hp, "gpytorch")
    ms = time_call(lambda: exact.fit(X, y).predict(Xs), repeats=10)
    rows.append(Row(f"GP fit+predict (gpytorch ExactGP), {what}", ms, "sklearn GPR", sk_gp))
    svr = SVRSurrogate(hp, C, eps)
    ms = time_call(lambda: svr.fit(X, y).predict(Xs), repeats=10)
    rows.append(Row(f"SVR fit+predict (torch interior point), {what}", ms, "sklearn SVR", sk_svr))
    lib = SVRSurrogate(hp, C, eps, backend="sklearn")
    ms = time_call(lambda: lib.fit(X, y).predict(Xs), repeats=few)
    rows.append(Row(f"SVR fit+predict (sklearn backend), {what}", ms, "sklearn SVR", sk_svr))
    return rows


def run() -> list[Row]:
    rows = [r for n, trials in ((10, 1), (20, 1), (10, 64), (20, 64)) for r in _case(n, trials)]
    t0 = time.perf_counter()
    data = collect_training_data(states=240, seed=0)
    t1 = time.perf_counter()
    fit_hyperparameters(data, seed=0)
    t2 = time.perf_counter()
    rows.append(Row("trainer: collect 240 states (both maps)", (t1 - t0) * 1e3, note="wall time"))
    rows.append(Row("trainer: fit 3 nu + SVR grid, 240 states", (t2 - t1) * 1e3, note="wall time"))
    return rows


if __name__ == "__main__":
    for r in run():
        print(f"{r.figure}: {r.ours_ms:.3f} ms, peer {r.peer_ms} ({r.ratio}) {r.target}")
