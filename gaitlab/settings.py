"""Typed, range-checked settings.

A plugin's ``Config`` is a plain dataclass. Hydra's ConfigStore checks types as configs are
composed (``gait.steps=five`` fails there); :func:`setting` adds the range or the choices a
value must respect, and :func:`check_config` enforces them before any trial runs. A number must
be finite (``nan`` passes every range comparison, so it is refused first) unless its setting
says ``finite=False``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import MISSING, dataclass, field
from typing import Any

from gaitlab.errors import ConfigError
from gaitlab.runfolder import check_record_name


def setting(default: Any = MISSING, *, low: float | None = None, high: float | None = None,
            choices: tuple[Any, ...] | None = None, help: str = "", finite: bool = True,
            path: bool | tuple[str, ...] = False) -> Any:
    """A dataclass field with a documented, checked range (applied to each item of a list or
    each value of a dict). ``finite=False`` lets the value be ``nan``, ``inf`` or ``-inf``.
    ``path=True``: a file or folder the run reads; one that exists is made absolute before the
    run starts, so its record (a resume, a replay, a report) finds it from any folder. A tuple
    of words (``path=("off",)``) is that, but those words are the setting's own values, never
    paths, whatever the folder holds."""
    meta = {"low": low, "high": high, "choices": choices, "help": help, "finite": finite, "path": path}
    if isinstance(default, (list, dict)):
        value = default
        return field(default_factory=lambda: type(value)(value), metadata=meta)
    return field(default=default, metadata=meta)


def check_config(config: Any, prefix: str) -> None:
    """Raise ConfigError naming the first key whose value breaks its declared range."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        key = f"{prefix}.{f.name}" if prefix else f.name
        if dataclasses.is_dataclass(value):
            check_config(value, key)
            continue
        for item in _items(value):
            _check_value(key, item, f.metadata)


def _items(value: Any) -> list[Any]:
    if isinstance(value, (list, tuple)):
        return list(value)
    if isinstance(value, dict):
        return list(value.values())
    return [value]


def _check_value(key: str, value: Any, meta: Any) -> None:
    if isinstance(value, float) and not math.isfinite(value) and meta.get("finite", True):
        low, high = meta.get("low"), meta.get("high")
        raise ConfigError(f"{key}={value} is not a finite number; set {key} to a number in {_range(low, high)}")
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(f"{key}={value!r} is not allowed; choose one of {', '.join(map(str, choices))}")
    low, high = meta.get("low"), meta.get("high")
    if value is None or (low is None and high is None):
        return
    if (low is not None and value < low) or (high is not None and value > high):
        raise ConfigError(f"{key}={value} is out of range; set {key} to a value in {_range(low, high)}")


def _range(low: float | None, high: float | None) -> str:
    return f"[{'-inf' if low is None else low}, {'inf' if high is None else high}]"


def describe_range(config_cls: type, name: str) -> str:
    """The documented range of a field, for help text."""
    meta = {f.name: f.metadata for f in dataclasses.fields(config_cls)}[name]
    return _range(meta.get("low"), meta.get("high"))


@dataclass(frozen=True)
class SettingDoc:
    """One setting as ``gaitlab --help`` shows it: its dotted key, help text and allowed values."""

    key: str
    help: str
    allowed: str


def setting_docs(config_cls: type, prefix: str = "", skip: tuple[str, ...] = ()) -> list[SettingDoc]:
    """Every setting of a Config dataclass (nested dataclasses included, as dotted keys)."""
    docs = []
    for f in dataclasses.fields(config_cls):
        key = f"{prefix}.{f.name}" if prefix else f.name
        if f.name in skip:
            continue
        nested = _nested_dataclass(f)
        if nested is not None:
            docs += setting_docs(nested, key)
        else:
            docs.append(SettingDoc(key, f.metadata.get("help", ""), _allowed(f.metadata)))
    return docs


def _nested_dataclass(f: dataclasses.Field[Any]) -> type | None:
    default = f.default_factory() if f.default_factory is not MISSING else f.default
    return type(default) if dataclasses.is_dataclass(default) else None


