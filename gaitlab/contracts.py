"""The contracts between gaitlab and its four plugin kinds.

    policy* = argmax f(h(g(policy)))

- a **gait** (g) maps a policy in the unit cube [0,1]^d to a cyclic joint-angle table;
- a **robot** (h) plays that table and returns the telemetry it measured;
- a **fitness** (f) is a pure function of one trial's telemetry;
- an **optimiser** searches the unit cube by ask/tell and always maximises.

Each plugin is a small class with a unique ``name`` and a ``Config`` dataclass holding its
settings (see :mod:`gaitlab.settings` for ranges). Plugins never import each other; only the
runner knows all four kinds.
"""

from __future__ import annotations

import abc
import dataclasses
import json
import logging
import math
import time
from dataclasses import dataclass, field
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar, Generic, TypeVar, get_args, get_origin

import numpy as np

from gaitlab.errors import OptimiserError, RobotError

#: one warm-start observation: a policy in [0,1]^d and the value an earlier run told for it
Observation = tuple[np.ndarray, float]

#: a plugin's ``Config`` dataclass: ``Gait[MyConfig]`` types ``self.config`` as ``MyConfig``
ConfigT = TypeVar("ConfigT")
#: told of a running trial's newest encoder samples: ``(t, counts)``, ``t[i]`` seconds from the
#: trial's start and ``counts[i] = (left, right)`` as in :class:`Telemetry` (the live view)
SampleSink = Callable[[np.ndarray, np.ndarray], None]

# ----------------------------------------------------------------------------- data


@dataclass(frozen=True)
class Parameter:
    """One policy entry: its name, the physical range the unit interval maps onto, its unit.

    ``period`` (physical units) marks a circular parameter such as an oscillator phase:
    values ``period`` apart are the same point. Models that know it (the Bayesian
    optimiser) treat the parameter as circular; others may ignore it.
    """

    name: str
    low: float
    high: float
    unit: str = "deg"
    period: float | None = None

    def to_physical(self, u: float) -> float:
        return self.low + float(u) * (self.high - self.low)

    @property
    def unit_period(self) -> float | None:
        """The period in unit-cube coordinates (None when not circular)."""
        return None if self.period is None else self.period / (self.high - self.low)


@dataclass(frozen=True)
class SearchSpace:
    """What an optimiser knows of a gait: the dimension, names and circular periods, and which
    gait it is (``gait``, its name; ``settings``, its config as sorted JSON; '' when unknown), so an
    optimiser with a prior made for one gait can refuse another."""

    names: tuple[str, ...]
    periods: tuple[float | None, ...]
    gait: str = ""
    settings: str = ""

    @property
    def dimension(self) -> int:
        return len(self.names)

    @classmethod
    def of(cls, parameters: tuple[Parameter, ...], gait: str = "", settings: str = "") -> SearchSpace:
        return cls(tuple(p.name for p in parameters), tuple(p.unit_period for p in parameters), gait, settings)


@dataclass(frozen=True)
class JointTable:
    """A cyclic joint-angle table: ``angles[step, joint]`` in degrees, one row per step."""

    angles: np.ndarray
    joints: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.angles.ndim != 2 or self.angles.shape[1] != len(self.joints):
            raise ValueError(f"joint table of shape {self.angles.shape} does not match "
                             f"its {len(self.joints)} joint names")

    @property
    def steps(self) -> int:
        return int(self.angles.shape[0])


@dataclass(frozen=True)
class Protocol:
    """How one trial runs (seed report section 7.3): the table played ``cycles`` times at
    ``step_period_s`` a step, then the legs lifted to rest for ``rest_s``."""

    steps: int = 200
    step_period_s: float = 0.025
    cycles: int = 3
    rest_s: float = 3.0

    @property
    def gait_s(self) -> float:
        return self.steps * self.step_period_s * self.cycles

    @property
    def trial_s(self) -> float:
        return self.gait_s + self.rest_s

    #: the settings that decide what a trial measures (the rest after it does not)
    MEASURING: ClassVar[tuple[str, ...]] = ("steps", "step_period_s", "cycles")

    @staticmethod
    def differences(ours: dict[str, Any], theirs: dict[str, Any]) -> list[str]:
        """The measuring settings in which two protocols (as dicts) differ."""
        return [k for k in Protocol.MEASURING
                if k in theirs and k in ours and not math.isclose(float(theirs[k]), float(ours[k]))]


