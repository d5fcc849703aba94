"""``robot=serial``: the ESP32 robot (or its host-built simulator) over a serial link."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.contracts import JointTable, Motion, Protocol, Robot, Signal, Telemetry
from gaitlab.errors import ConfigError, GaitlabError, LinkFaultError, RobotError
from gaitlab.plugins.robots.serial import limits as saved_limits
from gaitlab.plugins.robots.serial.calibration import Calibration
from gaitlab.plugins.robots.serial.link import BoardRefused, Link, LinkFault, PortUnavailable, garbled, identify
from gaitlab.plugins.robots.serial.protocol import (MAX_TABLE_CELLS, MAX_TABLE_STEPS, SERVO_COUNT, Cmd, Err, encode,
                                                    table_chunks, table_crc)
from gaitlab.settings import setting

JOINTS = ("left.1", "left.2", "left.3", "right.1", "right.2", "right.3")
#: the limits that keep the report's legs clear of the chassis, the rear wheels and the ground,
#: per servo id (benchmarks/servo_limits.py derives them; the firmware compiles the same)
DEFAULT_MIN_DEG = [49, 59, 46, 0, 0, 0, 0, 0, 0, 0]
DEFAULT_MAX_DEG = [180, 180, 180, 131, 121, 134, 180, 180, 180, 180]


@dataclass
class SerialConfig:
    """The serial robot: where it is, how to talk to it, and how it plays a trial."""

    port: str = setting("", help="serial port path (/dev/ttyUSB0, /dev/rfcomm0) or pyserial URL")
    baud: int = setting(115200, low=300, high=4_000_000, help="baud rate (ignored by Bluetooth SPP and ptys)")
    reply_timeout_s: float = setting(2.0, low=0.05, high=60.0, help="longest wait for a reply to a command")
    connect_timeout_s: float = setting(5.0, low=0.1, high=120.0,
                                       help="how long identify is retried after opening (the board may be booting)")
    silence_s: float = setting(1.0, low=0.05, high=60.0,
                               help="a playing board silent this long is a lost link (Bluetooth out of range)")
    mode: str = setting("play", choices=("play", "stream"),
                        help="play: upload the table and the board plays it on its own timer; "
                             "stream: send set_servo every step from the host, as the seed report did")
    sample_every: int = setting(1, low=1, high=1000, help="play mode: the board reports encoders every n steps")
    stream_sample_every: int = setting(1, low=1, high=1000, help="stream mode: read the encoders every n steps")
    keepalive_s: float = setting(0.1, low=0.01, high=10.0,
                                 help="play mode: how often the host feeds the board's watchdog (and reads the IMU)")
    watchdog_ms: int = setting(1000, low=100, high=60000,
                               help="the board goes to rest when the host is silent this long while servos are driven")
    servo_map: dict[str, int] = setting({j: i for i, j in enumerate(JOINTS)},
                                        help=f"joint name -> servo id (0-{SERVO_COUNT - 1}) on the board")
    servo_min_deg: list[int] = setting(DEFAULT_MIN_DEG, low=0, high=180,
                                       help=f"lowest angle per servo id 0-{SERVO_COUNT - 1}: checked on the host "
                                            "and, for mapped servos, enforced by the board (inside its "
                                            "compiled limits); a value set here wins over a calibrated one")
    servo_max_deg: list[int] = setting(DEFAULT_MAX_DEG, low=0, high=180,
                                       help=f"highest angle per servo id 0-{SERVO_COUNT - 1}: checked on the host "
                                            "and, for mapped servos, enforced by the board (inside its "
                                            "compiled limits); a value set here wins over a calibrated one")
    limits_file: str = setting("", path=(saved_limits.OFF,),
                               help="calibrated limits of the board: '' = $XDG_CONFIG_HOME/gaitlab/limits/"
                                    "<board id>.json (~/.config without XDG_CONFIG_HOME), a path, or off")
    rest_pose_deg: dict[str, int] = setting({"left.1": 90, "left.2": 160, "left.3": 90,
                                             "right.1": 90, "right.2": 20, "right.3": 90},
                                            help="joint name -> servo angle of the rest pose (legs lifted)")
    reconnect_attempts: int = setting(6, low=0, high=100, help="reconnects tried after a link fault before giving up")
    backoff_s: float = setting(0.25, low=0.0, high=60.0, help="wait before the first reconnect; doubles each time")
    backoff_max_s: float = setting(4.0, low=0.0, high=600.0, help="longest wait between reconnects")
    trial_attempts: int = setting(3, low=1, high=20,
                                  help="attempts of one trial when link faults interrupt it before the robot moved "
                                       "(upload); a fault once it moves ends the attempt as a link_fault")
    max_skipped_steps: int = setting(10, low=0, high=1_000_000,
                                     help="steps a trial may skip (the board, or the host in stream mode, fell "
                                          "behind) before it gets robot.skipped_outcome")
    skipped_outcome: str = setting("suspect", choices=("suspect", "link_fault"),
                                   help="outcome of a trial that skipped more than robot.max_skipped_steps")
    calibrate_step_deg: int = setting(5, low=1, high=30, help="gaitlab calibrate: degrees per step")
    calibrate_speed_deg_s: float = setting(30.0, low=1.0, high=200.0,
                                           help="gaitlab calibrate: how fast a step moves the servo")
    ready_button: int = setting(0, low=0, high=1, help="the board's button the operator presses when the robot is reset")
    wheel_diameter_m: float = setting(0.106, low=0.001, high=10.0, help="rear wheel diameter (exploit detector)")
    encoder_ppr: int = setting(400, low=1, high=1_000_000, help="encoder counts per wheel revolution")
    leg_mm: list[float] = setting([30.0, 60.0, 85.0], low=1.0, high=2000.0,
                                  help="coxa, femur and tibia lengths (exploit detector's leg kinematics)")
    coxa_speed_deg_s: float = setting(375.0, low=1.0, high=10000.0,
                                      help="rated speed of the coxa servos (HS-422: 60 deg in 0.16 s)")
    mirror_right: bool = setting(True, help="right servos mounted mirror-image: the host sends 180 - a for a table's "
                                            "angle a, so a table means the same motion for both legs (tables are "
                                            "in the joints' frame, as on the simulator; servo limits, the rest pose "
                                            "and calibration stay in the servos' own degrees)")


class SerialRobot(Robot[SerialConfig]):
    """The board over pyserial: handshake with identify, then play (or stream) each trial.

    Link faults before the robot moves (while a table uploads) are retried inside the trial: the
    robot resynchronises or reconnects with backoff and uploads again. A fault once it moves
    (after ``play``, or the first streamed ``set_servo``) raises :class:`LinkFaultError` after
    the link is recovered for the next attempt: the robot may be anywhere, so the runner asks the
    operator to reset it before the gait runs again. Every fault of a trial is kept in
    ``Telemetry.faults`` (or in the error's message when there is no telemetry).
    """

    name = "serial"
    joints = JOINTS
    #: the link's settings: the same board on another port or with longer time-outs measures the same
    incidental_settings = ("port", "baud", "reply_timeout_s", "connect_timeout_s", "silence_s", "keepalive_s")
    exclusive = True  # one port, one robot: sweeps over it run one job at a time
    needs_operator = True  # a person rights the robot between trials: the console is on by default

    def __init__(self, config: SerialConfig | None = None, seed: int = 0):
        super().__init__(config, seed)
        self.link: Link | None = None
        self.board: dict[str, Any] = {}
        self.reconnects = 0
        self._moving = False  # the attempt in flight has sent play (or a streamed set_servo)
        self.limits = saved_limits.effective_limits(self.config, {})
        self.limits_file: Path | None = None

    @classmethod
    def conformance_config(cls) -> SerialConfig | None:
        """A config for the conformance checks when ``GAITLAB_SERIAL_PORT`` names a board's port, else None."""
        port = os.environ.get("GAITLAB_SERIAL_PORT")
        return SerialConfig(port=port) if port else None

    # ------------------------------------------------------------------ lifecycle

    def connect(self) -> None:
        self._check_config()
        try:
            self._open()
        except PortUnavailable:
            raise   # its message already says what to do
        except LinkFault as lost:
            raise RobotError(f"{lost}, while connecting; check that the board is powered and runs gaitlab's "
                             f"firmware (firmware/README.md) and that its cable or Bluetooth link holds, then run "
                             f"again") from None
        super().connect()

    def close(self) -> None:
        if self.link is not None:
            try:  # stop, not rest: a board still playing (a second Ctrl-C) refuses rest but always takes stop
                self.link.command(Cmd.stop)
            except RobotError:
                pass  # the link is already gone: the board's watchdog puts it at rest
            self.link.close()
            self.link = None
        super().close()

    def rest(self, seconds: float) -> None:
        """Lift the legs to rest; a link that stays down past the reconnect budget is a LinkFaultError."""
        self._with_recovery(lambda: self._link().request(Cmd.rest), "rest")
        time.sleep(seconds)

    def describe(self) -> dict[str, Any]:
        """Port, mode, the board's identity, and each mapped joint's limits with where they came from."""
        limits = {joint: f"[{self.limits[servo].low}, {self.limits[servo].high}] {self.limits[servo].source}"
                  for joint, servo in self.config.servo_map.items()}
        where = str(self.limits_file) if self.limits_file else saved_limits.OFF
        return {"port": self.config.port, "mode": self.config.mode, **self.board, "limits": limits,
                "limits_file": where}

    def motion(self) -> Motion:
        """The report's platform: the exploit detector's geometry, from this config."""
        cfg = self.config
        coxa, femur, tibia = (mm / 1000.0 for mm in cfg.leg_mm)
        return Motion(metres_per_pulse=math.pi * cfg.wheel_diameter_m / cfg.encoder_ppr,
                      legs=(("left.1", "left.2", "left.3"), ("right.1", "right.2", "right.3")),
                      coxa_m=coxa, femur_m=femur, tibia_m=tibia, ground_z_m=-tibia,
                      coxa_speed_deg_s=cfg.coxa_speed_deg_s)  # tables are in the joints' frame: none mirrored

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        """Each mapped joint's limits in the table's frame: its servo's limits (explicit
        robot.servo_min_deg/servo_max_deg, else the board's calibrated ones, else the defaults), mirrored
        for a mirror-mounted servo. Checked before sending, and pushed to the board at connect
        (set_limits), which refuses any angle outside them too."""
        limits = {}
        for joint, servo in self.config.servo_map.items():
            low, high = float(self.limits[servo].low), float(self.limits[servo].high)
            limits[joint] = (180.0 - high, 180.0 - low) if self._mirrored(joint) else (low, high)
        return limits

    def _mirrored(self, joint: str) -> bool:
        return self.config.mirror_right and joint.startswith("right.")

    def _servo_frame(self, angles: np.ndarray, joints: tuple[str, ...]) -> np.ndarray:
        """Table angles as servo angles (or back: mirroring is its own inverse)."""
        angles = np.array(angles, copy=True)
        for column, joint in enumerate(joints):
            if self._mirrored(joint):
                angles[:, column] = 180 - angles[:, column]
        return angles

    def signals(self) -> tuple[str, ...]:
        """The IMU's readings, when the connected board has one fitted (play mode reads it)."""
        return ("imu",) if self.board.get("imu") and self.config.mode == "play" else ()

    @property
    def resolution_deg(self) -> float:
        """The board takes whole degrees: tables are rounded to them before the limits are checked."""
        return 1.0

    def button(self) -> bool:
        """The board's ready button (robot.ready_button), read with get_button."""
        reply = self._link().request(Cmd.get_button, self.config.ready_button, reply=Cmd.button_return)
        return bool(reply.integer(0))

    def _link(self) -> Link:
        if self.link is None:
            raise LinkFault(f"no link to {self.config.port}")
        return self.link

    def _open(self) -> None:
        self.link = Link(self.config.port, self.config.baud, self.config.reply_timeout_s)
        try:
            self.link.resync()
            self.board = identify(self.link, self.config.connect_timeout_s)
            self._load_limits()
            self._configure_board()
        except Exception:
            self.link.close()
            self.link = None
            raise

    def _load_limits(self) -> None:
        """The board's calibrated limits (its own file, found by the id it reported) under this config."""
        board_id = str(self.board["board_id"])
        self.limits_file = saved_limits.limits_path(self.config.limits_file, board_id)
        if self.config.limits_file and self.limits_file is not None and not self.calibrating:
            saved_limits.check_named_file(self.limits_file)
        calibrated = saved_limits.load(self.limits_file, board_id)
        self.limits = saved_limits.effective_limits(self.config, calibrated)
        for joint, angle in self.config.rest_pose_deg.items():
            self._check_angle(joint, angle, "robot.rest_pose_deg")

    def _configure_board(self) -> None:
        link = self._link()
        link.request(Cmd.stop)  # after a reconnect the board may still be playing the interrupted trial
        link.request(Cmd.set_watchdog, self.config.watchdog_ms)
        # The board enforces the limits too, so an angle this host never checked (a stray command
        # on the port, a bug here) cannot pass them either.
        for joint, servo in self.config.servo_map.items():
            self._set_limits(link, joint, servo)
        for joint, angle in self.config.rest_pose_deg.items():
            link.request(Cmd.set_rest, self.config.servo_map[joint], int(angle))

    def _set_limits(self, link: Link, joint: str, servo: int) -> None:
        """Push one servo's limits. The board refuses limits that leave out its rest angle (the
        firmware's, or an earlier run's), so then this config's rest goes first and they again."""
        cfg = self.config
        low, high = self.limits[servo].low, self.limits[servo].high
        try:
            link.request(Cmd.set_limits, servo, low, high)
            return
        except BoardRefused as refusal:
            if garbled(refusal):
                raise
            if not refusal.is_code(Err.rest_outside) or joint not in cfg.rest_pose_deg:
                raise self._limits_error(joint, servo, refusal) from None
        rest = int(cfg.rest_pose_deg[joint])
        try:
            link.request(Cmd.set_rest, servo, rest)
        except BoardRefused as refusal:
            if garbled(refusal):
                raise
            raise RobotError(f"the board at {cfg.port} keeps limits and a rest angle for {joint} (servo {servo}) from "
                             f"an earlier run that leave out both robot.rest_pose_deg.{joint}={rest} and the "
                             f"limits [{low}, {high}] ({self.limits[servo].source}); power-cycle the board to restore "
                             f"its compiled limits") from None
        link.request(Cmd.set_limits, servo, low, high)

    def _limits_error(self, joint: str, servo: int, refusal: BoardRefused) -> GaitlabError:
        cfg, limit = self.config, self.limits[servo]
        what = (f"robot.servo_min_deg/servo_max_deg: the board at {cfg.port} refused [{limit.low}, {limit.high}] "
                f"({limit.source}) for {joint} (servo {servo})")
        if refusal.is_code(Err.past_compiled):
            return ConfigError(f"{what}: they go past the limits compiled into its firmware; narrow "
                               f"robot.servo_min_deg[{servo}]/servo_max_deg[{servo}] to the board's range, or widen "
                               f"that in firmware/lib/gaitlab_core/src/board_config.cpp and reflash")
        if refusal.is_code(Err.rest_outside):
            return ConfigError(f"{what}: its rest angle lies outside them; give {joint} a rest angle inside "
                               f"[{limit.low}, {limit.high}] in robot.rest_pose_deg")
        return RobotError(f"{what}: {refusal.reason}")

    def _check_config(self) -> None:
        cfg = self.config
        unknown = sorted(set(cfg.servo_map) - set(JOINTS)) + sorted(set(cfg.rest_pose_deg) - set(cfg.servo_map))
        if unknown:
            raise ConfigError(f"robot.servo_map/rest_pose_deg name unknown joint {unknown[0]!r}; joints are "
                              f"{', '.join(JOINTS)}")
        ids = list(cfg.servo_map.values())
        if len(set(ids)) != len(ids) or not all(0 <= i < SERVO_COUNT for i in ids):
            raise ConfigError(f"robot.servo_map={dict(cfg.servo_map)} must give each joint its own servo id "
                              f"0-{SERVO_COUNT - 1}")
        for key in ("servo_min_deg", "servo_max_deg"):
            if len(getattr(cfg, key)) != SERVO_COUNT:
                raise ConfigError(f"robot.{key} has {len(getattr(cfg, key))} entries; give one per servo id "
                                  f"0-{SERVO_COUNT - 1} ({SERVO_COUNT})")
        for joint, servo in cfg.servo_map.items():
            low, high = cfg.servo_min_deg[servo], cfg.servo_max_deg[servo]
            if low > high:
                raise ConfigError(f"robot.servo_min_deg[{servo}]={low} is above robot.servo_max_deg[{servo}]={high} "
                                  f"({joint}); make the lowest angle at most the highest")
        self.limits = saved_limits.effective_limits(cfg, {})
        for joint, angle in cfg.rest_pose_deg.items():
            self._check_angle(joint, angle, "robot.rest_pose_deg")

    def _check_angle(self, joint: str, angle: float, what: str) -> None:
        servo = self.config.servo_map[joint]
        limit = self.limits[servo]
        if not limit.low <= angle <= limit.high:
            raise RobotError(f"{what}: {joint} (servo {servo}) at {angle:g} deg is outside its limits "
                             f"[{limit.low}, {limit.high}] ({limit.source}); change the gait's range or "
                             f"robot.servo_min_deg/servo_max_deg")

    # ------------------------------------------------------------------ link faults

    def _with_recovery(self, action: Any, what: str) -> Any:
        for attempt in range(2):
            try:
                return action()
            except LinkFault as fault:
                if attempt:
                    raise LinkFaultError(f"{what}: the link to {self.config.port} failed again after recovering "
                                         f"({fault})") from None
                self._recover(fault)
        return None

    def _recover(self, fault: Exception) -> str:
        """Resynchronise the open link, or reconnect with exponential backoff (LinkFaultError past its budget)."""
        if self.link is not None:
            try:
                self.link.resync()
                identify(self.link, min(1.0, self.config.connect_timeout_s))
                self._configure_board()
                return "resync"
            except RobotError:
                self.link.close()
                self.link = None
        return self._reconnect(fault)

    def _reconnect(self, fault: Exception) -> str:
        cfg, last = self.config, fault
        started = time.monotonic()
        for attempt in range(cfg.reconnect_attempts):
            time.sleep(min(cfg.backoff_s * 2 ** attempt, cfg.backoff_max_s))
            try:
                self._open()
                self.reconnects += 1
                return f"reconnect after {attempt + 1} attempt(s)"
            except RobotError as exc:
                last = exc
        raise LinkFaultError(f"lost the board at {cfg.port} and {cfg.reconnect_attempts} reconnects over "
                             f"{time.monotonic() - started:.1f} s failed (last: {last}); check its power, cable or "
                             f"Bluetooth range, or raise robot.reconnect_attempts")

    # ------------------------------------------------------------------ trials

    def _run_trial(self, table: JointTable, protocol: Protocol, trial_index: int) -> Telemetry:
        cells, servos = self._cells(table)
        faults: list[dict[str, Any]] = []
        for attempt in range(1, self.config.trial_attempts + 1):
            started = time.monotonic()
            self._moving = False
            try:
                if self.link is None:
                    self._recover(LinkFault(f"no link to {self.config.port}"))
                restarted = self._board_restarted()
                if restarted:
                    faults.append({"attempt": attempt, "fault": restarted, "after_s": 0.0, "moving": False,
                                   "recovery": "configured again"})
                telemetry = self._attempt(table, cells, servos, protocol)
            except (LinkFault, BoardRefused) as fault:
                if isinstance(fault, BoardRefused) and not garbled(fault):
                    raise
                faults.append({"attempt": attempt, "fault": str(fault), "after_s": round(time.monotonic() - started, 3),
                               "moving": self._moving})
                if self._moving:
                    raise self._fault_while_moving(faults) from None
                if attempt < self.config.trial_attempts:
                    faults[-1]["recovery"] = self._recover(fault)
                continue
            telemetry.info.update(self._info(trial_index, attempt))
            telemetry.command_deg = self._servo_frame(telemetry.command_deg, tuple(telemetry.joints)).astype(float)
            telemetry.faults = faults
            self._judge_skipped(telemetry, protocol)
            return telemetry
        raise LinkFaultError(f"the attempt failed {len(faults)} times on link faults before the robot moved "
                             f"(last: {faults[-1]['fault']}); check the link to {self.config.port} or raise "
                             f"robot.trial_attempts", faults)

    def _board_restarted(self) -> str:
        """Why the board no longer holds the limits pushed at connect, after setting them (and its
        rest pose and watchdog) again; '' when it holds them.

        A board that restarts (a brown-out as the servos start, its loop watchdog) keeps the link
        but comes back with its compiled limits, so it would no longer refuse what this run's
        narrower ones (calibrated, or robot.servo_min_deg/servo_max_deg) leave out. Only such
        limits tell a restart from the host, so with any, the first is read back before each
        attempt; the default limits are the compiled ones, and a restart loses nothing of them.
        """
        narrowed = [(joint, servo) for joint, servo in self.config.servo_map.items()
                    if self.limits[servo].source != "default"]
        if not narrowed:
            return ""
        joint, servo = narrowed[0]
        reply = self._link().request(Cmd.get_limits, servo)   # ack: command, servo, min, max, compiled min, max
        held, pushed = (reply.integer(2), reply.integer(3)), (self.limits[servo].low, self.limits[servo].high)
        if held == pushed:
            return ""
        self._configure_board()
        return (f"the board at {self.config.port} had restarted: it held [{held[0]}, {held[1]}] for {joint} (servo "
                f"{servo}), not the [{pushed[0]}, {pushed[1]}] ({self.limits[servo].source}) set at connect, so its "
                f"limits, rest pose and watchdog were set again before the robot moved")

    def _fault_while_moving(self, faults: list[dict[str, Any]]) -> LinkFaultError:
        """The link failed once the robot moved: recover the link for the next attempt, and say so."""
        try:
            faults[-1]["recovery"] = self._recover(LinkFault(faults[-1]["fault"]))
        except LinkFaultError as lost:
            faults[-1]["recovery"] = f"failed: {lost}"
        listed = "; ".join(f"attempt {f['attempt']}: {f['fault']}" + (f" ({f['recovery']})" if "recovery" in f else "")
                           for f in faults)
        return LinkFaultError(f"the link to {self.config.port} failed while the robot was "
                              f"moving, so it may be anywhere; reset it before the gait runs again (faults: {listed})", faults)

    def _info(self, trial_index: int, attempt: int) -> dict[str, Any]:
        return {"robot": "serial", "mode": self.config.mode, "trial_index": trial_index, "attempts": attempt,
                "firmware": f"{self.board.get('firmware')} v{self.board.get('protocol')}",
                "board_id": self.board.get("board_id")}

    def _judge_skipped(self, telemetry: Telemetry, protocol: Protocol) -> None:
        """A trial that skipped more steps than robot.max_skipped_steps gets robot.skipped_outcome."""
        skipped = int(telemetry.info.get("skipped_steps", 0))
        limit = self.config.max_skipped_steps
        if skipped > limit:
            total = protocol.steps * protocol.cycles
            telemetry.outcome = self.config.skipped_outcome
            telemetry.reason = (f"{skipped} of {total} steps were skipped (the {self._clock(telemetry)} fell "
                                f"behind); more than robot.max_skipped_steps={limit}")

    @staticmethod
    def _clock(telemetry: Telemetry) -> str:
        return "host" if telemetry.info.get("clock") == "host" else "board's loop"

    def _attempt(self, table: JointTable, cells: np.ndarray, servos: list[int], protocol: Protocol) -> Telemetry:
        if self.config.mode == "stream":
            return self._stream(table, cells, servos, protocol)
        return self._play(table, cells, servos, protocol)

    def _cells(self, table: JointTable) -> tuple[np.ndarray, list[int]]:
        """The table as whole degrees per servo, checked against the host's limits."""
        missing = [j for j in table.joints if j not in self.config.servo_map]
        if missing:
            raise RobotError(f"the gait drives joint {missing[0]!r}, which robot.servo_map does not map to a servo; "
                             f"add it to robot.servo_map")
        cells = self._servo_frame(np.rint(np.asarray(table.angles, dtype=float)).astype(int), table.joints)
        for column, joint in enumerate(table.joints):
            worst = cells[:, column].min(), cells[:, column].max()
            for angle in worst:
                self._check_angle(joint, int(angle), "joint table (in servo degrees)")
        return cells, [self.config.servo_map[j] for j in table.joints]

    # ------------------------------------------------------------------ calibration

    def calibrate_joint(self, joint: str, ask: Callable[[str], str], say: Callable[[str], None]) -> tuple[int, int]:
        """Find one joint's range from rest with the operator confirming each step (see
        :mod:`.calibration`); the board enforces its compiled limits only meanwhile."""
        cfg = self.config
        if joint not in cfg.servo_map or joint not in cfg.rest_pose_deg:
            raise ConfigError(f"--joint {joint!r} is not a mapped joint with a rest angle; joints are "
                              f"{', '.join(j for j in JOINTS if j in cfg.servo_map and j in cfg.rest_pose_deg)}")
        servo, link = cfg.servo_map[joint], self._link()
        reply = link.request(Cmd.get_limits, servo)
        compiled = (reply.integer(4), reply.integer(5))
        link.request(Cmd.set_limits, servo, *compiled)  # the search may leave the current limits
        try:
            return Calibration(link, joint, servo, int(cfg.rest_pose_deg[joint]), compiled, cfg.calibrate_step_deg,
                               cfg.calibrate_speed_deg_s, cfg.keepalive_s, ask, say).run()
        finally:
            link.request(Cmd.rest)
            self._set_limits(link, joint, servo)  # back to what this run enforces until the limits are saved

    def save_calibration(self, joint: str, low: float, high: float) -> str:
        """Keep the joint's calibrated limits in the board's limits file; this run uses them from now on."""
        servo = self.config.servo_map[joint]
        board_id = str(self.board.get("board_id", ""))
        path = saved_limits.limits_path(self.config.limits_file, board_id)
        if path is None:
            raise ConfigError("robot.limits_file=off: there is no file to save the calibrated limits in; set "
                              "robot.limits_file to a path, or leave it empty for the board's own file")
        saved_limits.save(path, board_id, servo, joint, int(low), int(high))
        self.limits_file = path
        self._load_limits()
        self._set_limits(self._link(), joint, servo)
        return str(path)

    # ------------------------------------------------------------------ play mode

    def _upload(self, cells: np.ndarray, servos: list[int]) -> None:
        if len(cells) > MAX_TABLE_STEPS or cells.size > MAX_TABLE_CELLS:
            raise RobotError(f"a table of {len(cells)} steps x {len(servos)} servos does not fit the board "
                             f"({MAX_TABLE_STEPS} steps, {MAX_TABLE_CELLS} cells); lower protocol.steps")
        link = self._link()
        link.request(Cmd.table_begin, len(cells), *servos)
        for chunk in table_chunks(cells):
            link.send(chunk)
            link.expect(Cmd.ack, "table_rows", command=Cmd.table_rows)
        link.request(Cmd.table_end, table_crc(cells))

    def _play(self, table: JointTable, cells: np.ndarray, servos: list[int], protocol: Protocol) -> Telemetry:
        self._upload(cells, servos)
        link, cfg = self._link(), self.config
        period_us = int(round(protocol.step_period_s * 1e6))
        self._moving = True  # from here a fault leaves the robot somewhere in its gait
        link.request(Cmd.play, protocol.cycles, period_us, cfg.sample_every)
        recording = _PlayRecording(cells, protocol.step_period_s, self.sample)
        started = time.monotonic()
        deadline = started + protocol.gait_s + cfg.silence_s + 2.0
        next_keepalive = started
        while recording.done is None:
            now = time.monotonic()
            if now >= next_keepalive:
                link.send(encode(Cmd.get_imu if self.board.get("imu") else Cmd.ping))
                next_keepalive = now + cfg.keepalive_s
            message = link.poll(min(0.01, max(0.0, next_keepalive - now)))
            if message is not None:
                recording.take(message, time.monotonic() - started)
            elif time.monotonic() - link.last_rx > cfg.silence_s or time.monotonic() > deadline:
                raise LinkFault(f"the board at {cfg.port} went silent for {time.monotonic() - link.last_rx:.2f} s "
                                f"while playing")
        return recording.telemetry(table.joints, self.board)

    # ------------------------------------------------------------------ stream mode

    def _stream(self, table: JointTable, cells: np.ndarray, servos: list[int], protocol: Protocol) -> Telemetry:
        link, cfg = self._link(), self.config
        link.request(Cmd.reset_encoders)
        total = len(cells) * protocol.cycles
        rec = _StreamRecording(self.sample)
        self._moving = True
        t0 = time.monotonic()
        for k in range(total):
            _sleep_until(t0 + k * protocol.step_period_s)
            if k + 1 < total and time.monotonic() >= t0 + (k + 1) * protocol.step_period_s:
                rec.skipped += 1  # the host fell behind: skip to the step the clock says, as the board does
                continue
            messages = [encode(Cmd.set_servo, s, int(a)) for s, a in zip(servos, cells[k % len(cells)])]
            sample = k % cfg.stream_sample_every == 0
            if sample:
                messages += [encode(Cmd.get_encoder, 0), encode(Cmd.get_encoder, 1)]
            link.send(*messages)
            rec.command_t.append(time.monotonic() - t0)
            rec.command_deg.append(cells[k % len(cells)])
            rec.pending += 2 if sample else 0
            rec.collect(link, t0, cfg.silence_s)
        _sleep_until(t0 + total * protocol.step_period_s)
        link.send(encode(Cmd.get_encoder, 0), encode(Cmd.get_encoder, 1))
        rec.pending += 2
        rec.finish(link, t0, cfg.reply_timeout_s)
        link.request(Cmd.rest)
        return rec.telemetry(table.joints)


def _sleep_until(t: float) -> None:
    delay = t - time.monotonic()
    if delay > 0:
        time.sleep(delay)


class _PlayRecording:
    """What the board reports while it plays: samples, IMU readings, then play_done."""

    def __init__(self, cells: np.ndarray, period_s: float, live: Callable[[Any, Any], None]):
        self.cells, self.period_s, self.live = cells, period_s, live
        self.samples: list[tuple[float, int, int, int, int]] = []
        self.imu: list[tuple[float, list[int]]] = []
        self.done: list[int] | None = None
        self.board_errors: list[str] = []

    def take(self, message: Any, host_t: float) -> None:
        if message.command == Cmd.sample:
            t_us, step, left, right, skipped = message.ints()
            self.samples.append((t_us * 1e-6, step, left, right, skipped))
            self.live([t_us * 1e-6], [(left, right)])  # as the line arrives, for the live view
        elif message.command == Cmd.imu_return and self.samples:
            self.imu.append((host_t, message.ints()))
        elif message.command == Cmd.play_done:
            self.done = message.ints()
            self.live([self.done[0] * 1e-6], [self.done[2:4]])  # the last sample: the counts at the end
        elif message.command == Cmd.watchdog_fired:
            raise LinkFault(f"the board's watchdog fired mid-trial ({message.args[0]} ms without the host)")
        elif message.command == Cmd.error:
            self.board_errors.append(",".join(message.args))

    def telemetry(self, joints: tuple[str, ...], board: dict[str, Any]) -> Telemetry:
        assert self.done is not None
        t_end_us, played, left, right, late, skipped = self.done
        t = np.array([s[0] for s in self.samples] + [t_end_us * 1e-6], dtype=float)
        counts = np.array([s[2:4] for s in self.samples] + [(left, right)], dtype=np.int64).reshape(-1, 2)
        steps = self._played_steps(played + skipped, skipped)
        command_t = self._command_times(steps)
        command_deg = self.cells[np.asarray(steps, dtype=int) % len(self.cells)].astype(float)
        signals = {}
        if self.imu:
            imu_t = np.array([i[0] for i in self.imu])
            keep = np.concatenate([[True], np.diff(imu_t) > 0])
            signals["imu"] = Signal(imu_t[keep], np.array([i[1] for i in self.imu], dtype=float)[keep],
                                    ("ax_mg", "ay_mg", "az_mg", "gx_ddps", "gy_ddps", "gz_ddps"), "mg, 0.1 deg/s")
        info = {"steps_played": played, "late_steps": late, "skipped_steps": skipped,
                "board_errors": self.board_errors, "clock": "board", "imu_fitted": bool(board.get("imu"))}
        return Telemetry(t, counts, command_t, command_deg, tuple(joints), signals, info)

    def _played_steps(self, total: int, skipped_total: int) -> list[int]:
        """The steps the board applied. A skip always ends at a sampled step, whose sample counts the
        steps skipped so far, so the skipped ones are those just before it; skips left over at
        play_done were the last steps (the play's time ran out)."""
        skipped: set[int] = set()
        so_far = 0
        for _, step, _, _, count in self.samples:
            skipped.update(range(step - (count - so_far), step))
            so_far = count
        skipped.update(range(total - (skipped_total - so_far), total))
        return [k for k in range(total) if k not in skipped]

    def _command_times(self, steps: list[int]) -> np.ndarray:
        """When each played step was applied: its sample's board time, else the board's schedule from
        the last sample (with ``sample_every`` > 1, or a sample lost on the line)."""
        measured = {step: t for t, step, _, _, _ in self.samples}
        times: list[float] = []
        anchor_t, anchor_k = 0.0, 0
        for k in steps:
            value = measured.get(k, anchor_t + (k - anchor_k) * self.period_s)
            if times and value <= times[-1]:
                value = times[-1] + 1e-6
            times.append(value)
            if k in measured:
                anchor_t, anchor_k = value, k
        return np.array(times, dtype=float)


class _StreamRecording:
    """Stream mode: host times of each step's set_servo, encoder replies as they come."""

    def __init__(self, live: Callable[[Any, Any], None]) -> None:
        self.live = live
        self.command_t: list[float] = []
        self.command_deg: list[np.ndarray] = []
        self.encoder_t: list[float] = []
        self.counts: list[tuple[int, int]] = []
        self.pending = 0
        self.skipped = 0
        self._left: int | None = None
        self._asked_at: float | None = None

    def collect(self, link: Link, t0: float, silence_s: float) -> None:
        while self.pending:
            message = link.poll(0.0)
            if message is None:
                break
            self._take(message, time.monotonic() - t0)
        if self.pending and time.monotonic() - link.last_rx > silence_s:
            raise LinkFault(f"the board at {link.port_name} stopped answering get_encoder "
                            f"({time.monotonic() - link.last_rx:.2f} s silent)")

    def finish(self, link: Link, t0: float, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while self.pending:
            message = link.poll(max(0.0, deadline - time.monotonic()))
            if message is None:
                raise LinkFault(f"the board at {link.port_name} did not answer get_encoder within {timeout_s:.1f} s")
            self._take(message, time.monotonic() - t0)

    def _take(self, message: Any, t: float) -> None:
        if message.command == Cmd.watchdog_fired:
            raise LinkFault(f"the board's watchdog fired mid-trial ({message.args[0]} ms without the host)")
        if message.command == Cmd.error:
            raise BoardRefused(message, "a streamed command")
        if message.command != Cmd.encoder_return:
            return
        self.pending -= 1
        if self._left is None:
            self._left = message.integer(0)
            return
        if not self.encoder_t or t > self.encoder_t[-1]:
            self.encoder_t.append(t)
            self.counts.append((self._left, message.integer(0)))
            self.live([t], [self.counts[-1]])  # as the reply arrives, for the live view
        self._left = None

    def telemetry(self, joints: tuple[str, ...]) -> Telemetry:
        return Telemetry(np.array(self.encoder_t, dtype=float), np.array(self.counts, dtype=np.int64).reshape(-1, 2),
                         np.array(self.command_t, dtype=float), np.array(self.command_deg, dtype=float),
                         tuple(joints), {}, {"clock": "host", "steps_played": len(self.command_t),
                                             "skipped_steps": self.skipped})
