"""``optimiser=ite``'s model settings tried offline: every elite of a map screened in a check world, then M-BOA run on the screened trials.

    python benchmarks/ite_offline.py --work DIR                        # every variant, every check world
    python benchmarks/ite_offline.py --work DIR --set "reach 0.3:length_scale=0.3,kappa=0.5"

A real ``ite`` run costs its trials; choosing among model settings needs hundreds of runs per
world. Here each elite of the map (benchmarks/ite_model.py's maps: map seed ``MAP_SEED``, built
there or here) is played ``--repeats`` times in each check world's fixed judge world, once. An
``ite`` run is then the optimiser itself, asked and told in this process: each told value is one
of the asked elite's screened trials, drawn at random (its noise, topples included, is the
world's). Its recommendation after 5, 10, 15 and 30 trials scores the mean of its elite's screened
trials, as a share of the best elite's. The stopping rule is obeyed: a stopped run keeps its last
recommendation.

The check worlds are benchmarks/ite_model.py's and others the adaptation benchmark does not run
(other floors, another friction), so choosing a default here does not tune on that benchmark.
What it cannot show: a gait the map does not hold, or a trial's outcome that depends on the one
before (each screened trial starts afresh, as the simulators' trials do).
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import time
from pathlib import Path

import numpy as np

from adaptation import Judge
import ite_model
from ite_model import folder_name
from repertoire_quality import MAP_SEED, build_map, plan_of

CHECKPOINTS = (5, 10, 15, 30)
RUN_SEED = 9_500
CHECK_WORLDS = (  # benchmarks/ite_model.py's, and two floors that reorder the map's gaits
    *ite_model.CHECK_WORLDS[:2],
    ("friction 0.4", "mujoco", ("robot.friction=0.4",), "mujoco"),
    ("rough floor (2 cm)", "mujoco", ("robot.roughness_m=0.02",), "mujoco"),
    *ite_model.CHECK_WORLDS[2:],
)
PAPER = {"kappa": 0.05, "scale_sd": 0.0, "stop_kappa": 0.0, "length_scale": 0.4}
VARIANTS = {
    "paper": PAPER,
    "defaults of stop 24 (reach 0.4)": {"kappa": 0.3, "scale_sd": 1.0, "stop_kappa": 0.3, "length_scale": 0.4},
    "reach 0.3": {"kappa": 0.3, "scale_sd": 1.0, "stop_kappa": 0.3, "length_scale": 0.3},
    "reach 0.25": {"kappa": 0.3, "scale_sd": 1.0, "stop_kappa": 0.3, "length_scale": 0.25},
    "reach 0.2 (default)": {"kappa": 0.3, "scale_sd": 1.0, "stop_kappa": 0.3, "length_scale": 0.2},
    "reach 0.2, kappa 0.5": {"kappa": 0.5, "scale_sd": 1.0, "stop_kappa": 0.3, "length_scale": 0.2},
}


def screened(map_folder: Path, plan, repeats: int, cache: Path) -> np.ndarray:
    """Every elite's told value in ``repeats`` judge trials (elites x repeats), kept in ``cache``."""
    from gaitlab.repertoire import load

    if cache.is_file():
        return np.load(cache)
    judge = Judge(plan, repeats)
    values = np.array([judge.told_values(p) for p in load(map_folder).policies])
    np.save(cache, values)
    return values