@dataclass
class Signal:
    """A measured time series: ``values[i, k]`` at time ``t[i]`` (seconds from trial start)."""

    t: np.ndarray
    values: np.ndarray
    columns: tuple[str, ...]
    unit: str = ""


@dataclass
class Telemetry:
    """Everything a robot measured in one trial.

    ``encoder_counts[i] = (left, right)`` pulse counts since the trial started, sampled at
    ``encoder_t[i]``; ``command_deg[i]`` the joint angles commanded at ``command_t[i]``.
    ``signals`` holds anything else the robot measures (IMU, simulator ground truth); ``info``
    facts about the trial worth recording (drawn noise, firmware). ``faults`` lists the link
    faults the robot recovered from during the trial (each a dict with at least ``fault``).

    ``outcome`` is the robot's own verdict when the trial went wrong in a way only it can see:
    ``invalid``, ``toppled``, ``aborted`` (a safety stop), ``suspect`` or ``link_fault``, with
    ``reason`` saying why; ``ok`` otherwise. The run applies that outcome's rule.
    """

    encoder_t: np.ndarray
    encoder_counts: np.ndarray
    command_t: np.ndarray
    command_deg: np.ndarray
    joints: tuple[str, ...]
    signals: dict[str, Signal] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    outcome: str = "ok"
    reason: str = ""
    faults: list[dict[str, Any]] = field(default_factory=list)

    @property
    def final_counts(self) -> tuple[int, int]:
        """(c1, c2): left and right counts at the end of the trial."""
        if len(self.encoder_counts) == 0:
            return (0, 0)
        left, right = self.encoder_counts[-1]
        return int(left), int(right)


@dataclass(frozen=True)
class Score:
    """A fitness value and the named terms it was built from (all recorded)."""

    value: float
    terms: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Motion:
    """How a wheeled, legged robot's legs can move its body: what the exploit detector needs.

    ``metres_per_pulse`` of each wheel encoder; ``legs`` the (coxa, femur, tibia) joint names of
    each leg, ``mirrored`` which legs' servos act as 180 - s; the segment lengths (m) of the
    leg kinematics of :mod:`gaitlab.exploits` (a coxa swinging the leg fore-aft about a
    vertical axis, femur and tibia setting the reach and height); ``ground_z_m`` the foot's
    height below the hip where it meets flat ground; ``coxa_speed_deg_s`` the coxa servo's
    rated speed. ``body_length_m`` (rear axle to hips) and ``wheel_radius_m`` size the side
    view ``gaitlab report`` draws.
    """

    metres_per_pulse: float
    legs: tuple[tuple[str, str, str], ...]
    coxa_m: float
    femur_m: float
    tibia_m: float
    ground_z_m: float
    coxa_speed_deg_s: float
    mirrored: tuple[bool, ...] = ()
    body_length_m: float = 0.20
    wheel_radius_m: float = 0.053

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Motion:
        """A motion written with ``dataclasses.asdict`` and read back from JSON (lists for tuples)."""
        fields = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in data.items() if k in fields}
        values["legs"] = tuple(tuple(leg) for leg in values.get("legs", ()))
        values["mirrored"] = tuple(values.get("mirrored", ()))
        return cls(**values)

    @property
    def mirrors(self) -> tuple[bool, ...]:
        """Per leg, whether its servos act as 180 - s (a leg ``mirrored`` leaves out is not)."""
        return tuple(self.mirrored) + (False,) * (len(self.legs) - len(self.mirrored))


