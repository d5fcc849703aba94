"""Adaptation to worlds a map was not built in: ``ite``, ``bayes`` with a prior, ``bayes`` from scratch.

    python benchmarks/adaptation.py                       # 10 seeds, every world, the targets checked
    python benchmarks/adaptation.py --quick               # 2 seeds, short ceilings: a smoke test
    python benchmarks/adaptation.py --only bayes --quick  # the bayes rows alone
    python benchmarks/adaptation.py --work DIR --json out.json --figure docs/adaptation.png
    python benchmarks/adaptation.py --report out.json     # the table again from saved results

Everything runs through the ``gaitlab`` command a user types, one worker, sweeping the seeds:

* per engine (pymunk, mujoco), in its default world: a map, ``gaitlab repertoire gait=G robot=E
  repertoire.evaluations=N repertoire.worlds=K``, and a prior run, ``gaitlab optimiser=bayes
  budget=P`` (both with seeds of their own, never a benchmark seed);
* per target world and method, ``gaitlab -m seed=0,...,S-1 ...``: ``optimiser=ite
  optimiser.repertoire=MAP budget=30``, with the paper's stopping rule and without it
  (``optimiser.stop_fraction=0``: every trial of the budget); ``optimiser=bayes prior=PRIOR
  budget=30``; ``optimiser=bayes budget=100`` from scratch;
* per target world, the ceiling: long runs in it (``--ceiling-bayes`` trials of ``bayes`` and
  ``--ceiling-cmaes`` of ``cmaes``, ``--ceiling-runs`` of each, seeds from 1 000 000), their
  recommendation judged every ``CEILING_EVERY`` trials and their best told trials judged too; any
  benchmark run that beats them raises the ceiling, as in benchmarks/optimisers.py.

Judged fitness (as benchmarks/optimisers.py judges): the recommendation a run would make after k
trials (its record's trials told again to a fresh optimiser of its recorded config, seed and
priors, then ``recommend()``) scored by its mean over ``--judge-repeats`` noisy trials in fixed
judge worlds: the target world's robot seeded with ``JUDGE_SEED``, which no run uses. A run that
stopped early (``ite``'s stopping rule) counts its last recommendation for every later k.

Per world also the best gait the map holds there (every elite screened over 2 judge trials, the
ten best judged in full): the most ``ite`` can find in it, whatever its model does, which tells a
map too poor for the world from an M-BOA that does not find the map's best.

Targets (issue: a good gait in 15 trials): ``ite`` reaches 90% of the world's ceiling in median within
15 trials, and ``ite`` at 15 beats ``bayes`` from scratch at 100, in every world. ``optimiser=ite``
and ``gaitlab repertoire`` come from their own package; without them the ite rows are skipped and
say so. Nothing here was tuned on the benchmark's seeds.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from gaitlab.report import JUDGE_REPEATS, JUDGE_SEED

GAIT = "interp4"
CHECKPOINTS = (5, 10, 15, 30)
SCRATCH_LONG = 100
PRIOR_SEED = 7_000             # the prior run in the map's world
MAP_SEED = 7_001               # the map
CEILING_SEED = 1_000_000       # long runs in each target world
CEILING_EVERY = 25             # a long run's recommendation is judged every this many trials
METHODS = ("ite", "ite, no early stop", "bayes+prior", "bayes")


@dataclass(frozen=True)
class World:
    """A target world: its engine, its settings, and the engine whose default world built the map."""

    name: str
    engine: str
    overrides: tuple[str, ...]
    source: str


WORLDS = (
    World("weak servo (left.2 at 30%)", "mujoco", ("robot.weak_joints=[left.2]",), "mujoco"),
    World("seized joint (right.1)", "mujoco", ("robot.seized_joints=[right.1]",), "mujoco"),
    World("missing lower leg (left)", "mujoco", ("robot.missing_tibia=[left]",), "mujoco"),
    World("grass", "mujoco", ("robot.ground=grass",), "mujoco"),
    World("slope (10 deg uphill)", "mujoco", ("robot.ground=slope",), "mujoco"),
    World("payload 1 kg", "mujoco", ("robot.payload_kg=1.0",), "mujoco"),
    World("locked joint 2 (pymunk)", "pymunk", ("robot.locked_joints=[2]",), "pymunk"),
    World("grass (pymunk)", "pymunk", ("robot.ground=grass",), "pymunk"),
    World("mujoco, map on pymunk", "mujoco", (), "pymunk"),
    World("pymunk, map on mujoco", "pymunk", (), "mujoco"),
)


@dataclass
class Sizes:
    """How much each part runs: the full benchmark or ``--quick``."""

    seeds: int = 10
    judge_repeats: int = JUDGE_REPEATS
    prior_budget: int = 100
    map_evaluations: int = 20_000
    map_worlds: int = 3
    ceiling_runs: int = 2
    ceiling_bayes: int = 200
    ceiling_cmaes: int = 1000
    map_settings: tuple[str, ...] = ()   # more repertoire.* settings of the maps, e.g. repertoire.descriptors=feet

    @classmethod
    def quick(cls) -> Sizes:
        return cls(seeds=2, judge_repeats=8, prior_budget=30, map_evaluations=2000, map_worlds=2, ceiling_runs=1,
                   ceiling_bayes=40, ceiling_cmaes=60)


@dataclass
class WorldResult:
    """Judged fitness per method and checkpoint (one value per seed), and the ceiling with its origin."""

    world: str
    ceiling: float = float("nan")
    ceiling_from: str = ""
    judged: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    map_holds: float = float("nan")   # the best gait the map holds in this world: the most ite can find


# ----------------------------------------------------------------------------- the gaitlab command


def gaitlab(*args: str) -> None:
    """Run ``gaitlab ARGS`` as a user would; a failure ends the benchmark with its message."""
    command = [sys.executable, "-m", "gaitlab", *args]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise SystemExit(f"`gaitlab {' '.join(args)}` failed ({done.returncode}): {tail}")


def sweep(folder: Path, seeds: list[int], *args: str) -> list[Path]:
    """One job per seed in ``folder`` (kept when a previous call finished them all): their records."""
    records = [folder / str(i) / "trials.mcap" for i in range(len(seeds))]
    if not all(_complete(r) for r in records):
        shutil.rmtree(folder, ignore_errors=True)
        gaitlab("-m", f"gait={GAIT}", *args, "seed=" + ",".join(map(str, seeds)), "live=false",
                f"hydra.sweep.dir={folder}")
    return records


def single(folder: Path, *args: str) -> Path:
    """One run in ``folder`` (kept when a previous call finished it): its folder."""
    if not _complete(folder / "trials.mcap"):
        shutil.rmtree(folder, ignore_errors=True)
        gaitlab(f"gait={GAIT}", *args, "live=false", f"hydra.run.dir={folder}")
    return folder


def build_map(folder: Path, engine: str, sizes: Sizes) -> Path:
    """``gaitlab repertoire`` in the engine's default world: the folder holding repertoire.mcap."""
    if not (folder / "repertoire.mcap").is_file():
        shutil.rmtree(folder, ignore_errors=True)
        gaitlab("repertoire", f"gait={GAIT}", f"robot={engine}", f"repertoire.evaluations={sizes.map_evaluations}",
                f"repertoire.worlds={sizes.map_worlds}", *sizes.map_settings, f"seed={MAP_SEED}",
                f"hydra.run.dir={folder}")
    if not (folder / "repertoire.mcap").is_file():
        raise SystemExit(f"`gaitlab repertoire` wrote no {folder / 'repertoire.mcap'}; the ite rows need a map there")
    return folder


