"""Bayesian optimisation (seed report section 8.3, Algorithm 4), noise-aware.

A Gaussian process (:mod:`._gp`: Matern 5/2, a length scale per parameter, learned noise,
standardised targets; circular parameters embedded on a circle) models the fitness. The first
``initial`` asks are a scrambled Sobol design; after that each ask maximises expected
improvement over the unit cube: ``candidates`` quasi-random points, ``local`` moves of the best
policies (several sizes, shaped by the length scales, TuRBO-style) and ``edge`` points with
coordinates on a bound are screened, and the best ``polish`` of them plus the incumbent are
polished together by L-BFGS-B on log-EI with its analytic gradient.

Priors (:class:`._gp.Prior`): log-normal on the length scales (centred on the cube's width) and
the signal variance; the noise variance centres on 0.05 of the target variance with a wide
spread (``log_noise``, ``log_noise_sd``), about what a robot with a 5-12% trial-to-trial
variation shows once good and bad gaits are both in the data.

Noise: :meth:`BayesOptimiser.recommend` returns the evaluated policy with the best *posterior
mean* (basis ``"posterior mean"``), not the luckiest single observation;
:meth:`BayesOptimiser.best_observed` gives the latter so a run can record both. Expected
improvement is measured against the best observation by default (``incumbent=observed``): on
the simulator, with 48 tuning seeds, that beat the lower posterior-mean incumbent
(``incumbent=mean``), which makes EI settle around the incumbent too early.

Cost: hyperparameters are refitted on every tell while there are few observations, then every
``refit_every`` tells, on at most ``fit_points`` observations; between refits a tell only
re-conditions the GP. Everything an ask computes is a pure function of the seed and the tells
so far, and refits happen inside ``tell``: replaying the same tells into a fresh optimiser with
the same seed reproduces the same asks.

Warm start (``prior=RUN``, :meth:`BayesOptimiser.warm_start`): earlier trials on the same robot
are observations, in the GP's data from the first ask and in place of the first design points;
trials from another robot or world are a prior mean (:mod:`._transfer`). Either way the
recommendation is one of this run's own trials.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Sequence
from typing import Any

import numpy as np

from gaitlab.contracts import Observation, Optimiser, Recommendation, SearchSpace
from gaitlab.hookspecs import hookimpl
from gaitlab.settings import setting

from . import _gp, _transfer
from ._sobol import scrambled_sobol

#: what an ask maximises EI over: the GP, or the GP over another robot's scaled prior mean
Model = _gp.Posterior | _transfer.PriorMeanPosterior


@dataclass
class BayesConfig:
    initial: int = setting(10, low=1, high=10_000, help="quasi-random (Sobol) policies before the model is used")
    candidates: int = setting(1024, low=16, high=1_000_000, help="quasi-random points screened per ask")
    local: int = setting(256, low=0, high=1_000_000, help="moves of the best policies screened per ask")
    edge: int = setting(256, low=0, high=1_000_000, help="screened points with some coordinates on a bound")
    elite: int = setting(5, low=1, high=1000, help="best policies (by posterior mean) the local moves start from")
    scales: list[float] = setting([0.02, 0.05, 0.15], low=1e-4, high=10.0,
                                  help="sizes of the local moves (unit-cube units, stretched by the length scales)")
    polish: int = setting(10, low=0, high=100, help="best screened points polished by L-BFGS-B (plus the incumbent)")
    dense: int = setting(20, low=1, high=10_000, help="refit the hyperparameters on every tell up to this many trials")
    refit_every: int = setting(5, low=1, high=10_000, help="then refit every this many tells")
    fit_points: int = setting(100, low=10, high=100_000, help="at most this many observations in a hyperparameter fit")
    restarts: int = setting(1, low=0, high=100, help="random restarts of each hyperparameter fit (plus the warm start)")
    incumbent: str = setting("observed", choices=("observed", "mean"),
                             help="what EI improves on: the best observation, or the best posterior mean at a trial")
    log_noise: float = setting(-3.0, low=-20.0, high=5.0,
                               help="prior mode of the log noise variance, in standardised target units")
    log_noise_sd: float = setting(1.5, low=0.01, high=10.0, help="prior sd of the log noise variance")


class BayesOptimiser(Optimiser[BayesConfig]):
    """Gaussian-process Bayesian optimisation with expected improvement, noise-aware."""

    name = "bayes"

    def __init__(self, space: SearchSpace, config: BayesConfig | None = None, seed: int = 0):
        super().__init__(space, config, seed)
        self.embedding = _gp.Embedding(space.periods)
        self.prior = _gp.Prior(log_noise=self.config.log_noise, log_noise_sd=self.config.log_noise_sd)
        self.hyper: _gp.Hyper | None = None
        self._posterior: Model | None = None
        self._fitted_at = 0
        self._cache: tuple[int, np.ndarray] | None = None
        self._design = scrambled_sobol(space.dimension, self.config.initial, self.rng)
        self._known: list[tuple[np.ndarray, float]] = []   # same-robot observations of earlier runs
        self.source: _transfer.Source | None = None        # another robot's runs: the prior mean

    # ------------------------------------------------------------------ warm start

    def warm_start(self, observations: Sequence[Observation], same_robot: bool) -> None:
        """Same robot: the earlier trials join the GP's data and take the place of the first policies
        of the quasi-random design, which goes on from where they leave off (``initial`` = 10 and 6
        earlier trials: 4 design points, then EI; 10 or more: the first ask already maximises EI).
        Another robot: they fit a GP whose mean, scaled to this robot (:mod:`._transfer`), is the
        prior mean of this run's GP; the design is skipped and the first ask is the other robot's
        trial with the best posterior mean."""
        if same_robot:
            self._known += [(np.asarray(p, dtype=float).copy(), float(v)) for p, v in observations]
            self._design = self._design[len(self._known):]
        else:
            x = np.array([p for p, _ in observations], dtype=float)
            y = np.array([v for _, v in observations], dtype=float)
            with _gp.single_threaded():
                self.source = _transfer.Source(x, y, self.embedding, self.prior, np.random.default_rng([self.seed, 2]),
                                               self.config.fit_points, self.config.restarts)
            self._design = self._design[:0]
        self._posterior, self._cache = None, None
        if self._count() >= 2:
            with _gp.single_threaded():
                self._refit(self._count())

    def _count(self) -> int:
        """Observations in the GP's data: the same-robot prior ones and this run's trials."""
        return len(self._known) + len(self.history)

    # ------------------------------------------------------------------ ask / tell

    def ask(self) -> np.ndarray:
        n = len(self.history)
        if self._cache is None or self._cache[0] != n:
            with _gp.single_threaded():
                self._cache = (n, self._next(n))
        return self._cache[1].copy()

    def _next(self, n: int) -> np.ndarray:
        if n < len(self._design):
            designed: np.ndarray = self._design[n].copy()
            return designed
        if self.source is not None and not self._count():
            return self.source.best()
        post = self.posterior()
        rng = np.random.default_rng([self.seed, n])   # per-ask randomness: a function of (seed, n)
        return maximise_ei(post, self._incumbent(post), rng, self.config, self._count())

    def _tell(self, policy: np.ndarray, value: float) -> None:
        self._posterior = None
        n = self._count()
        if n >= 2 and (n <= self.config.dense or n - self._fitted_at >= self.config.refit_every):
            with _gp.single_threaded():
                self._refit(n)

    # ------------------------------------------------------------------ model

    def _observed(self) -> tuple[np.ndarray, np.ndarray]:
        data = self._known + self.history
        return (np.array([p for p, _ in data]).reshape(len(data), self.space.dimension),
                np.array([v for _, v in data], dtype=float))

    def _data(self) -> tuple[np.ndarray, np.ndarray]:
        """The GP's training data: the policies and the standardised values (with a source, the
        values less the scaled prior mean, in units of the residuals' spread)."""
        x, y = self._observed()
        if self.source is not None:
            scale = _transfer.scaling(self.source, x, y)
            return x, (y - scale.a - scale.b * self.source.mean(x) - scale.residual_mean) / scale.q
        spread = y.std()
        return x, (y - y.mean()) / (spread if spread > 0 else 1.0)

    def _units(self) -> tuple[float, float]:
        """offset, scale: a fitness is offset + scale * the posterior's value."""
        x, y = self._observed()
        if self.source is not None:
            return 0.0, _transfer.scaling(self.source, x, y).q
        return float(y.mean()), float(y.std()) if y.std() > 0 else 1.0

    def _refit(self, n: int) -> None:
        x, y = self._data()
        rng = np.random.default_rng([self.seed, n, 1])
        if n > self.config.fit_points:
            keep = np.sort(rng.choice(n, self.config.fit_points, replace=False))
            x, y = x[keep], y[keep]
        d = self.space.dimension
        mode, sd = self.prior.mode(d), self.prior.sd(d)
        starts = [mode if self.hyper is None else self.hyper.vector()]
        starts += [mode + sd * rng.standard_normal(d + 2) * 0.5 for _ in range(self.config.restarts)]
        self.hyper = _gp.fit_hyper(self.embedding.features(x), y, self.embedding, self.prior, starts)
        self._fitted_at = n

    def posterior(self) -> Model:
        """The GP conditioned on every observation (standardised targets)."""
        if self._posterior is None:
            hyper = self.hyper or _gp.Hyper.of(self.prior.mode(self.space.dimension))
            x, y = self._data()
            with _gp.single_threaded():
                self._posterior = _gp.Posterior(x, y, hyper, self.embedding)
                if self.source is not None:
                    scale = _transfer.scaling(self.source, *self._observed())
                    self._posterior = _transfer.PriorMeanPosterior(self.source, scale, self._posterior)
        return self._posterior

    def _incumbent(self, post: Model) -> float:
        return float((post.y if self.config.incumbent == "observed" else post.mean_at_data()).max())

    # ------------------------------------------------------------------ recommendation

    def posterior_means(self) -> np.ndarray:
        """The model's mean fitness at each policy this run evaluated, in fitness units."""
        offset, scale = self._units()
        means: np.ndarray = offset + scale * self.posterior().mean_at_data()[len(self._known):]
        return means

    def recommend(self) -> Recommendation:
        """The evaluated policy with the best posterior mean (robust to one lucky trial)."""
        if len(self.history) < 2:
            return super().recommend()
        means = self.posterior_means()
        best = int(np.argmax(means))
        lucky = self.best_observed()
        basis = f"posterior mean (the best single observation was {lucky.estimate:.6g})"
        return Recommendation(self.history[best][0].copy(), float(means[best]), basis)

    def best_observed(self) -> Recommendation:
        """The luckiest single observation, for the record next to :meth:`recommend`."""
        return super().recommend()


