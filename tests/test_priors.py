"""``prior=RUN[,RUN...]``: warm starts from earlier runs of the same gait, for every optimiser."""

from __future__ import annotations

import dataclasses
import json
import logging
import shutil
from dataclasses import dataclass

import numpy as np
import pytest

from helpers import ask_and_tell, refusal, run_gaitlab
from test_resume import REGISTRY, compose_run
from gaitlab import runner
from gaitlab.contracts import Optimiser, SearchSpace
from gaitlab.recording import Recorder, read_record
from gaitlab.resume import resume
from gaitlab.plugins.optimisers import _transfer
from gaitlab.plugins.optimisers.bayes import BayesOptimiser
from gaitlab.plugins.optimisers.cmaes import CmaesOptimiser, best_mean
from gaitlab.plugins.optimisers.genetic import GeneticOptimiser
from gaitlab.plugins.optimisers.hillclimb import HillClimb
from gaitlab.plugins.optimisers.random_search import RandomSearch

FAST = ("gait=interp3", "protocol.cycles=1", "protocol.rest_s=0", "live=false")
CENTRE = np.array([0.7, 0.2, 0.6, 0.4])


def space(d: int = 4) -> SearchSpace:
    return SearchSpace(tuple(f"p{i}" for i in range(d)), (None,) * d)


def bowl(x: np.ndarray, height: float = 500.0, width: float = 400.0) -> float:
    """A smooth task with one top at CENTRE."""
    return float(height - width * np.sum((np.asarray(x) - CENTRE) ** 2))


def observations(count: int, seed: int, task=bowl) -> list[tuple[np.ndarray, float]]:
    rng = np.random.default_rng(seed)
    return [(x, task(x)) for x in rng.random((count, 4))]


def first_asks(opt: Optimiser, count: int, task=bowl) -> list[np.ndarray]:
    return ask_and_tell(opt, count, task)


# ----------------------------------------------------------------------------- bayes, same robot


def test_bayes_same_robot_trials_take_the_place_of_the_first_design_points():
    fresh = first_asks(BayesOptimiser(space(), seed=3), 10)          # the 10 Sobol design points
    warm = BayesOptimiser(space(), seed=3)
    warm.warm_start([(x, bowl(x)) for x in fresh[:4]], same_robot=True)
    assert len(warm.posterior().x) == 4                              # the GP has them before any trial
    asked = first_asks(warm, 7)
    np.testing.assert_array_equal(np.array(asked[:6]), np.array(fresh[4:10]))   # the design goes on after them
    assert not any(np.allclose(asked[6], x) for x in fresh)          # then EI, on all 10 observations
    assert len(warm.history) == 7 and len(warm.posterior().x) == 11


def test_bayes_with_as_many_same_robot_trials_as_its_design_asks_by_ei_at_once():
    prior = observations(12, seed=5)
    warm = BayesOptimiser(space(), seed=3)
    warm.warm_start(prior, same_robot=True)
    assert warm.hyper is not None and len(warm.posterior().x) == 12  # fitted on them before the first ask
    first = warm.ask()
    design = first_asks(BayesOptimiser(space(), seed=3), 10)
    assert not any(np.allclose(first, x) for x in design)
    # the recommendation is one of the run's own trials, never an earlier run's
    for x in (first, warm.ask()):
        warm.tell(x, bowl(x))
    assert any(np.allclose(warm.recommend().policy, p) for p, _ in warm.history)


# ----------------------------------------------------------------------------- bayes, another robot


def test_bayes_from_another_robot_starts_at_its_best_and_uses_its_scaled_mean():
    other = observations(40, seed=7)                                 # the other robot: the same shape
    target = lambda x: 0.3 * bowl(x) - 40.0                          # here: less of it, and lower

    warm = BayesOptimiser(space(), seed=3)
    warm.warm_start(other, same_robot=False)
    assert warm.hyper is None and not warm.history                   # nothing was observed here
    start = warm.ask()
    source_best = warm.source.posterior.x[np.argmax(warm.source.posterior.mean_at_data())]
    np.testing.assert_array_equal(start, source_best)
    with_prior = max(target(x) for x in first_asks(warm, 6, target))
    scratch = max(target(x) for x in first_asks(BayesOptimiser(space(), seed=3), 6, target))
    assert with_prior > scratch
    assert isinstance(warm.posterior(), _transfer.PriorMeanPosterior)