def _complete(record: Path) -> bool:
    from gaitlab.recording import read_record

    return record.is_file() and read_record(record).recommendation is not None


# ----------------------------------------------------------------------------- judging


class Judge:
    """A world's fixed judge worlds: a policy's mean told value over ``repeats`` noisy trials there.

    Each judge trial scores what a run would tell for it (the outcome rules: a toppled or suspect
    trial counts its penalty), not the raw encoder fitness: in 3D a gait that turns round and rolls
    down the slope, or spins a lifted wheel, counts tens of metres of encoder travel, and the raw
    fitness would make that the world's ceiling."""

    def __init__(self, plan, repeats: int):
        from gaitlab.runner import Plugins
        from gaitlab.trials import TrialExecutor

        plugins = Plugins(plan)
        choice = plan.choices["robot"]
        robot = choice.info.cls(choice.config, JUDGE_SEED)
        robot.connect()
        self.executor = TrialExecutor(plugins.gait, plugins.fitness, robot, plan.protocol, plan.settings,
                                      plugins.names)
        self.repeats = repeats
        self._cache: dict[bytes, float] = {}

    def __call__(self, policy: np.ndarray) -> float:
        from gaitlab.events import Kind

        key = np.asarray(policy, dtype=float).tobytes()
        if key not in self._cache:
            self._cache[key] = float(np.mean(self.told_values(policy)))
        return self._cache[key]

    def told_values(self, policy: np.ndarray) -> list[float]:
        """What a run would tell for each of the ``repeats`` judge trials of ``policy``."""
        from gaitlab.events import Kind

        return [self._told(self.executor.attempt(Kind.PLAY, i + 1, 1, policy).event) for i in range(self.repeats)]

    def _told(self, event) -> float:
        from gaitlab.outcomes import decide

        final = decide(event.outcome, event.fitness, 1_000_000, self.executor.settings.outcomes)  # no retries left
        return final.told if final.told is not None else 0.0


