"""Sample efficiency of gaitlab's optimisers and the peers a user would pick instead.

    python benchmarks/optimisers.py                  # 20 seeds, 100 trials, gaits interp4 and osc
    python benchmarks/optimisers.py --quick          # 4 seeds, small ceiling run: a smoke test
    python benchmarks/optimisers.py --json out.json  # also keep every run
    python benchmarks/optimisers.py --report a.json b.json   # merge saved runs, print the tables

Task: the built-in simulator (``robot=pymunk``, default config and noise), fitness ``encoder``,
the default protocol, ``--budget`` trials per run. Every optimiser sees the same seeds: run seed
``s`` seeds the optimiser and the robot, so trial ``i`` of every optimiser meets the same noise.

Score of a run: the TRUE fitness of its recommended policy, re-measured on the simulator with
noise off (so a lucky trial does not count). gaitlab's optimisers recommend through
``recommend()``; the Optuna peers through ``study.best_trial`` (what their users get). GPSampler
is also scored the way ``bayes`` recommends (the trial with the best posterior mean of its own GP),
in the row "optuna-gp (posterior mean)".

Ceiling: the best true fitness found by long noise-free CMA-ES runs (``--ceiling-evals`` each,
restarting), or by any benchmark run if one beat it; each score is also a percentage of it.

The peers (Optuna's GPSampler, TPESampler and CmaEsSampler) need the ``bench`` extra:
``pip install .[bench]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
import warnings
from multiprocessing import Pool

import numpy as np

OURS = ("random", "hillclimb", "genetic", "bayes", "cmaes")
PEERS = ("optuna-gp", "optuna-tpe", "optuna-cmaes")
GAITS = ("interp4", "osc")
_LIMITS = None


# ----------------------------------------------------------------------------- the task


class Task:
    """One gait on the simulator: noisy trials for the optimiser, noise-free ones for scoring."""

    def __init__(self, gait: str, seed: int):
        from gaitlab.contracts import Protocol
        from gaitlab.registry import Registry

        registry = Registry.load()
        if "pymunk" not in registry.names("robot"):
            raise SystemExit(f"robot 'pymunk' is not installed ({'; '.join(registry.failures)})")
        robot_cls = registry.get("robot", "pymunk").cls
        self.gait = registry.get("gait", gait).cls()
        self.fitness = registry.get("fitness", "encoder").cls()
        self.protocol = Protocol()
        self.robot = robot_cls(seed=seed)
        self.robot.connect()
        self.truth = robot_cls(dataclasses.replace(robot_cls.default_config(), noise=False), seed=0)
        self.truth.connect()

    def trial(self, policy: np.ndarray, index: int) -> float:
        table = self.gait.render(policy, self.protocol.steps)
        return self.fitness.score(self.robot.run_trial(table, self.protocol, index)).value

    def true_fitness(self, policy: np.ndarray) -> float:
        table = self.gait.render(policy, self.protocol.steps)
        return self.fitness.score(self.truth.run_trial(table, self.protocol, 0)).value


# ----------------------------------------------------------------------------- optimisers


class Ours:
    """A registered gaitlab optimiser."""

    def __init__(self, name: str, space, seed: int, overrides: dict | None = None):
        from gaitlab.registry import Registry

        cls = Registry.load().get("optimiser", name).cls
        config = dataclasses.replace(cls.default_config(), **overrides) if overrides else None
        self.opt = cls(space, config, seed=seed)

    def ask(self) -> np.ndarray:
        return self.opt.ask()

    def tell(self, policy: np.ndarray, value: float) -> None:
        self.opt.tell(policy, value)

    def recommend(self) -> np.ndarray:
        return self.opt.recommend().policy

    def best_observed(self) -> np.ndarray:
        return max(self.opt.history, key=lambda pv: pv[1])[0]


class Peer:
    """An Optuna sampler driven by ask/tell over d FloatDistribution(0, 1) parameters."""

    def __init__(self, name: str, space, seed: int):
        import optuna

        optuna.logging.set_verbosity(optuna.logging.ERROR)
        warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
        samplers = {"optuna-gp": optuna.samplers.GPSampler, "optuna-tpe": optuna.samplers.TPESampler,
                    "optuna-cmaes": optuna.samplers.CmaEsSampler}
        self.study = optuna.create_study(direction="maximize", sampler=samplers[name](seed=seed))
        self.dists = {f"x{i:02d}": optuna.distributions.FloatDistribution(0.0, 1.0)
                      for i in range(space.dimension)}
        self.trial = None

    def ask(self) -> np.ndarray:
        self.trial = self.study.ask(self.dists)
        return self._vector(self.trial.params)

    def tell(self, policy: np.ndarray, value: float) -> None:
        self.study.tell(self.trial, value)

    def recommend(self) -> np.ndarray:
        return self._vector(self.study.best_trial.params)

    best_observed = recommend

    def posterior_mean_recommend(self) -> np.ndarray | None:
        """GPSampler only: the trial with the best posterior mean of Optuna's own GP, refitted on
        every trial with GPSampler's priors -- the equivalent of ``bayes``'s recommendation, which
        Optuna does not offer its users (they get ``best_trial``)."""
        if not isinstance(self.study.sampler, __import__("optuna").samplers.GPSampler):
            return None
        import torch
        from optuna._gp import gp, prior

        trials = self.study.get_trials(deepcopy=False)
        x = np.array([self._vector(t.params) for t in trials])
        y = np.array([t.value for t in trials])
        with torch.device("cpu"):
            model = gp.fit_kernel_params(X=x, Y=(y - y.mean()) / max(y.std(), 1e-10),
                                         is_categorical=np.zeros(x.shape[1], dtype=bool),
                                         log_prior=prior.default_log_prior,
                                         minimum_noise=prior.DEFAULT_MINIMUM_NOISE_VAR,
                                         deterministic_objective=False)
            mean, _ = model.posterior(torch.from_numpy(x))
        return x[int(np.argmax(mean.detach().numpy()))]

    def _vector(self, params: dict) -> np.ndarray:
        return np.clip(np.array([params[k] for k in self.dists]), 0.0, 1.0)


def run(job: tuple[str, str, int, int, dict]) -> dict:
    """One optimiser, one gait, one seed: ``budget`` noisy trials, then the true score."""
    name, gait, seed, budget, overrides = job
    task = Task(gait, seed)
    opt = Peer(name, task.gait.space, seed) if name in PEERS else Ours(name, task.gait.space, seed, overrides)
    spent = 0.0
    for i in range(budget):
        start = time.perf_counter()
        policy = opt.ask()
        spent += time.perf_counter() - start
        value = task.trial(policy, i)
        start = time.perf_counter()
        opt.tell(policy, value)
        spent += time.perf_counter() - start
    out = {"optimiser": name, "gait": gait, "seed": seed, "budget": budget, "true": task.true_fitness(opt.recommend()),
           "lucky_true": task.true_fitness(opt.best_observed()), "overhead_s": spent}
    alternative = getattr(opt, "posterior_mean_recommend", lambda: None)()
    if alternative is not None:
        out["posterior_mean_true"] = task.true_fitness(alternative)
    return out


def ceiling(job: tuple[str, int, int]) -> dict:
    """Noise-free CMA-ES (pycma, restarting) for ``evals`` trials: what the task allows."""
    import cma

    gait, seed, evals = job
    task = Task(gait, 0)
    rng = np.random.default_rng(1000 + seed)
    best, best_x, used = -np.inf, None, 0
    while used < evals:
        es = cma.CMAEvolutionStrategy(rng.random(task.gait.dimension), 0.3,
                                      {"bounds": [0, 1], "seed": int(rng.integers(1, 2**31)), "verbose": -9,
                                       "verb_log": 0, "verb_disp": 0})
        while not es.stop() and used < evals:
            xs = es.ask()
            values = [task.true_fitness(np.clip(x, 0, 1)) for x in xs]
            used += len(xs)
            es.tell(xs, [-v for v in values])
            if max(values) > best:
                best, best_x = max(values), np.clip(xs[int(np.argmax(values))], 0, 1)
    return {"gait": gait, "seed": seed, "true": best, "policy": best_x.tolist(), "evals": used}


# ----------------------------------------------------------------------------- report


def _stats(values: list[float]) -> tuple[float, float, float]:
    q1, med, q3 = np.percentile(values, [25, 50, 75])
    return med, q1, q3


def table(results: list[dict], ceilings: dict[str, float], names: list[str], gaits: list[str]) -> str:
    head = "| optimiser | " + " | ".join(f"{g}: median [IQR] | {g}: % of ceiling" for g in gaits) + " |"
    lines = [head, "|---|" + "---:|---:|" * len(gaits)]
    best = {g: max(names, key=lambda n: _stats(_true(results, n, g))[0]) for g in gaits}
    for name in names:
        cells = []
        for g in gaits:
            med, q1, q3 = _stats(_true(results, name, g))
            mark = "**" if best[g] == name else ""
            cells.append(f"{mark}{med:.0f}{mark} [{q1:.0f}, {q3:.0f}] | {100 * med / ceilings[g]:.0f}% "
                         f"[{100 * q1 / ceilings[g]:.0f}, {100 * q3 / ceilings[g]:.0f}]")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("| ceiling | " + " | ".join(f"{ceilings[g]:.0f} | 100%" for g in gaits) + " |")
    return "\n".join(lines)


def luck_table(results: list[dict], names: list[str], gaits: list[str]) -> str:
    lines = ["| optimiser | " + " | ".join(f"{g}: recommended | {g}: luckiest trial" for g in gaits) + " |",
             "|---|" + "---:|---:|" * len(gaits)]
    for name in names:
        cells = []
        for g in gaits:
            rec = np.median(_true(results, name, g))
            lucky = np.median([r["lucky_true"] for r in results if r["optimiser"] == name and r["gait"] == g])
            cells.append(f"{rec:.0f} | {lucky:.0f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _true(results: list[dict], name: str, gait: str) -> list[float]:
    return [r["true"] for r in results if r["optimiser"] == name and r["gait"] == gait]


def _single_thread_worker() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        from threadpoolctl import threadpool_limits

        global _LIMITS
        _LIMITS = threadpool_limits(1)
    except ImportError:
        pass
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="4 seeds and a short ceiling run")
    parser.add_argument("--seeds", type=int, default=None, help="run seeds 0..N-1 (default 20, quick 4)")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--budget", type=int, default=100)
    parser.add_argument("--gaits", nargs="+", default=list(GAITS))
    parser.add_argument("--optimisers", nargs="+", default=list(OURS + PEERS))
    parser.add_argument("--ceiling-evals", type=int, default=None, help="noise-free CMA-ES trials per ceiling run")
    parser.add_argument("--ceiling-runs", type=int, default=4, help="noise-free CMA-ES ceiling runs per gait (0: none)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                        help="settings of gaitlab's optimisers for this run (e.g. polish=20), to compare variants")
    parser.add_argument("--json", default=None, help="write every run and ceiling here")
    parser.add_argument("--report", nargs="+", default=None, metavar="JSON",
                        help="run nothing: merge these --json files (a later run of the same optimiser, gait "
                             "and seed replaces an earlier one; ceilings are pooled) and print the tables")
    args = parser.parse_args()
    if args.report:
        merged: dict[tuple, dict] = {}
        tops: list[dict] = []
        for path in args.report:
            with open(path) as saved:
                data = json.load(saved)
            merged.update({(r["optimiser"], r["gait"], r["seed"]): r for r in data["runs"]})
            tops += data["ceilings"]
        results = list(merged.values())
        gaits = [g for g in GAITS if any(r["gait"] == g for r in results)]
        report(results, tops, gaits, f"merged from {', '.join(args.report)}")
        return
    seeds = range(args.first_seed, args.first_seed + (args.seeds or (4 if args.quick else 20)))
    evals = args.ceiling_evals or (300 if args.quick else 3000)
    slow_first = sorted(args.optimisers, key=lambda n: n != "optuna-gp")
    overrides = _settings(args.set)
    jobs = [(n, g, s, args.budget, overrides) for n in slow_first for g in args.gaits for s in seeds]
    ceiling_jobs = [(g, s, evals) for g in args.gaits for s in range(args.ceiling_runs)]
    start = time.time()
    with Pool(args.workers, initializer=_single_thread_worker) as pool:
        pending = pool.map_async(ceiling, ceiling_jobs)
        results = list(pool.imap_unordered(run, jobs))
        tops = pending.get()
    if args.json:
        with open(args.json, "w") as out:
            json.dump({"args": vars(args), "runs": results, "ceilings": tops}, out, indent=1)
    report(results, tops, args.gaits, f"{time.time() - start:.0f} s on {args.workers} workers")


def _settings(pairs: list[str]) -> dict:
    """``KEY=VALUE`` pairs -> a dict of settings, values read as YAML would (numbers, lists)."""
    import yaml

    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep:
            raise SystemExit(f"--set {pair!r}: give KEY=VALUE, e.g. --set polish=20")
        out[key] = yaml.safe_load(value)
    return out


def report(results: list[dict], tops: list[dict], gaits: list[str], note: str) -> None:
    """Print the tables of a set of runs and ceiling runs."""
    ceilings = {g: max([t["true"] for t in tops if t["gait"] == g] + _true_all(results, g)) for g in gaits}
    results = results + [dict(r, optimiser=f"{r['optimiser']} (posterior mean)", true=r["posterior_mean_true"])
                         for r in results if "posterior_mean_true" in r]
    present = {r["optimiser"] for r in results}
    names = [row for n in OURS + PEERS for row in (n, f"{n} (posterior mean)") if row in present]
    seeds = sorted({r["seed"] for r in results})
    budgets = sorted({r.get("budget", 100) for r in results})
    counts = {g: [t for t in tops if t["gait"] == g] for g in gaits}
    print(f"True fitness of the recommended policy after {'/'.join(map(str, budgets))} trials, {len(seeds)} seeds "
          f"({seeds[0]}..{seeds[-1]}); best median in bold; ceiling = best of "
          + ", ".join(f"{g}: {len(c)} x {max([t['evals'] for t in c] or [0])}" for g, c in counts.items())
          + f" noise-free CMA-ES trials (or of any run, if higher). {note}.\n")
    print(table(results, ceilings, names, gaits))
    print("\nMedian true fitness of the recommendation versus of the luckiest single trial:\n")
    print(luck_table(results, [n for n in names if "(" not in n], gaits))
    print("\nMean optimiser time per run (s): " + ", ".join(
        f"{n} {np.mean([r['overhead_s'] for r in results if r['optimiser'] == n]):.1f}"
        for n in names if "(" not in n))
    order = ("bayes", "hillclimb", "genetic")
    if all(n in present for n in order):
        medians = {g: [np.median(_true(results, n, g)) for n in order] for g in gaits}
        print("\nFor context, the seed report (section 9.1) ranked Bayesian > hill climbing > genetic on the real "
              "robot; here: " + "; ".join(
                  f"{g}: " + " > ".join(f"{n} {v:.0f}" for v, n in sorted(zip(m, order), reverse=True))
                  for g, m in medians.items()))


def _true_all(results: list[dict], gait: str) -> list[float]:
    return [r["true"] for r in results if r["gait"] == gait]


if __name__ == "__main__":
    main()
