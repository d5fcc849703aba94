"""``gaitlab repertoire`` (MAP-Elites maps in simulation) and ``optimiser=ite`` (M-BOA on a map).

One tiny map is built through the command line for the module (200 evaluations of a short trial
in 2 worlds); the ite runs adapt from it. A kill, a resume and a Dask cluster each build maps of
their own, compared batch by batch with an uninterrupted build in this process.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import time
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from mcap.reader import make_reader

from helpers import refusal, run_gaitlab, start_gaitlab
from gaitlab import composition, runner
from gaitlab.checks import check_optimiser
from gaitlab.errors import ConfigError
from gaitlab.plugins.optimisers.ite import IteConfig, IteOptimiser
from gaitlab.contracts import Telemetry
from gaitlab.recording import read_record
from gaitlab.recording.maps import BATCH_TOPIC, ELITE_TOPIC, read_map
from gaitlab.registry import Registry
from gaitlab.repertoire import load, workers
from gaitlab.repertoire.build import build, resume as resume_map
from gaitlab.repertoire.descriptors import feet_descriptors, leg_reach
from gaitlab.repertoire.heatmap import drawn_grid, fitness_grid
from gaitlab.resume import resume

REGISTRY = Registry.load()
#: a 0.5 s trial: the map and the runs stay a few seconds long
TINY = ("gait=interp3", "protocol.steps=20", "protocol.cycles=1", "protocol.rest_s=0", "seed=3")
MAP = ("repertoire.evaluations=200", "repertoire.batch=40", "repertoire.worlds=2", "repertoire.workers=1")
ITE = ("optimiser=ite", "live=true", *TINY)


def compose_config(*overrides: str):
    composition.store_schemas(REGISTRY)
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module=composition.CONFIG_MODULE, version_base=None):
        return compose(config_name=composition.CONFIG_NAME, overrides=list(overrides))


def plan_of(*overrides: str):
    return composition.plan(compose_config(*overrides), REGISTRY)


@pytest.fixture(scope="module")
def tiny_map(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("map")
    result = run_gaitlab("repertoire", *TINY, *MAP, "hydra.run.dir=map", cwd=folder)
    assert result.code == 0, result.stderr
    assert "repertoire 200/200 evaluations" in result.stdout  # the live line of the last batch
    return folder / "map"


def batches(path: Path) -> list[tuple[list, list, list]]:
    return [(b.policies, b.fitness, b.descriptors) for b in read_map(path).batches]


# ----------------------------------------------------------------------------- the map


def test_a_maps_gaitlab_log_holds_its_live_lines_and_summary(tiny_map):
    log = (tiny_map / "gaitlab.log").read_text()
    assert "repertoire 200/200 evaluations" in log and "map: " in log and "cells filled by 200 evaluations" in log


def test_the_official_reader_reads_one_valid_message_per_elite(tiny_map):
    with open(tiny_map / "repertoire.mcap", "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        by_topic: dict[str, list] = {}
        for schema, channel, message in reader.iter_messages():
            payload = json.loads(message.data)
            jsonschema.validate(payload, json.loads(schema.data))
            by_topic.setdefault(channel.topic, []).append(payload)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    repertoire = load(tiny_map)
    assert summary is not None and len(by_topic[BATCH_TOPIC]) == 5
    assert len(by_topic[ELITE_TOPIC]) == len(repertoire) > 20
    assert metadata["plugins"]["robot"].startswith("pymunk") and "optimiser" not in metadata["plugins"]
    assert "worlds: 2" in metadata["config"]["yaml"]


def test_each_elite_is_the_best_evaluation_of_its_cell(tiny_map):
    """The map's semantics checked from the recorded evaluations alone, not through pyribs."""
    repertoire, record = load(tiny_map), read_map(tiny_map / "repertoire.mcap")
    low, high = np.array(repertoire.ranges).T
    grid = np.array(repertoire.grid)
    best: dict[tuple[int, ...], float] = {}
    for batch in record.batches:
        for fitness, descriptors, worlds in zip(batch.fitness, batch.descriptors, batch.worlds):
            assert fitness == pytest.approx(np.mean(worlds))  # the mean over the 2 worlds
            cell = tuple(np.clip(((np.array(descriptors) - low) / (high - low) * grid).astype(int), 0, grid - 1))
            best[cell] = max(best.get(cell, -np.inf), fitness)
    assert {tuple(c) for c in repertoire.cells} == set(best)
    for cell, fitness in zip(repertoire.cells, repertoire.fitness):
        assert fitness == pytest.approx(best[tuple(cell)])
    assert repertoire.policies.shape == (len(repertoire), 9) and repertoire.descriptors.shape == (len(repertoire), 3)
    assert repertoire.gait == "interp3" and repertoire.robot == "pymunk"


@pytest.mark.parametrize("kept_bytes", [600, 3000])   # inside its metadata: no settings, no batch yet
def test_a_map_cut_before_its_first_batch_is_one_line(tiny_map, outside, kept_bytes):
    cut = outside / f"cut{kept_bytes}"
    cut.mkdir()
    (cut / "repertoire.mcap").write_bytes((tiny_map / "repertoire.mcap").read_bytes()[:kept_bytes])
    for args in ([*ITE, f"optimiser.repertoire={cut}", "budget=2", "hydra.run.dir=adapt"], ["report", str(cut)]):
        result = run_gaitlab(*args, cwd=outside)
        assert result.code == 2 and "Traceback" not in result.stderr, result.stderr
        assert "holds no elite yet" in result.stderr and f"gaitlab resume {cut}" in result.stderr


