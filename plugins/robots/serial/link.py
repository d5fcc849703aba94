"""The serial link to the board: opening the port with clear errors, sending commands and
reading the board's messages, with link faults raised as :class:`LinkFault`."""

from __future__ import annotations

import errno
import os
import termios
import time
from collections import deque
from typing import Protocol, runtime_checkable

import serial
import serial.tools.list_ports

from gaitlab.errors import RobotError
from gaitlab.plugins.robots.serial.protocol import (FIRMWARE_NAME, LINE_ERRORS, PROTOCOL_VERSION, Cmd, Decoder, Err,
                                                    Message, encode, to_message)


#: what a port raises when the device goes away (TypeError: pyserial reading a closed fd)
IO_ERRORS = (serial.SerialException, OSError, termios.error, TypeError)


@runtime_checkable
class Port(Protocol):
    """What the link uses of an open pyserial port. Every port class pyserial opens (the OS's
    serial ports, and each URL handler's) has these; ``SerialBase``, which ``serial_for_url`` is
    declared to return, declares only part of them."""

    @property
    def in_waiting(self) -> int: ...

    def read(self, size: int = 1) -> bytes: ...

    def write(self, data: bytes, /) -> int | None: ...

    def reset_input_buffer(self) -> None: ...

    def close(self) -> None: ...


class LinkFault(RobotError):
    """The link failed mid-conversation (lost, silent or garbled); the robot reconnects and retries."""


class PortUnavailable(LinkFault):
    """The port would not open (absent, busy, held by another process): the message says what to
    do. A reconnect retries it, as a USB port re-enumerating after a reset is absent for a moment."""


class BoardRefused(RobotError):
    """The board answered a command with ``error``: the command's id, the error code, the text."""

    def __init__(self, message: Message, sent: str):
        self.command, self.code, self.reason = int(message.args[0]), int(message.args[1]), message.args[2]
        super().__init__(f"the board refused {sent}: {self.reason}")

    def is_code(self, code: Err) -> bool:
        return self.code == int(code)


def garbled(refusal: BoardRefused) -> bool:
    """The refusal means the bytes were damaged on the way (the protocol's LINE errors), not that
    the command was wrong: sending it again may pass."""
    return refusal.code in LINE_ERRORS


def refusal(message: Message) -> bool:
    """An ``error`` message in this protocol's form: command id, integer code, text."""
    return (message.command == Cmd.error and len(message.args) == 3
            and all(a.lstrip("-").isdigit() for a in message.args[:2]))


