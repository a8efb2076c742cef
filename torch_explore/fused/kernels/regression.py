"""The regression kernels (:mod:`torch_explore.fused.regression`): the Matérn GP's Cholesky fit
and posterior (``gp_fit``, ``gp_predict``, ``gp_fit_predict``) and the SVR's interior-point
dual (``svr_dual``)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = [
    "gp_fit",
    "gp_fit_item",
    "gp_fit_predict",
    "gp_fit_predict_parallel",
    "gp_predict",
    "gp_predict_item",
    "gp_predict_parallel",
    "svr_dual",
    "svr_dual_parallel",
]


@njit(cache=True)
def _matern(d, nu_code):
    """The Matérn correlation of a scaled distance (``nu_code`` 0, 1, 2: nu = 1/2, 3/2, 5/2)."""
    if nu_code == 0:
        return math.exp(-d)
    if nu_code == 1:
        s = math.sqrt(3.0) * d
        return (1.0 + s) * math.exp(-s)
    s = math.sqrt(5.0) * d
    return (1.0 + s + s * s / 3.0) * math.exp(-s)


@njit(cache=True, inline="always")
def _kernel(xa, xb, nu_code, lengthscale, outputscale, heading_lengthscale):
    """``matern_kernel`` of two feature rows: ``(x, y)`` or ``(x, y, cos theta, sin theta)``."""
    d = math.sqrt((xa[0] - xb[0]) ** 2 + (xa[1] - xb[1]) ** 2) / lengthscale
    k = outputscale * _matern(d, nu_code)
    if xa.shape[0] == 4:
        dh = math.sqrt((xa[2] - xb[2]) ** 2 + (xa[3] - xb[3]) ** 2) / heading_lengthscale
        k *= _matern(dh, nu_code)
    return k


@njit(cache=True)
def gp_fit(x, y, m, nu_code, lengthscale, outputscale, heading_lengthscale, noise, mean,
           chol, alpha):  # fmt: skip
    """The GP's Cholesky factor ``chol`` (`B x n x n`) and weights ``alpha`` (`B x n`) of
    samples ``x`` (`B x n x F` features), MI ``y`` and mask ``m`` (1.0 / 0.0), as
    ``GPSurrogate.fit`` computes them (jitter from ``1e-6 outputscale`` up, tenfold, where the
    factorisation fails). Returns False where even ``outputscale`` of jitter does not help."""
    ok = True
    for b in range(x.shape[0]):
        ok &= gp_fit_item(b, x, y, m, nu_code, lengthscale, outputscale, heading_lengthscale,
                           noise, mean, chol, alpha)  # fmt: skip
    return ok


@njit(cache=True)
def gp_fit_item(b, x, y, m, nu_code, lengthscale, outputscale, heading_lengthscale, noise,
                 mean, chol, alpha):  # fmt: skip
    """One item (b) of ``gp_fit``; False where its factorisation fails."""
    n = x.shape[1]
    kmat = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            k = _kernel(x[b, i], x[b, j], nu_code, lengthscale, outputscale,
                        heading_lengthscale) * m[b, i] * m[b, j]  # fmt: skip
            if i == j:  # observed samples: + noise; masked ones: an identity row
                k += noise * m[b, i] + (1.0 - m[b, i])
            kmat[i, j] = k
    jitter = 1e-6 * outputscale
    while not _cholesky(kmat, chol[b]):
        if jitter > outputscale:
            return False
        for i in range(n):
            kmat[i, i] += jitter
        jitter *= 10.0
    # alpha = K^-1 (y - mean) m by two triangular solves
    for i in range(n):
        s = (y[b, i] - mean) * m[b, i]
        for j in range(i):
            s -= chol[b, i, j] * alpha[b, j]
        alpha[b, i] = s / chol[b, i, i]
    for i in range(n - 1, -1, -1):
        s = alpha[b, i]
        for j in range(i + 1, n):
            s -= chol[b, j, i] * alpha[b, j]
        alpha[b, i] = s / chol[b, i, i]
    return True


@njit(cache=True)
def _cholesky(a, out):
    """Lower Cholesky factor of ``a`` into ``out``; False if ``a`` is not positive definite."""
    n = a.shape[0]
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= out[j, k] * out[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        out[j, j] = d
        for i in range(j + 1, n):
            t = a[i, j]
            for k in range(j):
                t -= out[i, k] * out[j, k]
            out[i, j] = t / d
        for i in range(j):
            out[i, j] = 0.0
    return True


@njit(cache=True)
def gp_predict(*args):
    """``GPSurrogate.predict`` of queries ``xs`` (`B x q x F`): the posterior mean into
    ``out_mean`` and, with ``variance``, the latent variance (clamped at 0) into ``out_var``."""
    for b in range(args[0].shape[0]):
        gp_predict_item(b, *args)


@njit(cache=True, parallel=True)
def gp_predict_parallel(*args):
    """``gp_predict`` with its items in parallel (``prange``; large batches only)."""
    for b in prange(args[0].shape[0]):
        gp_predict_item(b, *args)


@njit(cache=True)
def gp_fit_predict(x, y, m, xs, nu_code, lengthscale, outputscale, heading_lengthscale, noise,
                   mean, chol, alpha, out):  # fmt: skip
    """``gp_fit`` then ``gp_predict``'s posterior mean at ``xs`` (`B x q x F`) into ``out``
    (`B x q`), in one call: the values of the two calls. Returns ``gp_fit``'s flag (nothing
    predicted where it is False)."""
    ok = gp_fit(x, y, m, nu_code, lengthscale, outputscale, heading_lengthscale, noise, mean,
                chol, alpha)  # fmt: skip
    var = np.empty((0, 0))
    if ok:
        for b in range(x.shape[0]):
            gp_predict_item(b, x, m, chol, alpha, xs, nu_code, lengthscale, outputscale,
                             heading_lengthscale, mean, False, out, var)  # fmt: skip
    return ok


@njit(cache=True, parallel=True)
def gp_fit_predict_parallel(x, y, m, xs, nu_code, lengthscale, outputscale,
                            heading_lengthscale, noise, mean, chol, alpha, out):  # fmt: skip
    """``gp_fit_predict`` with the predictions' items in parallel (``prange``)."""
    ok = gp_fit(x, y, m, nu_code, lengthscale, outputscale, heading_lengthscale, noise, mean,
                chol, alpha)  # fmt: skip
    var = np.empty((0, 0))
    if ok:
        for b in prange(x.shape[0]):
            gp_predict_item(b, x, m, chol, alpha, xs, nu_code, lengthscale, outputscale,
                             heading_lengthscale, mean, False, out, var)  # fmt: skip
    return ok


