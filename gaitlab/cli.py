"""The ``gaitlab`` command.

    gaitlab [-m] [OVERRIDES...]   run an optimisation (Hydra: gait=osc budget=50 seed=3, -m for sweeps)
    gaitlab plugins               list every installed plugin
    gaitlab check [KIND NAME ...]  run the conformance checks on installed plugins (all by default)
    gaitlab resume RUN [budget=N]  continue a run that was cut off, in the same record
    gaitlab play RUN [--trial K] [--repeat R] [--export FILE] [OVERRIDES...]
                                  play a run's recommended gait (or trial K) on any robot
    gaitlab repertoire [OVERRIDES...]  build a behaviour-performance map in simulation (MAP-Elites)
    gaitlab report RUN|MULTIRUN   PNG figures and a Markdown summary of a run or a sweep
    gaitlab serve RUN|MULTIRUN    the live page of a recorded run or sweep (one still being written too)
    gaitlab calibrate robot=serial robot.port=... --joint left.2
                                  find and save one servo's safe range, with a person watching
    gaitlab [OVERRIDES...] --help  the commands, and the settings of the plugins the overrides choose
    gaitlab --version             gaitlab's version

Errors the user can fix print one line and exit 2; set GAITLAB_TRACEBACK=1 for the full traceback.
Start-up is kept short: Hydra is imported only for a run (or its help), and a plain ``kind=NAME``
naming no installed plugin is refused before that.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from gaitlab.errors import CommandParser, ConfigError, GaitlabError, did_you_mean

if TYPE_CHECKING:  # imported for a command only when it runs: start-up stays short
    from gaitlab.checks import Verdict
    from gaitlab.composition import RunPlan
    from gaitlab.operator import Operator, Stop
    from gaitlab.registry import PluginInfo, Registry
    from gaitlab.summary import RunSummary

TRACEBACK_ENV = "GAITLAB_TRACEBACK"
INTERRUPTED = 130

# Hydra flags that ask for information or change where configs come from: left to Hydra alone.
_HYDRA_OWN_FLAGS = {"--hydra-help", "-c", "--cfg", "-i", "--info", "-sc", "--shell-completion",
                    "-cp", "--config-path", "-cn", "--config-name", "-cd", "--config-dir", "--resolve",
                    "--experimental-rerun", "-p", "--package"}
_MULTIRUN_FLAGS = {"-m", "--multirun"}
_HELP_FLAGS = {"-h", "--help"}


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``gaitlab`` console script."""
    argv = sys.argv[1:] if argv is None else argv
    from gaitlab.runfolder import remember_command

    remember_command(argv)   # the lock's note names the command as typed, `gaitlab repertoire ...` too
    logging.raiseExceptions = False  # a log file on a full disk must not print tracebacks over the run
    try:
        code = _dispatch(argv)
    except GaitlabError as exc:
        code = _report(exc)
    except KeyboardInterrupt:
        code = _interrupted()
    sys.exit(code)


def _interrupted() -> int:
    """Stopped at once: by a second signal in a run (say which run, and how it goes on), or by
    Ctrl-C before a run took the signals over or in a command that has no run (nothing to resume
    then); exit 128 + the first signal's number."""
    stop = _Operators.last_stop
    if stop is None:
        print("gaitlab: stopped by Ctrl-C", file=sys.stderr)
        return INTERRUPTED
    folder = _Operators.last_folder or "RUN"
    print(f"gaitlab: stopped by {stop.why}; every finished trial is in the run's record, and "
          f"`gaitlab resume {folder}` runs the one in flight again", file=sys.stderr)
    return stop.exit_code or INTERRUPTED


def _dispatch(argv: list[str]) -> int:
    if argv[:1] and argv[0] in COMMANDS:
        return COMMANDS[argv[0]].run(argv[1:])
    if "--version" in argv:
        return _version()
    if _HELP_FLAGS & set(argv):
        return _help([a for a in argv if a not in _HELP_FLAGS | _MULTIRUN_FLAGS])
    return _run(argv)


def _report(exc: GaitlabError) -> int:
    if os.environ.get(TRACEBACK_ENV):
        raise exc
    print(f"gaitlab: error: {exc}", file=sys.stderr)
    return exc.exit_code


def _version() -> int:
    from gaitlab import __version__, console

    console.say(f"gaitlab {__version__}")
    return 0


def _plugins(argv: list[str]) -> int:
    CommandParser(prog="gaitlab plugins", description=COMMANDS["plugins"].summary).parse_args(argv)
    from gaitlab import console
    from gaitlab.registry import Registry

    console.say(console.plugins_table(Registry.load()))
    return 0


