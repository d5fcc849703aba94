"""The Bayesian optimiser: it finds optima, is noise-aware, knows circular parameters, stays cheap."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import approx_fprime
from scipy.stats import norm

from gaitlab.contracts import SearchSpace
from gaitlab.plugins.optimisers import _gp
from gaitlab.plugins.optimisers._sobol import scrambled_sobol
from gaitlab.plugins.optimisers.bayes import BayesConfig, BayesOptimiser, log_ei, log_ei_grad


def space(d: int, periods=None) -> SearchSpace:
    return SearchSpace(tuple(f"x{i}" for i in range(d)), tuple(periods or (None,) * d))


def bumpy(x: np.ndarray) -> float:
    """Maximum 1 at x = 0.7 in every coordinate, with ripples that trap a local search."""
    return float(np.exp(-8 * np.sum((x - 0.7) ** 2)) + 0.1 * np.cos(9 * x).mean())


# ----------------------------------------------------------------------------- search quality


def test_finds_the_optimum_of_a_noisy_function_far_better_than_random():
    d, trials, noise = 4, 30, 0.05
    regret_bayes, regret_random = [], []
    best = bumpy(np.full(d, 0.7))
    for seed in range(3):
        rng = np.random.default_rng(seed)
        opt = BayesOptimiser(space(d), seed=seed)
        for _ in range(trials):
            x = opt.ask()
            opt.tell(x, bumpy(x) + noise * rng.standard_normal())
        regret_bayes.append(best - bumpy(opt.recommend().policy))
        rng = np.random.default_rng(seed)
        xs = np.random.default_rng(seed).random((trials, d))
        noisy = [bumpy(x) + noise * rng.standard_normal() for x in xs]
        regret_random.append(best - bumpy(xs[int(np.argmax(noisy))]))
    assert np.median(regret_bayes) < 0.1
    assert np.median(regret_bayes) < 0.3 * np.median(regret_random)


def test_the_initial_design_is_a_quasi_random_sobol_set():
    opt = BayesOptimiser(space(3), BayesConfig(initial=8), seed=0)
    design = []
    for i in range(8):
        design.append(opt.ask())
        opt.tell(design[-1], 0.0)
    design = np.array(design)
    # a scrambled Sobol set of 8 points has exactly one point in each half of every axis, 4 + 4
    assert all(np.sum(design[:, j] < 0.5) == 4 for j in range(3))


@pytest.mark.parametrize("d", [1, 2, 5, 24, 61])
def test_the_design_is_scipys_scrambled_sobol_set_bit_for_bit(d):
    """gaitlab's own Sobol' points are SciPy's, and leave the caller's generator as SciPy does: a
    record made with SciPy's points asks the same first policies on resume and replay."""
    from scipy.stats import qmc

    for seed in (0, 3, 2024):
        for count in (1, 2, 3, 10, 16, 100):
            mine, theirs = np.random.default_rng(seed), np.random.default_rng(seed)
            points = scrambled_sobol(d, count, mine)
            expected = qmc.Sobol(d, scramble=True, seed=theirs).random_base2(int(np.ceil(np.log2(count))))[:count]
            assert points.shape == (count, d) and np.array_equal(points, expected), (d, count, seed)
            assert mine.random() == theirs.random() and mine.spawn(1)[0].random() == theirs.spawn(1)[0].random()
    assert scrambled_sobol(d, 0, np.random.default_rng(0)).shape == (0, d)