def _allowed(meta: Any) -> str:
    if meta.get("choices") is not None:
        return "one of " + ", ".join(map(str, meta["choices"]))
    low, high = meta.get("low"), meta.get("high")
    allowed = "" if low is None and high is None else _range(low, high)
    if not meta.get("finite", True):
        allowed += (" " if allowed else "") + "(nan and inf allowed)"
    return allowed


# ----------------------------------------------------------------------------- run-level schema


@dataclass
class ProtocolConfig:
    """The trial protocol of seed report section 7.3, the default for every robot."""

    steps: int = setting(200, low=2, high=100_000, help="discrete joint-angle sets per cycle")
    step_period_s: float = setting(0.025, low=0.001, high=10.0, help="seconds per step")
    cycles: int = setting(3, low=1, high=1000, help="times the table is played per trial")
    rest_s: float = setting(3.0, low=0.0, high=600.0, help="rest pose after each trial")


@dataclass
class OutcomeRule:
    """What the run does with a trial of one outcome: re-run it up to ``retries`` times (retries
    do not count against the budget), then ``then``: ``tell`` the measured fitness, ``penalise``
    (tell ``penalty`` instead), ``drop`` it (the optimiser is not told) or ``stop`` the run
    cleanly (``gaitlab resume`` runs the trial again)."""

    retries: int = setting(0, low=0, high=100, help="times a trial with this outcome is run again first")
    then: str = setting("penalise", choices=("tell", "penalise", "drop", "stop"),
                        help="after the retries: tell the fitness, tell the penalty, tell nothing, or stop the run")
    penalty: float = setting(0.0, low=-1e12, high=1e12, help="the fitness told for a penalised trial")


@dataclass
class RefusedRule(OutcomeRule):
    """The rule for a refused trial: never run again (the same table would be refused again), so
    its ``retries`` is always 0 and setting it is refused rather than ignored."""

    retries: int = setting(0, low=0, high=0, help="always 0: a refused trial is never run again (the same table "
                                                  "would be refused again)")


def _rule(retries: int, then: str, penalty: float = 0.0, rule: type[OutcomeRule] = OutcomeRule) -> Any:
    return field(default_factory=lambda: rule(retries, then, penalty))


@dataclass
class OutcomesConfig:
    """The rule per trial outcome (``ok`` is always told its fitness); see :mod:`gaitlab.outcomes`."""

    invalid: OutcomeRule = _rule(1, "penalise")      # rejected by the operator: once more, then penalise
    toppled: OutcomeRule = _rule(0, "penalise")      # the robot fell: the gait did it, penalise
    refused: RefusedRule = _rule(0, "penalise", rule=RefusedRule)   # beyond the joint limits: never retried
    link_fault: OutcomeRule = _rule(3, "stop")       # the link failed for good: retry, then stop (resumable)
    aborted: OutcomeRule = _rule(0, "drop")          # a safety stop says nothing about the gait
    suspect: OutcomeRule = _rule(0, "penalise")      # the exploit detector fired: penalise and flag it
    fault: OutcomeRule = _rule(0, "stop")            # a plugin misbehaved: stop, resumable once it is fixed


@dataclass
class ExploitConfig:
    """The exploit detector (report 9.1.6; :mod:`gaitlab.exploits`). Its push, coast and lift
    checks measure, per wheel, the travel the commanded feet cannot explain, and a small model
    trained on simulator trials scores each wheel from them; a trial is suspect when a wheel's
    score passes ``threshold``, when a wheel turns faster than ``max_speed_factor`` times the
    fastest push the servos can make, or when at least ``roll_share`` of a wheel's count (and
    ``roll_min_m``) is travel no push explains: a roll down a slope. docs/real-robot.md gives
    the false-alarm and detection rates at the default, measured by benchmarks/exploits.py on
    seeds the model never saw."""

    enabled: bool = setting(True, help="check each trial's encoder trace for wheel spin")
    threshold: float = setting(0.5, low=0.0, high=1.0,
                               help="a wheel whose spin score passes this makes the trial suspect; 0.5 is the "
                                    "measured operating point, higher flags less")
    max_speed_factor: float = setting(1.5, low=0.1, high=100.0, help="multiplier on the servos' fastest push speed")
    roll_share: float = setting(0.8, low=0.0, high=10.0,
                                help="a wheel whose count is at least this share travel no push explains rolled on "
                                     "its own (down a slope); higher flags less")
    roll_min_m: float = setting(2.0, low=0.0, high=1000.0,
                                help="the least unexplained travel (m) that counts as rolling on its own (1000: "
                                     "never)")


