"""``gaitlab report RUN|MULTIRUN``: PNG figures and a Markdown summary of recorded runs.

A map (a folder with ``repertoire.mcap``, from ``gaitlab repertoire``): ``map.png``, the map as a
heat map, and ``report.md`` (:mod:`gaitlab.repertoire.heatmap`).

One run (a folder with ``trials.mcap``):

- ``fitness.png``: per trial (numbered from 1, as the live lines number them) the value the
  optimiser was told and the best told so far (the seed report's Figures 8 to 10); a trial
  whose measured fitness differs from what was told (penalised, e.g. a wheel-spin exploit) is
  marked at its measured value, and refused or unmeasured trials are marked on the axis;
- ``joints.png``: one cycle of the recommended gait's joint angles;
- ``walk.gif``: the recommended gait walking. On a simulator robot (one that declares
  ``simulator``) it is played once on the run's own robot; otherwise it is the best told trial
  as recorded. A robot with a renderer of its own draws it (``Robot.animate``: MuJoCo's, for
  ``robot=mujoco``); otherwise, or when that renderer cannot run here, it is a side-view
  schematic drawn from the trial's recorded pose, when the robot records one;
- ``report.md``: the run's plugins, budget, best trial, flagged trials and recommendation.

A multirun (a folder of job folders, e.g. ``multirun/DATE/TIME``):

- ``grid.png``: optimiser (rows) x gait (columns); the median across seeds of the best told
  value so far per trial, with the interquartile band. Jobs that differ in more than their seed
  (``optimiser.kappa=0.05,0.3``, ``robot.friction=...``, two maps) are cells of their own, named
  by what differs: gait settings with the gait, everything else with the optimiser;
- ``report.md``: per cell, the *true* fitness of each job's recommendation, median and
  interquartile range across seeds. On a simulator that is its mean over ``--repeats`` trials
  on the job's own robot, in the same worlds for every job (seed ``JUDGE_SEED``), once when the
  simulator has no noise; every measured play counts, flagged ones too (the basis says how many); on hardware the optimiser's own estimate (the report never drives a
  real robot), said so. Progress is printed job by job.

Every trial the report plays is recorded under ``report/`` like any other. The report refuses
to replace an earlier one unless given ``--force``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import shutil
import sys
from collections import defaultdict
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab import composition
from gaitlab.composition import RunPlan
from gaitlab.contracts import Motion, Telemetry
from gaitlab.errors import ConfigError, RecordError, RobotError
from gaitlab.events import Action, Outcome, TrialEvent
from gaitlab.figures import pyplot, save
from gaitlab.recording import Record
from gaitlab.registry import Registry
from gaitlab.resume import load_run
from gaitlab.runfolder import (DEFAULT_RECORD, LOCK_NAME, FolderBusyError, command_line, find_record, holder,
                               locked, record_name, run_records)
from gaitlab.runner import Plugins, Run
from gaitlab.summary import best_told

GIF_FRAMES = 60
JUDGE_SEED = 2_000_003   # the worlds every multirun job's recommendation is judged in (no sweep's own seed)
JUDGE_REPEATS = 32       # ~8% trial-to-trial spread of a good gait -> ~1.5% standard error of the mean
#: the report plays recommendations, asking no optimiser: the runs a run warm-started from are not read
NO_PRIOR = ["prior="]


def main(argv: list[str]) -> int:
    """The ``gaitlab report`` command."""
    parser = argparse.ArgumentParser(prog="gaitlab report", description="Figures and a summary of recorded runs.")
    parser.add_argument("path", help="a run folder, or a multirun folder of job folders")
    parser.add_argument("--out", default="", help="where to write (default PATH/report)")
    parser.add_argument("--no-gif", action="store_true", help="skip the walking animation")
    parser.add_argument("--force", action="store_true", help="replace an earlier report in the same folder")
    parser.add_argument("--repeats", type=_positive, default=JUDGE_REPEATS,
                        help=f"noisy trials that make a multirun job's true fitness (default {JUDGE_REPEATS})")
    args = parser.parse_args(argv)
    path = Path(args.path)
    out = Path(args.out) if args.out else (path.parent if path.is_file() else path) / "report"
    from gaitlab.repertoire.build import is_map_folder

    if is_map_folder(path):
        from gaitlab.repertoire.heatmap import map_report

        with _writing(out, args.force):
            written = map_report(path, out)
        print(f"report: {written}")
        return 0
    registry = Registry.load()
    records = run_records(path) if path.is_dir() or path.is_file() else []
    single = path.is_file() or records == [path / record_name(path)]
    if not records:
        raise ConfigError(f"{path} holds no run ({record_name(path) if path.is_dir() else DEFAULT_RECORD}) and "
                          f"no job folders with one; give a run folder or a multirun folder")
    with _writing(out, args.force):
        written = run_report(path, out, registry, gif=not args.no_gif) if single else \
            multirun_report(path, out, registry, args.repeats)
    print(f"report: {written}")
    return 0


@contextlib.contextmanager
def _writing(out: Path, force: bool) -> Iterator[None]:
    """The report folder, prepared and held by this process while the report is written (a second
    report into it is refused, naming this one); a report that fails leaves no empty folder."""
    busy = holder(out) if out.is_dir() else None
    if busy is not None:
        raise FolderBusyError(f"{out} is being written by {busy}; wait for it to finish, or give --out DIR")
    made = not out.exists()
    _prepare(out, force)
    try:
        with locked(out, command_line()):
            yield
    except OSError as exc:   # a full disk, a folder made read-only meanwhile: the record is untouched
        raise RecordError(f"cannot write the report in {out} ({exc.strerror or exc}); free space or fix the "
                          f"folder, then `gaitlab report ... --force` writes it again") from None
    except BaseException:
        if made:
            with contextlib.suppress(OSError):
                out.rmdir()   # only if the report wrote nothing
        raise


def _positive(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of trials; give 1 or more, e.g. 32")
    return int(text)


#: what a report folder holds: its Markdown and figures, and the folders of the plays behind them
#: (``walk``: the recommendation played for the walk picture; ``truth``: a multirun's judge)
REPORT_SUFFIXES, REPORT_FOLDERS = (".md", ".png", ".gif"), ("walk", "truth")


def _prepare(out: Path, force: bool) -> None:
    """A folder for the report: new, or an earlier report's replaced with ``force``; never a
    folder that holds anything else (a run's record above all)."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} is a file; give a folder for the report")
    if out.is_dir() and any(e.name != LOCK_NAME for e in out.iterdir()):
        foreign = _not_of_a_report(out)
        if foreign is not None:
            raise ConfigError(f"--out {out} holds {foreign.name}, which no report writes, so it is not an earlier "
                              f"report to replace; give --out a new or empty folder")
        if not force:
            raise ConfigError(f"{out} already holds a report; give --force to replace it, or --out DIR")
        shutil.rmtree(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot make the folder ({exc.strerror})") from None


#: files only a report writes: one of them marks a folder as a report's, even one whose report was
#: killed before its report.md (written last)
REPORT_FILES = ("report.md", "fitness.png", "joints.png", "walk.gif", "grid.png", "map.png")


def _not_of_a_report(folder: Path) -> Path | None:
    """An entry of ``folder`` that a report does not write, a record first (None: it is a report's)."""
    entries = [e for e in sorted(folder.iterdir()) if e.name != LOCK_NAME]   # a killed report's lock
    if any((folder / name).is_file() for name in REPORT_FILES):
        entries = [e for e in entries if e.is_symlink() or not (
            e.name in REPORT_FOLDERS if e.is_dir() else e.suffix in REPORT_SUFFIXES)]
    records = [e for e in entries if e.suffix == ".mcap" or e.name == ".hydra"]
    return (records + entries)[0] if entries else None


def _say(text: str) -> None:
    print(f"gaitlab report: {text}", file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------- one run


@dataclasses.dataclass
class Loaded:
    """A run's record, its plan rebuilt from the record, and its plugins built (nothing connected)."""

    path: Path
    record: Record
    plan: RunPlan
    plugins: Plugins
    registry: Registry

    def name(self, kind: str) -> str:
        return self.plan.choices[kind].info.name

    @property
    def events(self) -> list[TrialEvent]:
        return [t.event for t in self.record.trials]

    @property
    def fitness_label(self) -> str:
        unit = self.plugins.fitness.unit
        return f"fitness ({unit})" if unit else f"fitness ({self.name('fitness')})"

    def recommended(self) -> np.ndarray:
        if self.record.recommendation is not None:
            return np.asarray(self.record.recommendation.policy, dtype=float)
        best = best_told(self.events)
        if best is None:
            raise ConfigError(f"{self.path} has no recommendation and no trial told as measured; nothing to draw")
        return np.asarray(best.policy, dtype=float)


def load(folder: Path, registry: Registry) -> Loaded:
    path = find_record(folder)
    try:
        record, plan = load_run(path, registry)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    if not record.trials:
        raise ConfigError(f"{path} holds no finished trial; there is nothing to report")
    return Loaded(path, record, plan, Plugins(plan, asks=False), registry)


def run_report(folder: Path, out: Path, registry: Registry, gif: bool = True) -> Path:
    """Figures and ``report.md`` for one run; returns the Markdown file."""
    run = load(folder, registry)
    figures: list[Path | None] = [fitness_figure(run, out / "fitness.png"), joints_figure(run, out / "joints.png")]
    walk_note = ""
    if gif:
        walk, walk_note = walk_animation(run, out)
        figures.append(walk)
    markdown = out / "report.md"
    markdown.write_text(run_markdown(run, [f for f in figures if f is not None], walk_note))
    return markdown


def told_series(events: list[TrialEvent]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Trial numbers, the value told for each (NaN: nothing told) and the best told so far."""
    numbers = np.array([e.number for e in events])
    told = np.array([math.nan if e.told is None else e.told for e in events], dtype=float)
    best = np.fmax.accumulate(told) if len(told) else told  # NaN (nothing told) never becomes the best
    return numbers, told, best


def fitness_figure(run: Loaded, path: Path) -> Path:
    plt = pyplot()
    events = run.events
    numbers, told, best = told_series(events)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(numbers, told, "o", ms=3.5, alpha=0.6, label="value told to the optimiser")
    ax.plot(numbers, best, "-", lw=2, label="best told so far")
    _mark_flagged(ax, events, told)
    ax.set(title=f"Fitness per trial: gait {run.name('gait')}, optimiser {run.name('optimiser')}, "
                 f"seed {run.plan.seed}", xlabel="trial number", ylabel=run.fitness_label)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return save(fig, path)


def _mark_flagged(ax: Any, events: list[TrialEvent], told: np.ndarray) -> None:
    """Penalised trials at their measured value; unmeasured (refused, faulted) ones on the axis."""
    penalised = [e for e in events if e.action is Action.PENALISE and e.measured]
    if penalised:
        ax.plot([e.number for e in penalised], [e.fitness for e in penalised], "x", color="tab:red",
                label=f"measured, but penalised ({len(penalised)}: {_outcomes(penalised)})")
    unmeasured = [e for e in events if not e.measured]
    if unmeasured:
        floor = np.nanmin(told) if np.isfinite(told).any() else 0.0
        ax.plot([e.number for e in unmeasured], [floor] * len(unmeasured), "|", ms=12, color="tab:grey",
                label=f"not measured ({len(unmeasured)}: {_outcomes(unmeasured)})")


def _outcomes(events: list[TrialEvent]) -> str:
    counts: dict[str, int] = defaultdict(int)
    for e in events:
        counts[e.outcome.value] += 1
    return ", ".join(f"{n} {name}" for name, n in sorted(counts.items()))


def joints_figure(run: Loaded, path: Path) -> Path:
    plt = pyplot()
    gait = run.plugins.gait
    table = gait.render(run.recommended(), run.plan.protocol.steps)
    t = np.arange(table.steps) * run.plan.protocol.step_period_s
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for column, joint in enumerate(table.joints):
        ax.plot(t, table.angles[:, column], label=joint)
    ax.set(title=f"Joint angles of the recommended {gait.name} gait (one cycle)", xlabel="time in the cycle (s)",
           ylabel="servo angle (deg)")
    ax.grid(alpha=0.3)
    ax.legend(ncol=3, fontsize="small")
    return save(fig, path)


def walk_animation(run: Loaded, out: Path) -> tuple[Path | None, str]:
    """The recommended gait walking: drawn by the robot's own renderer if it has one (a simulator
    may), else as a side-view schematic (or why there is no picture)."""
    robot = run.plugins.robot
    motion = robot.motion()
    if motion is None or not motion.legs:
        return None, f"no walk picture: robot {run.name('robot')} declares no leg geometry (motion)"
    telemetry, what, player = _walk_telemetry(run, out)
    if telemetry is None:
        return None, what
    title = f"{what} ({run.name('gait')} gait)"
    picture, note = _rendered(player, telemetry, out / "walk.gif", title)
    if picture is not None:
        return picture, note
    if "pose" not in telemetry.signals or not {"x_m", "y_m", "pitch_deg"} <= set(telemetry.signals["pose"].columns):
        return None, f"no walk picture: robot {run.name('robot')} records no pose (x_m, y_m, pitch_deg)"
    return _animate(telemetry, motion, out / "walk.gif", f"{title[:-1]}, side view)"), note


def _rendered(robot: Any, telemetry: Telemetry, path: Path, title: str) -> tuple[Path | None, str]:
    """The robot's own picture of the trial (``Robot.animate``), or None and why not."""
    try:
        how = robot.animate(telemetry, path, title)
    except RobotError as exc:
        return None, f"walk picture drawn as a schematic: {exc}"
    return (path, f"walk picture {how}") if how else (None, "")


def _walk_telemetry(run: Loaded, out: Path) -> tuple[Telemetry | None, str, Any]:
    """Telemetry to draw and the robot that measured it: the recommendation played once on a
    simulator, else the best recorded trial."""
    if run.plugins.robot.simulator:
        cfg = composition.config_from_yaml(run.record.config_yaml, run.registry, [f"seed={JUDGE_SEED}", *NO_PRIOR])
        plan = composition.plan(cfg, run.registry)
        player = Run(plan, out / "walk", asks=False)
        played = player.play(run.recommended(), 1, {"source": str(run.path)})
        if played and played[0].event.measured:
            what = "the recommendation on the run's simulator"
            if played[0].event.outcome is Outcome.TOPPLED:
                what += f", {played[0].event.reason.split(';')[0]}"
            return played[0].telemetry, what, player.robot
        return None, "no walk picture: the recommendation was not measured on the simulator", None
    best = best_told(run.events)
    recorded = {t.event.number: t.telemetry for t in run.record.trials}
    if best is None or best.number not in recorded:
        return None, "no walk picture: no trial was told as measured", None
    return recorded[best.number], f"trial {best.number}, the best told, as recorded", run.plugins.robot


def _animate(telemetry: Telemetry, motion: Motion, path: Path, title: str) -> Path:
    plt = pyplot()

    pose = telemetry.signals["pose"]
    column = {name: i for i, name in enumerate(pose.columns)}
    t = telemetry.command_t
    x = np.interp(t, pose.t, pose.values[:, column["x_m"]])
    y = np.interp(t, pose.t, pose.values[:, column["y_m"]])
    pitch = np.radians(np.interp(t, pose.t, pose.values[:, column["pitch_deg"]]))
    half = motion.body_length_m / 2
    y = y - float(np.min(y - half * np.sin(pitch))) + motion.wheel_radius_m  # wheel on the ground at 0
    leg = [telemetry.joints.index(j) for j in motion.legs[0]]
    fig, ax = plt.subplots(figsize=(7, 3))
    body_line, = ax.plot([], [], "-", lw=4, color="tab:blue", label="chassis", animated=True)
    leg_line, = ax.plot([], [], "-o", lw=2, ms=3, color="tab:orange", label=motion.legs[0][0].split(".")[0] + " leg",
                        animated=True)
    wheel = plt.Circle((0, 0), motion.wheel_radius_m, fill=False, color="tab:blue", animated=True)
    ax.add_patch(wheel)
    ax.axhline(0, color="grey", lw=1)
    span = max(0.5, float(x.max() - x.min()) + 0.5)
    ax.set(xlim=(float(x.min()) - 0.25, float(x.min()) + span), ylim=(-0.05, 0.3), aspect="equal",
           xlabel="distance along the ground (m)", ylabel="height (m)", title=title)
    ax.legend(loc="upper right", fontsize="small")
    fig.tight_layout()

    def draw(i: int) -> tuple[Any, ...]:
        rear, hip, knee, foot = _sketch(x[i], y[i], pitch[i], telemetry.command_deg[i, leg], motion)
        body_line.set_data([rear[0], hip[0]], [rear[1], hip[1]])
        leg_line.set_data([hip[0], knee[0], foot[0]], [hip[1], knee[1], foot[1]])
        wheel.center = rear
        return body_line, leg_line, wheel

    # at most GIF_FRAMES, each sample at most once: a short trial's picture is not drawn over and over
    frames = np.unique(np.linspace(0, len(t) - 1, min(GIF_FRAMES, len(t))).astype(int))
    _save_gif(fig, draw, frames, path)
    plt.close(fig)
    return path


def _save_gif(fig: Any, draw: Callable[[int], tuple[Any, ...]], frames: np.ndarray, path: Path, fps: int = 15) -> None:
    """A GIF of ``draw(i)`` for each i of ``frames`` (it moves the figure's animated artists and
    returns them).

    The axes, ticks and labels are drawn once and each frame draws only the moving artists over a
    copy of them (blitting): a whole figure drawn 60 times took most of ``gaitlab report``'s time.
    """
    from PIL import Image

    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for frame in frames:
        canvas.restore_region(background)
        for artist in draw(int(frame)):
            artist.axes.draw_artist(artist)
        images.append(Image.frombuffer("RGBA", canvas.get_width_height(), bytes(canvas.buffer_rgba())).convert("RGB"))
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)


def _sketch(x: float, y: float, pitch: float, angles: np.ndarray, motion: Motion) -> tuple[Any, ...]:
    """Rear axle, hip, knee and foot in the side view for a pose and one leg's servo angles (deg).

    The leg's fore-aft reach follows the coxa (joint 1); femur and tibia set its height, as in
    :func:`gaitlab.exploits.foot` (90 degrees is each joint's centre)."""
    half = motion.body_length_m / 2
    axle = (x - half * np.cos(pitch), y - half * np.sin(pitch))
    hip = (x + half * np.cos(pitch), y + half * np.sin(pitch))
    s1, s2, s3 = np.radians(np.clip(angles, 0.0, 180.0) - 90.0)
    reach = motion.coxa_m + motion.femur_m * np.cos(s2) + motion.tibia_m * np.sin(s2 + s3)
    knee_reach = motion.coxa_m + motion.femur_m * np.cos(s2)
    knee = (hip[0] + knee_reach * np.sin(s1), hip[1] + motion.femur_m * np.sin(s2))
    foot = (hip[0] + reach * np.sin(s1), hip[1] + motion.femur_m * np.sin(s2) - motion.tibia_m * np.cos(s2 + s3))
    return axle, hip, knee, foot


def _finished_note(run: Loaded) -> str:
    """Whether the record is finished; one that a live process still writes is not 'cut off'."""
    if run.record.complete:
        return "yes"
    writing = holder(run.path.parent)
    if writing is not None and not run.record.damage:
        return f"no: it is being written by {writing} (this report shows its trials so far)"
    return f"no ({run.record.problem})"


def run_markdown(run: Loaded, figures: list[Path], walk_note: str = "") -> str:
    best = best_told(run.events)
    rec = run.record.recommendation
    names = {kind: run.name(kind) for kind in ("gait", "optimiser", "fitness", "robot")}
    best_line = f"#{best.number}, {run.fitness_label} {best.fitness:.1f}" if best else "none told as measured"
    lines = [f"# gaitlab run: {run.path.parent}", "",
             "| | |", "|---|---|", *(f"| {kind} | {name} |" for kind, name in names.items()),
             f"| seed | {run.plan.seed} |", f"| trials | {len(run.record.trials)} of {run.plan.budget} |",
             f"| record finished | {_finished_note(run)} |",
             f"| best single trial | {best_line} |", ""]
    if rec is not None:
        lines += [f"## Recommendation ({rec.basis}, estimate {rec.estimate:.1f})", "",
                  "| parameter | value |", "|---|---|",
                  *(f"| {name} | {value:.2f} |" for name, value in rec.physical.items()), ""]
    lines += _flagged_table(run.events)
    if walk_note:
        lines += [walk_note, ""]
    lines += [f"![{f.stem}]({f.name})" for f in figures]
    return "\n".join(lines) + "\n"


def _flagged_table(events: list[TrialEvent]) -> list[str]:
    flagged = [e for e in events if e.outcome is not Outcome.OK]
    if not flagged:
        return []
    rows = [f"## Flagged trials ({len(flagged)})", "", "| trial | outcome | action | measured | told | reason |",
            "|---|---|---|---|---|---|"]
    for e in flagged:
        measured = f"{e.fitness:.1f}" if e.measured else "-"
        told = "-" if e.told is None else f"{e.told:g}"
        rows.append(f"| {e.number} | {e.outcome.value} | {e.action.value} | {measured} | {told} | "
                    f"{e.reason.replace('|', '/')} |")
    return rows + [""]


# ----------------------------------------------------------------------------- a multirun


def multirun_report(folder: Path, out: Path, registry: Registry, repeats: int = JUDGE_REPEATS) -> Path:
    """The optimiser x gait grid and the true-fitness table of a sweep; returns the Markdown file."""
    paths = run_records(folder)
    jobs = []
    for k, path in enumerate(paths, 1):
        _say(f"reading job {k}/{len(paths)}: {_job_name(path, folder)}")
        jobs.append(load(path.parent, registry))
    cells: dict[tuple[str, str], list[Loaded]] = defaultdict(list)
    for job, cell in zip(jobs, sweep_cells(jobs)):
        cells[cell].append(job)
    grid = grid_figure(cells, out / "grid.png")
    truth: dict[tuple[str, str], list[tuple[float, str]]] = {}
    done = 0
    for cell, members in cells.items():
        truth[cell] = []
        for job in members:
            done += 1
            name = _job_name(job.path, folder)
            _say(f"judging job {done}/{len(jobs)}: {name} ({cell[0]} x {cell[1]})")
            truth[cell].append(true_fitness(job, out, registry, repeats, name))
    markdown = out / "report.md"
    markdown.write_text(multirun_markdown(folder, cells, truth, grid))
    return markdown


#: settings that differ between a sweep's jobs without making them different experiments
NOT_A_CELL = ("seed", "record")


def sweep_cells(jobs: list[Loaded]) -> list[tuple[str, str]]:
    """Each job's (optimiser, gait) cell of a sweep's report: the plugins' names, and what else the
    job's recorded config sets differently from the other jobs (the seed aside). A sweep over
    ``optimiser.kappa``, ``robot.friction`` or two maps gets a row per value, not one row that
    pools them as seeds. Gait settings go with the gait; everything else with the optimiser."""
    flats = [_flat(composition.record_yaml(job.record.config_yaml)) for job in jobs]
    cells = []
    for job, flat in zip(jobs, flats):
        row, column = [job.name("optimiser")], [job.name("gait")]
        for key, value in sorted(flat.items()):
            if key in NOT_A_CELL or key.endswith(".name"):
                continue
            kind = key.split(".")[0]
            peers = [f for f in flats if f.get(f"{kind}.name") == flat.get(f"{kind}.name")]   # the same plugin
            if len({repr(f.get(key)) for f in peers}) > 1:
                (column if kind == "gait" else row).append(f"{key}={value}")
        cells.append((" ".join(row), " ".join(column)))
    return cells


def _flat(node: Any, prefix: str = "") -> dict[str, Any]:
    """A config's values by their dotted keys."""
    if not isinstance(node, dict):
        return {prefix: node}
    flat: dict[str, Any] = {}
    for key, value in node.items():
        flat.update(_flat(value, f"{prefix}.{key}" if prefix else str(key)))
    return flat


def grid_figure(cells: dict[tuple[str, str], list[Loaded]], path: Path) -> Path:
    plt = pyplot()
    optimisers = sorted({o for o, _ in cells})
    gaits = sorted({g for _, g in cells})
    # at least 6.5 in wide: one gait's column alone is narrower than the title
    fig, axes = plt.subplots(len(optimisers), len(gaits), figsize=(max(4 * len(gaits), 6.5), 3 * len(optimisers)),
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
    fig.suptitle("Best value told so far: median across seeds, interquartile band")
    return save(fig, path)


def _band(ax: Any, members: list[Loaded]) -> None:
    length = min(len(m.record.trials) for m in members)
    best = np.array([told_series(m.events[:length])[2] for m in members])
    q1, median, q3 = np.nanpercentile(best, [25, 50, 75], axis=0) if np.isfinite(best).any() else (best[0],) * 3
    trials = np.arange(1, length + 1)
    ax.fill_between(trials, q1, q3, alpha=0.3, label="interquartile range")
    ax.plot(trials, median, lw=2, label="median best so far")


def _job_name(record: Path, sweep: Path) -> str:
    """A job's folder as the sweep names it: its path below the sweep's folder (``3``, ``osc/s1``)."""
    return record.parent.relative_to(sweep).as_posix()


def true_fitness(job: Loaded, out: Path, registry: Registry, repeats: int = JUDGE_REPEATS,
                 name: str = "") -> tuple[float, str]:
    """The recommendation's mean fitness over ``repeats`` trials in the judge's worlds on the job's
    own simulator (once when it has no noise); on hardware, the optimiser's estimate. And how."""
    rec = job.record.recommendation
    if rec is None:
        best = best_told(job.events)
        return (best.fitness if best else math.nan), "best observed (the run has no recommendation)"
    robot = job.plugins.robot
    if not robot.simulator:
        return rec.estimate, f"the optimiser's estimate (robot {job.name('robot')} is not a simulator)"
    noisy = robot.noisy
    cfg = composition.config_from_yaml(job.record.config_yaml, registry,
                                       ([f"seed={JUDGE_SEED}"] if noisy else []) + NO_PRIOR)
    plan = composition.plan(cfg, registry)
    folder = out / "truth" / (name or job.path.parent.name)
    played = Run(plan, folder, asks=False).play(np.asarray(rec.policy, dtype=float), repeats if noisy else 1,
                                    {"source": str(job.path)})
    how = f"mean of {{}} noisy trials (seed {JUDGE_SEED})" if noisy else "played again (the job ran noise-free)"
    return judged([m.event for m in played], how)


def judged(plays: list[TrialEvent], how: str) -> tuple[float, str]:
    """The judge's value and basis: the mean fitness of every play it measured, flagged ones
    included (it judges the gait in fixed worlds, so each world counts as measured), and the basis
    says how many were flagged and how many it could not measure (``how`` takes the count)."""
    measured = [e for e in plays if e.measured]
    value = float(np.mean([e.fitness for e in measured])) if measured else math.nan
    count = f"{len(measured)}" if len(measured) == len(plays) else f"{len(measured)} of {len(plays)}"
    notes = [f"{n} {outcome}, counted as measured" for outcome, n in _not_ok_counts(measured)]
    notes += [f"{n} {outcome}, not measured" for outcome, n in _not_ok_counts(e for e in plays if not e.measured)]
    return value, how.format(count) + "".join(f"; {note}" for note in notes)


def _not_ok_counts(events: Iterable[TrialEvent]) -> list[tuple[str, int]]:
    """How many events of each outcome other than ok, by outcome name."""
    counts: dict[str, int] = defaultdict(int)
    for event in events:
        if event.outcome is not Outcome.OK:
            counts[event.outcome.value] += 1
    return sorted(counts.items())


def multirun_markdown(folder: Path, cells: dict[tuple[str, str], list[Loaded]],
                      truth: dict[tuple[str, str], list[tuple[float, str]]], grid: Path) -> str:
    lines = [f"# gaitlab multirun: {folder}", "",
             "Final true fitness of each job's recommendation (median [25%, 75%] across seeds); best observed is "
             "the best trial told as measured.", "",
             "| optimiser | gait | seeds | true fitness | best observed | basis |", "|---|---|---|---|---|---|"]
    for (optimiser, gait), members in sorted(cells.items()):
        values = np.array([value for value, _ in truth[(optimiser, gait)]])
        observed = np.array([_best_value(m) for m in members])
        bases = sorted({basis for _, basis in truth[(optimiser, gait)]})
        lines.append(f"| {optimiser} | {gait} | {len(members)} | {_quartiles(values)} | {_quartiles(observed)} "
                     f"| {'; '.join(bases)} |")
    lines += ["", f"![{grid.stem}]({grid.name})"]
    return "\n".join(lines) + "\n"


def _best_value(job: Loaded) -> float:
    best = best_told(job.events)
    return best.fitness if best else math.nan


def _quartiles(values: np.ndarray) -> str:
    if not np.isfinite(values).any():
        return "-"
    q1, median, q3 = np.nanpercentile(values, [25, 50, 75])
    return f"{median:.1f} [{q1:.1f}, {q3:.1f}]"
