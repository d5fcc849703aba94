"""``ReplayRobot``: the attempts of a recorded run, answered again from the log."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gaitlab.contracts import JointTable, Motion, Protocol, Robot, Telemetry
from gaitlab.errors import ConfigError, LinkFaultError, RobotError
from gaitlab.events import Outcome, Stage, TrialEvent
from gaitlab.settings import setting

if TYPE_CHECKING:  # the MCAP reader is imported when a log is read, not when the plugin registers
    from gaitlab.recording import RecordedEvent

#: answers, in the order they are tried
LOGGED, REPEAT, NEAREST = "logged", "repeat", "nearest"
#: stages of a logged attempt at which the robot was asked to play (not render or limit failures)
_PLAYED = (Stage.ROBOT, Stage.MEASURED, Stage.DETECTOR, Stage.OPERATOR, Stage.FITNESS)
#: verdicts a replay gives again, because no replayed telemetry can reproduce them: the robot's own
#: (a topple, a safety stop) and the operator's
_VERDICT_STAGES = (Stage.MEASURED, Stage.OPERATOR)


@dataclass
class ReplayConfig:
    """Which log to answer from and when a table counts as one that was logged."""

    log: str = setting("", path=True, help="the record (trials.mcap) of the run to replay")
    match_deg: float = setting(0.01, low=0.0, high=10.0,
                               help="a table within this many degrees (every angle) of a logged one is that table")


class ReplayRobot(Robot[ReplayConfig]):
    """Answers each attempt from a recorded run; see :mod:`gaitlab.plugins.robots.replay`."""

    name = "replay"

    def __init__(self, config: ReplayConfig | None = None, seed: int = 0):
        super().__init__(config, seed)
        self.logged: list[RecordedEvent] = []          # every attempt the logged robot played, in order
        self.measured: list[int] = []                  # positions in logged of those with telemetry
        self.steps: list[np.ndarray] = []              # per measured attempt, the table step of each command row
        self.commands = np.zeros((0, 0, 0))            # their commands, stacked, each row at its step
        self.by_index: dict[int, list[int]] = {}       # robot index -> positions in logged, in order
        self.calls: Counter[int] = Counter()           # calls so far per robot index
        self.answers: Counter[str] = Counter()
        self.protocol: dict[str, Any] = {}
        self.facts: dict[str, str] = {}

    @classmethod
    def replays(cls, config: ReplayConfig) -> str:
        return config.log

    @classmethod
    def conformance_config(cls) -> ReplayConfig | None:
        """A config for the conformance checks when ``GAITLAB_REPLAY_LOG`` names a log recorded with their
        protocol (protocol.steps=20 protocol.cycles=1), else None."""
        log = os.environ.get("GAITLAB_REPLAY_LOG")
        return ReplayConfig(log=log) if log else None

    @property
    def joints(self) -> tuple[str, ...]:
        """The logged joints (known once connected)."""
        return self.logged[self.measured[0]].telemetry.joints if self.measured else ()

    # ------------------------------------------------------------------ lifecycle

    def connect(self) -> None:
        """Read the log: every attempt the logged robot played, and the facts it was recorded with."""
        if not self.config.log:
            raise RobotError("robot.log is not set; give the record to replay, robot.log=<run folder>/trials.mcap")
        from gaitlab.recording import read_record

        record = read_record(self.config.log)
        self.logged = [e for e in record.events if e.event.stage in _PLAYED]
        self.measured = [i for i, e in enumerate(self.logged) if len(e.telemetry.command_t)]
        if not self.measured:
            raise RobotError(f"robot.log={self.config.log} holds no measured trial; replay a run that recorded some")
        if record.problem:
            print(f"gaitlab: robot.log={self.config.log} is damaged or cut off ({record.problem}); replaying its "
                  f"{len(self.measured)} readable measured attempts", file=sys.stderr)
        self.protocol = json.loads(record.metadata.get("gaitlab", {}).get("protocol", "{}"))
        measured = [self.logged[i] for i in self.measured]
        self.steps = [_played_steps(e.telemetry, self.protocol) for e in measured]
        self.commands = _stack_commands(measured, self.steps, self.config.log)
        for position, recorded in enumerate(self.logged):
            self.by_index.setdefault(recorded.event.robot_index, []).append(position)
        self.facts = record.metadata.get("robot", {})
        super().connect()

    def rest(self, seconds: float) -> None:
        """Nothing to move."""

    def _run_trial(self, table: JointTable, protocol: Protocol, trial_index: int) -> Telemetry:
        self._check_fits(table, protocol)
        commanded = np.tile(np.asarray(table.angles, dtype=float), (protocol.cycles, 1))
        logged = self._logged_attempt(trial_index)
        if logged is not None and logged not in self.measured:
            self._replay_failure(self.logged[logged].event)
        position, answer, distance = self._answer(commanded, logged)
        self.answers[answer] += 1
        return self._telemetry(position, commanded, protocol, answer, distance)

    # ------------------------------------------------------------------ what the log says

    def _logged_attempt(self, trial_index: int) -> int | None:
        """The logged attempt (its position) this call corresponds to: the log's next for this index."""
        positions = self.by_index.get(trial_index, [])
        call = self.calls[trial_index]
        self.calls[trial_index] += 1
        return positions[call] if call < len(positions) else None

    def _replay_failure(self, event: TrialEvent) -> None:
        """A logged attempt that failed on the robot fails here the same way."""
        self.answers[LOGGED] += 1
        if event.outcome is Outcome.LINK_FAULT:
            raise LinkFaultError(f"as logged: {event.reason}")
        raise RobotError(f"as logged: {event.reason}")

    def _check_fits(self, table: JointTable, protocol: Protocol) -> None:
        if tuple(table.joints) != self.joints:
            raise ConfigError(f"joint table has joints {', '.join(table.joints)}; robot.log was recorded with "
                             f"{', '.join(self.joints)} (use a gait for those joints)")
        recorded = {k: self.protocol.get(k) for k in ("steps", "cycles", "step_period_s")}
        asked = {k: getattr(protocol, k) for k in recorded}
        if any(recorded[k] is not None and recorded[k] != asked[k] for k in recorded):
            fix = " ".join(f"protocol.{k}={v}" for k, v in recorded.items() if v is not None)
            raise ConfigError(f"robot.log was recorded with protocol {recorded}, this run asks {asked}; "
                             f"replay it with {fix}")

    def _answer(self, commanded: np.ndarray, logged: int | None) -> tuple[int, str, float]:
        """(the measured attempt to answer with, by its position in ``measured``; how it was chosen;
        RMS distance in degrees)."""
        # The log holds angles rounded to 1e-3 degrees; round the same way before comparing.
        # An attempt cut short (a topple ends the trial), or one whose board skipped steps, is
        # compared over the steps it played.
        diff = _rows(self.commands, len(commanded)) - np.round(commanded, 3)[None]
        worst = np.nanmax(np.abs(diff), axis=(1, 2))
        rms = np.sqrt(np.nanmean(diff ** 2, axis=(1, 2)))
        matches = np.flatnonzero(worst <= self.config.match_deg)
        if logged is not None:
            position = self.measured.index(logged)
            if position in matches:
                return position, LOGGED, float(rms[position])
        if len(matches):
            rng = np.random.default_rng(np.random.SeedSequence([self.seed, int(self.calls.total())]))
            position = int(rng.choice(matches))
            return position, REPEAT, float(rms[position])
        position = int(np.argmin(rms))
        return position, NEAREST, float(rms[position])

    def _telemetry(self, position: int, commanded: np.ndarray, protocol: Protocol,
                   answer: str, distance: float) -> Telemetry:
        source = self.logged[self.measured[position]]
        logged, event = source.telemetry, source.event
        played = self.steps[position]
        played = played[played < len(commanded)]
        commanded = commanded[played]   # the steps the logged attempt played: none it skipped, none after it ended
        command_t = logged.command_t if len(logged.command_t) == len(commanded) else \
            played * protocol.step_period_s
        info = {"robot": "replay", "replay": {"answer": answer, "source": f"{event.kind.value} {event.number}",
                                              "source_attempt": event.attempt, "source_robot_index": event.robot_index,
                                              "distance_deg": distance, "logged_fitness": event.fitness},
                "logged_info": event.info}
        telemetry = Telemetry(encoder_t=logged.encoder_t.copy(), encoder_counts=logged.encoder_counts.copy(),
                              command_t=np.asarray(command_t, dtype=float).copy(), command_deg=commanded,
                              joints=logged.joints, signals={k: dataclasses.replace(s) for k, s in logged.signals.items()},
                              info=info, faults=list(event.faults))
        if answer == LOGGED and event.stage in _VERDICT_STAGES and event.outcome is not Outcome.OK:
            telemetry.outcome, telemetry.reason = event.outcome.value, f"as logged: {event.reason}"
        return telemetry

    # ------------------------------------------------------------------ the logged robot's facts

    def motion(self) -> Motion | None:
        """The logged robot's geometry, so the exploit detector checks the trials as it did."""
        data = json.loads(self.facts.get("gaitlab.motion", "null"))
        return Motion.from_json(data) if data else None

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        """The logged robot's joint limits, so the same tables are refused."""
        limits = json.loads(self.facts.get("gaitlab.joint_limits", "{}"))
        return {joint: (float(low), float(high)) for joint, (low, high) in limits.items()}

    @property
    def resolution_deg(self) -> float:
        return float(json.loads(self.facts.get("gaitlab.resolution_deg", "0")))

    def summary(self) -> str:
        counts = ", ".join(f"{self.answers[a]} {a}" for a in (LOGGED, REPEAT, NEAREST))
        return f"replay: answers {counts} (robot.log={self.config.log})"

    def describe(self) -> dict[str, Any]:
        """The log replayed: its path, SHA-256, attempts and protocol."""
        facts: dict[str, Any] = {"backend": "replay", "log": str(self.config.log), "match_deg": self.config.match_deg}
        if self.logged:
            facts.update(log_sha256=_sha256(Path(self.config.log)), log_attempts=len(self.logged),
                         log_protocol=json.dumps(self.protocol), joints=list(self.joints))
        return facts