#: ``exp``'s range reduction: 1 / ln 2, ln 2 in two parts (the high part's trailing zeros make
#: ``k * _LN2_HI`` exact), and 1.5 * 2^52, whose addition rounds to an integer in the low bits.
_INV_LN2 = 1.4426950408889634


_LN2_HI = 6.93147180369123816490e-01


_LN2_LO = 1.90821492927058770002e-10


_ROUND = 6755399441055744.0


@njit(cache=True)
def _exp_nonpositive(x):
    """``exp(x)`` for ``x <= 0`` within 1 ulp of libm's (equal in ~90 % of inputs, tested),
    without a call or a branch, so that loops over it vectorise (libm's scalar ``exp`` was
    ~80 % of a GP prediction): ``2^k e^r``, ``|r| <= ln 2 / 2``, e^r by its Taylor series to
    degree 13 (truncation below 5e-18); 0 below -708 (where libm's result is subnormal)."""
    kd = x * _INV_LN2 + _ROUND
    k = kd - _ROUND
    r = (x - k * _LN2_HI) - k * _LN2_LO
    p = 1.0 + r * (1.0 + r * (1.0 / 2 + r * (1.0 / 6 + r * (1.0 / 24 + r * (1.0 / 120 + r * (
        1.0 / 720 + r * (1.0 / 5040 + r * (1.0 / 40320 + r * (1.0 / 362880 + r * (
        1.0 / 3628800 + r * (1.0 / 39916800 + r * (1.0 / 479001600 + r * (
        1.0 / 6227020800)))))))))))))  # fmt: skip
    scale = (np.float64(kd).view(np.int64) + np.int64(1023)) << np.int64(52)
    v = p * np.int64(scale).view(np.float64)
    return v if x >= -708.0 else (0.0 if x < -708.0 else x)  # (NaN stays NaN)


@njit(cache=True)
def _matern_row(d, nu_code, out):
    """``out[a] = matern(d[a])`` (``_matern``'s expressions with ``_exp_nonpositive``), one
    loop per ``nu`` so that each vectorises."""
    if nu_code == 0:
        for a in range(d.shape[0]):
            out[a] = _exp_nonpositive(-d[a])
    elif nu_code == 1:
        c = math.sqrt(3.0)
        for a in range(d.shape[0]):
            s = c * d[a]
            out[a] = (1.0 + s) * _exp_nonpositive(-s)
    else:
        c = math.sqrt(5.0)
        for a in range(d.shape[0]):
            s = c * d[a]
            out[a] = (1.0 + s + s * s / 3.0) * _exp_nonpositive(-s)