def recommendations(record: Path, checkpoints: tuple[int, ...], registry) -> dict[int, np.ndarray]:
    """What the run would recommend after each number of trials: its trials told again, in order,
    to a fresh optimiser of its recorded config, seed and priors (each ask checked)."""
    from gaitlab.resume import load_run
    from gaitlab.runner import Run

    read, plan = load_run(record, registry)
    trials = read.trials
    with tempfile.TemporaryDirectory() as scratch:
        run = Run(plan, Path(scratch))
        picks, told = {}, 0
        for k in sorted(checkpoints):
            upto = min(k, len(trials))
            run.catch_up(trials[told:upto])
            told = upto
            picks[k] = run.optimiser.recommend().policy.copy()
    return picks


def judge_runs(records: list[Path], checkpoints: tuple[int, ...], judge: Judge, registry) -> dict[str, list[float]]:
    """Judged fitness per checkpoint, one value per run."""
    judged: dict[str, list[float]] = {str(k): [] for k in checkpoints}
    for record in records:
        for k, policy in recommendations(record, checkpoints, registry).items():
            judged[str(k)].append(judge(policy))
    return judged


def best_held(policies: np.ndarray, screen: Judge, judge: Judge, top: int = 10) -> float:
    """The best gait among ``policies`` in the judges' world: every one screened by ``screen``
    (few trials), the ``top`` best of those judged by ``judge``, the best of that."""
    screened = np.array([screen(p) for p in policies])
    return max(judge(policies[i]) for i in np.argsort(-screened)[:top])


def ceiling_of(records: list[Path], judge: Judge, registry, best_told: int = 5) -> float:
    """The best judged policy of the long runs: recommendations every CEILING_EVERY trials, and
    each run's best told trials."""
    from gaitlab.recording import read_record

    values = []
    for record in records:
        trials = read_record(record).trials
        marks = tuple(range(CEILING_EVERY, len(trials) + 1, CEILING_EVERY)) or (len(trials),)
        values += [judge(p) for p in recommendations(record, marks, registry).values()]
        ok = sorted((t.event for t in trials if t.event.told is not None), key=lambda e: -e.told)[:best_told]
        values += [judge(np.asarray(e.policy)) for e in ok]
    return max(values)


# ----------------------------------------------------------------------------- the benchmark


def world_folder(work: Path, world: World) -> Path:
    return work / "".join(c if c.isalnum() else "-" for c in world.name).strip("-")