def test_report_draws_the_map_as_a_heat_map(tiny_map):
    result = run_gaitlab("report", str(tiny_map), cwd=tiny_map)
    assert result.code == 0, result.stderr
    assert (tiny_map / "report" / "map.png").read_bytes().startswith(b"\x89PNG")
    text = (tiny_map / "report" / "report.md").read_text()
    repertoire = load(tiny_map)
    assert f"elites: {len(repertoire)} of 512 cells" in text
    assert np.count_nonzero(~np.isnan(fitness_grid(repertoire))) == len(repertoire)
    drawn = drawn_grid(repertoire)   # duty across, stride up, each cell the best press
    for (i, j), value in np.ndenumerate(drawn):
        here = repertoire.fitness[(repertoire.cells[:, 0] == i) & (repertoire.cells[:, 1] == j)]
        assert (np.isnan(value) and here.size == 0) or value == here.max()


@pytest.mark.parametrize("given", ["map", "map/repertoire.mcap"])
def test_serve_of_a_map_says_it_is_a_map_and_that_report_draws_it(tiny_map, given):
    result = run_gaitlab("serve", given, "--port", "0", cwd=tiny_map.parent, timeout=60)
    line = refusal(result)
    assert f"{given} is a behaviour-performance map" in line and f"`gaitlab report {given}` draws the map" in line
    assert "holds no" not in line


def test_a_real_robot_is_refused_in_one_line(outside):
    result = run_gaitlab("repertoire", "robot=serial", "hydra.run.dir=m", cwd=outside)
    assert result.code == 2 and result.stderr.count("\n") == 1
    assert "robot 'serial'" in result.stderr and "is not a simulator" in result.stderr
    assert not (outside / "m" / "repertoire.mcap").exists()
    assert not (outside / "m" / ".hydra").exists()  # so the mended command may use the same folder


@pytest.mark.parametrize("settings, says", [
    (("repertoire.descriptors=wheels", "repertoire.speed_range=[0.1,0.0]"), "speed_range=[0.1, 0.0] is not a range"),
    (("repertoire.descriptors=wheels", "repertoire.cells=[20]"), "needs 2 counts, one per descriptor"),
    (("repertoire.feet_cells=[8,8]",), "needs 3 counts, one per descriptor (duty, stride, press)")])
def test_a_grid_that_cannot_be_is_refused_before_anything_is_written(tmp_path, settings, says):
    with pytest.raises(ConfigError, match=re.escape(says)):
        build(plan_of(*TINY, *settings), tmp_path)
    assert not (tmp_path / "repertoire.mcap").exists()


def test_a_killed_build_resumes_into_the_uninterrupted_map(outside, tmp_path):
    settings = (*TINY, "repertoire.evaluations=100", "repertoire.batch=10", "repertoire.worlds=1",
                "repertoire.workers=1")
    proc = start_gaitlab("repertoire", *settings, "hydra.run.dir=killed", cwd=outside)
    seen = 0
    while seen < 3:  # the live line of each batch, once it is on disk
        line = proc.stdout.readline()
        assert line, "the build ended before it could be killed"
        seen += line.startswith("repertoire ")
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    record = read_map(outside / "killed" / "repertoire.mcap")
    assert not record.finished and 3 <= len(record.batches) < 10

    # the cut map is a map already: read back from its batches, reported and adapted from
    cut = load(outside / "killed")
    told = np.concatenate([b.fitness for b in record.batches])
    assert not cut.finished and cut.evaluations == 10 * len(record.batches)
    assert np.isin(cut.fitness, told).all() and cut.fitness.max() == told.max()
    report = run_gaitlab("report", "killed", cwd=outside)
    assert report.code == 0 and (outside / "killed" / "report" / "map.png").exists(), report.stderr
    adapted = run_gaitlab(*ITE, "optimiser.repertoire=killed", "budget=2", "hydra.run.dir=adapt", cwd=outside)
    assert adapted.code == 0, adapted.stderr
    shutil.rmtree(outside / "killed" / "report")

    resumed = resume_map(outside / "killed")
    whole = build(plan_of(*settings), tmp_path)

    assert resumed.evaluations == whole.evaluations == 100 and resumed.elites == whole.elites
    assert batches(outside / "killed" / "repertoire.mcap") == batches(tmp_path / "repertoire.mcap")
    assert read_map(outside / "killed" / "repertoire.mcap").finished
    with pytest.raises(ConfigError, match="is finished"):
        resume_map(outside / "killed")


def _children(pid: int) -> list[int]:
    """The processes ``pid`` started (its worker pool), from /proc."""
    return [int(c) for task in Path(f"/proc/{pid}/task").iterdir()
            for c in (task / "children").read_text().split()]


def test_sigterm_stops_a_build_as_ctrl_c_does_and_leaves_no_worker_behind(outside):
    """SLURM's time limit sends SIGTERM: the map keeps its finished batches, says how to go on,
    exits 143, and its worker processes end with it (they were left running on their own)."""
    settings = (*TINY, "repertoire.evaluations=4000", "repertoire.batch=20", "repertoire.worlds=1",
                "repertoire.workers=2")
    proc = start_gaitlab("repertoire", *settings, "hydra.run.dir=termed", cwd=outside)
    seen = 0
    while seen < 2:
        line = proc.stdout.readline()
        assert line, "the build ended before it could be stopped"
        seen += line.startswith("repertoire ")
    pool = _children(proc.pid)
    assert len(pool) >= 2
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143
    message = proc.stderr.read().strip().splitlines()[-1]
    assert "map stopped by SIGTERM" in message and "gaitlab resume" in message
    record = read_map(outside / "termed" / "repertoire.mcap")
    assert not record.finished and len(record.batches) >= 2
    deadline = time.monotonic() + 20
    while any(Path(f"/proc/{pid}").exists() for pid in pool) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [pid for pid in pool if Path(f"/proc/{pid}").exists()]


