"""Sample efficiency of gaitlab's optimisers and the peers a user would pick instead.

    python benchmarks/optimisers.py                  # 20 seeds, 100 trials, gaits interp4 and osc
    python benchmarks/optimisers.py --quick          # 4 seeds, small ceiling run: a smoke test
    python benchmarks/optimisers.py --json out.json  # also keep every run
    python benchmarks/optimisers.py --report a.json b.json   # merge saved runs, print the tables
    python benchmarks/optimisers.py --robot mujoco   # the same task and judge on the 3D simulator

Task: a built-in simulator (``--robot pymunk``, the default, or ``--robot mujoco``; default config
and noise), fitness ``encoder``, the default protocol, ``--budget`` trials per run. Every optimiser sees the same seeds: run seed
``s`` seeds the optimiser and the robot, so trial ``i`` of every optimiser meets the same noise.

Score of a run: the TRUE fitness of its recommended policy, so a lucky trial does not count:
its mean over ``--judge-repeats`` noisy trials in a fixed set of simulated worlds (the judge: the
simulator with its default noise, seeded with ``JUDGE_SEED``, which no run uses), the same worlds
for every policy. Not the noise-off simulator: the nominal world is one deterministic world whose
contacts make its fitness a rough function of the policy, with narrow spikes, and a long
noise-free search finds exactly those (``benchmarks/roughness.py``: the best ``interp4`` policy of
a noise-free CMA-ES run scores 5770 there but 4885 judged, and moving its angles by 0.2 degrees
takes its noise-off score as low as 5287, its judged score no lower than 4859). A real servo
takes whole degrees; what a user wants is the gait that walks well on average, which is
also what the noisy trials an optimiser sees measure. The noise-off value is kept in each run as
``noise_off`` and printed too. gaitlab's optimisers recommend through ``recommend()``; the Optuna
peers through ``study.best_trial`` (what their users get). GPSampler is also scored the way
``bayes`` recommends (the trial with the best posterior mean of its own GP), in the row
"optuna-gp (posterior mean)".

Ceiling: the best true fitness found by long runs, or by any benchmark run if one beat it; each
score is also a percentage of it. Three kinds of long run, ``--ceiling-runs`` of each, with noise
streams of their own: CMA-ES (pycma, restarting) for ``--ceiling-evals`` noisy trials, the judge
scoring its search distribution's mean every 200 trials; CMA-ES for as many noise-free trials,
the judge scoring the same checkpoints and the best policy it found; and ``bayes`` for a tenth as
many noisy trials, its recommendation judged every 100. The best judged policy of a long run is
picked among many judged ones, so the ceiling leans high: the targets are, if anything, harder.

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

# the judge's worlds (a noise stream no run or ceiling run draws from) and trials per judged policy:
# the same as gaitlab report's true fitness of a multirun job
from gaitlab.report import JUDGE_REPEATS, JUDGE_SEED

OURS = ("random", "hillclimb", "genetic", "bayes", "cmaes")
PEERS = ("optuna-gp", "optuna-tpe", "optuna-cmaes")
GAITS = ("interp4", "osc")
CEILING_SEED = 1_000_000         # long noisy ceiling runs draw their trials' noise from seeds above this
CHECKPOINT = 200                 # a long run's search distribution is judged every this many trials
CEILING_KINDS = ("noisy", "noise-free", "bayes")   # bayes runs a tenth of --ceiling-evals trials
_LIMITS = None


# ----------------------------------------------------------------------------- the task


class Task:
    """One gait on the simulator, through the pipeline a user's run goes through: the table rendered,
    rounded and limited to the robot's joint limits, played, scored, checked by the exploit detector
    and decided on by the default outcome rules (a suspect trial is told its penalty). The optimiser
    is told what a ``gaitlab`` run would tell it; the judge scores the table as played."""

    def __init__(self, gait: str, seed: int, repeats: int = JUDGE_REPEATS, robot: str = "pymunk"):
        from gaitlab.contracts import Protocol
        from gaitlab.registry import Registry
        from gaitlab.settings import RunConfig

        registry = Registry.load()
        if robot not in registry.names("robot"):
            raise SystemExit(f"robot {robot!r} is not installed ({'; '.join(registry.failures)})")
        robot_cls = registry.get("robot", robot).cls
        self.gait = registry.get("gait", gait).cls()
        self.fitness = registry.get("fitness", "encoder").cls()
        self.protocol = Protocol()
        self.settings = RunConfig(gait=None, optimiser=None, fitness=None, robot=None)
        self.robot = self._executor(robot_cls(seed=seed))
        self.nominal = self._executor(robot_cls(dataclasses.replace(robot_cls.default_config(), noise=False), seed=0))
        self.judge = self._executor(robot_cls(seed=JUDGE_SEED))
        self.repeats = repeats

    def _executor(self, robot):
        from gaitlab.trials import TrialExecutor

        robot.connect()
        names = {"gait": self.gait.name, "fitness": self.fitness.name, "robot": robot.name}
        return TrialExecutor(self.gait, self.fitness, robot, self.protocol, self.settings, names)

    def trial(self, policy: np.ndarray, index: int) -> float:
        """What a run tells the optimiser for this trial: the fitness, or the outcome rule's penalty."""
        from gaitlab.events import Kind
        from gaitlab.outcomes import decide

        measured = self.robot.attempt(Kind.TRIAL, index + 1, 1, policy).event
        told = decide(measured.outcome, measured.fitness, 0, self.settings.outcomes).told
        return told if told is not None else 0.0

    def true_fitness(self, policy: np.ndarray) -> float:
        """The policy's mean fitness over the judge's ``repeats`` worlds (the same for every policy)."""
        return float(np.mean([self._score(self.judge, policy, i) for i in range(self.repeats)]))

    def noise_off_fitness(self, policy: np.ndarray) -> float:
        """The policy's fitness in the one nominal world, the simulator with its noise off."""
        return self._score(self.nominal, policy, 0)

    def _score(self, executor, policy: np.ndarray, index: int) -> float:
        from gaitlab.events import Kind

        return executor.attempt(Kind.PLAY, index + 1, 1, policy).event.fitness