class Link:
    """One open serial port to the board."""

    def __init__(self, port: str, baud: int, reply_timeout_s: float):
        self.port_name = port
        self.reply_timeout_s = reply_timeout_s
        self.port = open_port(port, baud)
        self.decoder = Decoder()
        self.inbox: deque[Message] = deque()
        self.last_rx = time.monotonic()

    # ------------------------------------------------------------------ sending

    def send(self, *messages: bytes) -> None:
        """Write whole messages in one go."""
        try:
            self.port.write(b"".join(messages))
        except IO_ERRORS as exc:
            raise LinkFault(f"lost the link to {self.port_name} while writing: {exc}") from None

    def command(self, command: int, *args: int | str) -> None:
        self.send(encode(command, *args))

    # ------------------------------------------------------------------ receiving

    def poll(self, wait_s: float = 0.0) -> Message | None:
        """The next message from the board, waiting up to ``wait_s``; None when none came."""
        deadline = time.monotonic() + wait_s
        while not self.inbox:
            self._read(max(0.0, deadline - time.monotonic()))
            if not self.inbox and time.monotonic() >= deadline:
                return None
        return self.inbox.popleft()

    def _read(self, wait_s: float) -> None:
        try:
            waiting = self.port.in_waiting
            if not waiting and wait_s <= 0:
                return
            data = self.port.read(max(1, waiting))  # blocks at most the port's 10 ms timeout
        except IO_ERRORS as exc:
            raise LinkFault(f"lost the link to {self.port_name}: {exc}") from None
        if data:
            self.last_rx = time.monotonic()
            for fields in self.decoder.feed(data):
                message = to_message(fields)
                if message is not None:
                    self.inbox.append(message)

    def expect(self, reply: int, sent: str, timeout_s: float | None = None, command: int | None = None) -> Message:
        """Wait for ``reply`` to ``command`` (for an ``ack``: the ack of that command), skipping strays.

        An ``error`` for the command, or for an unknown one (ours may have been garbled), raises
        :class:`BoardRefused`; a watchdog report or silence raises :class:`LinkFault`.
        """
        timeout_s = self.reply_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        while True:
            message = self.poll(max(0.0, deadline - time.monotonic()))
            if message is None:
                raise LinkFault(f"the board at {self.port_name} did not answer {sent} within {timeout_s:.1f} s")
            if refusal(message) and message.args[0] in ("-1", str(command)):
                raise BoardRefused(message, sent)
            if message.command == Cmd.watchdog_fired:
                raise LinkFault(f"the board's watchdog fired ({message.args[0]} ms without the host)")
            if message.command == reply and (reply != Cmd.ack or (message.args and message.args[0] == str(command))):
                return message

    def request(self, command: int, *args: int | str, reply: int = Cmd.ack, timeout_s: float | None = None) -> Message:
        """Send a command and wait for its answer (an ack of it by default)."""
        self.command(command, *args)
        return self.expect(reply, Cmd(command).name, timeout_s, command=int(command))

    def drain(self, quiet_s: float = 0.05) -> None:
        """Discard what the board sends until it has been quiet for ``quiet_s``."""
        self.inbox.clear()
        while self.poll(quiet_s) is not None:
            self.inbox.clear()

    def resync(self) -> None:
        """End any partial message the board holds (a lone ``;``) and drop whatever is pending."""
        try:
            self.port.reset_input_buffer()
        except IO_ERRORS as exc:
            raise LinkFault(f"lost the link to {self.port_name}: {exc}") from None
        self.decoder = Decoder()  # a message's first bytes may have been read before the flush
        self.inbox.clear()
        self.send(b";")
        self.drain()

    def close(self) -> None:
        try:
            self.port.close()
        except IO_ERRORS:
            pass


# ----------------------------------------------------------------------------- opening


def open_port(port: str, baud: int) -> Port:
    """Open a port path or pyserial URL, turning the usual failures into one-line RobotErrors."""
    if not port:
        raise RobotError("robot.port is empty; set robot.port=/dev/ttyUSB0 (USB), /dev/rfcomm0 (Bluetooth) "
                         f"or a pyserial URL; {_available_ports()}")
    try:
        # exclusive: an advisory lock on the port (POSIX), so a second gaitlab process cannot open
        # the board a run is driving and take its replies
        handle = serial.serial_for_url(port, baudrate=baud, timeout=0.01, write_timeout=2.0, do_not_open=True,
                                       exclusive=True if os.name == "posix" else None)
        # Keep DTR and RTS low: on ESP32 dev boards they are wired to reset and boot mode.
        handle.dtr = False
        handle.rts = False
        handle.open()
    except (serial.SerialException, OSError, ValueError) as exc:
        raise port_error(port, exc) from None
    if not isinstance(handle, Port):
        handle.close()
        raise RobotError(f"robot.port={port} opens a {type(handle).__name__}, which cannot tell how many bytes "
                         f"wait to be read; use a serial port path or another pyserial URL")
    return handle


def port_error(port: str, exc: Exception) -> RobotError:
    code = getattr(exc, "errno", None)
    if code == errno.ENOENT:
        return PortUnavailable(f"serial port {port} does not exist; {_available_ports()} "
                               f"(set robot.port=...; for Bluetooth pair the board first, see firmware/README.md)")
    if code in (errno.EACCES, errno.EPERM):
        return RobotError(f"permission denied opening {port}; add yourself to the port's group "
                          f"(sudo usermod -aG dialout $USER, then log in again) or check its owner with ls -l {port}")
    if code in (errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK):   # EAGAIN: another process holds its lock
        return PortUnavailable(f"serial port {port} is in use by {_holders(port)}; stop it or wait for it to end "
                               f"(one process drives a robot at a time), then run again")
    return PortUnavailable(f"cannot open serial port {port}: {exc}; set robot.port to the board's port "
                           f"({_available_ports()}) or a pyserial URL")