def measure_world(world: World, work: Path, sizes: Sizes, methods: list[str], sources: dict[str, dict[str, Path]],
                  registry, say) -> WorldResult:
    """Every method's sweep in one target world, judged, and the world's ceiling."""
    folder = world_folder(work, world)
    robot = (f"robot={world.engine}", *world.overrides)
    seeds = list(range(sizes.seeds))
    result = WorldResult(world.name)
    runs: dict[str, list[Path]] = {}
    for method in methods:
        say(f"{world.name}: {method}, {sizes.seeds} seeds")
        if method.startswith("ite"):
            if "ite" not in sources[world.source]:
                result.skipped[method] = sources[world.source].get("ite-missing", "no map")
                continue
            go_on = ("optimiser.stop_fraction=0",) if method != "ite" else ()   # every trial of the budget
            runs[method] = sweep(folder / ("ite" if method == "ite" else "ite-all"), seeds, *robot, "optimiser=ite",
                                 f"optimiser.repertoire={sources[world.source]['ite']}", *go_on,
                                 f"budget={max(CHECKPOINTS)}")
        elif method == "bayes+prior":
            runs[method] = sweep(folder / "bayes-prior", seeds, *robot, "optimiser=bayes",
                                 f"prior={sources[world.source]['prior']}", f"budget={max(CHECKPOINTS)}")
        else:
            runs[method] = sweep(folder / "bayes", seeds, *robot, "optimiser=bayes", f"budget={SCRATCH_LONG}")
    from gaitlab.resume import load_run

    any_run = next(iter(runs.values()))[0]
    plan = load_run(any_run, registry)[1]
    judge = Judge(plan, sizes.judge_repeats)
    if "ite" in runs:
        from gaitlab.repertoire import load

        say(f"{world.name}: the best gait the map holds here")
        result.map_holds = best_held(load(sources[world.source]["ite"]).policies, Judge(plan, 2), judge)
    for method, records in runs.items():
        marks = CHECKPOINTS + ((SCRATCH_LONG,) if method == "bayes" else ())
        result.judged[method] = judge_runs(records, marks, judge, registry)
    say(f"{world.name}: ceiling runs")
    long_runs = []
    for optimiser, budget in (("bayes", sizes.ceiling_bayes), ("cmaes", sizes.ceiling_cmaes)):
        long_runs += sweep(folder / f"ceiling-{optimiser}", [CEILING_SEED + i for i in range(sizes.ceiling_runs)],
                           *robot, f"optimiser={optimiser}", f"budget={budget}")
    result.ceiling = ceiling_of(long_runs, judge, registry)
    result.ceiling_from = "long runs"
    best_run = max((v for per_k in result.judged.values() for vs in per_k.values() for v in vs), default=-np.inf)
    if best_run > result.ceiling:
        result.ceiling, result.ceiling_from = best_run, "a benchmark run (beat the long runs)"
    return with_the_maps_best(result)


def with_the_maps_best(result: WorldResult) -> WorldResult:
    """The ceiling raised to the best gait the map holds in the world, where that is better: the
    ceiling is the best gait known there."""
    if math.isfinite(result.map_holds) and result.map_holds > result.ceiling:
        result.ceiling, result.ceiling_from = result.map_holds, "the map's best gait here"
    return result


def prepare_sources(work: Path, sizes: Sizes, engines: set[str], want_ite: bool, registry, say) -> dict:
    """Per engine: the prior run and (when ite is installed) the map, in its default world."""
    have_ite = "ite" in registry.names("optimiser")
    sources: dict[str, dict[str, Path | str]] = {}
    for engine in sorted(engines):
        say(f"{engine}: prior run ({sizes.prior_budget} trials of bayes)")
        sources[engine] = {"prior": single(work / f"prior-{engine}", f"robot={engine}", "optimiser=bayes",
                                           f"budget={sizes.prior_budget}", f"seed={PRIOR_SEED}")}
        if want_ite and have_ite:
            say(f"{engine}: map ({sizes.map_evaluations} evaluations x {sizes.map_worlds} worlds)")
            sources[engine]["ite"] = build_map(work / f"map-{engine}", engine, sizes)
        elif want_ite:
            sources[engine]["ite-missing"] = ("optimiser=ite is not installed (it comes with `gaitlab repertoire`); "
                                              "the ite rows are skipped")
    return sources


# ----------------------------------------------------------------------------- the table and the figure


def _median(values: list[float]) -> float:
    return float(np.median(values)) if values else float("nan")