@dataclass(frozen=True)
class Recommendation:
    """An optimiser's pick: the policy it believes best and its estimate of that policy's fitness.

    ``estimate`` is the model's mean where the optimiser has a model, otherwise the observed value.
    """

    policy: np.ndarray
    estimate: float
    basis: str = "best observed"


# ----------------------------------------------------------------------------- plugins


class _NoConfig:
    """The ``Config`` of a plugin class that declares none (not a dataclass: the registry refuses it)."""


class Plugin(Generic[ConfigT]):
    """Common to every plugin class: a registered ``name`` and a ``Config`` dataclass.

    The config class is the type argument: ``class Wave(Gait[WaveConfig])`` sets ``Wave.Config``
    to ``WaveConfig`` and types ``self.config`` as a ``WaveConfig``. A class may also set
    ``Config`` itself (a subclass of its type argument, if it has one).
    """

    name: ClassVar[str]
    Config: ClassVar[type[Any]] = _NoConfig

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        argument = _config_argument(cls)
        if argument is None:
            return
        if "Config" not in vars(cls):
            cls.Config = argument
        elif not (isinstance(cls.Config, type) and issubclass(cls.Config, argument)):
            raise TypeError(f"{cls.__name__}.Config is {cls.Config!r}, but {cls.__name__} is a plugin of "
                            f"{argument.__name__}; drop Config, or make it a subclass of {argument.__name__}")

    @classmethod
    def default_config(cls) -> ConfigT:
        """A config with every setting at its default."""
        config: ConfigT = cls.Config()
        return config

    @classmethod
    def pinned(cls, config: ConfigT) -> dict[str, Any]:
        """Settings the run records for this plugin as it starts, from what the plugin would read
        then (``optimiser=ite``: how many batches of a map still being built it adapts from), so a
        resume and a replay build it as it was although that has changed since. Nothing by default;
        a setting already pinned (a resume's, a replay's) is left as it is."""
        return {}


def _config_argument(cls: type) -> type | None:
    """The config class ``cls`` names as its type argument (``Gait[WaveConfig]``), if any."""
    for base in vars(cls).get("__orig_bases__", ()):
        origin = get_origin(base)
        if isinstance(origin, type) and issubclass(origin, Plugin):
            arguments = get_args(base)
            if arguments and isinstance(arguments[0], type):
                return arguments[0]
    return None


def _plugin_config(plugin: Plugin[ConfigT], config: ConfigT | None) -> ConfigT:
    return type(plugin).default_config() if config is None else config


class Gait(Plugin[ConfigT], abc.ABC):
    """g: policy in [0,1]^d -> cyclic joint-angle table (steps x joints, degrees).

    Contract (``gaitlab check gait NAME`` checks it; docs/plugins.md explains it):
    ``table(physical, steps)`` returns ``steps`` rows, one per joint column, row i at cycle
    fraction i/steps (so the even rows of a 2S-row table are the S-row table); the same policy
    always gives the same table; every angle is finite and inside :meth:`angle_range`.
    """

    def __init__(self, config: ConfigT | None = None):
        self.config: ConfigT = _plugin_config(self, config)

    @property
    @abc.abstractmethod
    def parameters(self) -> tuple[Parameter, ...]:
        """Every policy entry in order, with its physical range, unit and period."""

    @property
    @abc.abstractmethod
    def joints(self) -> tuple[str, ...]:
        """The joint names of the table's columns, e.g. ``('left.1', ..., 'right.3')``."""

    @abc.abstractmethod
    def table(self, physical: np.ndarray, steps: int) -> np.ndarray:
        """The (steps x joints) angle table in degrees for a policy in physical units."""

    @property
    def dimension(self) -> int:
        return len(self.parameters)

    @property
    def space(self) -> SearchSpace:
        settings = json.dumps(config_dict(self.config), sort_keys=True, default=str)
        return SearchSpace.of(self.parameters, self.name, settings)

    def to_physical(self, policy: np.ndarray) -> np.ndarray:
        """Map a unit-cube policy onto each parameter's physical range."""
        low, high = self._bounds()
        physical: np.ndarray = low + check_policy(policy, len(low)) * (high - low)
        return physical

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        # A gait's parameters follow from its config, fixed once built: compute the bounds once.
        if "_bounds_cache" not in self.__dict__:
            params = self.parameters
            self._bounds_cache = (np.array([p.low for p in params]), np.array([p.high for p in params]))
        return self._bounds_cache

    def render(self, policy: np.ndarray, steps: int) -> JointTable:
        """The joint table of a unit-cube policy."""
        angles = np.asarray(self.table(self.to_physical(policy), steps), dtype=float)
        return JointTable(angles, self.joints)

    def angle_range(self) -> tuple[float, float]:
        """The lowest and highest angle (degrees) this gait's tables can hold: 0..180, the servos'
        range (seed report 7.1), unless the gait says otherwise."""
        return 0.0, 180.0