#: Queries a GP prediction item handles at once (its workspace is ``n`` kernel values per
#: query: bounded for any action space).
_QUERY_BLOCK = 512


@njit(cache=True)
def gp_predict_item(b, x, m, chol, alpha, xs, nu_code, lengthscale, outputscale,
                     heading_lengthscale, mean, variance, out_mean, out_var):  # fmt: skip
    """One item (b) of ``gp_predict``: for each block of queries, the kernel values
    ``k(x_i, xs_a) m_i`` of each input ``i`` against the block's queries at once (loops over
    queries, which vectorise), the mean summed over the inputs in order, the variance by
    forward substitution per query."""
    n, q, f = x.shape[1], xs.shape[1], x.shape[2]
    nb = max(1, min(q, _QUERY_BLOCK))  # (no query: no block)
    ks = np.empty((n, nb))
    d, k, mu = np.empty(nb), np.empty(nb), np.empty(nb)
    # the queries' columns, contiguous (loads that vectorise)
    qx, qy = np.empty(nb), np.empty(nb)
    qc, qs = np.empty(nb if f == 4 else 0), np.empty(nb if f == 4 else 0)
    v = np.empty(n)
    for a0 in range(0, q, nb):
        na = min(nb, q - a0)
        for a in range(na):
            qx[a], qy[a] = xs[b, a0 + a, 0], xs[b, a0 + a, 1]
            if f == 4:
                qc[a], qs[a] = xs[b, a0 + a, 2], xs[b, a0 + a, 3]
            mu[a] = 0.0
        for i in range(n):
            x0, x1 = x[b, i, 0], x[b, i, 1]
            for a in range(na):
                d[a] = math.sqrt((x0 - qx[a]) ** 2 + (x1 - qy[a]) ** 2) / lengthscale
            _matern_row(d[:na], nu_code, k)
            for a in range(na):
                ks[i, a] = outputscale * k[a]
            if f == 4:
                x2, x3 = x[b, i, 2], x[b, i, 3]
                for a in range(na):
                    d[a] = (math.sqrt((x2 - qc[a]) ** 2 + (x3 - qs[a]) ** 2)
                            / heading_lengthscale)  # fmt: skip
                _matern_row(d[:na], nu_code, k)
                for a in range(na):
                    ks[i, a] *= k[a]
            mi, wi = m[b, i], alpha[b, i]
            for a in range(na):
                ks[i, a] *= mi
                mu[a] += ks[i, a] * wi
        for a in range(na):
            out_mean[b, a0 + a] = mean + mu[a]
        if variance:
            for a in range(na):
                # v = L^-1 ks[:, a]
                ss = 0.0
                for i in range(n):
                    s = ks[i, a]
                    for j in range(i):
                        s -= chol[b, i, j] * v[j]
                    v[i] = s / chol[b, i, i]
                    ss += v[i] * v[i]
                out_var[b, a0 + a] = max(outputscale - ss, 0.0)


@njit(cache=True)
def svr_dual(*args):
    """``models.svr.solve_svr_dual``'s primal-dual interior-point method, item by item: the
    same scaling, Newton systems (solved by Gaussian elimination with partial pivoting), step
    rule and stopping test (checked every fifth iteration, per item: an item stops when it
    has converged, where the batched eager loop runs until all have), and the same guard (an
    item whose step is not finite keeps its iterate)."""
    for b in range(args[0].shape[0]):
        _svr_dual_item(b, *args)


@njit(cache=True, parallel=True)
def svr_dual_parallel(*args):
    """``svr_dual`` with its items in parallel (``prange``; large batches only)."""
    for b in prange(args[0].shape[0]):
        _svr_dual_item(b, *args)


@njit(cache=True)
def _max_step(v, dv):
    """The largest step ``s`` with ``v + s dv >= 0`` (inf where no component decreases)."""
    best = np.inf
    for i in range(v.shape[0]):
        if dv[i] < 0.0:
            best = min(best, -v[i] / dv[i])
    return best