def _check(argv: list[str]) -> int:
    parser = CommandParser(prog="gaitlab check", description=COMMANDS["check"].summary + "; exit 1 if one breaks "
                     "a rule, with a line per breach naming the plugin and the rule (docs/plugins.md has them)")
    parser.add_argument("plugins", nargs="*", metavar="KIND NAME",
                        help="the plugins to check, e.g. `gait wave` (or gait=wave); every installed one if none")
    args = parser.parse_args(argv)
    from gaitlab import console
    from gaitlab.checks import check_installed
    from gaitlab.registry import Registry

    registry = Registry.load()
    chosen = _chosen(args.plugins, registry)
    load_failures = [] if args.plugins else registry.failures
    verdicts = []
    for line in load_failures:
        console.say(f"error: {line}")
    for info in chosen:
        verdict = check_installed(info)
        verdicts.append(verdict)
        for line in _verdict_lines(verdict):
            console.say(line)
    breaches = sum(v.breach is not None for v in verdicts)
    skipped = sum(bool(v.skipped) for v in verdicts)
    warnings = sum(len(v.advice) for v in verdicts if v.breach is None)
    unloaded = f", {len(load_failures)} failed to load" if load_failures else ""
    console.say(f"checked {_count(len(verdicts), 'plugin')}: {len(verdicts) - breaches - skipped} passed, "
                f"{breaches} failed, {skipped} skipped{unloaded}; {_count(warnings, 'warning')}")
    return 1 if breaches or load_failures else 0


def _chosen(words: list[str], registry: Registry) -> list[PluginInfo]:
    """The plugins ``KIND NAME`` pairs (or ``KIND=NAME``) name; every installed one for none."""
    from gaitlab.registry import KINDS

    tokens = [part for word in words for part in word.split("=", 1)]
    if len(tokens) % 2:
        raise ConfigError(f"gaitlab check takes KIND NAME pairs, e.g. `gaitlab check gait wave`; got {' '.join(words)}")
    pairs = list(zip(tokens[::2], tokens[1::2]))
    for kind, _ in pairs:
        if kind not in KINDS:
            raise ConfigError(f"gaitlab check: unknown plugin kind {kind!r}{did_you_mean(kind, KINDS)}; kinds are "
                              f"{', '.join(KINDS)}")
    return [registry.get(kind, name) for kind, name in pairs] if pairs else registry.all()


def _count(n: int, thing: str) -> str:
    return f"{n} {thing}" + ("" if n == 1 else "s")


def _verdict_lines(verdict: Verdict) -> list[str]:
    """``error:`` for a breach, ``skipped:``, ``ok:``, then a ``warning:`` per advice not followed."""
    if verdict.breach is not None:
        breach = verdict.breach
        return [f"error: {verdict.label} breaks the rule '{breach.rule}': {breach.detail}"]
    if verdict.skipped:
        how = _first_paragraph(verdict.info.cls.conformance_config).replace("``", "`").rstrip(".")
        return [f"skipped: {verdict.label}: {verdict.skipped}" + (f" ({how})" if how else "")]
    lines = [f"ok: {verdict.label}" + (f" ({_count(len(verdict.advice), 'warning')})" if verdict.advice else "")]
    advice = [f"warning: {verdict.label} does not follow the advice '{a.rule}': {a.detail}" for a in verdict.advice]
    return lines + advice


def _resume(argv: list[str]) -> int:
    from gaitlab import console
    from gaitlab.registry import Registry
    from gaitlab.resume import resume

    parser = CommandParser(prog="gaitlab resume", description="Continue a run that was cut off.")
    parser.add_argument("run", help="the run's folder (or its trials.mcap)")
    parser.add_argument("overrides", nargs="*", help="key=value, e.g. budget=200 to extend a finished run")
    args = parser.parse_intermixed_args(argv)
    from gaitlab.repertoire.build import is_map_folder

    if is_map_folder(args.run):
        if args.overrides:
            raise ConfigError(f"gaitlab resume of a map takes no overrides (got {' '.join(args.overrides)}); "
                              f"the map goes on with the settings it was started with")
        return _resume_map(args.run)
    registry = Registry.load()
    registry.warn_failures()
    op = _Operators(folder=str(args.run))
    with op.interrupts(), _run_log(Path(args.run)), op.live_until_done() as done:
        summary = done(resume(args.run, registry, args.overrides, progress=console.print_progress, operator=op,
                              watch=op.watch, samples=op.samples, told=op.told))
    return _finished(summary)


