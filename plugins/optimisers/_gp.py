"""The Gaussian process behind the ``bayes`` optimiser.

A zero-mean GP on standardised targets with a Matern 5/2 kernel, one length scale per policy
parameter (ARD), a learned signal variance and a learned noise variance. Hyperparameters are
the maximum a posteriori values under wide log-normal priors, found by L-BFGS-B on the exact
log marginal likelihood and its analytic gradient.

Circular parameters (a period in unit-cube units) enter the kernel through the embedding
``u -> (P / 2 pi) (cos 2 pi u / P, sin 2 pi u / P)``: the distance between two phases is the
chord of the circle, which is ``|u - u'|`` for small differences (so the length scale keeps its
meaning) and zero for ``u' = u + P``. Both columns of a circular parameter share its length scale.

With the same hyperparameters the posterior equals scikit-learn's ``GaussianProcessRegressor``
with ``ConstantKernel * Matern(nu=2.5) + WhiteKernel`` on the embedded inputs (tests check it);
it is written out here because the optimiser needs what scikit-learn does not give: the
gradient of the posterior with respect to the input (to polish the acquisition), length scales
tied across the two columns of a circular parameter, and a fit cheap enough to repeat.
"""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Any

import numpy as np

# SciPy is imported inside the functions that use it: importing it costs a third of a second,
# and every gaitlab command imports this module to register the optimiser, most never fitting.

SQRT5 = np.sqrt(5.0)
JITTER = 1e-6
_CONTROLLER: Any = None  # a threadpoolctl.ThreadpoolController, made at first use


def single_threaded() -> AbstractContextManager[object]:
    """A context with BLAS on one thread: the matrices here are small (n <= a few hundred), and
    on a busy machine a threaded BLAS is many times slower on them than a single thread."""
    global _CONTROLLER
    if _CONTROLLER is None:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    limited: AbstractContextManager[object] = _CONTROLLER.limit(limits=1, user_api="blas")
    return limited


# ----------------------------------------------------------------------------- inputs


class Embedding:
    """Unit-cube points -> kernel features; circular parameters become two columns."""

    def __init__(self, periods: Sequence[float | None]):
        self.periods = tuple(periods)
        self.dimension = len(self.periods)
        groups, circular = [], []
        for p, period in enumerate(self.periods):
            width = 1 if period is None else 2
            groups += [p] * width
            circular += [period is not None] * width
        self.groups = np.array(groups, dtype=int)          # feature column -> parameter
        self._p = np.array([self.periods[g] or 1.0 for g in groups], dtype=float)
        self._cos = np.zeros(len(groups), dtype=bool)
        self._sin = np.zeros(len(groups), dtype=bool)
        for c in range(len(groups)):
            if circular[c]:
                first = c == 0 or self.groups[c - 1] != self.groups[c]
                (self._cos if first else self._sin)[c] = True
        self.onehot = np.eye(self.dimension)[self.groups]   # (features, parameters)
        self._circular = np.flatnonzero(self._cos | self._sin)

    @property
    def width(self) -> int:
        return len(self.groups)

    def features(self, x: np.ndarray) -> np.ndarray:
        """(m, d) unit-cube points -> (m, width) features."""
        u = x[:, self.groups].astype(float, copy=False)   # a copy; only circular columns change
        c = self._circular
        if len(c):
            angle = 2 * np.pi * u[:, c] / self._p[c]
            radius = self._p[c] / (2 * np.pi)
            u[:, c] = np.where(self._cos[c], radius * np.cos(angle), radius * np.sin(angle))
        return u

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """d feature_c / d x_{group(c)} for each point, shape (m, width)."""
        out = np.ones((len(x), self.width))
        c = self._circular
        if len(c):
            angle = 2 * np.pi * x[:, self.groups[c]] / self._p[c]
            out[:, c] = np.where(self._cos[c], -np.sin(angle), np.cos(angle))
        return out