class Optimiser(Plugin[ConfigT], abc.ABC):
    """Ask/tell search of the unit cube, always maximising.

    ``ask()`` returns the next policy to try; ``tell(policy, value)`` reports the fitness of
    the policy from the latest ask. The same seed and the same tells give the same asks:
    resuming a run replays its tells into a fresh optimiser.
    """

    #: the settings that turn :meth:`stop` off (``ite``: ``{"stop_fraction": 0}``): what a resume
    #: of a run its stopping rule ended names to go on
    stop_off: ClassVar[dict[str, Any]] = {}

    def __init__(self, space: SearchSpace, config: ConfigT | None = None, seed: int = 0):
        self.space = space
        self.config: ConfigT = _plugin_config(self, config)
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.history: list[tuple[np.ndarray, float]] = []

    @abc.abstractmethod
    def ask(self) -> np.ndarray:
        """The next policy to evaluate, in [0,1]^d."""

    @abc.abstractmethod
    def _tell(self, policy: np.ndarray, value: float) -> None:
        """Update the search with a checked observation."""

    def tell(self, policy: np.ndarray, value: float) -> None:
        """Report ``value`` (higher is better) for ``policy``; the input is checked first."""
        policy = check_policy(policy, self.space.dimension)
        value = check_value(value)
        self.history.append((policy.copy(), value))
        self._tell(policy, value)

    @classmethod
    def conformance_config(cls) -> ConfigT | None:
        """A config the conformance checks can build this optimiser with on any search space, or
        None when it needs more than settings (a map made for the run's gait): the default config
        unless the optimiser says otherwise."""
        return cls.default_config()

    def stop(self) -> str:
        """Why the search is finished before the budget, or '' while it goes on (the default).

        Asked before each trial: a reason ends the run there, as ``budget_minutes`` does, and is
        recorded with the recommendation. It must follow from the tells alone, so a resumed run
        stops where the original would have."""
        return ""

    def scored_with(self) -> str:
        """The fitness plugin the values of this optimiser's own prior were scored with ('' when it
        has none: the default). A prior in another fitness's values is in other units, so the run
        refuses one that is not its own fitness (``optimiser=ite``: the fitness its map was built
        with)."""
        return ""

    def scored_under(self) -> dict[str, Any] | None:
        """The trial protocol (``steps``, ``step_period_s``, ``cycles``) the values of this
        optimiser's own prior were measured with (None when it has none: the default). Values of
        other trials measure other things (a fitness sums over the trial), so the run refuses a
        prior whose protocol is not its own (``optimiser=ite``: the protocol its map was built with)."""
        return None

    def warm_start(self, observations: Sequence[Observation], same_robot: bool) -> None:
        """Start from earlier runs of the same gait (``prior=RUN``); called before the first ask.

        ``same_robot``: the values were measured on this robot, in this world, with this fitness,
        so they are observations of the function this run optimises; otherwise they come from
        another robot or simulator and are prior knowledge only (other units, another function).
        Called at most twice, prior knowledge first. Must be a pure function of its arguments and
        the seed: a resumed run calls it again with the same observations. They are not part of
        :attr:`history` (the run's own trials). The default uses none of them and says so.
        """
        kind = "observations" if same_robot else "prior knowledge"
        logging.getLogger("gaitlab").warning(
            "optimiser %r does not use prior runs: %d earlier trials (%s) are recorded but ignored",
            self.name, len(observations), kind)

    def recommend(self) -> Recommendation:
        """The best policy so far. Model-free optimisers return the best observation.

        Must not change the optimiser: neither its state nor its random numbers (a cache the next
        ask would fill the same way is fine). The run asks for it after every tell for the live view
        and mid-run for re-tests, and a run must ask the same policies whether it was asked or not."""
        if not self.history:
            raise OptimiserError(f"optimiser {self.name!r} has no observations yet; tell it at least one trial")
        policy, value = max(self.history, key=lambda pv: pv[1])
        return Recommendation(policy.copy(), value, "best observed")

    def random_policy(self) -> np.ndarray:
        return self.rng.random(self.space.dimension)


