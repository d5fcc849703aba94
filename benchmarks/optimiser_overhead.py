"""Optimiser overhead: milliseconds per ask+tell of ``bayes`` and Optuna's GPSampler, side by side.

    python benchmarks/optimiser_overhead.py            # n = 10, 50, 100, 200, 500; d = 12
    python benchmarks/optimiser_overhead.py --quick    # 5 timed cycles per n instead of 20

For each n both optimisers first hold the same n observations of a noisy test function; then
their ask+tell cycles are timed alternately (one of ours, one of theirs, ...), so both meet the
same machine load. The table shows the mean per cycle, which includes ``bayes``'s amortised
hyperparameter refits, and the slowest single cycle. Imports and first calls are warmed up first.

Optuna's GPSampler needs the ``bench`` extra (``pip install .[bench]``: optuna, torch, greenlet;
greenlet makes it faster). It runs at its best: on a 2-core machine that is torch on one thread
(``--torch-threads 0`` keeps torch's default); gaitlab's ``bayes`` keeps BLAS on one thread itself.
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable

import numpy as np

from gaitlab.contracts import SearchSpace
from gaitlab.registry import Registry

SIZES = (10, 50, 100, 200, 500)
Cycle = Callable[[], None]


def objective(x: np.ndarray, rng: np.random.Generator) -> float:
    """A smooth multimodal function of the unit cube plus 5% noise."""
    centre = np.linspace(0.2, 0.8, len(x))
    return float(-np.sum((x - centre) ** 2) + 0.1 * np.sum(np.cos(6 * x)) + 0.05 * rng.standard_normal())


def bayes_cycle(d: int, n: int, seed: int = 0) -> Cycle:
    """``bayes`` holding n observations; each call runs one ask+tell."""
    cls = Registry.load().get("optimiser", "bayes").cls
    opt = cls(SearchSpace(tuple(f"x{i}" for i in range(d)), (None,) * d), seed=seed)
    rng = np.random.default_rng(seed)
    for x in rng.random((n, d)):
        opt.tell(x, objective(x, rng))

    def cycle() -> None:
        x = opt.ask()
        opt.tell(x, objective(x, rng))
    return cycle


def gpsampler_cycle(d: int, n: int, seed: int = 0) -> Cycle:
    """Optuna's GPSampler holding the same n observations; each call runs one ask+tell."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    dists = {f"x{i}": optuna.distributions.FloatDistribution(0.0, 1.0) for i in range(d)}
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.GPSampler(seed=seed))
    rng = np.random.default_rng(seed)
    study.add_trials([optuna.trial.create_trial(params=dict(zip(dists, x)), distributions=dists,
                                                value=objective(x, rng)) for x in rng.random((n, d))])

    def cycle() -> None:
        trial = study.ask(dists)
        study.tell(trial, objective(np.array([trial.params[k] for k in dists]), rng))
    return cycle


def alternate(cycles: list[Cycle], steps: int) -> list[np.ndarray]:
    """Milliseconds of each cycle, run in turn ``steps`` times."""
    times = [[] for _ in cycles]
    for _ in range(steps):
        for cycle, spent in zip(cycles, times):
            start = time.perf_counter()
            cycle()
            spent.append(1e3 * (time.perf_counter() - start))
    return [np.array(t) for t in times]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="time 5 cycles per n instead of 20")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument("--dimension", type=int, default=12)
    parser.add_argument("--steps", type=int, default=None, help="timed cycles per n (default 20, quick 5)")
    parser.add_argument("--torch-threads", type=int, default=1, help="torch threads for GPSampler (0: default)")
    args = parser.parse_args()
    steps = args.steps or (5 if args.quick else 20)
    if args.torch_threads:
        import torch

        torch.set_num_threads(args.torch_threads)
    alternate([bayes_cycle(args.dimension, 12), gpsampler_cycle(args.dimension, 12)], 1)   # warm-up
    print(f"ms per ask+tell, d = {args.dimension}: mean of {steps} cycles timed alternately "
          f"(slowest single cycle in brackets)\n")
    print("| n | bayes | Optuna GPSampler | bayes / GPSampler |")
    print("|---:|---:|---:|---:|")
    for n in args.sizes:
        ours, peer = alternate([bayes_cycle(args.dimension, n), gpsampler_cycle(args.dimension, n)], steps)
        print(f"| {n} | {ours.mean():.1f} ({ours.max():.0f}) | {peer.mean():.1f} ({peer.max():.0f}) "
              f"| {ours.mean() / peer.mean():.2f} |", flush=True)


if __name__ == "__main__":
    main()