@dataclass
class RetestConfig:
    """Incumbent re-test: the ``top`` best policies (the optimiser's pick first) are run
    ``repeats`` more times at the end, and every ``every`` trials if set; nothing is told."""

    top: int = setting(0, low=0, high=100, help="policies re-tested (0: no re-test)")
    repeats: int = setting(3, low=1, high=100, help="runs of each re-tested policy")
    every: int = setting(0, low=0, high=1_000_000, help="also re-test every this many trials (0: only at the end)")


@dataclass
class ConsoleConfig:
    """The operator console of robots that need a person (see docs/real-robot.md)."""

    review_s: float = setting(5.0, low=0.0, high=3600.0, help="window after a trial to mark it invalid")
    button: bool = setting(False, help="the robot's button (where it has one) also means ready")
    confirm_retries: bool = setting(True, help="ask for a reset before an attempt is run again (the robot "
                                                     "may be anywhere after a fault); false runs retries at once")


@dataclass
class WebConfig:
    """The live page of a run (:mod:`gaitlab.web`): trials, fitness, the operator's buttons."""

    enabled: bool = setting(False, help="serve the run's live page (the URL is printed at start)")
    host: str = setting("127.0.0.1", help="address to listen on; any but a loopback one (0.0.0.0: the lab "
                                          "network) needs the token printed in the URL")
    port: int = setting(8765, low=0, high=65535, help="port to listen on (0: any free port)")


@dataclass
class FoxgloveConfig:
    """A live stream of the record's topics to Foxglove (:mod:`gaitlab.foxglove`)."""

    enabled: bool = setting(False, help="stream the run live to Foxglove over its WebSocket protocol")
    host: str = setting("127.0.0.1", help="address the Foxglove WebSocket server listens on")
    port: int = setting(8766, low=0, high=65535, help="port of the Foxglove WebSocket server (0: any free port)")
    samples: str = setting("auto", choices=("auto", "on", "off"),
                           help="per-sample topics in the record (/encoder/sample, /tf, /scene) for Foxglove's "
                                "Plot and 3D panels: auto = on for robots that are not simulators (they cost "
                                "a simulated trial more than its physics)")


@dataclass
class RepertoireConfig:
    """``gaitlab repertoire``: a behaviour-performance map built in simulation with MAP-Elites
    (docs/adaptation.md). A run ignores these settings."""

    evaluations: int = setting(20_000, low=1, high=100_000_000,
                               help="policies evaluated, rounded up to whole batches (each in every world)")
    worlds: int = setting(1, low=1, high=1000,
                          help="perturbed worlds (noise seeds) each policy is scored in: its fitness and "
                               "descriptors are the mean over them, so the map holds robust gaits")
    batch: int = setting(32, low=1, high=100_000, help="policies MAP-Elites asks for at once (shared among the workers)")
    workers: int = setting(0, low=0, high=4096,
                           help="local worker processes (0: one per core); ignored with repertoire.cluster")
    cluster: str = setting("", help="address of a Dask distributed scheduler, e.g. tcp://10.0.0.5:8786, to "
                                    "evaluate on its workers ('' evaluates on this machine)")
    descriptors: str = setting("feet", choices=("feet", "wheels"),
                               help="what places a gait in the grid: feet (duty factor, stride and press of the "
                                    "commanded feet) or wheels (forward and turning speed from the encoders)")
    cells: list[int] = setting([20, 20], low=1, high=1000, help="with descriptors=wheels: grid cells along (speed, turn)")
    feet_cells: list[int] = setting([8, 8, 8], low=1, high=1000,
                                    help="with descriptors=feet: grid cells along (duty, stride, press), each over [0, 1]")
    speed_range: list[float] = setting([-0.05, 0.15], low=-100.0, high=100.0,
                                       help="forward speed (m/s) the grid spans; faster or slower gaits go in the edge cells")
    turn_range: list[float] = setting([-0.01, 0.01], low=-100.0, high=100.0,
                                      help="turning speed (m/s, half the wheels' speed difference) the grid spans")
    iso_sigma: float = setting(0.05, low=0.0, high=1.0, help="MAP-Elites mutation: isotropic spread (unit cube)")
    line_sigma: float = setting(0.2, low=0.0, high=10.0, help="MAP-Elites mutation: spread along the line between two elites")
    emitter: str = setting("isoline", choices=("isoline", "cma-me"),
                           help="what proposes each batch: isoline (the Iso+LineDD mutation of elites) or cma-me "
                                "(CMA-ES emitters ranked by archive improvement, which climb to better elites)")
    cma_emitters: int = setting(4, low=1, high=1000,
                                help="with emitter=cma-me: CMA-ES emitters sharing each batch (at least 2 policies each)")
    cma_sigma: float = setting(0.15, low=1e-6, high=1.0, help="with emitter=cma-me: each emitter's initial step (unit cube)")


