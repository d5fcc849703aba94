"""Hill climbing with random starts (Algorithm 2, section 8.1), ask by ask."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.contracts import SearchSpace
from gaitlab.errors import OptimiserError
from gaitlab.plugins.optimisers.hillclimb import HillClimb
from gaitlab.plugins.optimisers.random_search import RandomSearch

SPACE = SearchSpace(tuple(f"x{i}" for i in range(4)), (None,) * 4)


def climber(seed=0, **config):
    return HillClimb(SPACE, HillClimb.Config(**config), seed=seed)


def tell_all(opt, values):
    asks = []
    for value in values:
        asks.append(opt.ask())
        opt.tell(asks[-1], value)
    return asks


def test_defaults_are_algorithm_2():
    config = HillClimb.Config()
    assert (config.random_starts, config.population, config.sigma) == (5, 10, 0.1)


def test_first_asks_are_the_random_starts_then_variations_of_the_best():
    opt = climber(seed=4)
    starts = tell_all(opt, [1.0, 3.0, 7.0, 2.0, 0.0])
    rng = np.random.default_rng(4)
    expected_starts = [rng.random(4) for _ in range(5)]
    for got, want in zip(starts, expected_starts):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(opt.current, starts[2])  # the best start: 7.0
    generation = tell_all(opt, [0.0] * 10)
    expected = [np.clip(rng.normal(starts[2], 0.1), 0.0, 1.0) for _ in range(10)]
    for got, want in zip(generation, expected):
        np.testing.assert_array_equal(got, want)


def test_current_becomes_the_best_of_each_generation_even_when_worse():
    opt = climber(seed=1)
    tell_all(opt, [10.0, 0.0, 0.0, 0.0, 0.0])
    values = [-5.0, -1.0, -3.0, -9.0, -2.0, -4.0, -6.0, -7.0, -8.0, -1.5]  # all worse than 10
    generation = tell_all(opt, values)
    np.testing.assert_array_equal(opt.current, generation[1])
    assert opt.generation == 2
    rng = np.random.default_rng(1)
    starts = [rng.random(4) for _ in range(5)]
    [rng.normal(starts[0], 0.1) for _ in range(10)]  # the generation just told
    np.testing.assert_array_equal(opt.ask(), np.clip(rng.normal(generation[1], 0.1), 0.0, 1.0))
    rec = opt.recommend()  # the recommendation is still the best trial seen
    assert rec.estimate == 10.0 and np.array_equal(rec.policy, opt.history[0][0])


def test_next_generation_is_centred_on_the_new_current():
    opt = climber(seed=6, population=2000, sigma=0.05, random_starts=1)
    centre = tell_all(opt, [1.0])[0]
    assert np.all((centre > 0.3) & (centre < 0.7))  # seed 6 starts mid-cube: clipping does not bias the spread
    generation = np.array(tell_all(opt, [0.0] * 2000))
    np.testing.assert_allclose(generation.mean(axis=0), centre, atol=0.005)
    np.testing.assert_allclose(generation.std(axis=0), 0.05, rtol=0.06)


def test_variations_are_clipped_to_the_cube():
    opt = climber(seed=3, sigma=5.0)
    tell_all(opt, [1.0, 2.0, 3.0, 4.0, 5.0])
    generation = np.array(tell_all(opt, [0.0] * 10))
    assert generation.min() == 0.0 and generation.max() == 1.0
    assert np.mean((generation == 0.0) | (generation == 1.0)) > 0.5


def test_one_random_start_is_algorithm_1():
    opt = climber(seed=5, random_starts=1, population=3)
    start = tell_all(opt, [-100.0])[0]
    np.testing.assert_array_equal(opt.current, start)  # the only start, however bad
    generation = tell_all(opt, [1.0, 5.0, 2.0])
    np.testing.assert_array_equal(opt.current, generation[1])
    assert opt.generation == 2 and len(tell_all(opt, [0.0, 0.0])) == 2 and opt.generation == 2


def test_asking_again_before_telling_repeats_the_policy():
    opt = climber()
    first = opt.ask()
    np.testing.assert_array_equal(opt.ask(), first)
    opt.tell(first, 1.0)
    assert not np.array_equal(opt.ask(), first)


def test_same_seed_and_tells_give_the_same_asks():
    values = np.random.default_rng(9).normal(size=30)
    a = tell_all(climber(seed=8), values)
    b = tell_all(climber(seed=8), values)
    c = tell_all(climber(seed=9), values)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])


def test_a_rejected_tell_does_not_advance_the_batch():
    opt = climber()
    policy = opt.ask()
    with pytest.raises(OptimiserError):
        opt.tell(policy, float("nan"))
    np.testing.assert_array_equal(opt.ask(), policy)


def test_random_search_is_uniform_and_seeded():
    opt = RandomSearch(SPACE, seed=6)
    asks = np.array(tell_all(opt, np.zeros(4000)))
    rng = np.random.default_rng(6)
    np.testing.assert_array_equal(asks[0], rng.random(4))
    np.testing.assert_allclose(asks.mean(axis=0), 0.5, atol=0.02)
    assert asks.min() >= 0.0 and asks.max() <= 1.0