def _played_steps(telemetry: Telemetry, protocol: dict[str, Any]) -> np.ndarray:
    """The step of the played table (cycles included) each logged command row is, from its time.

    A board whose loop stalled skips the steps it missed rather than play them late (and the
    serial robot's stream mode does the same on the host), so the rows after a skip are later
    steps: a row is step floor(t / step period) (a step is applied at its time or within the step
    after it). Rows whose times cannot say (no step period in the log, times that do not advance a
    step a row, or a step past the trial) are taken to be consecutive steps from the first.
    """
    rows = len(telemetry.command_deg)
    consecutive = np.arange(rows)
    period = float(protocol.get("step_period_s") or 0.0)
    total = int(protocol.get("steps") or 0) * int(protocol.get("cycles") or 0)
    times = np.asarray(telemetry.command_t, dtype=float)
    if not rows or not period or len(times) != rows:
        return consecutive
    steps = np.floor(times / period + 1e-6).astype(int)   # 1e-6: 0.075 / 0.025 is 2.9999999999999996
    if steps[0] < 0 or np.any(np.diff(steps) < 1) or (total and steps[-1] >= total):
        return consecutive
    return steps


def _stack_commands(measured: list[RecordedEvent], steps: list[np.ndarray], log: str) -> np.ndarray:
    """Every measured logged attempt's commands as one (attempts, rows, joints) array, each row at
    the step it played (``steps``). The steps an attempt never played (skipped by a stalled board,
    or after it ended early, a topple) are NaN."""
    widths = {t.telemetry.command_deg.shape[1] for t in measured}
    if len(widths) != 1 or 0 in widths:
        raise RobotError(f"robot.log={log} holds attempts commanding {sorted(widths)} joints; replay needs the "
                         f"same joints throughout the log")
    rows = max(int(at[-1]) + 1 for at in steps)
    stacked = np.full((len(measured), rows, widths.pop()), np.nan)
    for k, (recorded, at) in enumerate(zip(measured, steps)):
        stacked[k, at] = np.asarray(recorded.telemetry.command_deg, dtype=float)
    return stacked


def _rows(commands: np.ndarray, rows: int) -> np.ndarray:
    """(attempts, rows, joints) commands cut or NaN-padded to ``rows`` rows."""
    out = np.full((commands.shape[0], rows, commands.shape[2]), np.nan)
    kept = min(rows, commands.shape[1])
    out[:, :kept] = commands[:, :kept]
    return out


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