@dataclass
class RunConfig:
    """The top level of a gaitlab run; the four plugin groups are filled by Hydra."""

    gait: Any = MISSING
    optimiser: Any = MISSING
    fitness: Any = MISSING
    robot: Any = MISSING
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    budget: int = setting(100, low=1, high=1_000_000, help="trials in the run")
    seed: int = setting(0, low=0, high=2**32 - 1, help="seeds the optimiser and the robot's noise")
    record: str = setting("trials.mcap", help="file name of the run's MCAP record")
    prior: str = setting("", help="earlier runs of the same gait to warm-start from, comma-separated run folders or "
                                  "records: observations when on the same robot and world, prior knowledge otherwise")
    live: bool = setting(True, help="print a line per trial")
    budget_minutes: float = setting(0.0, low=0.0, high=1e7,
                                    help="stop starting trials after this much wall time (0: no time limit)")
    operator: str = setting("auto", choices=("auto", "on", "off"),
                            help="operator console: auto = on for robots that need a person (serial), off for the simulator")
    limits: str = setting("clip", choices=("clip", "refuse"),
                          help="a table beyond the robot's joint limits: clip it to them (what is played and recorded "
                               "is the clipped table) or refuse it (outcome refused, nothing moves)")
    outcomes: OutcomesConfig = field(default_factory=OutcomesConfig)
    exploits: ExploitConfig = field(default_factory=ExploitConfig)
    retest: RetestConfig = field(default_factory=RetestConfig)
    console: ConsoleConfig = field(default_factory=ConsoleConfig)
    web: WebConfig = field(default_factory=WebConfig)
    foxglove: FoxgloveConfig = field(default_factory=FoxgloveConfig)
    repertoire: RepertoireConfig = field(default_factory=RepertoireConfig)


def check_retest(retest: RetestConfig) -> None:
    """Periodic re-tests need policies to re-test: ``retest.every`` with ``retest.top=0`` would
    be accepted and re-test nothing."""
    if retest.every and not retest.top:
        raise ConfigError(f"retest.every={retest.every} re-tests nothing while retest.top=0; set retest.top to the "
                          f"number of policies to re-test (e.g. retest.top=3), or leave retest.every at 0")


def check_run_config(config: RunConfig) -> None:
    """Check the run-level settings (plugin settings are checked by their plugins' schemas)."""
    check_refusals_not_retried(config.outcomes)
    for section in ("protocol", "outcomes", "exploits", "retest", "console", "web", "foxglove", "repertoire"):
        check_config(getattr(config, section), section)
    for key in ("budget", "seed", "budget_minutes", "operator", "limits"):
        meta = {f.name: f.metadata for f in dataclasses.fields(RunConfig)}[key]
        _check_value(key, getattr(config, key), meta)
    check_record_name(config.record)


def check_refusals_not_retried(outcomes: OutcomesConfig) -> None:
    """Refuse ``outcomes.refused.retries`` other than 0 with the reason, not just its range: a
    refused table was never played, and the same table would be refused again."""
    retries = outcomes.refused.retries
    if retries != 0:
        raise ConfigError(f"outcomes.refused.retries={retries} cannot be set: a refused trial is never retried "
                          f"(nothing was played, and the same table would be refused again); leave it at 0 "
                          f"(outcomes.refused.retries=0) and choose what is told with outcomes.refused.then")
