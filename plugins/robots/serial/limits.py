"""Calibrated servo limits, kept per board, and the limits a run enforces.

``gaitlab calibrate`` saves each servo's range, found with a person watching, in one JSON file
per board (the board's id from ``identify``: its factory MAC):
``$XDG_CONFIG_HOME/gaitlab/limits/<board id>.json`` (``~/.config/...`` without
``XDG_CONFIG_HOME``), or the file ``robot.limits_file`` names. Later runs load it at connect;
a file the config names must exist (only ``gaitlab calibrate`` may start it), while the board's
own file is simply absent until the board is calibrated.

Which limits a servo gets, per servo id (:func:`effective_limits`):

1. ``robot.servo_min_deg[i]`` / ``servo_max_deg[i]`` when set to something else than the
   default: an explicit setting wins;
2. else the board's calibrated limits, if the file has that servo;
3. else the defaults (derived from the leg geometry, as the firmware's compiled ones).

``robot.limits_file=off`` ignores saved limits. ``describe()`` records each mapped joint's
limits and where they came from, so a run's record says which applied.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gaitlab.errors import ConfigError, RobotError

if TYPE_CHECKING:
    from gaitlab.plugins.robots.serial.robot import SerialConfig

OFF = "off"


@dataclass(frozen=True)
class Limits:
    """One servo's limits and where they came from (``default``, ``robot.servo_min_deg/max_deg``,
    or ``calibrated``)."""

    low: int
    high: int
    source: str


def config_dir() -> Path:
    """gaitlab's folder under the XDG config home."""
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "gaitlab"


def limits_path(setting: str, board_id: str) -> Path | None:
    """Where this board's calibrated limits live: ``robot.limits_file``, or the per-board file;
    None for ``robot.limits_file=off``."""
    if setting == OFF:
        return None
    return Path(setting).expanduser() if setting else config_dir() / "limits" / f"{board_id}.json"


def check_named_file(path: Path) -> None:
    """A limits file the config names must be there: a typo in its path would otherwise run the
    robot on the wider default limits without a word (the board's own file may be missing: an
    uncalibrated board)."""
    if not path.is_file():
        raise ConfigError(f"robot.limits_file={path}: there is no such file; fix the path, calibrate the board "
                          f"into it (gaitlab calibrate robot=serial robot.limits_file={path} --joint JOINT), or "
                          f"leave robot.limits_file empty for the board's own file")


def load(path: Path | None, board_id: str) -> dict[int, tuple[int, int]]:
    """Calibrated (low, high) by servo id from ``path`` (nothing when it does not exist)."""
    if path is None or not path.exists():
        return {}
    try:
        data = json.loads(path.read_text())
        if data.get("board") != board_id:
            raise RobotError(f"the limits file {path} is for board {data.get('board')!r}, but the board connected "
                             f"is {board_id!r}; calibrate this board (gaitlab calibrate) or set "
                             f"robot.limits_file to its own file (or off)")
        return {int(servo): (int(entry["min_deg"]), int(entry["max_deg"])) for servo, entry in data["servos"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise ConfigError(f"the limits file {path} cannot be read ({exc}); fix or delete it, calibrate again "
                          f"(gaitlab calibrate), or set robot.limits_file=off") from None


def save(path: Path, board_id: str, servo: int, joint: str, low: int, high: int) -> None:
    """Add (or replace) one servo's calibrated limits in the board's file, keeping the others."""
    data: dict[str, Any] = {"board": board_id, "servos": {}}
    if path.exists():
        data = json.loads(path.read_text())
    data["servos"][str(servo)] = {"joint": joint, "min_deg": int(low), "max_deg": int(high),
                                  "calibrated_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    tmp.replace(path)  # whole or not at all: an interrupted save keeps the old file


def effective_limits(config: SerialConfig, calibrated: dict[int, tuple[int, int]]) -> list[Limits]:
    """Per servo id, the limits a run enforces (see the module docstring for the order)."""
    defaults = type(config)()
    out = []
    for servo, (low, high) in enumerate(zip(config.servo_min_deg, config.servo_max_deg)):
        explicit = low != defaults.servo_min_deg[servo] or high != defaults.servo_max_deg[servo]
        if explicit:
            out.append(Limits(low, high, "robot.servo_min_deg/servo_max_deg"))
        elif servo in calibrated:
            out.append(Limits(*calibrated[servo], "calibrated"))
        else:
            out.append(Limits(low, high, "default"))
    return out