@njit(cache=True)
def _svr_dual_item(b, kmat, y, m, C, epsilon, iterations, tol, beta, bias):
    """Item ``b`` of ``svr_dual``: ``kmat`` `B x n x n`, ``y`` and ``m`` (1.0 / 0.0) `B x n`
    float64; writes ``beta[b]`` (`n`) and ``bias[b]``."""
    n = y.shape[1]
    n2 = 2 * n
    scale = epsilon
    for i in range(n):
        scale = max(scale, abs(y[b, i]) * m[b, i])
    if not scale > 0.0:
        scale = 1.0
    eps = epsilon / scale
    cap = C / scale
    q = np.empty((n2, n2))
    diag = 1.0
    for i in range(n):
        diag = max(diag, kmat[b, i, i] * m[b, i] * m[b, i])
    big = 1e3 * (1.0 + eps + cap * diag)
    c = np.empty(n2)
    a = np.empty(n2)
    for i in range(n):
        for j in range(n):
            k = kmat[b, i, j] * (m[b, i] * m[b, j])
            q[i, j] = k
            q[i, j + n] = -k
            q[i + n, j] = -k
            q[i + n, j + n] = k
        ys = y[b, i] * m[b, i] / scale
        cost = 0.0 if m[b, i] != 0.0 else big
        c[i] = eps - ys + cost
        c[i + n] = eps + ys + cost
        a[i] = 1.0
        a[i + n] = -1.0
    z = np.full(n2, 0.5 * cap)
    lam = np.ones(n2)
    mu = np.ones(n2)
    nu = 0.0
    sigma = 0.1
    s_up = np.empty(n2)
    r_d = np.empty(n2)
    mat = np.empty((n2 + 1, n2 + 1))
    sol = np.empty(n2 + 1)
    dz = np.empty(n2)
    dlam = np.empty(n2)
    dmu = np.empty(n2)
    neg_dz = np.empty(n2)
    for it in range(iterations):
        gap = 0.0
        r_p = 0.0
        worst = 0.0
        for i in range(n2):
            s_up[i] = cap - z[i]
            gap += lam[i] * z[i] + mu[i] * s_up[i]
            acc = 0.0
            for j in range(n2):
                acc += q[i, j] * z[j]
            r_d[i] = acc + c[i] - a[i] * nu - lam[i] + mu[i]
            worst = max(worst, abs(r_d[i]))
            r_p += a[i] * z[i]
        gap /= 2 * n2
        if it % 5 == 4 and gap < tol and worst < tol and abs(r_p) < tol:
            break
        t = sigma * gap
        for i in range(n2):
            for j in range(n2):
                mat[i, j] = q[i, j]
            mat[i, i] += lam[i] / z[i] + mu[i] / s_up[i]
            mat[i, n2] = -a[i]
            mat[n2, i] = a[i]
            sol[i] = -r_d[i] + (t / z[i] - lam[i]) - (t / s_up[i] - mu[i])
        mat[n2, n2] = 0.0
        sol[n2] = -r_p
        _solve(mat, sol)
        for i in range(n2):
            dz[i] = sol[i]
            dlam[i] = (t - lam[i] * z[i] - lam[i] * dz[i]) / z[i]
            dmu[i] = (t - mu[i] * s_up[i] + mu[i] * dz[i]) / s_up[i]
            neg_dz[i] = -dz[i]
        step = min(_max_step(z, dz), _max_step(s_up, neg_dz), _max_step(lam, dlam),
                   _max_step(mu, dmu))  # fmt: skip
        step = min(0.99 * step, 1.0)
        finite = math.isfinite(step * sol[n2])
        for i in range(n2):
            finite = finite and math.isfinite(step * dz[i]) and math.isfinite(step * dlam[i])
            finite = finite and math.isfinite(step * dmu[i])
        if not finite:  # converged past the floating-point resolution: keep the iterate
            break
        for i in range(n2):
            z[i] += step * dz[i]
            lam[i] += step * dlam[i]
            mu[i] += step * dmu[i]
        nu += step * sol[n2]
    for i in range(n):
        beta[b, i] = (z[i] - z[i + n]) * m[b, i] * scale
    bias[b] = -nu * scale


@njit(cache=True)
def _solve(mat, rhs):
    """``mat x = rhs`` in place (``rhs`` becomes ``x``) by Gaussian elimination with partial
    pivoting (``mat`` is overwritten)."""
    n = rhs.shape[0]
    for col in range(n):
        piv = col
        for r in range(col + 1, n):
            if abs(mat[r, col]) > abs(mat[piv, col]):
                piv = r
        if piv != col:
            for j in range(n):
                mat[col, j], mat[piv, j] = mat[piv, j], mat[col, j]
            rhs[col], rhs[piv] = rhs[piv], rhs[col]
        d = mat[col, col]
        for r in range(col + 1, n):
            f = mat[r, col] / d
            if f != 0.0:
                for j in range(col + 1, n):
                    mat[r, j] -= f * mat[col, j]
                rhs[r] -= f * rhs[col]
    for r in range(n - 1, -1, -1):
        acc = rhs[r]
        for j in range(r + 1, n):
            acc -= mat[r, j] * rhs[j]
        rhs[r] = acc / mat[r, r]