@pytest.mark.parametrize("emitter", ["isoline", "cma-me"])
def test_a_build_stopped_by_ctrl_c_resumes_into_the_uninterrupted_map(tmp_path, emitter):
    settings = (*TINY, "repertoire.evaluations=60", "repertoire.batch=20", "repertoire.worlds=1",
                "repertoire.workers=1", f"repertoire.emitter={emitter}")
    lines: list[str] = []

    def ctrl_c_after_two_batches(line: str) -> None:
        lines.append(line)
        if len(lines) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        build(plan_of(*settings), tmp_path / "stopped", say=ctrl_c_after_two_batches)
    record = read_map(tmp_path / "stopped" / "repertoire.mcap")
    assert len(record.batches) == 2 and not record.finished and not record.elites

    resume_map(tmp_path / "stopped")
    build(plan_of(*settings), tmp_path / "whole")
    assert batches(tmp_path / "stopped" / "repertoire.mcap") == batches(tmp_path / "whole" / "repertoire.mcap")
    assert load(tmp_path / "stopped").fitness.tolist() == load(tmp_path / "whole").fitness.tolist()
    emitters = read_map(tmp_path / "whole" / "repertoire.mcap").facts("repertoire")["emitter"]
    assert emitters["name"] == {"isoline": "IsoLineEmitter", "cma-me": "EvolutionStrategyEmitter"}[emitter]


def test_cma_me_emitters_that_cannot_share_the_batch_are_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ConfigError, match=re.escape("repertoire.batch=6 cannot be shared by repertoire.cma_emitters=4")):
        build(plan_of(*TINY, "repertoire.emitter=cma-me", "repertoire.batch=6"), tmp_path)
    assert not (tmp_path / "repertoire.mcap").exists()


def test_a_dask_cluster_builds_the_same_map(tmp_path):
    from distributed import LocalCluster

    settings = (*TINY, "repertoire.evaluations=40", "repertoire.batch=20", "repertoire.worlds=1")
    here = build(plan_of(*settings, "repertoire.workers=1"), tmp_path / "here")
    started = time.monotonic()
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None) as cluster:
        there = build(plan_of(*settings, f"repertoire.cluster={cluster.scheduler_address}"), tmp_path / "there")
    assert "Dask cluster" in there.where and time.monotonic() - started < 60
    assert batches(tmp_path / "here" / "repertoire.mcap") == batches(tmp_path / "there" / "repertoire.mcap")
    assert here.elites == there.elites