def simulate(space, map_folder: Path, values: np.ndarray, settings: dict, seeds: int) -> dict[int, list[float]]:
    """Each checkpoint's recommendation (its elite's mean screened value / the best elite's), per run."""
    from gaitlab.plugins.optimisers.ite import IteConfig, IteOptimiser

    truth = values.mean(axis=1)
    shares: dict[int, list[float]] = {k: [] for k in CHECKPOINTS}
    fresh = IteOptimiser(space, IteConfig(repertoire=str(map_folder), **settings))   # the map read once
    for seed in range(seeds):
        draw = np.random.default_rng(RUN_SEED + seed)
        opt = copy.deepcopy(fresh)   # M-BOA's asks have no randomness of their own: the draws differ
        stopped = False
        for trial in range(1, max(CHECKPOINTS) + 1):
            stopped = stopped or bool(opt.stop())
            if not stopped:
                policy = opt.ask()
                opt.tell(policy, float(values[elite_of(opt, policy), draw.integers(values.shape[1])]))
            if trial in shares:
                shares[trial].append(truth[elite_of(opt, opt.recommend().policy)] / truth.max())
    return shares


def elite_of(opt, policy: np.ndarray) -> int:  # type: ignore[no-untyped-def]
    """The map's elite that ``policy`` is (ite asks and recommends only the map's elites)."""
    return int(np.argmin(np.sum((opt.map.policies - policy) ** 2, axis=1)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("ite-model"), help="benchmarks/ite_model.py's folder")
    parser.add_argument("--evaluations", type=int, default=4000, help="each map's evaluations")
    parser.add_argument("--map-worlds", type=int, default=2, help="worlds each policy is scored in while mapping")
    parser.add_argument("--repeats", type=int, default=4, help="screened trials per elite and world")
    parser.add_argument("--seeds", type=int, default=40, help="simulated ite runs per variant and world")
    parser.add_argument("--set", action="append", default=[], metavar="NAME:KEY=VALUE,...",
                        help="another variant: ite settings (repeatable)")
    parser.add_argument("--worlds", default="", help="comma-separated substrings of the check worlds to run")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from gaitlab.registry import Registry
    from gaitlab.runner import Plugins

    variants = dict(VARIANTS)
    for text in args.set:
        name, _, pairs = text.partition(":")
        variants[name] = {**VARIANTS["reach 0.2 (default)"],
                          **{k: float(v) for k, v in (p.split("=") for p in pairs.split(",") if p)}}
    registry = Registry.load()
    started = time.monotonic()
    say = lambda text: print(f"[{time.monotonic() - started:6.0f} s] {text}", file=sys.stderr, flush=True)
    wanted = [w.strip() for w in args.worlds.split(",") if w.strip()]
    worlds = [w for w in CHECK_WORLDS if not wanted or any(part in w[0] for part in wanted)]
    rows = []
    for name, engine, overrides, source in worlds:
        folder = args.work / f"map-{source}-{args.evaluations}x{args.map_worlds}"
        say(f"map on {source}")
        map_folder = build_map(folder, source, "isoline/feet", args.evaluations, args.map_worlds).resolve()
        plan = plan_of(registry, "gait=interp4", f"robot={engine}", *overrides)
        say(f"{name}: every elite, {args.repeats} trials")
        # kept by map, world and repeats: another map or count screens again
        values = screened(map_folder, plan, args.repeats,
                          args.work / f"screened-{folder.name}-{folder_name(name)}-{args.repeats}.npy")
        space = Plugins(plan, asks=False).gait.space
        for variant, settings in variants.items():
            shares = simulate(space, map_folder, values, settings, args.seeds)
            rows.append((name, variant, [float(np.median(shares[k])) for k in CHECKPOINTS]))
    print(f"gait interp4, maps by feet of {args.evaluations} evaluations x {args.map_worlds} worlds, map seed "
          f"{MAP_SEED}; every elite screened over {args.repeats} trials per world; {args.seeds} simulated ite "
          f"runs per row; median share of the best elite's screened mean ({time.monotonic() - started:.0f} s)\n")
    print("| world | variant | " + " | ".join(f"@{k}" for k in CHECKPOINTS) + " |")
    print("|---|---|" + "---:|" * len(CHECKPOINTS))
    for name, variant, medians in rows:
        print(f"| {name} | {variant} | " + " | ".join(f"{m:.0%}" for m in medians) + " |")


if __name__ == "__main__":
    main()
