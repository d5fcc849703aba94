"""One attempt at a policy, start to finish: render -> limit -> robot -> score -> classify.

:class:`TrialExecutor` turns a policy into a :class:`~gaitlab.events.TrialEvent` and the
telemetry it measured. Whatever goes wrong becomes the event's outcome, with the stage where
it happened and a reason that names the plugin, never an exception out of the run:

| stage    | what can go wrong                                     | outcome      |
|----------|-------------------------------------------------------|--------------|
| render   | the gait raises, or its table has the wrong shape, NaN | ``fault``    |
| limits   | a joint beyond the robot's limits (``limits=refuse``)  | ``refused``  |
| robot    | the link fails for good                                | ``link_fault`` |
| robot    | the robot will not play the table (``RobotError``)     | ``refused``  |
| robot    | the robot raises anything else, or bad telemetry       | ``fault``    |
| any      | a ``ConfigError``: the config cannot work with it      | the run ends with that one line |
| robot    | a second Ctrl-C while it plays                         | ``aborted``  |
| fitness  | the fitness raises, or returns NaN or infinity         | ``fault``    |
| measured | the robot's own verdict (a topple, a safety stop)      | as it says   |
| detector | the encoder trace is one the legs cannot make          | ``suspect``  |

Before the limit check the table is rounded to the robot's resolution (whole degrees on the
serial robot), so the angles checked are the angles played; limits are compared with a
tolerance far below any servo's resolution, so float noise (180.00000000000003) is not a breach.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import orjson

from gaitlab import exploits
from gaitlab.contracts import Fitness, Gait, JointTable, Protocol, Robot, Score, Telemetry
from gaitlab.errors import ConfigError, LinkFaultError, PluginError, RobotError
from gaitlab.events import Kind, Outcome, Stage, TrialEvent, robot_index

#: told of an attempt's encoder samples while its trial runs: (the attempt's event, t, counts)
LiveSamples = Callable[[TrialEvent, np.ndarray, np.ndarray], None]
#: how far past a joint limit an angle may be and still count as inside it (degrees)
LIMIT_TOLERANCE_DEG = 1e-6


@dataclass
class Measured:
    """One attempt: its event and the telemetry behind it (empty when the robot did not move).

    ``interrupted``: a second Ctrl-C abandoned it; the run records it, then stops at once."""

    event: TrialEvent
    telemetry: Telemetry
    interrupted: bool = False


def _outside(angles: np.ndarray, low: float, high: float) -> np.ndarray:
    """Which angles breach ``[low, high]`` by more than float noise (:data:`LIMIT_TOLERANCE_DEG`)."""
    return (angles < low - LIMIT_TOLERANCE_DEG) | (angles > high + LIMIT_TOLERANCE_DEG)


class _Closed(Exception):
    """The attempt ends early with this outcome (nothing after its stage runs)."""

    def __init__(self, outcome: Outcome, stage: Stage, reason: str, interrupted: bool = False,
                 telemetry: Telemetry | None = None, faults: list[dict[str, Any]] | None = None):
        super().__init__(reason)
        self.outcome, self.stage, self.reason, self.interrupted = outcome, stage, reason, interrupted
        self.telemetry = telemetry  # what the robot measured before the attempt failed, if it moved
        self.faults = faults or []  # the link faults of an attempt lost on the link


class TrialExecutor:
    """Plays policies on the robot and classifies each attempt (see the module's table).

    ``names`` says how each plugin is named in reasons, e.g. ``gait 'wave' (gaitlab-wave 0.2)``;
    ``live``, when set, is told of each attempt's encoder samples as the robot hands them out.
    """

    live: LiveSamples | None = None

    def __init__(self, gait: Gait[Any], fitness: Fitness[Any], robot: Robot[Any], protocol: Protocol,
                 settings: Any, names: dict[str, str]):
        self.gait, self.fitness, self.robot = gait, fitness, robot
        self.protocol, self.settings, self.names = protocol, settings, names
        self.parameter_names = tuple(p.name for p in gait.parameters)

    def physical(self, policy: np.ndarray) -> dict[str, float]:
        """The policy in each parameter's physical unit, by name."""
        return {name: float(v) for name, v in zip(self.parameter_names, self.gait.to_physical(policy))}

    def clipped(self, policy: np.ndarray) -> list[str]:
        """Where the robot's limits change the policy's table, a note per joint (empty when it fits).

        A summary prints the gait's own parameters; these notes say what the robot plays instead,
        e.g. ``coxa_l 4 of 8 steps clipped to [49, 131] deg``, without playing anything."""
        try:
            table = self._rounded(self._render(policy))
        except _Closed:
            return []
        what = "outside" if self.settings.limits == "refuse" else "clipped to"
        limits = self.robot.joint_limits()
        notes = []
        for column, joint in enumerate(table.joints):
            low, high = limits.get(joint, (-math.inf, math.inf))
            outside = int(np.sum(_outside(table.angles[:, column], low, high)))
            if outside:
                notes.append(f"{joint} {outside} of {table.steps} steps {what} [{low:g}, {high:g}] deg")
        return notes

    def table_to_play(self, policy: np.ndarray) -> JointTable:
        """The table the robot would be sent for ``policy``, as :meth:`attempt` makes it (rendered,
        rounded to the robot's resolution, within its limits), or the one-line reason it would
        send none: a gait fault (:class:`PluginError`) or a refusal under ``limits=refuse``."""
        try:
            return self._table(policy)
        except _Closed as closed:
            if closed.outcome is Outcome.FAULT:
                raise PluginError(closed.reason) from None
            raise ConfigError(f"the robot would not play it: {closed.reason}") from None

    def attempt(self, kind: Kind, number: int, attempt: int, policy: np.ndarray) -> Measured:
        """Run one attempt and return its event (outcome, fitness, timings) and telemetry."""
        event = TrialEvent(kind=kind, number=number, policy=np.asarray(policy, dtype=float).tolist(), attempt=attempt,
                           gait=self.gait.name, physical=self.physical(policy), robot_index=robot_index(kind, number),
                           started_at=time.time())
        t0 = time.monotonic()
        table = None
        try:
            table = self._table(policy)
            telemetry = self._play(table, event)
            score = self._score(telemetry)
        except _Closed as closed:
            return self._unmeasured(event, table, closed, time.monotonic() - t0)
        self._fill(event, telemetry, score, time.monotonic() - t0)
        return Measured(event, telemetry)

    # ------------------------------------------------------------------ the stages

    def _table(self, policy: np.ndarray) -> JointTable:
        return self._limited(self._rounded(self._render(policy)))

    def _render(self, policy: np.ndarray) -> JointTable:
        steps, joints = self.protocol.steps, tuple(self.gait.joints)
        try:
            table = self.gait.render(policy, steps)
        except Exception as exc:
            raise self._fault(Stage.RENDER, "gait", f"raised {type(exc).__name__}: {exc}") from None
        angles: Any = getattr(table, "angles", None)
        if not isinstance(table, JointTable) or np.shape(angles) != (steps, len(joints)):
            raise self._fault(Stage.RENDER, "gait", f"rendered a table of shape {np.shape(angles)}, not "
                                                    f"{(steps, len(joints))} ({steps} steps x its {len(joints)} joints)")
        if not np.all(np.isfinite(table.angles)):
            raise self._fault(Stage.RENDER, "gait", "rendered a table holding NaN or infinite angles")
        return table

    def _rounded(self, table: JointTable) -> JointTable:
        step = self.robot.resolution_deg
        if not step:
            return table
        return JointTable(np.round(table.angles / step) * step, table.joints)

    def _limited(self, table: JointTable) -> JointTable:
        """The table within the robot's joint limits: as it is, clipped, or refused (``limits``)."""
        angles = np.array(table.angles, dtype=float)
        limits = self.robot.joint_limits()
        for column, joint in enumerate(table.joints):
            low, high = limits.get(joint, (-math.inf, math.inf))
            if not _outside(angles[:, column], low, high).any():
                angles[:, column] = np.clip(angles[:, column], low, high)  # float noise only
                continue
            if self.settings.limits == "refuse":
                lowest, highest = angles[:, column].min(), angles[:, column].max()
                bad = lowest if lowest < low else highest
                raise _Closed(Outcome.REFUSED, Stage.LIMITS, f"{joint} would go to {bad:.2f} deg, outside its "
                                                             f"limits [{low:g}, {high:g}] (limits=clip clips instead)")
            angles[:, column] = np.clip(angles[:, column], low, high)
        return JointTable(angles, table.joints)

    def _play(self, table: JointTable, event: TrialEvent) -> Telemetry:
        live = self.live
        sink = None if live is None else (lambda t, counts: live(event, t, counts))
        try:
            if sink is None:  # nobody watches: the three-argument call, so a run_trial override keeps working
                telemetry = self.robot.run_trial(table, self.protocol, event.robot_index)
            else:
                telemetry = self.robot.run_trial(table, self.protocol, event.robot_index, samples=sink)
        except LinkFaultError as fault:
            raise _Closed(Outcome.LINK_FAULT, Stage.ROBOT, str(fault), faults=fault.faults) from None
        except RobotError as refusal:
            raise _Closed(Outcome.REFUSED, Stage.ROBOT, f"{self.names['robot']} refused the table: {refusal}") from None
        except KeyboardInterrupt:
            raise _Closed(Outcome.ABORTED, Stage.INTERRUPT, "abandoned by a second Ctrl-C", interrupted=True) from None
        except ConfigError:
            raise  # the config cannot work with this robot: no attempt will do better
        except Exception as exc:
            raise self._fault(Stage.ROBOT, "robot", f"raised {type(exc).__name__}: {exc}") from None
        problem = telemetry_problem(telemetry, table)
        if problem:
            raise self._fault(Stage.ROBOT, "robot", f"returned telemetry that {problem}")
        from gaitlab.recording.messages import as_recorded  # here: the quick commands import no MCAP

        return as_recorded(telemetry)   # scored and checked as the record (and so a replay) holds it

    def _score(self, telemetry: Telemetry) -> Score:
        try:
            score = self.fitness.score(telemetry)
            value = float(score.value)
            terms = {k: float(v) for k, v in score.terms.items()}
        except ConfigError:
            raise  # e.g. a fitness that needs a signal this robot does not record
        except Exception as exc:
            raise self._fault(Stage.FITNESS, "fitness", f"raised {type(exc).__name__}: {exc}", telemetry) from None
        if not math.isfinite(value):
            raise self._fault(Stage.FITNESS, "fitness", f"returned {value} (the trial's telemetry is recorded; "
                                                        f"fix the fitness or choose another, then resume)", telemetry)
        return Score(value, terms)

    def _fault(self, stage: Stage, kind: str, what: str, telemetry: Telemetry | None = None) -> _Closed:
        return _Closed(Outcome.FAULT, stage, f"{self.names[kind]} {what}", telemetry=telemetry)

    # ------------------------------------------------------------------ the event

    def _fill(self, event: TrialEvent, telemetry: Telemetry, score: Score, duration_s: float) -> None:
        event.fitness, event.terms = score.value, dict(score.terms)
        event.duration_s, event.robot_s = duration_s, self.protocol.gait_s
        event.final_counts = list(telemetry.final_counts)
        event.faults = jsonable(list(telemetry.faults))
        event.info = jsonable(telemetry.info)
        event.outcome, event.stage, event.reason, event.flags = self._classify(telemetry)

    def _classify(self, telemetry: Telemetry) -> tuple[Outcome, Stage, str, list[str]]:
        """The robot's own verdict (a topple, a safety stop), else the exploit detector's."""
        if telemetry.outcome != "ok":
            try:
                return Outcome(telemetry.outcome), Stage.MEASURED, telemetry.reason, []
            except ValueError:
                return (Outcome.FAULT, Stage.ROBOT, f"{self.names['robot']} reported the outcome "
                        f"{telemetry.outcome!r}, which is not one of {', '.join(o.value for o in Outcome)}", [])
        config = self.settings.exploits
        if not config.enabled:
            return Outcome.OK, Stage.MEASURED, "", []
        # asked each time: a robot may know its geometry only once connected (a replay reads it from its log)
        finding = exploits.check_trial(telemetry, self.robot.motion(), config)
        if finding is None:
            return Outcome.OK, Stage.MEASURED, "", []
        return Outcome.SUSPECT, Stage.DETECTOR, finding.reason(), [f"suspect: {finding.check}"]

    def _unmeasured(self, event: TrialEvent, table: JointTable | None, closed: _Closed, duration_s: float) -> Measured:
        event.outcome, event.stage, event.reason = closed.outcome, closed.stage, closed.reason
        event.duration_s = duration_s
        telemetry = closed.telemetry or empty_telemetry(tuple(self.gait.joints))
        if closed.telemetry is not None:  # the robot moved: its time, counts and facts are kept
            event.robot_s, event.final_counts = self.protocol.gait_s, list(telemetry.final_counts)
            event.faults, event.info = jsonable(list(telemetry.faults)), jsonable(telemetry.info)
        if closed.faults:
            event.faults = jsonable(list(closed.faults))
        return Measured(event, telemetry, closed.interrupted)


def telemetry_problem(telemetry: Any, table: JointTable) -> str:
    """What is wrong with a robot's telemetry, enough to record it ('' when nothing is)."""
    if not isinstance(telemetry, Telemetry):
        return f"is a {type(telemetry).__name__}, not a gaitlab.Telemetry"
    try:
        counts = np.asarray(telemetry.encoder_counts).reshape(len(telemetry.encoder_t), 2)
        np.asarray(telemetry.command_deg, dtype=float).reshape(len(telemetry.command_t), len(telemetry.joints))
    except (ValueError, TypeError) as exc:
        return f"does not fit together ({exc})"
    if counts.dtype.kind not in "iu":
        return f"holds encoder counts of type {counts.dtype}, not integers"
    if tuple(telemetry.joints) != tuple(table.joints):
        return f"names the joints {tuple(telemetry.joints)}, not the table's {tuple(table.joints)}"
    return ""


def empty_telemetry(joints: tuple[str, ...]) -> Telemetry:
    """The telemetry of an attempt that measured nothing (refused, lost on the link, a fault)."""
    return Telemetry(np.zeros(0), np.zeros((0, 2), dtype=np.int64), np.zeros(0), np.zeros((0, len(joints))),
                     tuple(joints))


def jsonable(value: Any) -> Any:
    """Plain JSON types (numpy scalars and arrays included), as the record stores them."""
    return orjson.loads(orjson.dumps(value, default=str, option=orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS))