class Fitness(Plugin[ConfigT], abc.ABC):
    """f: a pure function of one trial's telemetry; higher is better."""

    def __init__(self, config: ConfigT | None = None):
        self.config: ConfigT = _plugin_config(self, config)

    @abc.abstractmethod
    def score(self, telemetry: Telemetry) -> Score:
        """The fitness value and its named terms."""

    @property
    def unit(self) -> str:
        """The unit of the value, for axis labels and tables (e.g. ``encoder pulses``)."""
        return ""


class Robot(Plugin[ConfigT], abc.ABC):
    """h: a robot that plays joint tables. Lifecycle: connect -> (rest, run_trial)* -> close.

    ``run_trial`` plays ``table`` for ``protocol.cycles`` cycles and returns what was measured;
    ``rest`` lifts the legs to the rest pose and holds it. ``trial_index`` lets a backend
    derive per-trial randomness that does not depend on what ran before.

    Facts the run reads (declared here, so no plugin is ever asked by name); docs/plugins.md says
    what the run does with each. On the class:

    - ``exclusive``: two jobs cannot share it (one port, one robot): sweeps run one job at a time;
    - ``needs_operator``: a person resets it between trials: the operator console is on by default;
    - ``simulator``: its trials cost no robot time, so the report may run more of them (the
      multirun judge, the walk picture); never set it on hardware;
    - ``deterministic``: the same seed, table and ``trial_index`` give the same telemetry
      (``gaitlab check`` verifies it).

    On the robot: :attr:`joints`, :attr:`noisy`, :attr:`resolution_deg`, :meth:`joint_limits`,
    :meth:`motion`, :meth:`button`, :meth:`summary`; and the class methods :meth:`replays` and
    :meth:`conformance_config`.

    While a trial runs, a robot may hand out its encoder samples as it measures them with
    :meth:`sample` (the live view draws them as they arrive); one that never does keeps working,
    and its trial is shown once it ends. The telemetry returned holds every sample either way.

    A trial that fails on the link raises :class:`gaitlab.errors.LinkFaultError`; a table the
    robot will not play raises :class:`gaitlab.errors.RobotError` (the attempt is ``refused``);
    a robot that sees a trial go wrong (a safety stop, a topple) says so in
    ``Telemetry.outcome`` with ``Telemetry.reason``.
    """

    exclusive: ClassVar[bool] = False
    needs_operator: ClassVar[bool] = False
    simulator: ClassVar[bool] = False
    deterministic: ClassVar[bool] = False

    def __init__(self, config: ConfigT | None = None, seed: int = 0):
        self.config: ConfigT = _plugin_config(self, config)
        self.seed = seed
        self.connected = False
        #: set by ``gaitlab calibrate`` before it connects: what only a calibration writes (the
        #: serial robot's named limits file) need not exist yet
        self.calibrating = False

    @property
    def joints(self) -> tuple[str, ...]:
        """The joint names the robot drives, in table order (empty: it takes any names). A plain
        class attribute (``joints = ("left.1", ...)``) declares them too."""
        return ()

    @classmethod
    def replays(cls, config: ConfigT) -> str:
        """The record this robot answers trials from ('' for none, the usual case). A run on such a
        robot takes its settings (gait, optimiser, budget, seed, fitness, outcome rules) from that
        record unless the command line overrides them, so with nothing else it reproduces the run."""
        return ""

    @classmethod
    def conformance_config(cls) -> ConfigT | None:
        """A config the conformance checks can run this robot with, or None when none is available
        here (hardware that is not connected): the default config unless the robot says otherwise."""
        return cls.default_config()

    @property
    def noisy(self) -> bool:
        """Whether this robot's trials vary from one to the next (a real robot does; a simulator
        may add seeded noise). The report judges a noisy simulator over several trials."""
        return not self.simulator

    @property
    def resolution_deg(self) -> float:
        """The finest angle step the robot's servos take (0: any angle). The run rounds each table
        to it before the joint limits are checked, so what is checked is what is played."""
        return 0.0

    #: settings that do not change what a trial measures (where the robot is plugged in, how long
    #: to wait for it): two runs whose robots differ only in these are on the same robot
    incidental_settings: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def world_settings(cls, config: ConfigT) -> dict[str, Any]:
        """The settings that decide what a trial measures (``prior=RUN`` compares them): every
        setting but :attr:`incidental_settings`."""
        settings: dict[str, Any] = dataclasses.asdict(config)  # type: ignore[call-overload]
        return {k: v for k, v in settings.items() if k not in cls.incidental_settings}

    def connect(self) -> None:
        self.connected = True

    @abc.abstractmethod
    def rest(self, seconds: float) -> None:
        """Go to the rest pose (legs lifted) and hold it for ``seconds``."""

    @abc.abstractmethod
    def _run_trial(self, table: JointTable, protocol: Protocol, trial_index: int) -> Telemetry:
        """Play the table; only called while connected."""

    def run_trial(self, table: JointTable, protocol: Protocol, trial_index: int,
                  samples: SampleSink | None = None) -> Telemetry:
        """Play ``table`` and return what was measured; ``samples``, if given, is told of the
        encoder samples while the trial runs (when the robot hands them out: :meth:`sample`)."""
        if not self.connected:
            raise RobotError(f"robot {self.name!r} is not connected; call connect() before run_trial()")
        self._sample_sink = samples
        try:
            return self._run_trial(table, protocol, trial_index)
        finally:
            self._sample_sink = None

    @property
    def watched(self) -> bool:
        """Whether someone is told of this trial's samples as they come (a robot that has to work
        to hand them out early, a simulator, can skip that work when nobody is)."""
        return getattr(self, "_sample_sink", None) is not None

    def sample(self, t: Any, counts: Any) -> None:
        """Hand out encoder samples of the running trial as they are measured: ``t`` (n,) seconds
        from the trial's start, ``counts`` (n, 2) left and right, as in :class:`Telemetry`. Does
        nothing when nobody watches; what is handed out never changes the telemetry returned."""
        sink = getattr(self, "_sample_sink", None)
        if sink is not None:
            sink(np.asarray(t, dtype=float).reshape(-1), np.asarray(counts, dtype=np.int64).reshape(-1, 2))

    def close(self) -> None:
        self.connected = False

    def describe(self) -> dict[str, Any]:
        """Facts about the robot worth recording with the run (model, firmware, ...)."""
        return {}

    def signals(self) -> tuple[str, ...]:
        """The names of the signals this robot's trials record (``Telemetry.signals``, each on the
        record's ``/signal/NAME``), once connected; the live stream announces them at the start.
        Empty: it records none, or says only as each trial ends."""
        return ()

    def motion(self) -> Motion | None:
        """The geometry and servo speed the exploit detector checks trials against (None: not checked)."""
        return None

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        """Per joint, the lowest and highest angle (degrees) the robot accepts; checked on the host."""
        return {}

    def animate(self, telemetry: Telemetry, path: Path, title: str) -> str:
        """Draw one of this robot's trials as an animated GIF at ``path`` with the robot's own
        renderer (a simulator may have one) and say how, e.g. ``drawn by MuJoCo (egl)``; '' when
        it has none, and ``gaitlab report`` draws its side-view schematic from the recorded pose.
        Raise RobotError to say why it cannot draw here (no OpenGL): the report notes it and
        draws the schematic."""
        return ""

    def button(self) -> bool | None:
        """Whether the robot's ready button is pressed (None: it has no button)."""
        return None

    def summary(self) -> str:
        """One line about the session for the end of a run ('' for none), e.g. how a replay answered."""
        return ""

    def __enter__(self) -> Robot[ConfigT]:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def calibrate_joint(self, joint: str, ask: Callable[[str], str], say: Callable[[str], None]) -> tuple[float, float]:
        """Find one joint's safe range on the connected robot, moving it slowly with a person
        watching: ``say(text)`` tells them what happens, ``ask(prompt)`` returns their answer.
        Returns (lowest, highest) angle in degrees; :meth:`save_calibration` keeps them."""
        raise RobotError(f"robot {self.name!r} cannot be calibrated; gaitlab calibrate works with robots that "
                         f"move real servos (robot=serial)")

    def save_calibration(self, joint: str, low: float, high: float) -> str:
        """Keep a calibrated range so later runs of this robot use it; returns where it was saved."""
        raise RobotError(f"robot {self.name!r} cannot keep calibrated limits")