def _finished(summary: RunSummary) -> int:
    """Print the end of a run (and why it stopped); its exit code."""
    from gaitlab import console

    console.say(console.summary_text(summary))
    if summary.stop is not None and summary.stop.why and summary.recommendation is None:
        _say_stopped(summary, summary.stop)
    return _exit_code(summary)


@contextlib.contextmanager
def _run_log(run: Path) -> Iterator[None]:
    """The run folder's ``gaitlab.log`` takes this process's log lines (Hydra does it for new runs).
    A path that holds no run is refused here, before any log is made beside it."""
    from gaitlab.runfolder import find_record

    record = find_record(run)
    with _log_into(record.parent if _is_mcap(record) else None):   # not a record: resume refuses it in a line
        yield


@contextlib.contextmanager
def _log_into(folder: Path | None) -> Iterator[None]:
    """``folder/gaitlab.log`` takes this process's log lines while it runs (none: no log)."""
    handler = None
    if folder is not None and folder.is_dir() and os.access(folder, os.W_OK):
        handler = logging.FileHandler(folder / "gaitlab.log")
        handler.setFormatter(logging.Formatter("[%(asctime)s][%(name)s][%(levelname)s] - %(message)s"))
        logging.getLogger().addHandler(handler)
        logging.getLogger().setLevel(logging.INFO)
    try:
        yield
    finally:
        if handler is not None:
            logging.getLogger().removeHandler(handler)
            handler.close()


def _is_mcap(path: Path) -> bool:
    """Whether ``path`` starts as an MCAP file does (its magic bytes), as a record must."""
    try:
        with open(path, "rb") as f:
            return f.read(8) == b"\x89MCAP0\r\n"
    except OSError:
        return False


class _ViewHook:
    """One of the runner's live hooks, passed on to every view of the job; false while there is
    none, so a run nobody watches is not asked for its samples at all (the runner builds the
    operator, and with it the views, before it looks at its hooks)."""

    def __init__(self, operators: _Operators, hook: str):
        self.operators, self.hook = operators, hook

    def __bool__(self) -> bool:
        return bool(self.operators.views)

    def __call__(self, *args: Any) -> None:
        self.operators._each(self.hook, *args)


class _Operators:
    """Makes the run's operator from its plan (the console for robots that need a person) and
    routes Ctrl-C (SIGTERM, SIGHUP) to it: once, a clean stop after the trial in flight; twice, stop now.
    With ``web.enabled=true`` it also puts the job on the live page, with ``foxglove.enabled=true``
    on the Foxglove stream (:mod:`gaitlab.web`)."""

    last_stop: Stop | None = None  # the stop the last signal asked for, for the exit code of an abrupt one
    last_folder = ""               # the folder of the run that signal stopped, for the resume it offers

    def __init__(self, label: str = "", folder: str = "") -> None:
        from gaitlab.operator import Operator

        self.operator = Operator()
        self.label, self.folder = label, folder
        self.views: list[Any] = []   # the live page's and the Foxglove stream's view of the job, once asked for

    def __call__(self, plan: RunPlan) -> Operator:
        from gaitlab.operator import operator_for

        made = operator_for(plan.settings, plan.choices["robot"].info.cls)
        made.stop = self.operator.stop
        self.operator = made
        if plan.settings.web.enabled:
            from gaitlab.web.live import LiveJob, page_for

            page = page_for(plan.settings.web)
            self.views += [LiveJob(page, self.label, self.folder, made)] if page else []
        if plan.settings.foxglove.enabled:
            from gaitlab.web.foxglove import StreamedJob, stream_for

            stream = stream_for(plan.settings.foxglove)
            self.views += [StreamedJob(stream)] if stream else []
        return made

    def watch(self, run: Any, measured: Any) -> None:
        """The runner's watch hook, passed on to the live page and the Foxglove stream."""
        self._each("watch", run, measured)

    @property
    def samples(self) -> _ViewHook:
        """The runner's live sample hook: a running attempt's newest encoder samples, to every view."""
        return _ViewHook(self, "samples")

    @property
    def told(self) -> _ViewHook:
        """The runner's hook after each tell: the optimiser's recommendation, to every view."""
        return _ViewHook(self, "told")

    def _each(self, hook: str, *args: Any) -> None:
        for view in self.views:
            try:
                getattr(view, hook)(*args)
            except Exception:  # one view failing neither stops the run nor the other views
                logging.getLogger("gaitlab").exception("a live view failed; the run goes on")

    @contextlib.contextmanager
    def live_until_done(self) -> Iterator[Callable[[RunSummary], RunSummary]]:
        """Marks the page's job finished with the run's summary, or stopped when the run raised."""
        ended: list[RunSummary] = []

        def done(summary: RunSummary) -> RunSummary:
            ended.append(summary)
            return summary

        try:
            yield done
        finally:
            for view in self.views:
                try:
                    view.finished(ended[0] if ended else None)
                except Exception:  # the views never change how a run ends
                    logging.getLogger("gaitlab").exception("a live view failed at the end of the run")

    @contextlib.contextmanager
    def interrupts(self) -> Iterator[None]:
        from gaitlab.operator import interrupts

        with interrupts(_Forward(self)):
            yield


