"""Finding one servo's safe range on the robot, with a person watching every move.

From the rest pose the servo moves one step (``robot.calibrate_step_deg``) at a time, slowly
(``robot.calibrate_speed_deg_s``), first towards lower angles, then towards higher ones; after
each step the operator answers: Enter moves one step further, ``s`` takes this angle as the
limit, ``b`` goes back one step and takes that one. The servo never goes past the board's
compiled limits. While the operator thinks, the host keeps the board's watchdog fed; if the
link drops, the board's watchdog lifts the leg to rest.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from gaitlab.errors import RobotError
from gaitlab.plugins.robots.serial.link import Link
from gaitlab.plugins.robots.serial.protocol import Cmd, encode

#: how often a set_servo goes out while a servo moves slowly (s)
RAMP_PERIOD_S = 0.02


@dataclass
class Calibration:
    """One servo's calibration: the link, the servo, where it starts and how it moves."""

    link: Link
    joint: str
    servo: int
    rest: int
    compiled: tuple[int, int]
    step_deg: int
    speed_deg_s: float
    keepalive_s: float
    ask: Callable[[str], str]
    say: Callable[[str], None]

    def run(self) -> tuple[int, int]:
        """Explore down, then up, from rest; back at rest at the end. (low, high) found."""
        self.say(f"[calibrate] {self.joint} (servo {self.servo}) moves from its rest angle {self.rest} deg in "
                 f"{self.step_deg} deg steps, never past the board's limits [{self.compiled[0]}, {self.compiled[1]}]; "
                 f"after each step: Enter = one step further, s = this is the limit, b = back one step, that is the "
                 f"limit")
        low = self._explore(-1, self.compiled[0], "lower")
        high = self._explore(+1, self.compiled[1], "higher")
        return low, high

    def _explore(self, direction: int, bound: int, way: str) -> int:
        angle = self.rest
        self.say(f"[calibrate] towards {way} angles")
        while True:
            target = max(bound, angle - self.step_deg) if direction < 0 else min(bound, angle + self.step_deg)
            if target == angle:
                self.say(f"[calibrate] {self.joint} reached the board's compiled limit {bound} deg")
                self.move(angle, self.rest)
                return angle
            self.move(angle, target)
            answer = self._answer(f"[ask] {self.joint} at {target} deg: Enter = further, s = limit here, b = back one")
            if answer == "s":
                self.move(target, self.rest)
                return target
            if answer == "b":
                self.move(target, self.rest)
                return angle
            angle = target

    def _answer(self, prompt: str) -> str:
        while True:
            with self.keepalive():
                answer = self.ask(prompt).strip().lower()
            if answer in ("", "s", "b"):
                return answer
            self.say(f"[calibrate] {answer!r}: answer with Enter, s or b")

    def move(self, start: int, end: int) -> None:
        """Slew the servo from ``start`` to ``end`` at the calibration speed, one set_servo per ramp period."""
        per_step = max(1.0, self.speed_deg_s * RAMP_PERIOD_S)
        count = max(1, int(abs(end - start) / per_step + 0.999))
        for k in range(1, count + 1):
            self.link.send(encode(Cmd.set_servo, self.servo, round(start + (end - start) * k / count)))
            time.sleep(RAMP_PERIOD_S)
        self._check_board()

    def _check_board(self) -> None:
        """A refused set_servo or a watchdog report ends the calibration (the board is at rest)."""
        while (message := self.link.poll(0.0)) is not None:
            if message.command == Cmd.error:
                raise RobotError(f"the board refused a calibration move of {self.joint}: {','.join(message.args)}")
            if message.command == Cmd.watchdog_fired:
                raise RobotError(f"the board's watchdog fired during the calibration of {self.joint} "
                                 f"({message.args[0]} ms without the host); it is at rest, calibrate again")

    @contextmanager
    def keepalive(self) -> Iterator[None]:
        """Ping the board while waiting for the operator, so its watchdog holds the servo where it is."""
        stop = threading.Event()

        def ping() -> None:
            while not stop.wait(self.keepalive_s):
                try:
                    self.link.send(encode(Cmd.ping))
                except RobotError:
                    return  # the link is gone: the board's watchdog rests the leg

        thread = threading.Thread(target=ping, daemon=True, name="gaitlab-calibrate-keepalive")
        thread.start()
        try:
            yield
        finally:
            stop.set()
            thread.join()