# ----------------------------------------------------------------------------- acquisition


def maximise_ei(post: Model, best: float, rng: np.random.Generator, config: BayesConfig,
                n: int) -> np.ndarray:
    """argmax of log-EI over [0,1]^d: screen many points, then polish the best few jointly."""
    d = post.x.shape[1]
    screened = _candidates(post, rng, config, n, d)
    score = log_ei(*post.predict(screened), best)
    order = np.argsort(-score)
    top = screened[order[:config.polish]]
    if config.polish > 0:   # the incumbent too: EI often peaks just beside the best policy
        top = np.vstack([top, post.x[[int(np.argmax(post.mean_at_data()))]]])
    if len(top) == 0:
        first: np.ndarray = screened[order[0]]
        return first
    polished = _polish(post, top, best)
    final = np.vstack([polished, screened[[order[0]]]])
    chosen: np.ndarray = np.clip(final[int(np.argmax(log_ei(*post.predict(final), best)))], 0.0, 1.0)
    return chosen


def _candidates(post: Model, rng: np.random.Generator, config: BayesConfig, n: int,
                d: int) -> np.ndarray:
    """The points screened by one ask, three kinds of them:

    * global: a scrambled Sobol set, fewer points as n grows (bounding the cost in n);
    * local: Gaussian moves of the ``elite`` best policies by posterior mean, of several sizes,
      each axis stretched by its length scale relative to their geometric mean (as TuRBO shapes
      its trust region), changing all coordinates or only a random few (one in d, two in d, half),
      clipped to the cube, so moves from a policy on a face stay on it;
    * edge: Sobol points and elite policies with a random share of their coordinates snapped to
      the nearer bound: gaits often do best at a joint's limit, where a smooth acquisition
      maximiser starting inside the cube arrives slowly.
    """
    count = int(np.clip(2 ** 18 // max(n, 1), 128, config.candidates))
    glob = scrambled_sobol(d, count, rng)
    mean = post.mean_at_data()
    elite = post.x[np.argsort(-mean)[:max(1, min(config.elite, len(mean)))]]
    parts = [glob]
    if config.local:
        m = config.local
        lengths = post.hyper.lengths
        shape = lengths / np.exp(np.mean(np.log(lengths)))
        steps = rng.standard_normal((m, d)) * rng.choice(config.scales, size=(m, 1)) * shape
        keep = rng.random((m, d)) < rng.choice([1.0 / d, 2.0 / d, 0.5, 1.0], size=(m, 1))
        keep[np.arange(m), rng.integers(d, size=m)] = True
        parts.append(np.clip(elite[rng.integers(len(elite), size=m)] + steps * keep, 0.0, 1.0))
    if config.edge:
        half = config.edge // 2
        base = np.vstack([glob[rng.integers(len(glob), size=half)],
                          elite[rng.integers(len(elite), size=config.edge - half)]])
        snap = rng.random(base.shape) < rng.choice([1.0 / d, 0.25, 0.5, 1.0], size=(len(base), 1))
        parts.append(np.where(snap, np.round(base), base))
    return np.vstack(parts)


def _polish(post: Model, starts: np.ndarray, best: float) -> np.ndarray:
    """L-BFGS-B on the sum of log-EI over all starts at once (the problems are separable)."""
    from scipy.optimize import minimize

    shape = starts.shape

    def objective(flat: np.ndarray) -> tuple[float, np.ndarray]:
        mean, var, dmean, dvar = post.predict_grad(flat.reshape(shape))
        value, d_mean, d_var = log_ei_grad(mean, var, best)
        grad = d_mean[:, None] * dmean + d_var[:, None] * dvar
        return -float(value.sum()), -grad.ravel()

    res = minimize(objective, starts.ravel(), jac=True, method="L-BFGS-B",
                   bounds=[(0.0, 1.0)] * starts.size, options={"maxiter": 50})
    return np.clip(res.x.reshape(shape), 0.0, 1.0)


def _log_h(z: np.ndarray) -> np.ndarray:
    """log(z Phi(z) + phi(z)), stable far into the lower tail (Ament et al. 2023)."""
    from scipy.special import erfcx, ndtr

    z = np.asarray(z, dtype=float)
    upper = z > -1.0
    if upper.all():   # the usual case in the polish: skip the masking
        value: np.ndarray = np.log(z * ndtr(z) + np.exp(-0.5 * z * z) / np.sqrt(2 * np.pi))
        return value
    out = np.empty_like(z)
    zu = z[upper]
    out[upper] = np.log(zu * ndtr(zu) + np.exp(-0.5 * zu * zu) / np.sqrt(2 * np.pi))
    zl = np.maximum(z[~upper], -1e8)
    a = np.log(erfcx(-zl / np.sqrt(2)) * np.abs(zl)) + 0.5 * np.log(np.pi / 2)
    log1mexp = np.where(a > -np.log(2), np.log(-np.expm1(a)), np.log1p(-np.exp(a)))
    out[~upper] = -0.5 * zl * zl - 0.5 * np.log(2 * np.pi) + log1mexp
    return out


def log_ei(mean: np.ndarray, var: np.ndarray, best: float) -> np.ndarray:
    """log expected improvement over ``best`` of a Gaussian N(mean, var)."""
    sd = np.sqrt(var)
    value: np.ndarray = np.log(sd) + _log_h((mean - best) / sd)
    return value


def log_ei_grad(mean: np.ndarray, var: np.ndarray, best: float) -> tuple[np.ndarray, ...]:
    """log-EI and its derivatives with respect to the mean and the variance."""
    from scipy.special import log_ndtr

    sd = np.sqrt(var)
    z = (mean - best) / sd
    lh = _log_h(z)
    d_mean = np.exp(log_ndtr(z) - lh) / sd                       # Phi / (sd h)
    d_sd = np.exp(-0.5 * z * z - 0.5 * np.log(2 * np.pi) - lh) / sd   # phi / (sd h)
    return np.log(sd) + lh, d_mean, d_sd / (2.0 * sd)


@hookimpl
def gaitlab_optimisers() -> list[type[Optimiser[Any]]]:
    return [BayesOptimiser]