class _Forward:
    """The current operator, looked up at each Ctrl-C (it is made once the plan is known)."""

    def __init__(self, operators: _Operators):
        self._operators = operators

    @property
    def stop_requested(self) -> str:
        return self._operators.operator.stop_requested

    def request_stop(self, why: str, exit_code: int = 0) -> None:
        self._operators.operator.request_stop(why, exit_code)
        _Operators.last_stop = self._operators.operator.stop
        _Operators.last_folder = self._operators.folder


def _say_stopped(summary: RunSummary, stop: Stop) -> None:
    from gaitlab import console

    signals = ("Ctrl-C", "SIGTERM", "SIGHUP")
    why = f"by {stop.why}" if stop.why in signals else f"({stop.why})"
    prefix = "gaitlab: error: stopped" if stop.exit_code == 2 else "gaitlab: stopped"
    console.say(f"{prefix} {why} after {len(summary.trials)} trials; every finished trial is in "
                f"{summary.record_path}; `gaitlab resume {summary.record_path.parent}` continues", sys.stderr)


def _exit_code(summary: RunSummary) -> int:
    """0 for a finished run or a quit by the operator; 128 + the signal for a signal; 2 for a rule's stop."""
    return summary.stop.exit_code if summary.stop and summary.recommendation is None else 0


def _play(argv: list[str]) -> int:
    from gaitlab.play import main as play_main

    return play_main(argv)


def _calibrate(argv: list[str]) -> int:
    from gaitlab.calibrate import main as calibrate_main

    return calibrate_main(argv)


def _serve(argv: list[str]) -> int:
    from gaitlab.web.follow import main as serve_main

    return serve_main(argv)


def _report_command(argv: list[str]) -> int:
    from gaitlab.report import main as report_main

    return report_main(argv)


# ----------------------------------------------------------------------------- runs


#: the keys a sweep varies, for the label of each job's lines (set for the jobs, in any process)
SWEPT_ENV = "GAITLAB_SWEPT_KEYS"
FIXED_ENV = "GAITLAB_FIXED_KEYS"


def _swept_keys(overrides: list[str]) -> list[str]:
    """The keys of the overrides that sweep (``seed=0,1``, ``seed=range(3)``, ``x=choice(a,b)``)."""
    keys = []
    for override in overrides:
        key, _, value = override.partition("=")
        if ("," in value and not value.startswith(("'", '"'))) or value.startswith(_SWEEP_FUNCTIONS):
            keys.append(key.lstrip("+~"))
    return keys


def _job_label(hydra_cfg) -> str:  # type: ignore[no-untyped-def]
    """A sweep job's label: its number and the values of the keys the sweep varies."""
    swept = set(filter(None, os.environ.get(SWEPT_ENV, "").split(",")))
    params = hydra_cfg.sweeper.get("params") or {}   # what an experiment preset sweeps
    fixed = set(filter(None, os.environ.get(FIXED_ENV, "").split(",")))
    swept |= set(_swept_keys([f"{key}={value}" for key, value in params.items()])) - fixed
    varied = [o for o in hydra_cfg.overrides.task if o.partition("=")[0].lstrip("+~") in swept]
    return f"#{hydra_cfg.job.num}" + (f" {','.join(varied)}" if varied else "")


#: Hydra functions that sweep; a ``prior=`` value that starts with one is a sweep over priors
_SWEEP_FUNCTIONS = ("range(", "choice(", "glob(", "interval(")


def _joined_priors(argv: list[str]) -> list[str]:
    """``prior=A,B`` is one setting naming two runs, in a run and in a sweep alike (Hydra would read
    it as a sweep): quoted for Hydra. ``-m prior='choice(A,B)'`` sweeps over priors."""
    joined = []
    for arg in argv:
        key, eq, value = arg.partition("=")
        if eq and key.lstrip("+") == "prior" and "," in value and not value.startswith((*_SWEEP_FUNCTIONS, "'", '"')):
            arg = f"{key}='{value}'"
        joined.append(arg)
    return joined