def test_a_bayes_run_starts_without_importing_scipys_stats_package():
    """``scipy.stats`` takes over a second to import, a third of a short run's start-up."""
    code = ("import sys\nfrom gaitlab.contracts import SearchSpace\n"
            "from gaitlab.plugins.optimisers.bayes import BayesOptimiser\n"
            "opt = BayesOptimiser(SearchSpace(('a', 'b', 'c'), (None, None, None)), seed=1)\n"
            "for _ in range(12):  # the design's 10, then two fitted asks\n"
            "    x = opt.ask(); opt.tell(x, float(x.sum()))\n"
            "assert opt.hyper is not None\n"
            "print(sorted(m for m in sys.modules if m.startswith('scipy.stats')))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    assert out.stdout.strip() == "[]", out.stdout


# ----------------------------------------------------------------------------- noise awareness


def lucky_run() -> tuple[BayesOptimiser, np.ndarray]:
    """A smooth function sampled on a 2-D grid; one poor point has a lucky, high measurement."""
    f = lambda x: -float(np.sum((x - np.array([0.6, 0.4])) ** 2))
    opt = BayesOptimiser(space(2), seed=0)
    grid = np.array([[a, b] for a in np.linspace(0, 1, 6) for b in np.linspace(0, 1, 6)])
    rng = np.random.default_rng(0)
    lucky = np.array([0.0, 1.0])
    for x in grid:
        value = f(x) + 0.02 * rng.standard_normal()
        opt.tell(x, 0.2 if np.array_equal(x, lucky) else value)
    return opt, lucky


def test_recommend_is_the_best_posterior_mean_not_the_lucky_trial():
    opt, lucky = lucky_run()
    rec, observed = opt.recommend(), opt.best_observed()
    np.testing.assert_array_equal(observed.policy, lucky)        # the luckiest trial ...
    assert not np.array_equal(rec.policy, lucky)                 # ... is not the recommendation
    assert np.linalg.norm(rec.policy - np.array([0.6, 0.4])) < 0.25
    assert rec.basis.startswith("posterior mean") and "the best single observation was 0.2" in rec.basis
    means = opt.posterior_means()
    assert rec.estimate == pytest.approx(means.max())
    assert means[[np.array_equal(p, lucky) for p, _ in opt.history].index(True)] < 0.2


def test_expected_improvement_is_measured_from_the_best_observation_or_posterior_mean():
    opt, _ = lucky_run()
    post = opt.posterior()
    assert opt._incumbent(post) == pytest.approx(post.y.max())   # the default: the best observation
    opt.config = dataclasses.replace(opt.config, incumbent="mean")
    assert opt._incumbent(post) == pytest.approx(post.mean_at_data().max())
    assert opt._incumbent(post) < post.y.max()                  # below the lucky observation


# ----------------------------------------------------------------------------- circular parameters


def test_u_0_and_u_period_are_the_same_point_of_a_circular_parameter():
    emb = _gp.Embedding((0.5, None))
    a, b = np.array([[0.0, 0.3]]), np.array([[0.5, 0.3]])
    np.testing.assert_allclose(emb.features(a), emb.features(b), atol=1e-12)
    opt = BayesOptimiser(space(2, (1.0, None)), seed=0)
    rng = np.random.default_rng(1)
    for x in rng.random((12, 2)):
        opt.tell(x, float(np.cos(2 * np.pi * x[0]) + x[1]))
    post = opt.posterior()
    m0, v0 = post.predict(np.array([[0.0, 0.4]]))
    m1, v1 = post.predict(np.array([[1.0, 0.4]]))
    np.testing.assert_allclose([m0, v0], [m1, v1], rtol=1e-9, atol=1e-12)


def test_a_circular_parameter_links_the_two_ends_of_its_range():
    x = np.array([[0.02, 0.5]])
    predictions = {}
    for periods in ((1.0, None), (None, None)):
        hyper = _gp.Hyper(np.array([0.1, 1.0]), 1.0, 1e-4)
        post = _gp.Posterior(x, np.array([1.0]), hyper, _gp.Embedding(periods))
        predictions[periods[0]] = post.predict(np.array([[0.98, 0.5]]))[0][0]
    assert predictions[1.0] > 0.85       # 0.04 apart around the circle: k(0.4 length scales) = 0.88
    assert predictions[None] < 0.01      # 0.96 apart on a line


def test_small_phase_differences_keep_their_length_scale():
    emb = _gp.Embedding((1.0,))
    f = emb.features(np.array([[0.3], [0.31]]))
    assert np.linalg.norm(f[0] - f[1]) == pytest.approx(0.01, rel=1e-3)


# ----------------------------------------------------------------------------- the model


def test_posterior_equals_scikit_learns_gaussian_process():
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    rng = np.random.default_rng(0)
    x, xt = rng.random((25, 3)), rng.random((7, 3))
    y = np.sin(4 * x).sum(1)
    hyper = _gp.Hyper(np.array([0.3, 0.7, 2.0]), 1.4, 0.05)
    ours = _gp.Posterior(x, y, hyper, _gp.Embedding((None,) * 3))
    kernel = (ConstantKernel(1.4, "fixed") * Matern([0.3, 0.7, 2.0], "fixed", nu=2.5)
              + WhiteKernel(0.05 + _gp.JITTER, "fixed"))
    theirs = GaussianProcessRegressor(kernel, optimizer=None, alpha=0.0).fit(x, y)
    mean, sd = theirs.predict(xt, return_std=True)
    m, v = ours.predict(xt)
    np.testing.assert_allclose(m, mean, atol=1e-9)
    np.testing.assert_allclose(v + 0.05 + _gp.JITTER, sd ** 2, atol=1e-9)
    value, _ = _gp.neg_log_posterior(hyper.vector(), x, y, _gp.Embedding((None,) * 3), _gp.Prior())
    prior = _gp.Prior()
    penalty = 0.5 * np.sum(((hyper.vector() - prior.mode(3)) / prior.sd(3)) ** 2)
    assert value - penalty == pytest.approx(-theirs.log_marginal_likelihood_value_, rel=1e-9)


def test_gradients_match_finite_differences():
    rng = np.random.default_rng(3)
    emb = _gp.Embedding((None, 0.5, None))
    x = rng.random((20, 3))
    y = np.cos(5 * x).sum(1)
    y = (y - y.mean()) / y.std()
    theta = _gp.Prior().mode(3) + 0.3 * rng.standard_normal(5)
    f = emb.features(x)
    value, grad = _gp.neg_log_posterior(theta, f, y, emb, _gp.Prior())
    numeric = approx_fprime(theta, lambda t: _gp.neg_log_posterior(t, f, y, emb, _gp.Prior())[0], 1e-6)
    np.testing.assert_allclose(grad, numeric, rtol=1e-3, atol=1e-3)

    post = _gp.Posterior(x, y, _gp.Hyper.of(theta), emb)
    xc = rng.random((4, 3))
    mean, var, dmean, dvar = post.predict_grad(xc)
    for j in range(3):
        step = np.zeros(3)
        step[j] = 1e-6
        (mp, vp), (mm, vm) = post.predict(xc + step), post.predict(xc - step)
        np.testing.assert_allclose(dmean[:, j], (mp - mm) / 2e-6, atol=1e-5)
        np.testing.assert_allclose(dvar[:, j], (vp - vm) / 2e-6, atol=1e-5)


def test_log_ei_is_exact_and_finite_far_below_the_incumbent():
    mean, var = np.array([0.3, -0.2, -40.0]), np.array([0.5, 0.1, 0.5])
    sd = np.sqrt(var)
    z = (mean[:2] - 0.1) / sd[:2]
    exact = sd[:2] * (z * norm.cdf(z) + norm.pdf(z))
    np.testing.assert_allclose(np.exp(log_ei(mean[:2], var[:2], 0.1)), exact, rtol=1e-10)
    value, d_mean, d_var = log_ei_grad(mean, var, 0.1)
    assert np.all(np.isfinite(value)) and value[2] < -1000
    h = 1e-6
    np.testing.assert_allclose(d_mean, (log_ei(mean + h, var, 0.1) - log_ei(mean - h, var, 0.1)) / (2 * h), rtol=1e-4)
    np.testing.assert_allclose(d_var, (log_ei(mean, var + h, 0.1) - log_ei(mean, var - h, 0.1)) / (2 * h), rtol=1e-4)


# ----------------------------------------------------------------------------- cost


def test_refits_are_amortised_and_bounded_in_size(monkeypatch):
    sizes = []
    real_fit = _gp.fit_hyper

    def counting_fit(f, y, *args, **kwargs):
        sizes.append(len(y))
        return real_fit(f, y, *args, **kwargs)

    monkeypatch.setattr(_gp, "fit_hyper", counting_fit)
    config = BayesConfig(dense=10, refit_every=5, fit_points=40)
    opt = BayesOptimiser(space(3), config, seed=0)
    rng = np.random.default_rng(0)
    for x in rng.random((120, 3)):
        opt.tell(x, bumpy(x))
    # every tell up to 10 trials (from the 2nd), then one refit per 5 tells
    assert len(sizes) == 9 + (120 - 10) // 5
    assert max(sizes) == 40


def test_screening_shrinks_as_observations_grow():
    from gaitlab.plugins.optimisers import bayes

    rng = np.random.default_rng(0)
    post = _gp.Posterior(rng.random((5, 2)), rng.random(5), _gp.Hyper(np.ones(2), 1.0, 0.1), _gp.Embedding((None, None)))
    config = BayesConfig()
    small = bayes._candidates(post, rng, config, 50, 2)
    large = bayes._candidates(post, rng, config, 2000, 2)
    fixed = config.local + config.edge
    assert len(small) == config.candidates + fixed
    assert len(large) - fixed < config.candidates / 2           # the Sobol screen shrinks


def test_screening_includes_bound_points_and_length_scaled_local_moves():
    from gaitlab.plugins.optimisers import bayes

    rng = np.random.default_rng(0)
    x = np.full((6, 4), 0.5)
    x[0] = 0.3                                                   # the best posterior mean, far from the others
    hyper = _gp.Hyper(np.array([0.05, 0.05, 0.8, 0.8]), 1.0, 1e-3)
    post = _gp.Posterior(x, np.array([2.0, 0, 0, 0, 0, 0]), hyper, _gp.Embedding((None,) * 4))
    config = BayesConfig(candidates=128, local=400, edge=400, elite=1)
    cands = bayes._candidates(post, rng, config, 6, 4)
    local, edge = cands[128:528], cands[528:]
    # local moves start at the incumbent and stretch along the long length scales
    moved = np.abs(local - 0.3)
    assert np.median(moved[:, 2:][moved[:, 2:] > 0]) > 4 * np.median(moved[:, :2][moved[:, :2] > 0])
    assert np.any(np.all(moved[:, 1:] == 0, axis=1))            # some change a single coordinate
    # edge points: coordinates snapped to a bound, from the incumbent and from global points
    on_bound = np.isin(edge, (0.0, 1.0))
    assert on_bound.any(axis=1).mean() > 0.8
    assert np.any(np.all(on_bound, axis=1))                      # whole corners too
    assert np.any(np.isin(edge, (0.3,)) & ~on_bound)             # the incumbent with a few snapped


def test_the_polish_starts_include_the_incumbent(monkeypatch):
    from gaitlab.plugins.optimisers import bayes

    opt, _ = lucky_run()
    post = opt.posterior()
    starts = []
    real = bayes._polish

    def spy(post, top, best):
        starts.append(top)
        return real(post, top, best)

    monkeypatch.setattr(bayes, "_polish", spy)
    bayes.maximise_ei(post, opt._incumbent(post), np.random.default_rng(0), BayesConfig(polish=3), len(opt.history))
    assert len(starts[0]) == 4
    np.testing.assert_array_equal(starts[0][-1], post.x[int(np.argmax(post.mean_at_data()))])


def test_an_ask_at_300_observations_is_fast():
    import time

    opt = BayesOptimiser(space(12), seed=0)
    rng = np.random.default_rng(0)
    for x in rng.random((300, 12)):
        opt.tell(x, bumpy(x) + 0.05 * rng.standard_normal())
    start = time.perf_counter()
    x = opt.ask()
    opt.tell(x, bumpy(x))
    assert time.perf_counter() - start < 2.0   # ~0.05 s on an idle core; loose for a busy machine


# ----------------------------------------------------------------------------- reproducibility


def test_replaying_tells_alone_reproduces_the_next_ask():
    rng = np.random.default_rng(5)
    opt = BayesOptimiser(space(3, (None, 1.0, None)), dataclasses.replace(BayesConfig(), initial=4), seed=9)
    told = []
    for _ in range(12):
        x = opt.ask()
        told.append((x, bumpy(x) + 0.1 * rng.standard_normal()))
        opt.tell(*told[-1])
    replay = BayesOptimiser(space(3, (None, 1.0, None)), dataclasses.replace(BayesConfig(), initial=4), seed=9)
    for x, v in told:
        replay.tell(x, v)
    np.testing.assert_array_equal(replay.ask(), opt.ask())
    np.testing.assert_array_equal(opt.ask(), opt.ask())          # asking twice asks the same policy