# ----------------------------------------------------------------------------- kernel


def _sqdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d2 = np.sum(a * a, 1)[:, None] + np.sum(b * b, 1)[None, :] - 2.0 * a @ b.T
    squared: np.ndarray = np.maximum(d2, 0.0)
    return squared


def _matern(d2: np.ndarray, signal: float) -> tuple[np.ndarray, np.ndarray]:
    """Matern 5/2 of squared scaled distances; also ``(5/3) s^2 (1 + sqrt5 r) exp(-sqrt5 r)``,
    which is ``-2 dk/d(r^2)`` and appears in every derivative."""
    r = np.sqrt(d2)
    e = signal * np.exp(-SQRT5 * r)
    k = (1.0 + SQRT5 * r + (5.0 / 3.0) * d2) * e
    return k, (5.0 / 3.0) * (1.0 + SQRT5 * r) * e


def _matern_only(d2: np.ndarray, signal: float) -> np.ndarray:
    """Matern 5/2 of squared scaled distances, in place on ``d2`` (for large prediction blocks)."""
    r = np.sqrt(d2)
    d2 *= 5.0 / 3.0
    d2 += 1.0
    r *= -SQRT5
    d2 -= r
    np.exp(r, out=r)
    d2 *= r
    d2 *= signal
    return d2


@dataclass
class Hyper:
    """Kernel hyperparameters in standardised target units."""

    lengths: np.ndarray   # one per policy parameter
    signal: float         # signal variance
    noise: float          # noise variance

    def vector(self) -> np.ndarray:
        logs: np.ndarray = np.log(np.concatenate([self.lengths, [self.signal, self.noise]]))
        return logs

    @classmethod
    def of(cls, theta: np.ndarray) -> Hyper:
        v = np.exp(theta)
        return cls(v[:-2].copy(), float(v[-2]), float(v[-1]))


@dataclass(frozen=True)
class Prior:
    """Normal priors on the log hyperparameters, and the box the fit stays in.

    Length scales centre on 1 (the width of the unit cube), signal variance on 1 (targets are
    standardised) and noise variance on exp(-1) of it, each with a wide spread: with few trials
    the model then prefers a smooth, fairly noisy explanation over interpolating every trial,
    which is what a noisy robot needs; the data override it as trials accumulate.
    """

    log_length: float = 0.0
    log_length_sd: float = 1.0
    log_signal: float = 0.0
    log_signal_sd: float = 1.0
    log_noise: float = -1.0
    log_noise_sd: float = 1.0

    def mode(self, d: int) -> np.ndarray:
        return np.array([self.log_length] * d + [self.log_signal, self.log_noise])

    def sd(self, d: int) -> np.ndarray:
        return np.array([self.log_length_sd] * d + [self.log_signal_sd, self.log_noise_sd])

    def bounds(self, d: int) -> list[tuple[float, float]]:
        return [(np.log(0.01), np.log(100.0))] * d + [(np.log(0.05), np.log(20.0)), (np.log(1e-6), np.log(2.0))]


def neg_log_posterior(theta: np.ndarray, f: np.ndarray, y: np.ndarray, emb: Embedding,
                      prior: Prior) -> tuple[float, np.ndarray]:
    """-(log marginal likelihood + log prior) of the hyperparameters and its gradient."""
    from scipy.linalg import LinAlgError, cho_solve, cholesky

    d, n = emb.dimension, len(y)
    h = Hyper.of(theta)
    z = f / h.lengths[emb.groups]
    kf, a = _matern(_sqdist(z, z), h.signal)
    try:
        chol = cholesky(kf + (h.noise + JITTER) * np.eye(n), lower=True)
    except LinAlgError:
        return 1e10, np.zeros_like(theta)
    alpha = cho_solve((chol, True), y)
    nll = 0.5 * y @ alpha + np.log(np.diag(chol)).sum() + 0.5 * n * np.log(2 * np.pi)
    w = np.outer(alpha, alpha) - cho_solve((chol, True), np.eye(n))
    m = w * a
    # sum_ij m_ij (z_ic - z_jc)^2 per feature column, via two matrix products
    per_col = 2.0 * (m.sum(1) @ (z * z)) - 2.0 * np.sum(z * (m @ z), axis=0)
    grad = -0.5 * np.concatenate([per_col @ emb.onehot, [np.sum(w * kf), h.noise * np.trace(w)]])
    mode, sd = prior.mode(d), prior.sd(d)
    nll += 0.5 * np.sum(((theta - mode) / sd) ** 2)
    grad += (theta - mode) / sd ** 2
    return float(nll), grad