class _PipeSafe:
    """Standard output for what Hydra prints itself: a reader that closed the pipe early (``| head``)
    silences the rest instead of raising BrokenPipeError through Hydra, which would print it."""

    def __init__(self, stream: Any):
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return int(self._stream.write(text))
        except BrokenPipeError:
            self._reader_gone()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._reader_gone()

    def _reader_gone(self) -> None:
        from gaitlab.console import silence   # here: the quick commands import no console

        silence(self._stream)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


#: Hydra's flags that each make it do one thing instead of running: only one may be given
_MODE_FLAGS = {"--cfg": "--cfg", "-c": "--cfg", "--info": "--info", "-i": "--info",
               "--shell-completion": "--shell-completion", "-sc": "--shell-completion",
               **{flag: "-m" for flag in _MULTIRUN_FLAGS}}


def _check_one_mode(argv: list[str]) -> None:
    """Hydra runs, sweeps (-m), prints a config (--cfg) or its info, one at a time; asked two, it
    raises a bare ValueError, so say it here in one line."""
    given = {_MODE_FLAGS[a.partition("=")[0]] for a in argv if a.partition("=")[0] in _MODE_FLAGS}   # --cfg=job too
    modes = [m for m in ("-m", "--cfg", "--info", "--shell-completion") if m in given]
    if len(modes) > 1:
        example = ("print one job's config with its values instead, e.g. `gaitlab --cfg job gait=osc seed=1`"
                   if "-m" in modes and "--cfg" in modes else f"give {modes[0]} or {modes[1]}")
        raise ConfigError(f"{' and '.join(modes)} cannot go together (Hydra does one of them at a time); {example}")


def _run(argv: list[str], job: Callable[[Any, Registry], None] | None = None, job_name: str = "") -> int:
    """A Hydra job per composed config: a run (``_task``) unless ``job`` says otherwise, and
    ``job_name`` its Hydra job name (in ``.hydra/hydra.yaml``: what the folder was made by)."""
    from gaitlab.registry import Registry

    argv = _joined_priors(argv)
    _check_one_mode(argv)
    registry = Registry.load()
    registry.warn_failures()
    checked = not any(arg.split("=")[0] in _HYDRA_OWN_FLAGS for arg in argv)
    overrides = [a for a in argv if a not in _MULTIRUN_FLAGS]
    swept = _swept_keys(overrides)
    os.environ[SWEPT_ENV] = ",".join(swept)  # jobs in other processes see it too
    # keys the command line sets to one value: an experiment preset's sweep over them does not happen
    os.environ[FIXED_ENV] = ",".join(k for k in (o.partition("=")[0].lstrip("+~") for o in overrides if "=" in o)
                                     if k not in swept)
    if checked:
        registry.check_choices(overrides)  # before Hydra is even imported

    import hydra

    from gaitlab import composition

    composition.store_schemas(registry)
    if checked:
        # a replay's settings are the log's: its overrides set the logged plugins' settings
        logged = composition.replay_choices(overrides, registry)
        # Hydra reads its -m before the overrides, wherever the command line gave it
        argv = [*(a for a in argv if a in _MULTIRUN_FLAGS), *logged, *overrides]
        overrides = [*logged, *overrides]
        composition.check_overrides(overrides, registry, multirun=any(a in _MULTIRUN_FLAGS for a in argv))
    task = hydra.main(version_base=None, config_path=f"pkg://{composition.CONFIG_MODULE}",
                      config_name=composition.CONFIG_NAME)(lambda cfg: (job or _task)(cfg, registry))
    sys.argv = [sys.argv[0], *argv, *([f"hydra.job.name={job_name}"] if job_name else [])]
    if not checked:   # Hydra prints (--cfg, --hydra-help, --info): `| head` must not end in its traceback
        sys.stdout = _PipeSafe(sys.stdout)
    try:
        with composition.config_writes_refused():
            task()
    except composition.Refused as refused:  # by the run-folder check, or a config Hydra could not write
        raise refused.error from None
    _SweepJobs.check()
    return 0


class _SweepJobs:
    """The jobs of a sweep that the basic launcher runs one after another in this process, and the
    ones that failed: a failed job says its line and the sweep goes on with the next (the others
    need nothing from it); once every job has run, the failures are listed and the exit code is 2."""

    started = 0
    failed: list[str] = []

    @classmethod
    def failure(cls, label: str, folder: Path, why: str) -> None:
        cls.failed.append(f"[{label}] in {folder}: {why}")

    @classmethod
    def check(cls) -> None:
        from gaitlab.errors import SweepError

        failed, started = cls.failed, cls.started
        cls.failed, cls.started = [], 0
        if failed:
            raise SweepError(f"{len(failed)} of {started} jobs of the sweep failed: {'; '.join(failed)}; the other "
                             f"jobs' records are kept: mend a failed job and run it alone into its folder "
                             f"(hydra.run.dir=FOLDER), or `gaitlab resume FOLDER` where it recorded trials")


