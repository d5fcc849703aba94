"""The seed report's first experiment (section 4, Figure 3) on the built-in simulator.

Runs ``experiment=crawler`` (single-legged crawler, 5 pairs of joint angles held in turn,
distance fitness, hill climbing as Algorithm 1) for several seeds through the real runner, and
prints the best fitness of each generation. The report saw a jump within the first generations,
a plateau by about generation 50, and runs that differ widely by seed.

    python benchmarks/crawler.py [--seeds 0 1 2 3] [--png crawler.png]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_module

from gaitlab import composition, runner
from gaitlab.registry import Registry

MARKS = (1, 2, 3, 5, 10, 20, 30, 40, 50, 60)


def generation_bests(registry: Registry, seed: int) -> np.ndarray:
    """Best fitness within each generation (trial 0 is the random start, then 10 a generation)."""
    with initialize_config_module(config_module=composition.CONFIG_MODULE, version_base=None):
        cfg = compose(config_name=composition.CONFIG_NAME, overrides=["experiment=crawler", f"seed={seed}", "live=false"])
    with tempfile.TemporaryDirectory() as folder:
        summary = runner.Run(runner.plan(cfg, registry), Path(folder)).execute()
    values = np.array([m.event.fitness for m in summary.trials[1:]])
    population = summary.plan.choices["optimiser"].config.population
    return values[: len(values) // population * population].reshape(-1, population).max(axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--png", type=Path, help="also draw the curves (needs matplotlib: pip install .[bench])")
    args = parser.parse_args()
    registry = Registry.load()
    composition.store_schemas(registry)
    curves = {seed: generation_bests(registry, seed) for seed in args.seeds}
    marks = [m for m in MARKS if m <= min(len(c) for c in curves.values())]
    print("best distance (mm) in generation g of hill climbing on the crawler\n")
    print("| seed | " + " | ".join(f"g={m}" for m in marks) + " |")
    print("|---|" + "---:|" * len(marks))
    for seed, curve in curves.items():
        print(f"| {seed} | " + " | ".join(f"{curve[m - 1]:.0f}" for m in marks) + " |")
    if args.png:
        draw(curves, args.png)


def draw(curves: dict[int, np.ndarray], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for seed, curve in curves.items():
        ax.plot(np.arange(1, len(curve) + 1), curve, label=f"seed {seed}")
    ax.set(title="Hill climbing on the simulated crawler (cf. report Figure 3)", xlabel="generation",
           ylabel="best distance in generation (mm)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"\nfigure: {path}")


if __name__ == "__main__":
    main()
