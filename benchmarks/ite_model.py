"""Which M-BOA model settings of ``optimiser=ite`` adapt best, on worlds and maps the adaptation benchmark does not use.

    python benchmarks/ite_model.py --work DIR                    # every variant, every check world
    python benchmarks/ite_model.py --work DIR --variants paper scale

Maps of ``interp4`` are built through the ``gaitlab repertoire`` command a user types, one per
engine, with map seed ``MAP_SEED`` (benchmarks/repertoire_quality.py's; the adaptation benchmark
uses another). Per check world and model variant, ``optimiser=ite`` runs ``--seeds`` times for 15
trials (run seeds from ``RUN_SEED``, which no other benchmark uses); its recommendation after 5,
10 and 15 trials is judged over ``--repeats`` noisy trials in the world's fixed judge world, as
benchmarks/adaptation.py judges. The best gait the map holds in each world (every elite screened
over 2 judge trials, the ten best judged in full) says how much of the map's reach a variant finds.

The check worlds are damaged and other-engine worlds that benchmarks/adaptation.py does not run,
so choosing a default here does not tune on that benchmark.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from adaptation import Judge, best_held, judge_runs, sweep
from gaitlab.report import JUDGE_REPEATS
from repertoire_quality import MAP_SEED, build_map, plan_of

RUN_SEED = 9_000
CHECKPOINTS = (5, 10, 15)
CHECK_WORLDS = (  # name, engine, overrides, the engine whose map it adapts from
    ("weak coxas (left.1, right.1 at 30%)", "mujoco", ("robot.weak_joints=[left.1,right.1]",), "mujoco"),
    ("seized tibia (left.3)", "mujoco", ("robot.seized_joints=[left.3]",), "mujoco"),
    ("friction 0.5 (pymunk)", "pymunk", ("robot.friction=0.5",), "pymunk"),
    ("locked joint 3 (pymunk)", "pymunk", ("robot.locked_joints=[3]",), "pymunk"),
    ("mujoco, weak coxas, map on pymunk", "mujoco", ("robot.weak_joints=[left.1,right.1]",), "pymunk"),
    ("pymunk, friction 0.5, map on mujoco", "pymunk", ("robot.friction=0.5",), "mujoco"),
)
PAPER = ("optimiser.kappa=0.05", "optimiser.scale_sd=0", "optimiser.stop_kappa=0", "optimiser.length_scale=0.4")
REACH = "optimiser.length_scale=0.4"   # the paper's, in the variants below that are not about it
VARIANTS = {   # each sets every model setting it is about, so it means the same whatever the defaults
    "paper": PAPER,
    "paper, no stop": (*PAPER, "optimiser.stop_fraction=0"),
    "scale": ("optimiser.kappa=0.05", "optimiser.scale_sd=1", "optimiser.stop_kappa=0", REACH),
    "scale, kappa 0.3": ("optimiser.kappa=0.3", "optimiser.scale_sd=1", "optimiser.stop_kappa=0", REACH),
    "kappa 0.3, no stop": ("optimiser.kappa=0.3", "optimiser.scale_sd=0", "optimiser.stop_fraction=0", REACH),
    "scale, kappa 0.3, no stop": ("optimiser.kappa=0.3", "optimiser.scale_sd=1", "optimiser.stop_fraction=0", REACH),
    "scale, kappa 0.3, stop on bound": ("optimiser.kappa=0.3", "optimiser.scale_sd=1", "optimiser.stop_kappa=0.3",
                                        REACH),
    "scale, kappa 0.3, stop on bound, reach 0.2 (default)": ("optimiser.kappa=0.3", "optimiser.scale_sd=1",
                                                             "optimiser.stop_kappa=0.3", "optimiser.length_scale=0.2"),
}


def folder_name(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text).strip("-")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("ite-model"))
    parser.add_argument("--evaluations", type=int, default=4000, help="each map's evaluations")
    parser.add_argument("--map-worlds", type=int, default=2, help="worlds each policy is scored in while mapping")
    parser.add_argument("--seeds", type=int, default=10, help="ite runs per variant and check world")
    parser.add_argument("--repeats", type=int, default=JUDGE_REPEATS // 4, help="judge trials per recommendation")
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--worlds", default="", help="comma-separated substrings of the check worlds to run")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from gaitlab.registry import Registry
    from gaitlab.repertoire import load

    registry = Registry.load()
    started = time.monotonic()
    say = lambda text: print(f"[{time.monotonic() - started:6.0f} s] {text}", file=sys.stderr, flush=True)
    wanted = [w.strip() for w in args.worlds.split(",") if w.strip()]
    worlds = [w for w in CHECK_WORLDS if not wanted or any(part in w[0] for part in wanted)]
    maps = {}
    for engine in sorted({w[3] for w in worlds}):
        say(f"map on {engine}")
        maps[engine] = build_map(args.work / f"map-{engine}-{args.evaluations}x{args.map_worlds}", engine,
                                 "isoline/feet", args.evaluations, args.map_worlds).resolve()
    seeds = [RUN_SEED + i for i in range(args.seeds)]
    rows = []
    for name, engine, overrides, source in worlds:
        plan = plan_of(registry, "gait=interp4", f"robot={engine}", *overrides)
        screen, judge = Judge(plan, 2), Judge(plan, args.repeats)
        say(f"{name}: the best gait the map holds here")
        held = best_held(load(maps[source]).policies, screen, judge)
        for variant in args.variants:
            say(f"{name}: {variant}")
            runs = sweep(args.work / folder_name(name) / folder_name(variant), seeds, f"robot={engine}", *overrides,
                         "optimiser=ite", f"optimiser.repertoire={maps[source]}", *VARIANTS[variant],
                         f"budget={max(CHECKPOINTS)}")
            judged = judge_runs(runs, CHECKPOINTS, judge, registry)
            rows.append((name, held, variant, [float(np.median(judged[str(k)])) for k in CHECKPOINTS],
                         float(np.mean([len(_trials(r)) for r in runs]))))
    print(f"gait interp4, maps by feet of {args.evaluations} evaluations x {args.map_worlds} worlds, map seed "
          f"{MAP_SEED}; {args.seeds} ite runs per row (seeds from {RUN_SEED}), median judged fitness over "
          f"{args.repeats} noisy trials, as a share of the best gait the map holds in the world "
          f"({time.monotonic() - started:.0f} s)\n")
    print("| world | best held | variant | " + " | ".join(f"@{k}" for k in CHECKPOINTS) + " | trials run |")
    print("|---|---:|---|" + "---:|" * (len(CHECKPOINTS) + 1))
    for name, held, variant, medians, trials in rows:
        shares = " | ".join(f"{m:.0f} ({m / held:.0%})" if held > 0 else f"{m:.0f}" for m in medians)
        print(f"| {name} | {held:.0f} | {variant} | {shares} | {trials:.1f} |")


def _trials(record: Path) -> list:
    from gaitlab.recording import read_record

    return read_record(record).trials


if __name__ == "__main__":
    main()