def _importable(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def versions() -> str:
    """gaitlab's and the peers' versions, for the record of a benchmark."""
    from importlib import metadata

    found = []
    for name in ("gaitlab", "optuna", "cmaes", "torch", "cma", "scikit-learn", "pymunk", "mujoco"):
        try:
            found.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            found.append(f"{name} (not installed)")
    return ", ".join(found)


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


def run(job: tuple[str, str, int, int, dict, int, int, str]) -> dict:
    """One optimiser, one gait, one seed: ``budget`` noisy trials, then the true score."""
    name, gait, seed, budget, overrides, repeats, evaluated, robot = job
    task = Task(gait, seed, repeats, robot)
    opt = Peer(name, task.gait.space, seed) if name in PEERS else Ours(name, task.gait.space, seed, overrides)
    spent, trials = 0.0, []
    for i in range(budget):
        start = time.perf_counter()
        policy = opt.ask()
        spent += time.perf_counter() - start
        value = task.trial(policy, i)
        trials.append((value, policy))
        start = time.perf_counter()
        opt.tell(policy, value)
        spent += time.perf_counter() - start
    recommended = opt.recommend()
    out = {"optimiser": name, "gait": gait, "seed": seed, "budget": budget, "true": task.true_fitness(recommended),
           "noise_off": task.noise_off_fitness(recommended), "lucky_true": task.true_fitness(opt.best_observed()),
           "overhead_s": spent}
    if evaluated:   # how good a pick could be: the best judged of the run's luckiest trials
        luckiest = sorted(trials, key=lambda vp: -vp[0])[:evaluated]
        out["best_evaluated_true"] = max([task.true_fitness(p) for _, p in luckiest] + [out["true"]])
    alternative = getattr(opt, "posterior_mean_recommend", lambda: None)()
    if alternative is not None:
        out["posterior_mean_true"] = task.true_fitness(alternative)
    return out


def _long_bayes(task: Task, gait: str, seed: int, budget: int) -> dict:
    """``bayes`` itself for ``budget`` noisy trials, its recommendation judged every 100."""
    opt = Ours("bayes", task.gait.space, seed)
    judged = []
    for i in range(budget):
        policy = opt.ask()
        opt.tell(policy, task.trial(policy, i))
        if (i + 1) % 100 == 0 or i + 1 == budget:
            recommended = opt.recommend()
            judged.append((task.true_fitness(recommended), recommended))
    true, policy = max(judged, key=lambda tp: tp[0])
    return {"gait": gait, "kind": "bayes", "seed": seed, "true": true, "policy": policy.tolist(), "evals": budget,
            "noise_off": task.noise_off_fitness(policy)}


def ceiling(job: tuple[str, str, int, int, int, str]) -> dict:
    """A long CMA-ES run (pycma, restarting) of ``evals`` trials, noisy or noise-free: what the task
    allows. The judge scores the search distribution's mean every ``CHECKPOINT`` trials (and, noise-free,
    the best policy found); the best judged policy is the run's ceiling."""
    import cma

    gait, kind, seed, evals, repeats, robot = job
    task = Task(gait, CEILING_SEED + seed, repeats, robot)
    if kind == "bayes":
        return _long_bayes(task, gait, seed, evals // 10)
    measure = task.trial if kind == "noisy" else lambda x, _index: task.noise_off_fitness(x)
    rng = np.random.default_rng(1000 + seed)
    judged: list[tuple[float, np.ndarray]] = []
    best_free, best_free_x, used, due = -np.inf, None, 0, CHECKPOINT
    while used < evals:
        es = cma.CMAEvolutionStrategy(rng.random(task.gait.dimension), 0.3,
                                      {"bounds": [0, 1], "seed": int(rng.integers(1, 2**31)), "verbose": -9,
                                       "verb_log": 0, "verb_disp": 0})
        while not es.stop() and used < evals:
            xs = [np.clip(x, 0, 1) for x in es.ask()]
            values = [measure(x, used + i) for i, x in enumerate(xs)]
            used += len(xs)
            es.tell(xs, [-v for v in values])
            if max(values) > best_free:
                best_free, best_free_x = max(values), xs[int(np.argmax(values))]
            if used >= due:
                due += CHECKPOINT
                mean = np.clip(es.result.xfavorite, 0, 1)
                judged.append((task.true_fitness(mean), mean))
    out = {"gait": gait, "kind": kind, "seed": seed, "evals": used}
    if kind == "noise-free":   # the best noise-off policy too, to show what a noise-free search finds
        judged.append((task.true_fitness(best_free_x), best_free_x))
        out.update(best_noise_off=best_free, best_noise_off_policy=best_free_x.tolist())
    true, policy = max(judged, key=lambda tp: tp[0])
    return dict(out, true=true, policy=policy.tolist(), noise_off=task.noise_off_fitness(policy))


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
    best = _evaluated(results)
    extra = " | {g}: best evaluated" if best else ""
    lines = ["| optimiser | " + " | ".join(f"{g}: recommended | {g}: luckiest trial" + extra.format(g=g)
                                           for g in gaits) + " |",
             "|---|" + ("---:|---:|---:|" if best else "---:|---:|") * len(gaits)]
    for name in names:
        cells = []
        for g in gaits:
            mine = [r for r in results if r["optimiser"] == name and r["gait"] == g]
            cell = f"{np.median([r['true'] for r in mine]):.0f} | {np.median([r['lucky_true'] for r in mine]):.0f}"
            if best:
                found = [r["best_evaluated_true"] for r in mine if "best_evaluated_true" in r]
                cell += f" | {np.median(found):.0f}" if found else " | -"
            cells.append(cell)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _kinds(tops: list[dict]) -> str:
    """'3 noisy, 3 noise-free CMA-ES x 4004 trials, 3 bayes x 400' for one gait's long runs."""
    if not tops:
        return "none"
    parts = []
    for kind in CEILING_KINDS:
        mine = [t for t in tops if t.get("kind", "noise-free") == kind]
        if mine:
            what = "bayes" if kind == "bayes" else f"{kind} CMA-ES"
            parts.append(f"{len(mine)} {what} x {max(t['evals'] for t in mine)} trials")
    return ", ".join(parts)


def _evaluated(results: list[dict]) -> bool:
    return any("best_evaluated_true" in r for r in results)


def noise_off_table(results: list[dict], names: list[str], gaits: list[str]) -> str:
    lines = ["| optimiser | " + " | ".join(f"{g}: noise-off" for g in gaits) + " |", "|---|" + "---:|" * len(gaits)]
    for name in names:
        cells = [f"{np.median([r['noise_off'] for r in results if r['optimiser'] == name and r['gait'] == g]):.0f}"
                 for g in gaits]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _ceiling_noise_off(tops: list[dict], results: list[dict], value: float, gait: str) -> str:
    found = [t for t in tops + results if t["gait"] == gait and t["true"] == value and "noise_off" in t]
    return f"{found[0]['noise_off']:.0f}" if found else "not recorded"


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
    parser.add_argument("--robot", default="pymunk", choices=("pymunk", "mujoco"),
                        help="the simulator of the task and of its judge")
    parser.add_argument("--optimisers", nargs="+", default=list(OURS + PEERS), choices=OURS + PEERS)
    parser.add_argument("--ceiling-evals", type=int, default=None, help="CMA-ES trials per ceiling run")
    parser.add_argument("--ceiling-runs", type=int, default=3,
                        help="long runs per gait of each kind: noisy CMA-ES, noise-free CMA-ES, bayes (0: none)")
    parser.add_argument("--evaluated", type=int, default=0, metavar="N",
                        help="also judge each run's N luckiest trials: the best pick its trials allowed")
    parser.add_argument("--judge-repeats", type=int, default=JUDGE_REPEATS,
                        help="noisy trials in the judge's worlds that make one true score")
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
        measures = {}
        for path in args.report:
            with open(path) as saved:
                data = json.load(saved)
            measures[path] = _measure(data["args"].get("judge_repeats"), data["args"].get("robot", "pymunk"))
            merged.update({(r["optimiser"], r["gait"], r["seed"]): r for r in data["runs"]})
            tops += data["ceilings"]
        if len(set(measures.values())) > 1:
            raise SystemExit("--report: these files score runs differently ("
                             + "; ".join(f"{p}: {m}" for p, m in measures.items())
                             + "); merge only files made with the same --judge-repeats and --robot")
        results = list(merged.values())
        gaits = [g for g in GAITS if any(r["gait"] == g for r in results)]
        report(results, tops, gaits, next(iter(measures.values())), f"merged from {', '.join(args.report)}")
        return
    seeds = range(args.first_seed, args.first_seed + (args.seeds or (4 if args.quick else 20)))
    evals = args.ceiling_evals or (300 if args.quick else 4000)
    if any(n in PEERS for n in args.optimisers) and not _importable("optuna"):
        print("the Optuna peers need the bench extra (pip install '.[bench]'); running gaitlab's optimisers only\n")
        args.optimisers = [n for n in args.optimisers if n not in PEERS]
    slow_first = sorted(args.optimisers, key=lambda n: n != "optuna-gp")
    overrides = _settings(args.set)
    jobs = [(n, g, s, args.budget, overrides, args.judge_repeats, args.evaluated, args.robot) for n in slow_first
            for g in args.gaits for s in seeds]
    ceiling_jobs = [(g, kind, s, evals, args.judge_repeats, args.robot) for g in args.gaits for kind in CEILING_KINDS
                    for s in range(args.ceiling_runs)]
    start = time.time()
    with Pool(args.workers, initializer=_single_thread_worker) as pool:
        pending = pool.map_async(ceiling, ceiling_jobs)
        results = list(pool.imap_unordered(run, jobs))
        tops = pending.get()
    if args.json:
        with open(args.json, "w") as out:
            json.dump({"args": vars(args), "runs": results, "ceilings": tops}, out, indent=1)
    report(results, tops, args.gaits, _measure(args.judge_repeats, args.robot),
           f"{time.time() - start:.0f} s on {args.workers} workers")


def _measure(repeats: int | None, robot: str = "pymunk") -> str:
    """How a file's runs were scored (files from before the judge have no ``judge_repeats``)."""
    if repeats is None:
        return f"the noise-off simulator robot={robot} (one nominal world)"
    return f"the mean of {repeats} noisy trials in robot={robot}'s judge worlds (seed {JUDGE_SEED})"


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


def report(results: list[dict], tops: list[dict], gaits: list[str], measure: str, note: str) -> None:
    """Print the tables of a set of runs and ceiling runs."""
    ceilings = {g: max([t["true"] for t in tops if t["gait"] == g] + _true_all(results, g)) for g in gaits}
    results = results + [dict(r, optimiser=f"{r['optimiser']} (posterior mean)", true=r["posterior_mean_true"])
                         for r in results if "posterior_mean_true" in r]
    present = {r["optimiser"] for r in results}
    names = [row for n in OURS + PEERS for row in (n, f"{n} (posterior mean)") if row in present]
    seeds = sorted({r["seed"] for r in results})
    budgets = sorted({r.get("budget", 100) for r in results})
    counts = {g: [t for t in tops if t["gait"] == g] for g in gaits}
    print(f"True fitness (scored as {measure}) of the recommended policy after {'/'.join(map(str, budgets))} "
          f"trials, {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}); best median in bold; ceiling = best judged "
          f"policy of the long runs ({'; '.join(f'{g}: {_kinds(c)}' for g, c in counts.items())}) "
          f"or of any run, if higher. {note}.\n")
    print(f"Versions: {versions()}.\n")
    print(table(results, ceilings, names, gaits))
    print("\nMedian true fitness of the recommendation versus of the luckiest single trial"
          + (" and of the best of a run's luckiest trials (--evaluated)" if _evaluated(results) else "") + ":\n")
    print(luck_table(results, [n for n in names if "(" not in n], gaits))
    if all("noise_off" in r for r in results if "(" not in r["optimiser"]):
        print("\nMedian noise-off fitness of the same recommendations (one nominal world; the ceiling's policy: "
              + ", ".join(f"{g} {_ceiling_noise_off(tops, results, ceilings[g], g)}" for g in gaits) + "):\n")
        print(noise_off_table(results, [n for n in names if "(" not in n], gaits))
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
