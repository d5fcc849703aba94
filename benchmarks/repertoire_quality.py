"""How good a map each MAP-Elites emitter builds for the same evaluations, and how good a gait it holds elsewhere.

    python benchmarks/repertoire_quality.py                      # mujoco, 2000 evaluations x 2 worlds
    python benchmarks/repertoire_quality.py --engine pymunk --evaluations 4000 --work DIR

For each ``repertoire.emitter`` a map of ``interp4`` is built through the ``gaitlab repertoire``
command a user types (one worker, map seed ``MAP_SEED``, which neither the adaptation benchmark
nor the suite uses), then read back and described:

* cells filled, the best elite's map fitness (the mean over the map's worlds) and the mean of the
  ten best;
* per check world, the best gait the map holds *there*: every elite judged over 2 noisy trials in
  the world's fixed judge world (``JUDGE_SEED``), the ten best of those judged again over
  ``--repeats`` trials, the best of that. This is the most ``optimiser=ite`` could find in the
  world, whatever its model does: if it is low, no setting of M-BOA helps, the map must.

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

from adaptation import Judge, best_held, gaitlab
from gaitlab.report import JUDGE_REPEATS

MAP_SEED = 8_001
EMITTERS = ("isoline", "cma-me")
CHECK_WORLDS = {
    "mujoco": (("default", ()), ("weak servo (right.1 at 30%)", ("robot.weak_joints=[right.1]",)),
               ("payload 0.5 kg", ("robot.payload_kg=0.5",))),
    "pymunk": (("default", ()), ("locked joint 3", ("robot.locked_joints=[3]",)),
               ("friction 0.5", ("robot.friction=0.5",))),
}


def build_map(folder: Path, engine: str, emitter: str, evaluations: int, worlds: int) -> Path:
    """``gaitlab repertoire`` with this emitter (kept when a previous call finished it)."""
    if not (folder / "repertoire.mcap").is_file():
        gaitlab("repertoire", "gait=interp4", f"robot={engine}", f"repertoire.emitter={emitter}",
                f"repertoire.evaluations={evaluations}", f"repertoire.worlds={worlds}", "repertoire.workers=1",
                f"seed={MAP_SEED}", f"hydra.run.dir={folder}")
    return folder


def plan_of(*overrides: str):  # type: ignore[no-untyped-def]
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    from gaitlab import composition
    from gaitlab.registry import Registry

    registry = Registry.load()
    composition.store_schemas(registry)
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module=composition.CONFIG_MODULE, version_base=None):
        cfg = compose(config_name=composition.CONFIG_NAME, overrides=list(overrides))
    return composition.plan(cfg, registry)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engine", choices=sorted(CHECK_WORLDS), default="mujoco")
    parser.add_argument("--evaluations", type=int, default=2000)
    parser.add_argument("--worlds", type=int, default=2, help="worlds each policy is scored in while mapping")
    parser.add_argument("--repeats", type=int, default=JUDGE_REPEATS // 4, help="judge trials for the ten best")
    parser.add_argument("--work", type=Path, default=Path("repertoire-quality"))
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from gaitlab.repertoire import load

    started = time.monotonic()
    say = lambda text: print(f"[{time.monotonic() - started:6.0f} s] {text}", file=sys.stderr, flush=True)
    worlds = CHECK_WORLDS[args.engine]
    judges = {name: (Judge(plan_of("gait=interp4", f"robot={args.engine}", *o), 2),
                     Judge(plan_of("gait=interp4", f"robot={args.engine}", *o), args.repeats)) for name, o in worlds}
    rows = []
    for emitter in EMITTERS:
        say(f"map with emitter={emitter}")
        folder = build_map(args.work / f"{args.engine}-{emitter}-{args.evaluations}x{args.worlds}", args.engine,
                           emitter, args.evaluations, args.worlds)
        found = load(folder)
        held = []
        for name, _ in worlds:
            say(f"  best gait it holds in: {name}")
            held.append(best_held(found.policies, *judges[name]))
        top = np.sort(found.fitness)[::-1]
        rows.append((emitter, found.evaluations, len(found), int(np.prod(found.grid)), top[0], top[:10].mean(), held))
    print(f"gait interp4, robot={args.engine}, {args.evaluations} evaluations x {args.worlds} worlds per map, "
          f"map seed {MAP_SEED}; best held: every elite judged over 2 trials, the ten best over {args.repeats} "
          f"({time.monotonic() - started:.0f} s)\n")
    print("| emitter | evaluations | cells filled | best elite (map) | mean of 10 best (map) | "
          + " | ".join(f"best held: {name}" for name, _ in worlds) + " |")
    print("|---|---:|---:|---:|---:|" + "---:|" * len(worlds))
    for emitter, evaluations, filled, cells, best, ten, held in rows:
        print(f"| {emitter} | {evaluations} | {filled}/{cells} | {best:.0f} | {ten:.0f} | "
              + " | ".join(f"{h:.0f}" for h in held) + " |")


if __name__ == "__main__":
    main()