def _goes_on_after_a_failure(hydra_cfg: Any) -> bool:
    """Whether a failed job lets the sweep go on: its jobs run in this process (the basic
    launcher), so the sweep can list the failures at its end. A parallel launcher's jobs end
    their own processes as a run does."""
    from hydra.types import RunMode

    from gaitlab.composition import SEQUENTIAL_LAUNCHER

    return bool(hydra_cfg.mode == RunMode.MULTIRUN and hydra_cfg.launcher.get("_target_") == SEQUENTIAL_LAUNCHER)


def _job_failed(label: str, folder: Path, exc: GaitlabError) -> None:
    """Say a sweep job's failure in its line, keep it in the job's log, and let the sweep go on."""
    if os.environ.get(TRACEBACK_ENV):
        raise exc
    print(f"gaitlab: error: [{label}] {exc}; the sweep goes on with its next job", file=sys.stderr)
    logging.getLogger("gaitlab").info("the job failed: %s", exc)
    _SweepJobs.failure(label, folder, str(exc))


def _task(cfg: Any, registry: Registry) -> None:
    """One Hydra job: a whole optimisation run in the job's output folder."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from gaitlab import composition, console, runner
    from gaitlab.runfolder import command_line, locked, refusals_leave_no_config

    hydra_cfg = HydraConfig.get()
    out_dir = Path(hydra_cfg.runtime.output_dir)
    multirun = hydra_cfg.mode == RunMode.MULTIRUN
    label = _job_label(hydra_cfg) if multirun else ""
    goes_on = _goes_on_after_a_failure(hydra_cfg)
    _SweepJobs.started += goes_on
    op = _Operators(label, str(out_dir))
    try:
        with op.interrupts(), locked(out_dir, command_line()), \
                refusals_leave_no_config(out_dir, str(cfg.record), hydra_cfg.output_subdir):
            cfg = composition.replayed(cfg, registry, list(hydra_cfg.overrides.task))
            with op.live_until_done() as done:
                summary = done(runner.run(cfg, registry, out_dir, operator=op, label=label, watch=op.watch,
                                          samples=op.samples, told=op.told,
                                          progress=console.print_progress if cfg.live else console.log_progress))
    except GaitlabError as exc:
        if goes_on:
            return _job_failed(label, out_dir, exc)
        sys.exit(_report(exc))  # inside Hydra: exit here, or Hydra prints its own traceback
    code = _finished(summary)
    if code == 2 and goes_on and summary.stop is not None:   # a rule's stop: said, recorded, resumable
        return _SweepJobs.failure(label, out_dir, f"stopped ({summary.stop.why})")
    if code:
        sys.exit(code)   # a signal stops the whole sweep


#: the run settings a map build does not use, and what does that job for a map
_NOT_FOR_MAPS = {
    "budget": "a map's size is repertoire.evaluations=N",
    "budget_minutes": "a map's size is repertoire.evaluations=N (Ctrl-C stops a build, `gaitlab resume` goes on)",
    "prior": "a map starts from random policies; prior=RUN warm-starts a run",
    "optimiser": "MAP-Elites builds the map (repertoire.emitter chooses its emitter); a run adapts from it "
                 "with optimiser=ite",
    "retest": "a map scores every policy in repertoire.worlds worlds instead",
    "record": "a map's record is repertoire.mcap in its run folder (hydra.run.dir=)",
    "web": "a map has no live page; its live line shows each batch",
    "foxglove": "a map is not streamed to Foxglove",
}


def _refuse_run_settings(argv: list[str]) -> None:
    """A run setting given to ``gaitlab repertoire`` would be accepted and do nothing: refused."""
    for arg in argv:
        key = arg.partition("=")[0].lstrip("+~")
        if arg.startswith("-") or "=" not in arg or key.split(".")[0] not in _NOT_FOR_MAPS:
            continue
        raise ConfigError(f"gaitlab repertoire does not use {arg}: {_NOT_FOR_MAPS[key.split('.')[0]]}; "
                          f"leave it out")


def _repertoire(argv: list[str]) -> int:
    if _HELP_FLAGS & set(argv):
        from gaitlab import console

        console.say(_REPERTOIRE_HELP)
        return 0
    _refuse_run_settings(argv)
    from gaitlab.runfolder import MAP_COMMAND

    return _run(argv, job=_repertoire_task, job_name=MAP_COMMAND)


_REPERTOIRE_HELP = """\
usage: gaitlab repertoire [KEY=VALUE ...]

