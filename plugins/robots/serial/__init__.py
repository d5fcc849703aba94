"""The serial robot ``robot=serial``: the seed report's ESP32 board over USB or Bluetooth serial.

The board runs the gaitlab firmware (``firmware/`` in the source tree; protocol in
:mod:`gaitlab.plugins.robots.serial.protocol`). At connect the host opens the port (a path or
a pyserial URL), checks ``identify`` (firmware name and protocol version) and sets the board's
watchdog, the joint limits it enforces (``robot.servo_min_deg``/``servo_max_deg`` of each mapped
servo, inside the firmware's compiled limits) and its rest pose. Each trial then runs in one of
two modes:

- ``mode=play`` (default): the joint table is uploaded in chunks (CRC-checked) and the board
  plays it ``protocol.cycles`` times on its own timer, so the gait's timing does not depend on
  the radio link; it reports encoder samples as it goes and the final counts at the end, then
  lifts the legs to rest. The host feeds the board's watchdog (reading the IMU where fitted).
- ``mode=stream``: the host sends ``set_servo`` for every joint at every step, as the report did,
  and reads the encoders with ``get_encoder``.

Link faults (an exception from the port, silence past ``silence_s``, the board's watchdog, or
bytes garbled on the line) before the robot moved (while the table uploads) are retried inside
the trial: the robot resynchronises or reconnects with exponential backoff and uploads again.
A fault once it moved, or a link that stays down past ``reconnect_attempts``, raises
:class:`gaitlab.errors.LinkFaultError` (the runner's ``link_fault`` outcome: the robot may be
anywhere, so the operator resets it before the gait runs again). ``Telemetry.faults``
lists every fault of a trial that finished and ``info["attempts"]`` how many it took;
``info["skipped_steps"]`` counts steps skipped after stalls, and more than
``max_skipped_steps`` gives the trial ``skipped_outcome``. Servo limits: explicit
``servo_min_deg``/``servo_max_deg``, else the board's calibrated ones (``gaitlab calibrate``,
:mod:`.limits`), else the defaults derived from the leg geometry.
"""

from __future__ import annotations

from typing import Any

from gaitlab.contracts import Robot
from gaitlab.hookspecs import hookimpl
from gaitlab.plugins.robots.serial.robot import SerialConfig, SerialRobot

__all__ = ["SerialConfig", "SerialRobot", "gaitlab_robots"]


@hookimpl
def gaitlab_robots() -> list[type[Robot[Any]]]:
    """The serial robot."""
    return [SerialRobot]