def table(results: list[WorldResult], sizes: dict) -> str:
    marks = [*CHECKPOINTS, SCRATCH_LONG]
    head = ("| world | ceiling | method | " + " | ".join(f"@{k}" for k in marks) + " |\n|---|---:|---|"
            + "---:|" * len(marks))
    lines = [head]
    for r in results:
        ceiling = f"{r.ceiling:.0f}" + {"long runs": "", "the map's best gait here": " (map)"}.get(r.ceiling_from, " (run)")
        for method in METHODS:
            if method in r.skipped:
                lines.append(f"| {r.world} | {ceiling} | {method} | skipped: {r.skipped[method]} |"
                             + " |" * (len(marks) - 1))
                continue
            if method not in r.judged:
                continue
            cells = []
            for k in marks:
                values = r.judged[method].get(str(k))
                med = _median(values) if values else float("nan")
                cells.append("" if values is None else f"{med:.0f} ({_percent(med, r.ceiling)})")
            lines.append(f"| {r.world} | {ceiling} | {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _percent(value: float, ceiling: float) -> str:
    """``value`` as a share of the world's ceiling; none where no gait beat 0 there."""
    return f"{100 * value / ceiling:.0f}%" if ceiling > 0 else "n/a"


def targets(results: list[WorldResult]) -> str:
    lines = ["| world | ite @15 / ceiling (target >= 90%) | ite @15 vs bayes @100 (target: beats) | the map's best gait "
             "here / ceiling | met |", "|---|---:|---:|---:|---|"]
    for r in results:
        if "ite" not in r.judged:
            lines.append(f"| {r.world} | n/a | n/a | n/a | not measured: {r.skipped.get('ite', 'no ite rows')} |")
            continue
        if r.ceiling <= 0:
            lines.append(f"| {r.world} | n/a | n/a | n/a | no: no run found a gait worth more than 0 here (ceiling "
                         f"{r.ceiling:.0f}), so no share of it can be judged |")
            continue
        share = _median(r.judged["ite"]["15"]) / r.ceiling
        ite = _median(r.judged["ite"]["15"])
        scratch = _median(r.judged["bayes"][str(SCRATCH_LONG)]) if "bayes" in r.judged else math.nan
        met = share >= 0.9 and ite > scratch
        why = [] if met else ([f"{100 * (0.9 - share):.0f} points short of 90%"] if share < 0.9 else []) + \
            ([f"{scratch - ite:.0f} below bayes @100"] if ite <= scratch else []) + \
            (["bayes @100 not measured"] if math.isnan(scratch) else [])
        holds = _percent(r.map_holds, r.ceiling) if math.isfinite(r.map_holds) else "-"
        lines.append(f"| {r.world} | {100 * share:.0f}% | {ite:.0f} vs {scratch:.0f} | {holds} | "
                     f"{'yes' if met else 'no: ' + '; '.join(why)} |")
    return "\n".join(lines)


def figure(results: list[WorldResult], path: Path) -> None:
    """Median judged fitness (share of the world's ceiling) against trials, a panel per world."""
    from gaitlab.figures import pyplot, save

    plt = pyplot()
    cols = 5
    rows = (len(results) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.8 * rows), squeeze=False, sharey=True)
    for ax, r in zip(axes.flat, results):
        if r.ceiling <= 0:   # no gait beat 0 here: no share to draw
            ax.text(0.5, 0.5, "no gait beat 0", ha="center", va="center", transform=ax.transAxes)
            ax.set_title(r.world, fontsize=9)
            continue
        for method, per_k in r.judged.items():
            ks = sorted(int(k) for k in per_k)
            shares = [100 * _median(per_k[str(k)]) / r.ceiling if r.ceiling > 0 else math.nan for k in ks]
            ax.plot(ks, shares, marker="o", label=method)
        ax.axhline(90, color="grey", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_title(r.world, fontsize=9)
        ax.set_xlabel("trials")
    for ax in axes[:, 0]:
        ax.set_ylabel("judged, % of ceiling")
    for ax in list(axes.flat)[len(results):]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=8)
    save(fig, path)