Build a behaviour-performance map in simulation with MAP-Elites: the run folder gets repertoire.mcap,
the prior of `gaitlab optimiser=ite optimiser.repertoire=FOLDER` on the robot (docs/adaptation.md).
  gait=G robot=R               the gait to map and the simulator to map it on (pymunk or mujoco)
  repertoire.evaluations=N     policies to evaluate (whole batches of repertoire.batch)
  repertoire.worlds=K          perturbed worlds each policy is scored in (mean fitness and descriptors)
  repertoire.workers=W         local worker processes (0: one per core)
  repertoire.cluster=ADDRESS   a Dask scheduler's address: evaluate on its workers instead
  seed=S                       seeds MAP-Elites and the worlds' noise
`gaitlab repertoire.cells=[30,30] --help` lists every setting; `gaitlab resume FOLDER` finishes a map cut off."""


def _repertoire_task(cfg: Any, registry: Registry) -> None:
    """One Hydra job of ``gaitlab repertoire``: a map built in the job's output folder."""
    from hydra.core.hydra_config import HydraConfig

    from gaitlab import composition, console
    from gaitlab.repertoire.build import build
    from gaitlab.recording.maps import MAP_RECORD
    from gaitlab.runfolder import command_line, locked, refusals_leave_no_config

    hydra_cfg = HydraConfig.get()
    out_dir = Path(hydra_cfg.runtime.output_dir)
    try:
        with locked(out_dir, command_line()), refusals_leave_no_config(out_dir, MAP_RECORD, hydra_cfg.output_subdir):
            run_plan = composition.plan(cfg, registry)
            with _map_stops(out_dir):
                summary = build(run_plan, out_dir, say=console.say_logged if cfg.live else None)
    except GaitlabError as exc:
        sys.exit(_report(exc))  # inside Hydra: exit here, or Hydra prints its own traceback
    _say_map(summary)


@contextlib.contextmanager
def _map_stops(folder: Path) -> Iterator[None]:
    """A map build stopped by Ctrl-C, SIGTERM or SIGHUP: say where the finished batches are and
    exit 130, 143 or 129 (the batch in flight is evaluated again by the resume)."""
    from gaitlab.operator import SIGNAL_EXIT, SIGNAL_NAMES, signals_interrupt
    from gaitlab.recording.maps import MAP_RECORD

    with signals_interrupt() as caught:
        try:
            yield
        except KeyboardInterrupt:
            sig = caught[0] if caught else signal.SIGINT
            print(f"gaitlab: map stopped by {SIGNAL_NAMES[sig]}; every finished batch is in "
                  f"{folder / MAP_RECORD}, and `gaitlab resume {folder}` goes on", file=sys.stderr)
            sys.exit(SIGNAL_EXIT[sig])


def _say_map(summary: Any) -> None:
    from gaitlab import console

    console.say_logged(f"map: {summary.elites}/{summary.cells} cells filled by {summary.evaluations} evaluations "
                       f"in {summary.elapsed_s:.1f} s on {summary.where}; best {summary.best:.4g}; {summary.path}")


def _resume_map(folder: str) -> int:
    from gaitlab import console
    from gaitlab.repertoire.build import resume
    from gaitlab.runfolder import command_line, locked

    run = Path(folder)
    where = run if run.is_dir() else run.parent
    with locked(where, command_line()), _log_into(where), _map_stops(where):
        _say_map(resume(folder, say=console.say_logged))
    return 0


# ----------------------------------------------------------------------------- help


_USAGE = """\
usage: gaitlab [-m] [KEY=VALUE ...]   run an optimisation; KEY=VALUE changes any setting below
       gaitlab COMMAND [ARGS ...]    `gaitlab COMMAND --help` for a command's own arguments"""

_OPTIONS = [
    ("-m, --multirun", "a sweep: one job per combination of comma-separated values, e.g. -m gait=interp3,osc"),
    ("--cfg job|hydra|all", "print the composed config and exit"),
    ("--hydra-help", "Hydra's own options (hydra.run.dir=PATH, hydra/launcher=joblib, ...)"),
    ("--version", "print gaitlab's version and exit"),
    ("-h, --help", "this help; with KIND=NAME (gait=osc --help) it shows that plugin's settings, with -m "
                   "each plugin and value the sweep chooses"),
]


