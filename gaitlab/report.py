"""``gaitlab report RUN|MULTIRUN``: PNG figures and a Markdown summary of recorded runs.

One run (a folder with ``trials.mcap``):

- ``fitness.png``: fitness per trial and the best so far (the seed report's Figures 8 to 10);
- ``joints.png``: one cycle of the recommended gait's joint angles;
- ``walk.gif``: the recommended gait played once on the simulator (``robot=pymunk``, noise
  off), drawn as a schematic side view from the recorded pose and commanded angles;
- ``report.md``: the run's plugins, budget, best trial and recommendation in physical units.

A multirun (a folder of job folders, e.g. ``multirun/DATE/TIME``):

- ``grid.png``: optimiser (rows) x gait (columns); the median across seeds of the best fitness
  so far per trial, with the interquartile band;
- ``report.md``: per cell, the *true* fitness of each job's recommendation, as median and
  interquartile range across seeds: its mean over ``--repeats`` trials on the simulator with the
  job's noise, in the same worlds for every job (seed ``JUDGE_SEED``, so luck does not count and
  cells compare on equal terms); once with noise off if the job ran without noise; for other
  robots the optimiser's own estimate, said so. Not one noise-off trial: the noise-off
  simulator's fitness has narrow spikes a search can find (``benchmarks/roughness.py``).

Every simulator trial the report plays is recorded under ``report/`` like any other trial.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab import runner
from gaitlab.errors import ConfigError
from gaitlab.recording import Record
from gaitlab.registry import Registry
from gaitlab.resume import DEFAULT_RECORD, find_record, load_run

#: fitness plugin -> unit of its value, for axis labels
FITNESS_UNITS = {"encoder": "encoder pulses", "distance": "mm"}
#: the schematic's leg, metres: root reach of joint 1, femur, tibia; and the chassis, wheel
SKETCH = {"reach": 0.04, "femur": 0.06, "tibia": 0.085, "chassis": 0.20, "wheel": 0.053}
GIF_FRAMES = 60
JUDGE_SEED = 2_000_003   # the worlds every multirun job's recommendation is judged in (no sweep's own seed)
JUDGE_REPEATS = 32       # ~8% trial-to-trial spread of a good gait -> ~1.5% standard error of the mean


def main(argv: list[str]) -> int:
    """The ``gaitlab report`` command."""
    parser = argparse.ArgumentParser(prog="gaitlab report", description="Figures and a summary of recorded runs.")
    parser.add_argument("path", help="a run folder, or a multirun folder of job folders")
    parser.add_argument("--out", default="", help="where to write (default PATH/report)")
    parser.add_argument("--no-gif", action="store_true", help="skip the walking animation")
    parser.add_argument("--repeats", type=_positive, default=JUDGE_REPEATS,
                        help=f"noisy trials that make a multirun job's true fitness (default {JUDGE_REPEATS})")
    args = parser.parse_args(argv)
    path = Path(args.path)
    out = Path(args.out) if args.out else path / "report"
    registry = Registry.load()
    if (path / DEFAULT_RECORD).is_file() or path.is_file():
        written = run_report(path, out, registry, gif=not args.no_gif)
    else:
        written = multirun_report(path, out, registry, args.repeats)
    print(f"report: {written}")
    return 0


def _positive(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of trials; give 1 or more, e.g. 32")
    return int(text)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")  # files only; never a window
    import matplotlib.pyplot as plt

    return plt


# ----------------------------------------------------------------------------- one run


@dataclasses.dataclass
class Loaded:
    """A run's record, its plan rebuilt from the record, and its plugins' names."""

    path: Path
    record: Record
    plan: runner.RunPlan

    def name(self, kind: str) -> str:
        return self.plan.choices[kind].info.name

    @property
    def fitness_label(self) -> str:
        return f"fitness ({FITNESS_UNITS.get(self.name('fitness'), self.name('fitness'))})"

    def recommended(self) -> np.ndarray:
        if self.record.recommendation is not None:
            return np.asarray(self.record.recommendation["policy"], dtype=float)
        return np.asarray(max(self.record.trials, key=lambda t: t.record.fitness).record.policy, dtype=float)


def load(folder: Path, registry: Registry) -> Loaded:
    path = find_record(folder)
    try:
        record, plan = load_run(path, registry)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    if not record.trials:
        raise ConfigError(f"{path} holds no finished trial; there is nothing to report")
    return Loaded(path, record, plan)


def run_report(folder: Path, out: Path, registry: Registry, gif: bool = True) -> Path:
    """Figures and ``report.md`` for one run; returns the Markdown file."""
    run = load(folder, registry)
    out.mkdir(parents=True, exist_ok=True)
    figures = [fitness_figure(run, out / "fitness.png"), joints_figure(run, out / "joints.png")]
    if gif:
        figures.append(walk_animation(run, out, registry))
    markdown = out / "report.md"
    markdown.write_text(run_markdown(run, [f for f in figures if f is not None]))
    return markdown


def fitness_figure(run: Loaded, path: Path) -> Path:
    plt = _pyplot()
    index = np.array([t.record.index for t in run.record.trials])
    fitness = np.array([t.record.fitness for t in run.record.trials])
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(index, fitness, "o", ms=3.5, alpha=0.6, label="fitness of the trial")
    ax.plot(index, np.maximum.accumulate(fitness), "-", lw=2, label="best so far")
    ax.set(title=f"Fitness per trial: gait {run.name('gait')}, optimiser {run.name('optimiser')}, "
                 f"seed {run.plan.seed}", xlabel="trial number", ylabel=run.fitness_label)
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path)


def joints_figure(run: Loaded, path: Path) -> Path:
    plt = _pyplot()
    gait = runner.Run(run.plan, path.parent).gait
    table = gait.render(run.recommended(), run.plan.protocol.steps)
    t = np.arange(table.steps) * run.plan.protocol.step_period_s
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for column, joint in enumerate(table.joints):
        ax.plot(t, table.angles[:, column], label=joint)
    ax.set(title=f"Joint angles of the recommended {gait.name} gait (one cycle)", xlabel="time in the cycle (s)",
           ylabel="servo angle (deg)")
    ax.grid(alpha=0.3)
    ax.legend(ncol=3, fontsize="small")
    return _save(fig, path)


def walk_animation(run: Loaded, out: Path, registry: Registry) -> Path | None:
    """The recommended gait played once on the simulator, noise off, drawn as a side view."""
    if "pymunk" not in registry.names("robot"):
        return None
    from gaitlab import composition

    overrides = ["robot=pymunk", "robot.noise=false"]
    cfg = composition.config_from_yaml(run.record.metadata["config"]["yaml"], registry, overrides)
    plan = runner.plan(cfg, registry)
    sim = runner.Run(plan, out / "walk")
    if set(sim.gait.joints) != {f"{s}.{j}" for s in ("left", "right") for j in (1, 2, 3)}:
        return None  # the sketch is of the two-legged platform
    (out / "walk" / plan.record).unlink(missing_ok=True)
    result = sim.play(run.recommended(), 1, {"source": str(run.path), "policy_of": "the recommendation"})[0]
    return _animate(result.telemetry, out / "walk.gif", run)


def _animate(telemetry: Any, path: Path, run: Loaded) -> Path:
    plt = _pyplot()
    from matplotlib.animation import FuncAnimation, PillowWriter

    pose = telemetry.signals["pose"]
    frames = np.linspace(0, len(telemetry.command_t) - 1, GIF_FRAMES).astype(int)
    x = np.interp(telemetry.command_t, pose.t, pose.values[:, 0])
    y = np.interp(telemetry.command_t, pose.t, pose.values[:, 1])
    pitch = np.radians(np.interp(telemetry.command_t, pose.t, pose.values[:, 2]))
    y = y - float(np.min(y - SKETCH["chassis"] / 2 * np.sin(pitch))) + SKETCH["wheel"]  # wheel on the ground at 0
    left = [telemetry.joints.index(f"left.{j}") for j in (1, 2, 3)]
    fig, ax = plt.subplots(figsize=(7, 3))
    body, = ax.plot([], [], "-", lw=4, color="tab:blue", label="chassis")
    leg, = ax.plot([], [], "-o", lw=2, ms=3, color="tab:orange", label="left leg")
    wheel = plt.Circle((0, 0), SKETCH["wheel"], fill=False, color="tab:blue")
    ax.add_patch(wheel)
    ax.axhline(0, color="grey", lw=1)
    span = max(0.5, float(x.max() - x.min()) + 0.5)
    ax.set(xlim=(float(x.min()) - 0.25, float(x.min()) + span), ylim=(-0.05, 0.3), aspect="equal",
           xlabel="distance along the ground (m)", ylabel="height (m)",
           title=f"Recommended {run.name('gait')} gait on the simulator (schematic side view)")
    ax.legend(loc="upper right", fontsize="small")
    fig.tight_layout()

    def draw(i: int) -> tuple:
        rear, front, foot = _sketch(x[i], y[i], pitch[i], telemetry.command_deg[i, left])
        body.set_data([rear[0], front[0]], [rear[1], front[1]])
        leg.set_data([front[0], foot[0][0], foot[1][0]], [front[1], foot[0][1], foot[1][1]])
        wheel.center = rear
        return body, leg, wheel

    animation = FuncAnimation(fig, draw, frames=frames, blit=True)
    animation.save(path, writer=PillowWriter(fps=15))
    plt.close(fig)
    return path


def _sketch(x: float, y: float, pitch: float, angles: np.ndarray) -> tuple:
    """Rear axle, hip, and (knee, foot) of the left side for a pose and servo angles (deg)."""
    s = SKETCH
    axle = (x - s["chassis"] / 2 * np.cos(pitch), y - s["chassis"] / 2 * np.sin(pitch))
    hip = (x + s["chassis"] / 2 * np.cos(pitch), y + s["chassis"] / 2 * np.sin(pitch))
    s1, s2, s3 = np.radians(angles - 90.0)
    root = (hip[0] + s["reach"] * np.sin(s1), hip[1])
    knee = (root[0] + s["femur"] * np.cos(s2) * 0.3, root[1] + s["femur"] * np.sin(s2))
    foot = (knee[0] + s["tibia"] * np.sin(s3 + s2) * 0.3, knee[1] - s["tibia"] * np.cos(s3 + s2))
    return axle, hip, (knee, foot)


def run_markdown(run: Loaded, figures: list[Path]) -> str:
    best = max(run.record.trials, key=lambda t: t.record.fitness).record
    rec = run.record.recommendation
    names = {kind: run.name(kind) for kind in ("gait", "optimiser", "fitness", "robot")}
    lines = [f"# gaitlab run: {run.path.parent}", "",
             "| | |", "|---|---|", *(f"| {kind} | {name} |" for kind, name in names.items()),
             f"| seed | {run.plan.seed} |", f"| trials | {len(run.record.trials)} of {run.plan.budget} |",
             f"| record finished | {'yes' if run.record.complete else 'no (cut off: ' + run.record.problem + ')'} |",
             f"| best single trial | #{best.index}, {run.fitness_label} {best.fitness:.1f} |", ""]
    if rec is not None:
        lines += [f"## Recommendation ({rec['basis']}, estimate {rec['estimate']:.1f})", "",
                  "| parameter | value |", "|---|---|",
                  *(f"| {name} | {value:.2f} |" for name, value in rec["physical"].items()), ""]
    lines += [f"![{f.stem}]({f.name})" for f in figures]
    return "\n".join(lines) + "\n"


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


# ----------------------------------------------------------------------------- a multirun


def multirun_report(folder: Path, out: Path, registry: Registry, repeats: int = JUDGE_REPEATS) -> Path:
    """The optimiser x gait grid and the true-fitness table of a sweep; returns the Markdown file."""
    jobs = [load(p.parent, registry) for p in sorted(folder.glob(f"*/{DEFAULT_RECORD}"))]
    if not jobs:
        raise ConfigError(f"{folder} holds no run ({DEFAULT_RECORD}) and no job folders with one; "
                          f"give a run folder or a multirun folder")
    out.mkdir(parents=True, exist_ok=True)
    cells: dict[tuple[str, str], list[Loaded]] = defaultdict(list)
    for job in jobs:
        cells[(job.name("optimiser"), job.name("gait"))].append(job)
    grid = grid_figure(cells, out / "grid.png")
    truth = {cell: [true_fitness(job, out, registry, repeats) for job in members] for cell, members in cells.items()}
    markdown = out / "report.md"
    markdown.write_text(multirun_markdown(folder, cells, truth, grid))
    return markdown


def grid_figure(cells: dict[tuple[str, str], list[Loaded]], path: Path) -> Path:
    plt = _pyplot()
    optimisers = sorted({o for o, _ in cells})
    gaits = sorted({g for _, g in cells})
    fig, axes = plt.subplots(len(optimisers), len(gaits), figsize=(4 * len(gaits), 3 * len(optimisers)),
                             sharex=True, sharey=True, squeeze=False)
    for (row, optimiser), (col, gait) in ((r, c) for r in enumerate(optimisers) for c in enumerate(gaits)):
        ax = axes[row][col]
        members = cells.get((optimiser, gait), [])
        if members:
            _band(ax, members)
        ax.set_title(f"{optimiser} x {gait} ({len(members)} seeds)", fontsize="medium")
        ax.grid(alpha=0.3)
        if row == len(optimisers) - 1:
            ax.set_xlabel("trial number")
        if col == 0:
            ax.set_ylabel(next(iter(cells.values()))[0].fitness_label)
    axes[0][0].legend(fontsize="small")
    fig.suptitle("Best fitness so far: median across seeds, interquartile band")
    return _save(fig, path)


def _band(ax: Any, members: list[Loaded]) -> None:
    length = min(len(m.record.trials) for m in members)
    best = np.array([np.maximum.accumulate([t.record.fitness for t in m.record.trials[:length]]) for m in members])
    q1, median, q3 = np.percentile(best, [25, 50, 75], axis=0)
    trials = np.arange(length)
    ax.fill_between(trials, q1, q3, alpha=0.3, label="interquartile range")
    ax.plot(trials, median, lw=2, label="median best so far")


def true_fitness(job: Loaded, out: Path, registry: Registry, repeats: int = JUDGE_REPEATS) -> tuple[float, str]:
    """The recommendation's mean fitness over ``repeats`` simulator trials in the judge's worlds
    (once, if the job ran noise-free), else the optimiser's estimate; and how it was obtained."""
    rec = job.record.recommendation
    robot_config = job.plan.choices["robot"].config
    if rec is None:
        best = max(t.record.fitness for t in job.record.trials)
        return best, "best observed (the run has no recommendation)"
    if not hasattr(robot_config, "noise"):
        return float(rec["estimate"]), "the optimiser's estimate (the robot has no noise-free mode)"
    from gaitlab import composition

    noisy = bool(robot_config.noise)
    override = [f"seed={JUDGE_SEED}"] if noisy else []
    cfg = composition.config_from_yaml(job.record.metadata["config"]["yaml"], registry, override)
    plan = runner.plan(cfg, registry)
    folder = out / "truth" / job.path.parent.name
    (folder / plan.record).unlink(missing_ok=True)
    results = runner.Run(plan, folder).play(np.asarray(rec["policy"], dtype=float), repeats if noisy else 1,
                                            {"source": str(job.path)})
    value = float(np.mean([r.score.value for r in results]))
    if noisy:
        return value, f"mean of {len(results)} noisy trials (seed {JUDGE_SEED})"
    return value, "played again (the job ran noise-free)"


def multirun_markdown(folder: Path, cells: dict, truth: dict, grid: Path) -> str:
    lines = [f"# gaitlab multirun: {folder}", "",
             "Final true fitness of each job's recommendation (median [25%, 75%] across seeds).", "",
             "| optimiser | gait | seeds | true fitness | best observed | basis |", "|---|---|---|---|---|---|"]
    for (optimiser, gait), members in sorted(cells.items()):
        values = np.array([value for value, _ in truth[(optimiser, gait)]])
        observed = np.array([max(t.record.fitness for t in m.record.trials) for m in members])
        bases = sorted({basis for _, basis in truth[(optimiser, gait)]})
        lines.append(f"| {optimiser} | {gait} | {len(members)} | {_quartiles(values)} | {_quartiles(observed)} "
                     f"| {'; '.join(bases)} |")
    lines += ["", f"![{grid.stem}]({grid.name})"]
    return "\n".join(lines) + "\n"


def _quartiles(values: np.ndarray) -> str:
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return f"{median:.1f} [{q1:.1f}, {q3:.1f}]"
