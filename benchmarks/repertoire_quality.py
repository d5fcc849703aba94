"""How good a map each emitter and descriptor set builds for the same evaluations, and what ite finds on it elsewhere.

    python benchmarks/repertoire_quality.py                      # mujoco, 2000 evaluations x 2 worlds
    python benchmarks/repertoire_quality.py --engine pymunk --evaluations 4000 --work DIR
    python benchmarks/repertoire_quality.py --maps isoline/wheels isoline/feet

For each ``EMITTER/DESCRIPTORS`` (``repertoire.emitter``, ``repertoire.descriptors``) a map of
``interp4`` is built through the ``gaitlab repertoire`` command a user types (one worker, map seed
``MAP_SEED``, which neither the adaptation benchmark nor the suite uses), then read back and
described:

* cells filled, the best elite's map fitness (the mean over the map's worlds) and the mean of the
  ten best;
* per check world, the best gait the map holds *there*: every elite judged over 2 noisy trials in
  the world's fixed judge world (``JUDGE_SEED``), the ten best of those judged again over
  ``--repeats`` trials, the best of that. This is the most ``optimiser=ite`` could find in the
  world, whatever its model does: if it is low, no setting of M-BOA helps, the map must;
* per check world, what ``optimiser=ite`` on the map recommends after 15 trials there (the
  median over ``--seeds`` runs of the ``gaitlab`` command, judged over ``--repeats`` trials).

The check worlds are the engine's default world and two damaged ones that the adaptation
benchmark (benchmarks/adaptation.py) does not use, so choosing an emitter here does not tune on
that benchmark. A judge trial counts what a run would tell (a toppled or suspect trial counts its
penalty, 0), as in benchmarks/adaptation.py.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from adaptation import Judge, best_held, gaitlab, judge_runs, sweep
from gaitlab.report import JUDGE_REPEATS

MAP_SEED = 8_001
MAPS = ("isoline/wheels", "cma-me/wheels", "isoline/feet", "cma-me/feet")
ADAPT_TRIALS = 15
CHECK_WORLDS = {
    "mujoco": (("default", ()), ("seized tibia (left.3)", ("robot.seized_joints=[left.3]",)),
               ("weak coxas (left.1, right.1 at 30%)", ("robot.weak_joints=[left.1,right.1]",))),
    "pymunk": (("default", ()), ("locked joint 3", ("robot.locked_joints=[3]",)),
               ("friction 0.5", ("robot.friction=0.5",))),
}


def build_map(folder: Path, engine: str, kind: str, evaluations: int, worlds: int) -> Path:
    """``gaitlab repertoire`` with this emitter and descriptors (kept when a previous call finished it)."""
    emitter, descriptors = kind.split("/")
    if not (folder / "repertoire.mcap").is_file():
        gaitlab("repertoire", "gait=interp4", f"robot={engine}", f"repertoire.emitter={emitter}",
                f"repertoire.descriptors={descriptors}",
                f"repertoire.evaluations={evaluations}", f"repertoire.worlds={worlds}", "repertoire.workers=1",
                f"seed={MAP_SEED}", f"hydra.run.dir={folder}")
    return folder


def plan_of(registry, *overrides: str):  # type: ignore[no-untyped-def]
    """The plan of ``gaitlab OVERRIDES``, composed and checked as the command does."""
    from gaitlab import composition

    composition.store_schemas(registry)
    return composition.plan(composition.compose_jobs(list(overrides), registry)[0], registry)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engine", choices=sorted(CHECK_WORLDS), default="mujoco")
    parser.add_argument("--evaluations", type=int, default=2000)
    parser.add_argument("--worlds", type=int, default=2, help="worlds each policy is scored in while mapping")
    parser.add_argument("--repeats", type=int, default=JUDGE_REPEATS // 4, help="judge trials for the ten best")
    parser.add_argument("--work", type=Path, default=Path("repertoire-quality"))
    parser.add_argument("--maps", nargs="+", default=list(MAPS), help="EMITTER/DESCRIPTORS of each map")
    parser.add_argument("--seeds", type=int, default=2, help="ite runs per map and check world")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from gaitlab.registry import Registry
    from gaitlab.repertoire import load

    registry = Registry.load()
    started = time.monotonic()
    say = lambda text: print(f"[{time.monotonic() - started:6.0f} s] {text}", file=sys.stderr, flush=True)
    worlds = CHECK_WORLDS[args.engine]
    plans = {name: plan_of(registry, "gait=interp4", f"robot={args.engine}", *o) for name, o in worlds}
    judges = {name: (Judge(plan, 2), Judge(plan, args.repeats)) for name, plan in plans.items()}
    rows = []
    for kind in args.maps:
        say(f"map {kind}")
        name_of = kind.replace("/", "-")
        folder = build_map(args.work / f"{args.engine}-{name_of}-{args.evaluations}x{args.worlds}", args.engine,
                           kind, args.evaluations, args.worlds)
        found = load(folder)
        held, adapted = [], []
        for world, overrides in worlds:
            say(f"  best gait it holds in: {world}")
            held.append(best_held(found.policies, *judges[world]))
            say(f"  ite in: {world}")
            runs = sweep(args.work / f"ite-{args.engine}-{name_of}-{args.evaluations}x{args.worlds}-"
                         f"{''.join(c if c.isalnum() else '-' for c in world)}", list(range(args.seeds)),
                         f"robot={args.engine}", *overrides, "optimiser=ite", f"optimiser.repertoire={folder.resolve()}",
                         f"budget={ADAPT_TRIALS}")
            adapted.append(float(np.median(judge_runs(runs, (ADAPT_TRIALS,), judges[world][1], registry)
                                           [str(ADAPT_TRIALS)])))
        top = np.sort(found.fitness)[::-1]
        rows.append((kind, found.evaluations, len(found), int(np.prod(found.grid)), top[0], top[:10].mean(), held,
                     adapted))
    print(f"gait interp4, robot={args.engine}, {args.evaluations} evaluations x {args.worlds} worlds per map, "
          f"map seed {MAP_SEED}; best held: every elite judged over 2 trials, the ten best over {args.repeats} "
          f"({time.monotonic() - started:.0f} s)\n")
    print("| emitter/descriptors | evaluations | cells filled | best elite (map) | mean of 10 best (map) | "
          + " | ".join(f"{name}: best held / ite @{ADAPT_TRIALS}" for name, _ in worlds) + " |")
    print("|---|---:|---:|---:|---:|" + "---:|" * len(worlds))
    for kind, evaluations, filled, cells, best, ten, held, adapted in rows:
        print(f"| {kind} | {evaluations} | {filled}/{cells} | {best:.0f} | {ten:.0f} | "
              + " | ".join(f"{h:.0f} / {a:.0f}" for h, a in zip(held, adapted)) + " |")


if __name__ == "__main__":
    main()