def _help(overrides: list[str]) -> int:
    """The commands, the options, and every setting of the run the overrides describe."""
    from gaitlab import composition, console
    from gaitlab.registry import Registry

    registry = Registry.load()
    registry.warn_failures()
    registry.check_choices(overrides)
    composition.store_schemas(registry)
    # a replay's plugins are the log's (as the run it describes composes them), with their logged values
    logged = composition.replay_choices(overrides, registry)
    cfgs = composition.compose_jobs([*logged, *overrides], registry)
    if logged and not _swept_keys(overrides):   # a sweep's blocks are the log's plugins, at their defaults
        cfgs = [composition.replayed(cfg, registry, [*logged, *overrides]) for cfg in cfgs]
    console.say("\n".join([_USAGE, "", *_help_commands(), "", *_help_options(), "", *_help_settings(cfgs, registry)]))
    return 0


def _help_commands() -> list[str]:
    width = max(map(len, COMMANDS))
    return ["commands:", *(f"  {name:<{width}}  {command.summary}" for name, command in COMMANDS.items())]


def _help_options() -> list[str]:
    width = max(len(flag) for flag, _ in _OPTIONS)
    return ["options:", *(f"  {flag:<{width}}  {text}" for flag, text in _OPTIONS)]


def _help_settings(cfgs: list[Any], registry: Any) -> list[str]:
    """A block per chosen plugin (each plugin a sweep chooses), then the run's own settings: key =
    value (a swept key's values, comma-separated as -m takes them), help, allowed values."""
    from gaitlab.registry import KINDS
    from gaitlab.settings import RunConfig, setting_docs

    lines = ["plugins (KIND=NAME chooses another; `gaitlab plugins` lists where each comes from):"]
    lines += [f"  {kind:<9}  {', '.join(registry.names(kind))}" for kind in KINDS]
    for kind in KINDS:
        for name in _distinct(cfg[kind].name for cfg in cfgs):
            info = registry.get(kind, name)
            lines += ["", f"{kind}={info.name} ({info.distribution} {info.version}): {_first_line(info.cls)}"]
            lines += _setting_lines(setting_docs(info.cls.Config, kind), [c for c in cfgs if c[kind].name == name])
    lines += ["", "run settings:", *_setting_lines(setting_docs(RunConfig, skip=tuple(KINDS)), cfgs)]
    return lines


def _setting_lines(docs: list[Any], cfgs: list[Any]) -> list[str]:
    from omegaconf import OmegaConf

    shown = [(f"{d.key}={','.join(_distinct(_shown(OmegaConf.select(c, d.key)) for c in cfgs))}", d) for d in docs]
    width = min(40, max((len(text) for text, _ in shown), default=0))
    return [f"  {text:<{width}}  {d.help}{'  ' + d.allowed if d.allowed else ''}".rstrip() for text, d in shown]


def _distinct(values: Iterable[str]) -> list[str]:
    """The values in their first order, each once."""
    return list(dict.fromkeys(values))


def _shown(value: Any) -> str:
    from omegaconf import OmegaConf

    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value)
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {v}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(map(str, value)) + "]"
    return str(value) if value != "" else "''"


def _first_line(documented: object) -> str:
    return (documented.__doc__ or "").strip().split("\n", 1)[0]


def _first_paragraph(documented: object) -> str:
    return " ".join((documented.__doc__ or "").strip().split("\n\n", 1)[0].split())


# ----------------------------------------------------------------------------- commands


class _Command:
    """A subcommand: what runs it and the line ``gaitlab --help`` shows for it."""

    def __init__(self, run: Callable[[list[str]], int], summary: str):
        self.run, self.summary = run, summary


COMMANDS: dict[str, _Command] = {
    "plugins": _Command(_plugins, "list every installed plugin: kind, name, distribution, version"),
    "check": _Command(_check, "run the conformance checks on installed plugins (KIND NAME ...; all by default)"),
    "resume": _Command(_resume, "continue a run that was cut off (Ctrl-C, crash, power cut) in the same record"),
    "play": _Command(_play, "play a run's recommended gait (or one of its trials) again, on any robot"),
    "report": _Command(_report_command, "PNG figures and a Markdown summary of a run or a sweep"),
    "serve": _Command(_serve, "the live page of a recorded run or sweep, also one still being written"),
    "repertoire": _Command(_repertoire, "build a behaviour-performance map in simulation (MAP-Elites), the prior of "
                                        "optimiser=ite"),
    "calibrate": _Command(_calibrate, "find and save one servo's safe range on the robot, with a person watching"),
}


if __name__ == "__main__":
    main()