def test_no_scheduler_at_the_address_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setattr(workers, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(ConfigError, match="no Dask scheduler answers there"):
        build(plan_of(*TINY, "repertoire.cluster=tcp://127.0.0.1:9"), tmp_path)


# ----------------------------------------------------------------------------- optimiser=ite


def test_ite_adapts_from_the_map_through_the_command_line(tiny_map, outside):
    result = run_gaitlab(*ITE, f"optimiser.repertoire={tiny_map}", "budget=5", "optimiser.stop_fraction=0",
                         "hydra.run.dir=adapt", cwd=outside)
    assert result.code == 0, result.stderr
    trials = read_record(outside / "adapt" / "trials.mcap").trials
    repertoire = load(tiny_map)
    assert len(trials) == 5
    for trial in trials:  # every trial plays one of the map's elites
        assert np.min(np.abs(repertoire.policies - trial.event.policy).max(axis=1)) < 1e-12
    best = int(np.argmax(repertoire.fitness))
    assert trials[0].event.policy == repertoire.policies[best].tolist()
    # the same pipeline, seed and world as the map's first world: the same fitness
    assert trials[0].event.fitness == pytest.approx(repertoire.worlds[best][0])


def test_ite_stops_once_a_trial_reaches_the_fraction_of_the_expected_best(tiny_map, outside):
    result = run_gaitlab(*ITE, f"optimiser.repertoire={tiny_map}", "budget=15", "hydra.run.dir=stop", cwd=outside)
    assert result.code == 0, result.stderr
    record = read_record(outside / "stop" / "trials.mcap")
    assert len(record.trials) < 15 and "finished: a tried gait is expected to reach" in record.recommendation.stopped
    assert "stopped: optimiser 'ite'" in result.stdout
    optimiser = IteOptimiser(_space(), IteConfig(repertoire=str(tiny_map)), 3)
    for trial in record.trials:
        assert optimiser.stop() == ""  # it went on before this trial...
        optimiser.ask()
        optimiser.tell(np.asarray(trial.event.policy), trial.event.told)
    assert optimiser.stop() != ""      # ...and stopped after the last one


def _space():
    """The search space of the map's gait (interp3)."""
    gait = plan_of(*TINY).choices["gait"]
    return gait.info.cls(gait.config).space


def test_ite_resumes_a_cut_run_as_if_it_never_stopped(tiny_map, tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    sizes: list[int] = []
    cfg = compose_config(*ITE, f"optimiser.repertoire={tiny_map}", "budget=5", "optimiser.stop_fraction=0",
                         "live=false")
    runner.run(cfg, REGISTRY, whole, progress=lambda e, _: sizes.append((whole / "trials.mcap").stat().st_size))
    cut.mkdir()
    (cut / "trials.mcap").write_bytes((whole / "trials.mcap").read_bytes()[:(sizes[2] + sizes[3]) // 2])
    assert len(read_record(cut / "trials.mcap").trials) == 3

    resume(cut, REGISTRY)

    def told(path: Path) -> list:
        return [(t.event.policy, t.event.told) for t in read_record(path / "trials.mcap").trials]
    assert told(cut) == told(whole)


def test_ite_runs_replay(tiny_map, outside):
    adapt = ("budget=4", "optimiser.stop_fraction=0", f"optimiser.repertoire={tiny_map}")
    first = run_gaitlab(*ITE, *adapt, "hydra.run.dir=first", cwd=outside)
    assert first.code == 0, first.stderr
    log = outside / "first" / "trials.mcap"
    again = run_gaitlab("robot=replay", f"robot.log={log}", "optimiser=ite", *adapt, "hydra.run.dir=again",
                        cwd=outside)
    assert again.code == 0, again.stderr
    original, replayed = read_record(log).trials, read_record(outside / "again" / "trials.mcap").trials
    assert [t.event.info["replay"]["answer"] for t in replayed] == ["logged"] * 4
    assert [t.event.fitness for t in replayed] == [t.event.fitness for t in original]


def test_a_map_of_another_gait_is_one_line(tiny_map, outside):
    result = run_gaitlab(*ITE, "gait=interp4", f"optimiser.repertoire={tiny_map}", "budget=2", "hydra.run.dir=r",
                         cwd=outside)
    assert result.code == 2 and result.stderr.count("\n") == 1
    assert "maps gait 'interp3'" in result.stderr and "this run's gait has" in result.stderr


def test_a_map_of_the_same_gait_with_other_settings_is_one_line(tiny_map, outside):
    result = run_gaitlab(*ITE, "gait.phase_offset=0.25", f"optimiser.repertoire={tiny_map}", "budget=2",
                         "hydra.run.dir=r", cwd=outside)
    assert result.code == 2 and result.stderr.count("\n") == 1
    assert "gait.phase_offset=0.5, but this run has gait.phase_offset=0.25" in result.stderr


def test_a_map_scored_with_another_fitness_is_one_line(tiny_map, outside):
    # the map's values are encoder pulses; told metres, ite would learn that every gait fails
    result = run_gaitlab(*ITE, "fitness=distance", f"optimiser.repertoire={tiny_map}", "budget=2",
                         "hydra.run.dir=r", cwd=outside)
    assert result.code == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "was scored with fitness=encoder, but this run's fitness is distance (mm)" in result.stderr
    # refused before it recorded anything, the run leaves no config behind: mended, it uses the same folder
    assert not (outside / "r" / ".hydra").exists() and (outside / "r" / "gaitlab.log").is_file()
    mended = run_gaitlab(*ITE, f"optimiser.repertoire={tiny_map}", "budget=2", "hydra.run.dir=r", cwd=outside)
    assert mended.code == 0, mended.stderr


def test_a_map_scored_with_the_same_fitness_at_other_settings_adapts(tiny_map, outside):
    result = run_gaitlab(*ITE, "fitness.alpha=0.2", f"optimiser.repertoire={tiny_map}", "budget=2",
                         "hydra.run.dir=r", cwd=outside)
    assert result.code == 0, result.stderr


def test_ite_without_a_map_says_how_to_get_one():
    with pytest.raises(ConfigError, match="optimiser.repertoire=PATH"):
        IteOptimiser(_space(), IteConfig(), 0)


def test_ite_passes_the_optimiser_conformance_checks_on_a_real_map(tiny_map):
    check_optimiser(IteOptimiser, _space(), IteConfig(repertoire=str(tiny_map)))


def _far_low_elite(optimiser: IteOptimiser) -> int:
    """A poor elite of the map, as far in behaviour from its best one as there is."""
    best = int(np.argmax(optimiser.prior))
    distance = np.linalg.norm(optimiser.points - optimiser.points[best], axis=1)
    poor = np.flatnonzero(optimiser.prior < np.median(optimiser.prior))
    return int(poor[np.argmax(distance[poor])])


def test_ite_recommends_the_gait_its_model_expects_most_of_not_the_luckiest_trial(tiny_map):
    optimiser = IteOptimiser(_space(), IteConfig(repertoire=str(tiny_map), noise=0.5, stop_fraction=0), 3)
    best, poor = int(np.argmax(optimiser.prior)), _far_low_elite(optimiser)
    scale = optimiser.scale
    optimiser.tell(optimiser.map.policies[best], 0.9 * scale)   # the map's best, a little below its map value
    optimiser.tell(optimiser.map.policies[poor], 1.0 * scale)   # a poor gait's one lucky trial
    recommendation = optimiser.recommend()
    assert recommendation.policy.tolist() == optimiser.map.policies[best].tolist()
    assert recommendation.estimate < 1.0 * scale


def _paper(tiny_map, **settings) -> IteOptimiser:
    """ite with M-BOA's published settings."""
    return IteOptimiser(_space(), IteConfig(repertoire=str(tiny_map), kappa=0.05, scale_sd=0.0, stop_kappa=0.0,
                                            **settings), 3)


def test_one_lucky_trial_does_not_stop_ite(tiny_map):
    optimiser = _paper(tiny_map, noise=0.5)
    poor = _far_low_elite(optimiser)
    optimiser.tell(optimiser.map.policies[poor], 1.0 * optimiser.scale)  # as good as the map's best, once
    assert optimiser.stop() == ""
    again = _paper(tiny_map, noise=0.5)
    best = int(np.argmax(again.prior))
    again.tell(again.map.policies[best], again.scale)  # the map's best, as good as the map says: done
    assert "a tried gait is expected to reach" in again.stop()


def test_the_stopping_rule_s_bound_goes_on_while_the_untried_map_could_still_beat_the_tried_gait(tiny_map):
    optimiser = IteOptimiser(_space(), IteConfig(repertoire=str(tiny_map), noise=0.5), 3)   # the defaults
    best = int(np.argmax(optimiser.prior))
    optimiser.tell(optimiser.map.policies[best], optimiser.scale)   # the map's best, as the map says: the paper stops
    assert optimiser.config.stop_kappa > 0 and optimiser.stop() == ""
    mean, sd = optimiser.posterior()
    assert np.max(mean[optimiser.tried]) < optimiser.config.stop_fraction * np.max(mean + optimiser.config.stop_kappa * sd)
    for _ in range(30):   # trials that keep finding what the map says: the model's doubt shrinks and it stops
        if optimiser.stop():
            break
        policy = optimiser.ask()
        optimiser.tell(policy, optimiser.prior[optimiser._elite_of(policy)] * optimiser.scale)
    assert "a tried gait is expected to reach" in optimiser.stop(), len(optimiser.tried)


def test_ite_takes_its_trial_noise_from_the_spread_of_the_map_over_its_worlds(tiny_map):
    repertoire = load(tiny_map)
    optimiser = IteOptimiser(_space(), IteConfig(repertoire=str(tiny_map)), 3)
    spread = np.var(repertoire.worlds, axis=1, ddof=1).mean() / optimiser.scale ** 2
    assert optimiser.noise == pytest.approx(max(spread, 0.001))
    assert IteOptimiser(_space(), IteConfig(repertoire=str(tiny_map), noise=0.02), 3).noise == 0.02


def test_a_factor_on_the_whole_map_carries_one_trial_to_the_elites_unlike_the_one_tried(tiny_map):
    kept = {}
    for scale_sd in (0.0, 1.0):
        optimiser = IteOptimiser(_space(), IteConfig(repertoire=str(tiny_map), scale_sd=scale_sd, noise=0.001,
                                                     stop_fraction=0), 3)
        best = int(np.argmax(optimiser.prior))
        distance = np.linalg.norm(optimiser.points - optimiser.points[best], axis=1)
        fair = np.flatnonzero(optimiser.prior > 0.3)
        other = int(fair[np.argmax(distance[fair])])    # a fair gait that behaves least like the best one
        optimiser.tell(optimiser.map.policies[best], 0.5 * optimiser.scale)   # the robot runs the best gait at half
        mean, _ = optimiser.posterior()
        assert mean[best] == pytest.approx(0.5, abs=0.02)
        kept[scale_sd] = float(mean[other] / optimiser.prior[other])
    # Without the factor a gait unlike the one tried keeps its map value; with it, it is expected
    # lower too (the factor's posterior after one trial: half way from 1 to 0.5).
    assert kept[0.0] > 0.95 and kept[1.0] < 0.8, kept


# ----------------------------------------------------------------------------- the feet descriptors


def _commanded(motion, angles_per_step: list[list[float]]) -> Telemetry:
    """A trial's commands: every leg of ``motion`` at the same (coxa, femur, tibia) angles each step."""
    joints = tuple(j for leg in motion.legs for j in leg)
    t = np.linspace(0.0, 1.0, len(angles_per_step))
    deg = np.array([[a for _ in motion.legs for a in step] for step in angles_per_step], dtype=float)
    return Telemetry(encoder_t=t, encoder_counts=np.zeros((len(t), 2)), command_t=t, command_deg=deg, joints=joints)


def test_feet_descriptors_tell_a_foot_kept_up_from_one_pressed_down_and_swept():
    from gaitlab.plugins.robots.pymunk import PymunkRobot

    robot = PymunkRobot(seed=0)
    motion = robot.motion()
    reach = leg_reach(motion, robot.joint_limits())
    lifted = feet_descriptors(_commanded(motion, [[90, 170, 90]] * 40), motion, reach)
    assert lifted == [0.0, 0.0, 0.0]
    sweep = [[60 + 60 * abs(math.sin(k / 10)), 59, 90] for k in range(40)]   # the femur down, the coxa swinging
    duty, stride, press = feet_descriptors(_commanded(motion, sweep), motion, reach)
    assert duty == 1.0 and 0.1 < stride <= 1.0 and 0.0 < press <= 1.0
    half = [[90, 59, 90]] * 20 + [[90, 170, 90]] * 20
    assert feet_descriptors(_commanded(motion, half), motion, reach)[0] == pytest.approx(0.5, abs=0.05)


def test_the_deepest_press_and_widest_stride_within_the_joint_limits_score_one():
    from gaitlab.plugins.robots.pymunk import PymunkRobot

    robot = PymunkRobot(seed=0)
    motion, limits = robot.motion(), robot.joint_limits()
    reach = leg_reach(motion, limits)
    assert reach.press_m < motion.femur_m + motion.tibia_m and reach.stride_m > 0.05
    # every table within the limits scores within [0, 1], and some reach the ends
    rng = np.random.default_rng(5)
    lows, highs = zip(*(limits[j] for j in motion.legs[0]))
    scores = np.array([feet_descriptors(_commanded(motion, rng.uniform(lows, highs, (30, 3)).tolist()), motion, reach)
                       for _ in range(200)])
    assert ((scores >= 0) & (scores <= 1)).all() and scores[:, 2].max() > 0.8


def test_a_map_by_feet_places_its_elites_on_the_unit_cube(tiny_map):
    # the module's map is by feet (the default); ite adapts from it and the report draws it in the tests above
    repertoire = load(tiny_map)
    assert repertoire.descriptor_names == ("duty", "stride", "press") and repertoire.grid == (8, 8, 8)
    assert ((repertoire.descriptors >= 0) & (repertoire.descriptors <= 1)).all() and len(repertoire) > 4
    assert len({tuple(c) for c in repertoire.cells}) == len(repertoire)
    spread = repertoire.descriptors.max(axis=0) - repertoire.descriptors.min(axis=0)
    assert (spread > 0.1).all()  # 200 random gaits differ in each of the three ways


def test_a_map_by_wheels_places_its_elites_by_speed_and_turn(outside):
    result = run_gaitlab("repertoire", *TINY, *MAP, "repertoire.descriptors=wheels", "hydra.run.dir=wheels", cwd=outside)
    assert result.code == 0, result.stderr
    repertoire = load(outside / "wheels")
    assert repertoire.descriptor_names == ("speed_m_s", "turn_m_s") and repertoire.grid == (20, 20)
    speed = repertoire.descriptors[:, 0]
    assert speed.min() < speed.max() and len(repertoire) > 4


def test_the_crawler_cannot_be_mapped_by_its_feet_in_one_line(outside):
    result = run_gaitlab("repertoire", "experiment=crawler", "repertoire.descriptors=feet", "repertoire.evaluations=10",
                         "hydra.run.dir=c", cwd=outside)
    assert result.code == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "has no leg model" in result.stderr and "repertoire.descriptors=wheels" in result.stderr


def test_asking_ite_for_its_recommendation_after_every_tell_changes_none_of_its_asks(tiny_map):
    """The live view asks for the recommendation after every tell: it must not change the run."""
    asks: dict[bool, list[list[float]]] = {}
    for recommending in (False, True):
        optimiser = IteOptimiser(_space(), IteConfig(repertoire=str(tiny_map), stop_fraction=0), 3)
        asks[recommending] = []
        for k in range(8):
            policy = optimiser.ask()
            asks[recommending].append(policy.tolist())
            optimiser.tell(policy, optimiser.scale * (0.5 + 0.05 * k))
            if recommending:
                optimiser.recommend()
    assert asks[False] == asks[True]


def test_an_ite_run_given_its_map_by_a_relative_path_resumes_and_reports_from_another_folder(tiny_map, outside,
                                                                                            tmp_path):
    relative = os.path.relpath(tiny_map, outside)
    run = run_gaitlab(*ITE, f"optimiser.repertoire={relative}", "budget=2", "optimiser.stop_fraction=0",
                      "hydra.run.dir=rel", cwd=outside)
    assert run.code == 0, run.stderr
    elsewhere = tmp_path / "a" / "b" / "c" / "d"   # a folder from which the relative path names nothing
    elsewhere.mkdir(parents=True)
    assert not (elsewhere / relative).exists()
    resumed = run_gaitlab("resume", str(outside / "rel"), "budget=3", cwd=elsewhere)
    assert resumed.code == 0, resumed.stderr
    assert len(read_record(outside / "rel" / "trials.mcap").trials) == 3
    assert run_gaitlab("report", str(outside / "rel"), "--no-gif", cwd=elsewhere).code == 0


@pytest.mark.parametrize("args", [("play", "MAP"), ("budget=1", "prior=MAP", "hydra.run.dir=warm")])
def test_a_map_given_where_a_run_goes_says_what_a_map_is_for(tiny_map, outside, args):
    result = run_gaitlab(*[a.replace("MAP", str(tiny_map)) for a in args], cwd=outside)
    assert result.code == 2 and "Traceback" not in result.stderr
    assert f"{tiny_map} is a map (repertoire.mcap), not a run; a run adapts from it with optimiser=ite" \
        in result.stderr


def test_a_map_built_with_another_trial_protocol_is_one_line(tiny_map, outside):
    """The map's values are of 20-step, one-cycle trials: a run of 3 cycles measures other trials."""
    result = run_gaitlab(*ITE, f"optimiser.repertoire={tiny_map}", "budget=2", "protocol.cycles=3",
                         "hydra.run.dir=other", cwd=outside)
    assert result.code == 2 and "Traceback" not in result.stderr
    assert "was measured with protocol.cycles=1, but this run has cycles=3: its values measure other trials" \
        in result.stderr
    rested = run_gaitlab(*ITE, f"optimiser.repertoire={tiny_map}", "budget=1", "protocol.rest_s=0.5",
                         "hydra.run.dir=rested", cwd=outside)   # the rest after a trial measures nothing
    assert rested.code == 0, rested.stderr


def test_an_ite_run_whose_map_has_gone_is_still_reported_played_and_judged(tiny_map, outside):
    """Playing a recorded policy asks no optimiser: the lab machine that plays the learnt gait, or
    reports the run, need not hold the map it was adapted from."""
    shutil.copytree(tiny_map, outside / "map")
    adapt = (*ITE, "optimiser.repertoire=map", "budget=2", "optimiser.stop_fraction=0")
    assert run_gaitlab(*adapt, "hydra.run.dir=adapted", cwd=outside).code == 0
    assert run_gaitlab("-m", *adapt, "seed=3", "hydra.sweep.dir=sweep", cwd=outside).code == 0
    shutil.rmtree(outside / "map")

    report = run_gaitlab("report", "adapted", cwd=outside)   # with its walk: the recommendation played
    assert report.code == 0 and (outside / "adapted" / "report" / "walk.gif").exists(), report.stderr
    played = run_gaitlab("play", "adapted", "--repeat", "1", cwd=outside)
    assert played.code == 0 and "the recommendation played 1 times" in played.stdout, played.stderr
    judged = run_gaitlab("report", "sweep", "--repeats", "2", cwd=outside)
    assert judged.code == 0 and "mean of 2 noisy trials" in (outside / "sweep" / "report" / "report.md").read_text(), \
        judged.stderr


def test_a_resume_or_replay_of_an_ite_run_whose_map_has_moved_says_to_give_its_new_place(tiny_map, outside):
    shutil.copytree(tiny_map, outside / "map")
    assert run_gaitlab(*ITE, "optimiser.repertoire=map", "budget=2", "optimiser.stop_fraction=0",
                       "hydra.run.dir=adapted", cwd=outside).code == 0
    shutil.move(outside / "map", outside / "moved")
    for command in (("resume", "adapted", "budget=3"),
                    ("robot=replay", "robot.log=adapted/trials.mcap", "hydra.run.dir=again")):
        said = refusal(run_gaitlab(*command, cwd=outside))
        assert "has moved or gone" in said and "optimiser.repertoire=PATH" in said, said
    resumed = run_gaitlab("resume", "adapted", "budget=3", "optimiser.repertoire=moved", cwd=outside)
    assert resumed.code == 0 and len(read_record(outside / "adapted" / "trials.mcap").trials) == 3, resumed.stderr
    fresh = refusal(run_gaitlab(*ITE, "optimiser.repertoire=map", "budget=1", "hydra.run.dir=new", cwd=outside))
    assert "holds no map" in fresh and "has moved" not in fresh   # a new run was given a wrong path, not a moved map


def _chunk_offsets(path: Path) -> list[tuple[int, int]]:
    """Each chunk of a record: its offset and how many records it holds."""
    from gaitlab.recording.scan import walk
    from mcap.records import Chunk

    return [(item.offset, len(item.inner)) for item in walk(path.read_bytes())
            if isinstance(getattr(item, "record", None), Chunk)]


def _damage_at(path: Path, offset: int, length: int = 40) -> None:
    """Flip bytes inside a chunk, as a bad sector would."""
    data = bytearray(path.read_bytes())
    for i in range(offset + 100, offset + 100 + length):
        data[i] ^= 0x55
    path.write_bytes(bytes(data))


def test_a_finished_map_whose_elites_are_damaged_adapts_and_resumes_into_the_same_map(tiny_map, outside):
    """Every batch still reads: the archive they fill is the map; a resume writes its elites again
    and keeps the damaged file beside it."""
    shutil.copytree(tiny_map, outside / "map")
    record = outside / "map" / "repertoire.mcap"
    *_, (elites_at, _) = _chunk_offsets(record)   # the elites are the last chunk, written at the end
    _damage_at(record, elites_at)
    assert read_map(record).finished and not read_map(record).elites   # marked finished, its elites lost

    adapted = run_gaitlab(*ITE, "optimiser.repertoire=map", "budget=2", "hydra.run.dir=adapt", cwd=outside)
    assert adapted.code == 0, adapted.stderr
    resumed = run_gaitlab("resume", "map", cwd=outside)
    assert resumed.code == 0 and "was damaged" in resumed.stdout + resumed.stderr, resumed.stderr
    again, original = read_map(record), read_map(tiny_map / "repertoire.mcap")
    assert again.finished and again.elites == original.elites and again.batches == original.batches
    assert len(list((outside / "map").glob("repertoire.mcap.damaged-*"))) == 1


def test_a_cut_map_with_a_damaged_batch_resumes_into_the_uninterrupted_map(tiny_map, outside):
    """The batches after the damaged one were asked by emitters told it: they are evaluated again,
    and come out as they were."""
    shutil.copytree(tiny_map, outside / "map")
    record = outside / "map" / "repertoire.mcap"
    chunks = _chunk_offsets(record)
    record.write_bytes(record.read_bytes()[:chunks[4][0]])   # cut before batch 5: a kill
    _damage_at(record, chunks[1][0])                          # and batch 2 unreadable
    assert [b.number for b in read_map(record).batches] == [1, 3, 4]

    resumed = run_gaitlab("resume", "map", cwd=outside)
    assert resumed.code == 0, resumed.stderr
    assert "batches 1 to 1 are kept; 2 readable batches after the damage are evaluated again" \
        in resumed.stdout + resumed.stderr
    assert batches(record) == batches(tiny_map / "repertoire.mcap")   # the same policies, scored the same
    assert read_map(record).elites == read_map(tiny_map / "repertoire.mcap").elites


def test_an_ite_run_on_a_map_still_being_built_resumes_and_replays_once_the_map_has_grown(tiny_map, outside):
    """The run records how much of the map it read (optimiser.batches): the map's own resume adds
    elites the run never saw, and its resume and replay still ask what it asked."""
    shutil.copytree(tiny_map, outside / "map")
    record = outside / "map" / "repertoire.mcap"
    record.write_bytes(record.read_bytes()[:_chunk_offsets(record)[2][0]])   # a build killed after batch 2
    adapt = (*ITE, "optimiser.repertoire=map", "optimiser.stop_fraction=0")
    assert run_gaitlab(*adapt, "budget=3", "hydra.run.dir=adapt", cwd=outside).code == 0
    shutil.copy(tiny_map / "repertoire.mcap", record)   # the map resumed to its end (the uninterrupted map)

    resumed = run_gaitlab("resume", "adapt", "budget=5", cwd=outside)
    assert resumed.code == 0, resumed.stderr
    replayed = run_gaitlab("robot=replay", "robot.log=adapt/trials.mcap", "hydra.run.dir=again", cwd=outside)
    assert replayed.code == 0 and "answers 5 logged, 0 repeat, 0 nearest" in replayed.stdout, replayed.stderr

    def told(run: str) -> list:
        return [(t.event.policy, t.event.told) for t in read_record(outside / run / "trials.mcap").trials]
    assert told("adapt") == told("again")   # the resume asked trials 1-3 as recorded, or it would have refused


def test_more_batches_than_the_map_holds_is_one_line_naming_its_size_on_a_new_run_and_the_change_on_a_resume(
        tiny_map, outside):
    """optimiser.batches=99 of a 5-batch map on a new run: the map's size and the setting's fix. A
    run that recorded optimiser.batches=2, resumed or replayed on a map cut to 1 batch since: the
    map changed (another optimiser.batches would not rebuild the run that was recorded)."""
    fresh = refusal(run_gaitlab(*ITE, f"optimiser.repertoire={tiny_map}", "optimiser.batches=99", "budget=2",
                                "hydra.run.dir=fresh", cwd=outside))
    assert fresh.endswith("holds only 5 whole batches, not the first 99 that optimiser.batches=99 adapts from; "
                          "give optimiser.batches=5 or less (0 for all of them)"), fresh
    assert "replaced" not in fresh and not (outside / "fresh" / "trials.mcap").exists()

    shutil.copytree(tiny_map, outside / "map")
    adapt = (*ITE, "optimiser.repertoire=map", "optimiser.batches=2", "optimiser.stop_fraction=0")
    assert run_gaitlab(*adapt, "budget=2", "hydra.run.dir=adapt", cwd=outside).code == 0
    record = outside / "map" / "repertoire.mcap"
    record.write_bytes(record.read_bytes()[:_chunk_offsets(record)[1][0]])   # the map cut to its first batch
    kept = (outside / "adapt" / "trials.mcap").read_bytes()
    for command in (("resume", "adapt", "budget=3"),
                    ("robot=replay", "robot.log=adapt/trials.mcap", "hydra.run.dir=again")):
        line = refusal(run_gaitlab(*command, cwd=outside))
        assert "holds 1 whole batches, but the run adapted from its first 2 (optimiser.batches=2): the map was " \
               "replaced or damaged since" in line, line
    assert (outside / "adapt" / "trials.mcap").read_bytes() == kept   # the record as it was
    assert not (outside / "again" / "trials.mcap").exists()


def test_resuming_a_run_ites_stopping_rule_ended_names_the_setting_that_goes_on(tiny_map, outside):
    """The rule sees the same trials on a resume, so a larger budget alone would stop again at once
    (exit 0, nothing new): refused in a line before the record is touched; with the rule off
    (optimiser.stop_fraction=0) the resume runs the trials the budget adds."""
    ran = run_gaitlab(*ITE, f"optimiser.repertoire={tiny_map}", "budget=6", "hydra.run.dir=adapt", cwd=outside)
    assert ran.code == 0 and "stopped: optimiser 'ite' " in ran.stdout and " finished: " in ran.stdout, ran.stdout
    record = outside / "adapt" / "trials.mcap"
    kept, trials = record.read_bytes(), len(read_record(record).trials)
    assert trials < 6

    line = refusal(run_gaitlab("resume", "adapt", "budget=8", cwd=outside))
    assert "the stopping rule of optimiser 'ite' " in line and f"ended the run after {trials} trial" in line
    assert line.endswith("`gaitlab resume adapt optimiser.stop_fraction=0 budget=8` goes on with it off"), line
    assert record.read_bytes() == kept

    went_on = run_gaitlab("resume", "adapt", "optimiser.stop_fraction=0", "budget=8", cwd=outside)
    assert went_on.code == 0, went_on.stderr
    assert [t.event.number for t in read_record(record).trials] == list(range(1, 9))


def test_a_map_killed_before_its_first_batch_names_the_command_that_builds_it_again(outside):
    """The lock names the map's command, and the folder's resume prints `gaitlab repertoire ...`
    (not a run's command, which would start 100 trials of optimisation in the map's folder)."""
    settings = (*TINY, "repertoire.evaluations=40", "repertoire.batch=40", "repertoire.worlds=1",
                "repertoire.workers=1")
    proc = start_gaitlab("repertoire", *settings, "hydra.run.dir=cut", cwd=outside)
    lock = outside / "cut" / ".gaitlab.lock"
    deadline = time.monotonic() + 60
    while not (lock.exists() and lock.read_text()) and time.monotonic() < deadline:
        time.sleep(0.02)
    note = lock.read_text()
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert "(gaitlab repertoire gait=interp3 " in note
    (outside / "cut" / "repertoire.mcap").unlink(missing_ok=True)   # killed a moment earlier: no record yet

    resumed = run_gaitlab("resume", "cut", cwd=outside)
    assert resumed.code == 2 and resumed.stderr.count("\n") == 1, resumed.stderr
    assert "cut holds no repertoire.mcap: its map stopped before it recorded a batch" in resumed.stderr
    command = resumed.stderr.split("start it again: ")[1].split()
    assert command[:2] == ["gaitlab", "repertoire"] and command[-1] == "hydra.run.dir=cut"
    again = run_gaitlab(*command[1:], cwd=outside)
    assert again.code == 0 and read_map(outside / "cut" / "repertoire.mcap").finished, again.stderr


@pytest.mark.parametrize("setting", ["budget=5", "prior=elsewhere", "web.enabled=true", "optimiser=cmaes",
                                     "retest.every=2", "budget_minutes=1"])
def test_a_run_setting_a_map_does_not_use_is_one_line_before_anything_is_written(outside, setting):
    small = ("repertoire.evaluations=8", "repertoire.batch=8", "repertoire.workers=1")
    result = run_gaitlab("repertoire", *TINY, *small, setting, "hydra.run.dir=map", cwd=outside)
    assert result.code == 2 and result.stderr.count("\n") == 1, result.stderr
    assert f"gaitlab repertoire does not use {setting}: " in result.stderr
    assert not (outside / "map").exists()
