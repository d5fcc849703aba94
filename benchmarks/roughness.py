"""How rough the simulator's fitness is around a good policy: noise-off versus judged.

    python benchmarks/roughness.py --from runs.json     # the ceilings of an optimisers.py --json file
    python benchmarks/roughness.py --quick --from runs.json

For each gait, the policy with the best noise-off fitness that a long run found (what a long
noise-free search finds) and the ceiling policy with the best judged fitness are moved by small
Gaussian steps (``--sizes``, in unit-cube units; 0.001 is 0.18 degrees of a 0..180 servo range,
below the whole degree a real servo takes). Each moved policy is scored both ways: in the one
nominal world of the noise-off simulator, and by the judge of ``optimisers.py`` (the mean over a
fixed set of noisy worlds). A table row per policy and size: median, min and max over ``--moves``
moves. A fitness that collapses under moves no servo can make is a spike of the nominal world's
contacts, not a gait that walks that well. Then, for ``interp4``, each long run's best policy
with its key frames rotated, scored both ways.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def _bench():
    spec = importlib.util.spec_from_file_location("optimisers_bench", os.path.join(HERE, "optimisers.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--from", dest="source", required=True, help="an optimisers.py --json file with ceilings")
    parser.add_argument("--sizes", nargs="+", type=float, default=[0.001, 0.003, 0.01, 0.03])
    parser.add_argument("--moves", type=int, default=12)
    parser.add_argument("--quick", action="store_true", help="4 moves, two sizes")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.quick:
        args.moves, args.sizes = 4, args.sizes[::2]
    with open(args.source) as saved:
        ceilings = json.load(saved)["ceilings"]
    if not all("noise_off" in c for c in ceilings):
        raise SystemExit(f"--from {args.source}: its ceilings have no noise-off values; "
                         "make it with the current benchmarks/optimisers.py --json")
    bench = _bench()
    rng = np.random.default_rng(args.seed)
    print(f"Fitness around ceiling policies, {args.moves} Gaussian moves per size; "
          f"judged = mean of {bench.JUDGE_REPEATS} noisy trials in the judge's worlds\n")
    print("| gait | policy | move sd | noise-off: median [min, max] | judged: median [min, max] |")
    print("|---|---|---:|---:|---:|")
    for gait in sorted({c["gait"] for c in ceilings}):
        task = bench.Task(gait, 0)
        mine = [c for c in ceilings if c["gait"] == gait]
        spikes = [dict(c, policy=c["best_noise_off_policy"], noise_off=c["best_noise_off"])
                  for c in mine if "best_noise_off" in c]
        by_off, by_judge = max(mine + spikes, key=lambda c: c["noise_off"]), max(mine, key=lambda c: c["true"])
        picks = ({"best noise-off and judged": by_off} if by_off is by_judge
                 else {"best noise-off": by_off, "best judged": by_judge})
        for label, pick in picks.items():
            x0 = np.array(pick["policy"])
            name = f"{label} ({pick['kind']} run)"
            print(f"| {gait} | {name} | 0 | {task.noise_off_fitness(x0):.0f} | {task.true_fitness(x0):.0f} |")
            for size in args.sizes:
                moved = [np.clip(x0 + size * rng.standard_normal(len(x0)), 0.0, 1.0) for _ in range(args.moves)]
                off = [task.noise_off_fitness(x) for x in moved]
                judged = [task.true_fitness(x) for x in moved]
                print(f"| {gait} | {name} | {size:g} | {_cell(off)} | {_cell(judged)} |")
            sys.stdout.flush()
    rotations(bench, [c for c in ceilings if c["gait"] == "interp4"])


def rotations(bench, ceilings: list[dict]) -> None:
    """``interp4``'s key frames rotated by r play the same cycle from another point in it, and by
    two (the right leg half a cycle behind) swap the legs: how alike the rotations score."""
    if not ceilings:
        return
    task = bench.Task("interp4", 0)
    steps, joints = task.gait.config.steps, task.gait.config.joints_per_leg
    print("\nThe long runs' best `interp4` policies with their key frames rotated by r, judged / noise-off:\n")
    print("| run | " + " | ".join(f"r = {r}" for r in range(steps)) + " |")
    print("|---|" + "---:|" * steps)
    for c in sorted(ceilings, key=lambda c: -c["true"]):
        frames = np.array(c["policy"]).reshape(steps, joints)
        cells = []
        for r in range(steps):
            rotated = np.roll(frames, r, axis=0).ravel()
            cells.append(f"{task.true_fitness(rotated):.0f} / {task.noise_off_fitness(rotated):.0f}")
        print(f"| {c['kind']} {c['seed']} | " + " | ".join(cells) + " |")


def _cell(values: list[float]) -> str:
    return f"{np.median(values):.0f} [{min(values):.0f}, {max(values):.0f}]"


if __name__ == "__main__":
    main()