# ----------------------------------------------------------------------------- main


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 seeds, short ceilings, 8 judge repeats")
    parser.add_argument("--only", choices=("ite", "bayes"), help="only the ite rows, or only the two bayes rows")
    parser.add_argument("--seeds", type=int, help="seeds per world and method (default: 10, 2 with --quick)")
    parser.add_argument("--map-evaluations", type=int, help="the maps' evaluations (default: 20000, 2000 with --quick)")
    parser.add_argument("--map-worlds", type=int, help="the maps' worlds (default: 3, 2 with --quick)")
    parser.add_argument("--map", action="append", default=[], metavar="repertoire.KEY=VALUE",
                        help="a setting of the maps (repeatable), e.g. --map repertoire.descriptors=feet")
    parser.add_argument("--worlds", default="", help="comma-separated substrings of the world names to run")
    parser.add_argument("--work", type=Path, help="folder for the maps and runs (kept; finished runs are reused)")
    parser.add_argument("--json", type=Path, help="save the results")
    parser.add_argument("--figure", type=Path, help="save the figure (PNG)")
    parser.add_argument("--report", type=Path, help="print the tables of saved results and exit")
    args = parser.parse_args()
    if args.report:
        saved = json.loads(args.report.read_text())
        results = [with_the_maps_best(WorldResult(**r)) for r in saved["results"]]
        return _print(results, saved["sizes"], args.figure)
    os.environ.setdefault("OMP_NUM_THREADS", "1")   # one worker: leave the other core to others
    from gaitlab.registry import Registry

    registry = Registry.load()
    sizes = Sizes.quick() if args.quick else Sizes()
    sizes = dataclasses.replace(sizes, map_settings=tuple(args.map), seeds=args.seeds or sizes.seeds,
                                map_evaluations=args.map_evaluations or sizes.map_evaluations,
                                map_worlds=args.map_worlds or sizes.map_worlds)
    methods = [m for m in METHODS if not args.only or m.startswith("ite") == (args.only == "ite")]
    worlds = [w for w in WORLDS if not args.worlds or any(s in w.name for s in args.worlds.split(","))]
    missing = {w.engine for w in worlds} | {w.source for w in worlds}
    missing -= set(registry.names("robot"))
    if missing:
        print(f"skipped: the worlds on {', '.join(sorted(missing))} (robot not installed)", file=sys.stderr)
        worlds = [w for w in worlds if w.engine not in missing and w.source not in missing]
    work = args.work or Path(tempfile.mkdtemp(prefix="gaitlab-adaptation-"))
    work.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    say = lambda text: print(f"[{time.monotonic() - started:7.0f} s] {text}", file=sys.stderr, flush=True)
    sources = prepare_sources(work, sizes, {w.source for w in worlds}, any(m.startswith("ite") for m in methods),
                              registry, say)
    results: list[WorldResult] = []
    for world in worlds:   # saved after each world, so a long benchmark cut short keeps what it measured
        results.append(measure_world(world, work, sizes, methods, sources, registry, say))
        out = {"sizes": asdict(sizes), "results": [asdict(r) for r in results],
               "seconds": time.monotonic() - started, "work": str(work)}
        if args.json:
            args.json.write_text(json.dumps(out, indent=1))
    _print(results, asdict(sizes), args.figure)


def _print(results: list[WorldResult], sizes: dict, figure_path: Path | None) -> None:
    print(f"gait {GAIT}, {sizes['seeds']} seeds per world, judged over {sizes['judge_repeats']} noisy trials "
          f"in fixed judge worlds; ceiling: {sizes['ceiling_runs']} x bayes {sizes['ceiling_bayes']} trials + "
          f"{sizes['ceiling_runs']} x cmaes {sizes['ceiling_cmaes']} trials per world; prior runs: bayes "
          f"{sizes['prior_budget']} trials in the map's world; maps: {sizes['map_evaluations']} evaluations x {sizes['map_worlds']} "
          f"worlds, {' '.join(sizes.get('map_settings') or ['default settings'])}. "
          f"Median judged fitness (share of ceiling); "
          f"a ceiling marked (run) is a benchmark run's judged recommendation that beat the long runs, (map) the "
          f"best gait the map holds there:\n")
    print(table(results, sizes))
    print("\nTargets:\n")
    print(targets(results))
    if figure_path:
        figure(results, figure_path)
        print(f"\nfigure: {figure_path}")


if __name__ == "__main__":
    main()