def keep_pace(started: float, trial_s: float, realtime: float) -> None:
    """Wait until ``trial_s`` of a simulated trial that started at ``started`` (``time.monotonic()``)
    is due at ``realtime`` x real time (0: never wait): a simulator's ``robot.realtime`` setting,
    so a person watching the live view sees the trial take as long as the real robot's would."""
    if realtime > 0:
        delay = started + trial_s / realtime - time.monotonic()
        if delay > 0:
            time.sleep(delay)


def hand_out_paced(robot: Robot[Any], t: np.ndarray, counts: np.ndarray, started: float, realtime: float,
                   batch: int = 4) -> None:
    """Hand a trial computed at once (a simulator's single rollout) to :meth:`Robot.sample` a few
    samples at a time, each batch when the trial's clock reaches it at ``realtime`` pace (0: all
    at once)."""
    for first in range(0, len(t), batch):
        keep_pace(started, float(t[min(first + batch, len(t)) - 1]), realtime)
        robot.sample(t[first:first + batch], counts[first:first + batch])


# ----------------------------------------------------------------------------- checks


def check_policy(policy: Any, dimension: int) -> np.ndarray:
    """A policy as a float vector of the right length inside the unit cube, or OptimiserError."""
    arr = np.asarray(policy, dtype=float)
    if arr.shape != (dimension,):
        raise OptimiserError(f"policy has shape {arr.shape}, expected ({dimension},)")
    if not np.all(np.isfinite(arr)) or arr.min(initial=0.0) < 0.0 or arr.max(initial=0.0) > 1.0:
        raise OptimiserError(f"policy {np.round(arr, 4).tolist()} is outside the unit cube [0,1]^{dimension}")
    return arr


def check_value(value: Any) -> float:
    """A fitness value as a finite float, or OptimiserError."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise OptimiserError(f"fitness value {value!r} is not a number") from None
    if not np.isfinite(number):
        raise OptimiserError(f"fitness value {number} is not finite; tell a finite penalty instead")
    return number


def config_dict(config: Any) -> dict[str, Any]:
    """A plugin config as a plain dict (for the record)."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return dataclasses.asdict(config)
    return dict(vars(config))