def fit_hyper(f: np.ndarray, y: np.ndarray, emb: Embedding, prior: Prior,
              starts: list[np.ndarray], maxiter: int = 200) -> Hyper:
    """The MAP hyperparameters: L-BFGS-B from each start, keeping the best."""
    from scipy.optimize import minimize

    best, best_value = starts[0], np.inf
    bounds = prior.bounds(emb.dimension)
    low, high = np.array(bounds).T
    for start in starts:
        res = minimize(neg_log_posterior, np.clip(start, low, high), args=(f, y, emb, prior),
                       jac=True, method="L-BFGS-B", bounds=bounds, options={"maxiter": maxiter})
        if np.isfinite(res.fun) and res.fun < best_value:
            best, best_value = res.x, res.fun
    return Hyper.of(best)


# ----------------------------------------------------------------------------- posterior


class Posterior:
    """The GP conditioned on standardised observations ``y`` at unit-cube points ``x``."""

    def __init__(self, x: np.ndarray, y: np.ndarray, hyper: Hyper, emb: Embedding):
        from scipy.linalg import cho_solve, cholesky

        self.x, self.y, self.hyper, self.emb = x, y, hyper, emb
        self._scale = hyper.lengths[emb.groups]
        self.z = emb.features(x) / self._scale
        kf, _ = _matern(_sqdist(self.z, self.z), hyper.signal)
        self.chol = cholesky(kf + (hyper.noise + JITTER) * np.eye(len(y)), lower=True)
        self.alpha = cho_solve((self.chol, True), y)

    def mean_at_data(self) -> np.ndarray:
        """The posterior mean of f at the observed points (noise removed)."""
        return self.y - (self.hyper.noise + JITTER) * self.alpha

    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and variance of the latent f at (m, d) points."""
        from scipy.linalg import solve_triangular

        k = _matern_only(_sqdist(self.emb.features(x) / self._scale, self.z), self.hyper.signal)
        v = solve_triangular(self.chol, k.T, lower=True, check_finite=False)
        return k @ self.alpha, np.maximum(self.hyper.signal - np.sum(v * v, 0), 1e-12)

    def predict_grad(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """Mean, variance and their gradients with respect to the (m, d) input points."""
        from scipy.linalg.lapack import dpotrs as potrs

        zc = self.emb.features(x) / self._scale
        diff = zc[:, None, :] - self.z[None, :, :]                     # (m, n, width)
        k, a = _matern(np.sum(diff * diff, 2), self.hyper.signal)
        dk = -a[:, :, None] * diff                                       # dk/dz_c
        w, _ = potrs(self.chol, k.T, lower=1)                             # (n, m): cho_solve, unwrapped
        mean = k @ self.alpha
        var = np.maximum(self.hyper.signal - np.sum(k.T * w, 0), 1e-12)
        chain = self.emb.jacobian(x) / self._scale                       # dz_c/dx_group(c)
        dmean = (np.einsum("mnc,n->mc", dk, self.alpha) * chain) @ self.emb.onehot
        dvar = (-2.0 * np.einsum("mnc,nm->mc", dk, w) * chain) @ self.emb.onehot
        return mean, var, dmean, dvar