def _holders(port: str) -> str:
    """Who holds ``port``'s lock (Linux's /proc/locks), else who has it open, for the message."""
    try:
        device = os.path.realpath(port)
        pids = _lockers(os.stat(device)) or _openers(device)
    except OSError:
        pids = []
    found = [f"process {pid} ({_command(pid)})" for pid in pids if pid != os.getpid()]
    return ", ".join(found) if found else "another program (another gaitlab run, play or calibrate, a serial monitor)"


def _lockers(device: os.stat_result) -> list[int]:
    """The processes holding an flock on the file ``device`` is the status of."""
    pids = []
    with open("/proc/locks") as locks:
        for line in locks:
            fields = line.split()
            if len(fields) < 6 or fields[1] != "FLOCK":   # "->" lines are processes waiting for a lock
                continue
            major, minor, inode = fields[5].split(":")
            if int(inode) == device.st_ino and os.makedev(int(major, 16), int(minor, 16)) == device.st_dev:
                pids.append(int(fields[4]))
    return pids


def _openers(device: str) -> list[int]:
    """The processes that have ``device`` open."""
    pids = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            if any(os.path.realpath(f"/proc/{pid}/fd/{fd}") == device for fd in os.listdir(f"/proc/{pid}/fd")):
                pids.append(int(pid))
        except OSError:
            continue   # gone, or not ours to look at
    return pids


def _command(pid: int) -> str:
    """A process's command line as its user typed it (``gaitlab play ...``, not the interpreter's path)."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            args = [a.decode(errors="replace") for a in f.read().split(b"\0") if a]
    except OSError:
        return "?"
    for i, arg in enumerate(args):
        if os.path.basename(arg) == "gaitlab" or (arg == "-m" and args[i + 1:i + 2] == ["gaitlab"]):
            args = ["gaitlab", *args[i + (2 if arg == "-m" else 1):]]
            break
    line = " ".join(args)
    return line if len(line) <= 160 else line[:157] + "..."


def _available_ports() -> str:
    ports = sorted(p.device for p in serial.tools.list_ports.comports())
    return f"ports present: {', '.join(ports)}" if ports else "no serial ports are present"


# ----------------------------------------------------------------------------- handshake


def identify(link: Link, timeout_s: float) -> dict[str, int | str]:
    """Ask the board who it is, retrying until ``timeout_s`` (a board may still be booting)."""
    deadline = time.monotonic() + timeout_s
    while True:
        link.command(Cmd.identify)
        try:
            reply = link.expect(Cmd.identify_return, "identify", timeout_s=min(0.5, timeout_s), command=Cmd.identify)
            break
        except (LinkFault, BoardRefused):
            if time.monotonic() >= deadline:
                raise RobotError(f"no gaitlab firmware answered on {link.port_name} within {timeout_s:.1f} s; "
                                 f"check that the board is powered and flashed (firmware/README.md), that "
                                 f"robot.baud matches the firmware (115200), and for Bluetooth that it is paired "
                                 f"and in range") from None
            link.resync()
    return check_identity(link.port_name, reply)


def check_identity(port: str, reply: Message) -> dict[str, int | str]:
    """The board's identify answer as facts, or a one-line RobotError saying what to flash.

    Name and version come first (every protocol version starts identify_return with them), so an
    older firmware is told to reflash, whatever else its answer holds."""
    args = reply.args
    if len(args) < 2 or not args[1].isdigit():
        raise RobotError(f"the board at {port} answered identify with {list(args)}; "
                         f"flash the gaitlab firmware (firmware/README.md)")
    name, version = args[0], int(args[1])
    if name != FIRMWARE_NAME:
        raise RobotError(f"the board at {port} runs firmware {name!r}, not {FIRMWARE_NAME!r}; "
                         f"flash the gaitlab firmware (firmware/README.md)")
    if version != PROTOCOL_VERSION:
        raise RobotError(f"the board at {port} speaks protocol version {version}, this gaitlab speaks "
                         f"{PROTOCOL_VERSION}; flash the firmware from this gaitlab's source tree "
                         f"(firmware/README.md) or install the matching gaitlab")
    if len(args) != 6:
        raise RobotError(f"the board at {port} answered identify with {list(args)}; "
                         f"flash the gaitlab firmware (firmware/README.md)")
    return {"firmware": name, "protocol": version, "servos": int(args[2]), "max_table_cells": int(args[3]),
            "imu": int(args[4]), "board_id": args[5]}