def test_a_source_that_ranks_gaits_the_other_way_fades_to_no_prior():
    other = observations(40, seed=7)
    warm = BayesOptimiser(space(), seed=3)
    warm.warm_start(other, same_robot=False)
    x = np.random.default_rng(1).random((12, 4))
    upside_down = np.array([-bowl(p) for p in x])
    scale = _transfer.scaling(warm.source, x, upside_down)
    assert 0.0 < scale.b <= warm.source.scale * _transfer.SHRINK / (12 + _transfer.SHRINK) + 1e-12


# ----------------------------------------------------------------------------- the other built-ins


def test_cmaes_starts_from_the_weighted_mean_of_the_best_earlier_trials():
    prior = observations(30, seed=2)
    opt = CmaesOptimiser(space(), seed=1)
    opt.warm_start(prior, same_robot=True)
    np.testing.assert_allclose(opt.es.mean, best_mean(prior, opt.popsize // 2))
    top = sorted(prior, key=lambda pv: -pv[1])[0][0]
    assert np.linalg.norm(opt.es.mean - top) < np.linalg.norm(np.full(4, 0.5) - top)


def test_hillclimb_climbs_from_the_best_on_the_same_robot_and_tries_it_first_from_another():
    prior = observations(20, seed=4)
    best = max(prior, key=lambda pv: pv[1])[0]
    same = HillClimb(space(), seed=1)
    same.warm_start(prior, same_robot=True)
    np.testing.assert_array_equal(same.current, best)
    assert same.generation == 1 and not np.allclose(same.ask(), best)
    other = HillClimb(space(), seed=1)
    other.warm_start(prior, same_robot=False)
    np.testing.assert_array_equal(other.ask(), best)
    assert other.current is None


def test_genetic_seeds_its_population_with_the_best_earlier_trials():
    prior = observations(25, seed=6)
    ranked = sorted(prior, key=lambda pv: -pv[1])[:10]
    same = GeneticOptimiser(space(), seed=1)
    same.warm_start(prior, same_robot=True)
    assert len(same.generations) == 1                                 # fitness known: a generation ran
    parents = same.generations[0].parents
    assert {bowl(same.population[parents[0]]), bowl(same.population[parents[1]])} == {ranked[0][1], ranked[1][1]}
    other = GeneticOptimiser(space(), seed=1)
    other.warm_start(prior, same_robot=False)
    assert not other.generations and other.queue == list(range(10))  # to be measured here first
    np.testing.assert_array_equal(other.ask(), ranked[0][0])


def test_random_search_ignores_priors_and_says_so(caplog):
    fresh = first_asks(RandomSearch(space(), seed=9), 3)
    warm = RandomSearch(space(), seed=9)
    with caplog.at_level(logging.INFO, logger="gaitlab"):
        warm.warm_start(observations(5, seed=1), same_robot=True)
    assert "ignores prior runs" in caplog.text
    np.testing.assert_array_equal(np.array(first_asks(warm, 3)), np.array(fresh))


@dataclass
class _NoConfig:
    pass


class _Plain(Optimiser[_NoConfig]):
    name = "plain"

    def ask(self) -> np.ndarray:
        return self.random_policy()

    def _tell(self, policy: np.ndarray, value: float) -> None:
        pass


def test_an_optimiser_without_a_warm_start_warns_that_it_ignores_them(caplog):
    with caplog.at_level(logging.WARNING, logger="gaitlab"):
        _Plain(space()).warm_start(observations(3, seed=1), same_robot=False)
    assert "'plain' does not use prior runs: 3 earlier trials (prior knowledge)" in caplog.text


# ----------------------------------------------------------------------------- runs


def _run(out, *overrides: str):
    return runner.run(compose_run(*FAST, *overrides), REGISTRY, out)


def _trials(path):
    return [(t.event.number, t.event.policy, t.event.told) for t in read_record(path).trials]


def test_a_run_on_the_same_robot_tells_bayes_the_earlier_trials_and_records_them(tmp_path):
    _run(tmp_path / "a", "budget=6", "seed=1")
    # robot.realtime only paces the simulator (the physics is the same): still the same robot
    _run(tmp_path / "b", "budget=3", "seed=1", "robot.realtime=50", f"prior={tmp_path / 'a'}")
    earlier, record = read_record(tmp_path / "a" / "trials.mcap"), read_record(tmp_path / "b" / "trials.mcap")
    runs = json.loads(record.metadata["prior"]["runs"])
    assert [r["same_robot"] for r in runs] == [True]
    assert runs[0]["values"] == [t.event.told for t in earlier.trials]
    # the same seed's design, minus the 6 points the earlier run measured already
    from_scratch = [t.event.policy for t in read_record(tmp_path / "a" / "trials.mcap").trials]
    assert all(not np.allclose(t.event.policy, p) for t in record.trials for p in from_scratch)


def test_a_run_with_another_trial_protocol_is_prior_knowledge(tmp_path):
    """Three cycles a trial count about three times the pulses of one: not the same measurement."""
    _run(tmp_path / "a", "budget=3", "seed=1")
    _run(tmp_path / "b", "budget=2", "seed=1", "protocol.cycles=2", f"prior={tmp_path / 'a'}")
    record = read_record(tmp_path / "b" / "trials.mcap")
    assert [r["same_robot"] for r in json.loads(record.metadata["prior"]["runs"])] == [False]


def test_a_simulator_paced_in_real_time_measures_the_same_world():
    from gaitlab.plugins.robots.mujoco import MujocoRobot
    from gaitlab.plugins.robots.pymunk import PymunkRobot

    for robot in (PymunkRobot, MujocoRobot):
        paced = dataclasses.replace(robot.Config(), realtime=1.0)
        assert robot.world_settings(paced) == robot.world_settings(robot.Config())
        rougher = dataclasses.replace(robot.Config(), friction=0.5)
        assert robot.world_settings(rougher) != robot.world_settings(robot.Config())


def test_a_run_in_another_world_is_prior_knowledge_and_bayes_starts_at_its_best(tmp_path):
    _run(tmp_path / "grass", "budget=6", "robot.ground=grass")
    summary = _run(tmp_path / "flat", "budget=2", f"prior={tmp_path / 'grass'}")
    record = read_record(tmp_path / "flat" / "trials.mcap")
    assert json.loads(record.metadata["prior"]["runs"])[0]["same_robot"] is False
    grass = [t.event.policy for t in read_record(tmp_path / "grass" / "trials.mcap").trials]
    assert any(np.allclose(record.trials[0].event.policy, p) for p in grass)
    assert summary.recommendation is not None


def test_a_run_with_a_prior_resumes_to_the_same_trials_even_once_the_prior_is_gone(tmp_path):
    _run(tmp_path / "prior", "budget=5", "seed=2")
    _run(tmp_path / "whole", "budget=7", "seed=3", f"prior={tmp_path / 'prior'}", "optimiser.initial=3")
    (tmp_path / "cut").mkdir()
    whole = tmp_path / "whole" / "trials.mcap"
    events = read_record(whole).events
    fourth = next(i for i, e in enumerate(events) if e.event.number == 5)
    with Recorder(tmp_path / "cut" / "trials.mcap", read_record(whole).metadata) as rec:
        for kept in events[:fourth]:
            rec.write(kept.event, kept.telemetry)
    shutil.rmtree(tmp_path / "prior")                                # moved away since
    assert len(read_record(tmp_path / "cut" / "trials.mcap").trials) == 4
    resume(tmp_path / "cut", REGISTRY)
    assert _trials(tmp_path / "cut" / "trials.mcap") == _trials(whole)


def test_replay_of_a_run_with_a_prior_reproduces_it(outside):
    _run(outside / "a", "budget=4")
    assert run_gaitlab(*FAST, "budget=4", "seed=1", "prior=a", "hydra.run.dir=b", cwd=outside).code == 0
    again = run_gaitlab("robot=replay", f"robot.log={outside / 'b' / 'trials.mcap'}", "hydra.run.dir=c", cwd=outside)
    assert again.code == 0, again.stderr
    assert _trials(outside / "c" / "trials.mcap") == _trials(outside / "b" / "trials.mcap")
    # the replay measured what the robot it replays measured: as a prior, its trials are observations
    _run(outside / "d", "budget=1", f"prior={outside / 'c'}")
    runs = json.loads(read_record(outside / "d" / "trials.mcap").metadata["prior"]["runs"])
    assert runs[0]["same_robot"] is True


def test_another_gait_is_one_line_naming_both(outside):
    _run(outside / "a", "budget=2")
    line = refusal(run_gaitlab(*FAST, "gait=osc", "budget=2", "prior=a", "hydra.run.dir=b", cwd=outside))
    assert "is a run of gait 'interp3', but this run's gait is 'osc'" in line
    line = refusal(run_gaitlab(*FAST, "gait.steps=4", "budget=2", "prior=a", "hydra.run.dir=b", cwd=outside))
    assert "'interp3' (steps=3), but this run's gait is 'interp3' (steps=4)" in line
    assert not (outside / "b" / "trials.mcap").exists()


def test_two_priors_in_a_sweep_warm_start_every_job(outside):
    for name in ("a", "b"):
        _run(outside / name, "budget=2")
    swept = run_gaitlab("-m", *FAST, "budget=2", "seed=0,1", "prior=a,b", "hydra.sweep.dir=sweep", cwd=outside)
    assert swept.code == 0, swept.stderr
    for job in ("0", "1"):
        runs = json.loads(read_record(outside / "sweep" / job / "trials.mcap").metadata["prior"]["runs"])
        assert [r["given"] for r in runs] == [str(outside / "a"), str(outside / "b")]


def test_a_prior_that_is_not_a_run_is_one_line(outside):
    line = refusal(run_gaitlab(*FAST, "budget=2", "prior=nowhere", "hydra.run.dir=b", cwd=outside))
    assert "nowhere" in line and "run folder" in line


def test_the_command_line_reads_a_comma_in_prior_as_one_setting_unless_it_sweeps():
    from gaitlab.cli import _joined_priors

    assert _joined_priors(["prior=a,b", "seed=0,1"]) == ["prior='a,b'", "seed=0,1"]
    assert _joined_priors(["prior=choice(a,b)", "prior='a,b'", "prior=a"]) == \
        ["prior=choice(a,b)", "prior='a,b'", "prior=a"]


def test_the_report_judges_a_run_with_a_prior_without_the_earlier_run(tmp_path):
    from gaitlab import report

    _run(tmp_path / "a", "budget=3")
    _run(tmp_path / "b", "budget=3", f"prior={tmp_path / 'a'}")
    shutil.rmtree(tmp_path / "a")
    value, how = report.true_fitness(report.load(tmp_path / "b", REGISTRY), tmp_path / "report", REGISTRY, repeats=2)
    assert np.isfinite(value) and "2" in how


def test_a_sweep_given_as_a_prior_names_prior_and_the_sweeps_jobs(tmp_path):
    swept = run_gaitlab("-m", *FAST, "budget=2", "seed=0,1", "hydra.sweep.dir=sweep", cwd=tmp_path)
    assert swept.code == 0, swept.stderr
    line = refusal(run_gaitlab(*FAST, "budget=2", "prior=sweep", "hydra.run.dir=b", cwd=tmp_path))
    sweep = tmp_path / "sweep"   # prior= paths are made absolute
    assert line == (f"gaitlab: error: prior={sweep}: {sweep} is a sweep (multirun.yaml), not a run; give its "
                    f"jobs' folders, e.g. {sweep / '0'},{sweep / '1'}")
    assert run_gaitlab(*FAST, "budget=3", "prior=sweep/0,sweep/1", "hydra.run.dir=c", cwd=tmp_path).code == 0
