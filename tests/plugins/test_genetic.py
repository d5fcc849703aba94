"""The genetic optimiser is the seed report's Algorithm 3 exactly."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from gaitlab.contracts import SearchSpace
from gaitlab.plugins.optimisers.genetic import GeneticConfig, GeneticOptimiser

D = 6


def space(d: int = D) -> SearchSpace:
    return SearchSpace(tuple(f"x{i}" for i in range(d)), (None,) * d)


def sphere(x: np.ndarray) -> float:
    return -float(np.sum((x - 0.3) ** 2))


def evaluate_population(opt: GeneticOptimiser, values) -> None:
    for value in values:
        opt.tell(opt.ask(), value)


def test_first_asks_are_the_ten_random_members_in_order():
    opt = GeneticOptimiser(space(), seed=4)
    initial = np.random.default_rng(4).random((10, D))
    for i in range(10):
        np.testing.assert_array_equal(opt.ask(), initial[i])
        opt.tell(opt.ask(), float(i))
    assert len(opt.generations) == 1


def test_one_generation_follows_algorithm_3():
    opt = GeneticOptimiser(space(), seed=1)
    before = opt.population.copy()
    values = [5.0, 9.0, 1.0, 7.0, -3.0, 2.0, 0.0, 4.0, 3.0, 6.0]   # best 1, second 3, worst 4
    evaluate_population(opt, values)
    gen = opt.generations[0]
    assert gen.parents == (1, 3) and gen.replaced == 4
    assert 0 <= gen.point <= D
    expected_child = np.concatenate([before[1][:gen.point], before[3][gen.point:]])
    np.testing.assert_array_equal(gen.child, expected_child)

    members = [m for m, _, _ in gen.mutations]
    assert len(members) == 4 and len(set(members)) == 4
    after_crossover = before.copy()
    after_crossover[4] = expected_child
    expected = after_crossover.copy()
    for member, idx, steps in gen.mutations:
        assert len(idx) == D // 2 and len(set(idx.tolist())) == D // 2
        expected[member, idx] = np.clip(expected[member, idx] + steps, 0.0, 1.0)
    np.testing.assert_array_equal(opt.population, expected)
    # only the child and the mutated members are asked again, in index order
    assert opt.queue == sorted({4, *members})
    unchanged = [i for i in range(10) if i not in opt.queue]
    np.testing.assert_array_equal(opt.fitness[unchanged], np.array(values)[unchanged])


def test_crossover_point_is_uniform_over_0_to_n():
    points = []
    for seed in range(400):
        opt = GeneticOptimiser(space(3), seed=seed)
        evaluate_population(opt, np.arange(10.0))
        points.append(opt.generations[0].point)
    counts = np.bincount(points, minlength=4)
    assert len(counts) == 4                                  # p = n = 3 happens, p > n never
    assert stats.chisquare(counts).pvalue > 0.001


def test_mutation_steps_are_gaussian_with_variance_0_3_and_clipped():
    opt = GeneticOptimiser(space(8), seed=2)
    rng = np.random.default_rng(0)
    for _ in range(300):
        x = opt.ask()
        opt.tell(x, sphere(x) + 0.01 * rng.standard_normal())
    steps = np.concatenate([s for g in opt.generations for _, _, s in g.mutations])
    assert len(steps) > 1000
    assert stats.kstest(steps, "norm", args=(0.0, np.sqrt(0.3))).pvalue > 0.001
    assert opt.population.min() >= 0.0 and opt.population.max() <= 1.0
    assert np.any(opt.population == 0.0) or np.any(opt.population == 1.0)   # big steps are clipped


def test_the_told_policy_is_what_the_member_holds():
    opt = GeneticOptimiser(space(), seed=0)
    told = np.full(D, 0.25)
    opt.tell(told, 1.0)
    np.testing.assert_array_equal(opt.population[0], told)


def test_config_changes_the_algorithm_constants():
    opt = GeneticOptimiser(space(), GeneticConfig(population=5, mutated=2, mutation_share=1.0), seed=0)
    evaluate_population(opt, range(5))
    gen = opt.generations[0]
    assert len(gen.mutations) == 2 and all(len(idx) == D for _, idx, _ in gen.mutations)


@pytest.mark.parametrize("seed", [0, 1])
def test_improves_on_its_initial_population(seed):
    opt = GeneticOptimiser(space(), seed=seed)
    for _ in range(200):
        x = opt.ask()
        opt.tell(x, sphere(x))
    assert opt.recommend().estimate > max(v for _, v in opt.history[:10])
