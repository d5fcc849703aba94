"""The board's wire protocol on the host side: the command table and the codec.

The command and error tables are defined in the firmware
(``firmware/lib/gaitlab_core/src/gaitlab/protocol.h``); these are their copies for the installed
package (``Cmd`` and ``Err`` name the ids and codes, ``COMMANDS`` and ``ERRORS`` give each its
arguments and text), and ``tests/firmware/test_firmware_protocol.py`` fails when they differ. Wire format
(CmdMessenger-compatible): ``cmd,arg,...;`` text, ``,`` between fields, ``;`` after each command,
``/`` escapes the next byte.
"""

from __future__ import annotations

import binascii
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

FIRMWARE_NAME = "gaitlab-fw"
PROTOCOL_VERSION = 3  # 2: set_limits; 3: error codes, skipped steps, board id, get_limits
MAX_MESSAGE = 250
SERVO_COUNT = 10
MAX_TABLE_STEPS = 1000
MAX_TABLE_CELLS = 6000
MIN_WATCHDOG_MS = 100
MAX_WATCHDOG_MS = 60000

FIELD_SEPARATOR = ord(",")
COMMAND_SEPARATOR = ord(";")
ESCAPE = ord("/")


@dataclass(frozen=True)
class CommandSpec:
    """One entry of the command table: ``args`` is ``i`` int, ``s`` text, trailing ``*`` more ints."""

    id: int
    name: str
    args: str
    direction: str
    help: str


def _command(command: Cmd, args: str, direction: str, help: str) -> CommandSpec:
    return CommandSpec(int(command), command.name, args, direction, help)


class Cmd(IntEnum):
    """Command ids by name, e.g. ``Cmd.set_servo``."""

    error = 0
    hello = 1
    hello_return = 2
    set_servo = 3
    set_led = 4
    get_button = 5
    button_return = 6
    get_pot = 7
    pot_return = 8
    get_encoder = 9
    encoder_return = 10
    identify = 11
    identify_return = 12
    ack = 13
    table_begin = 14
    table_rows = 15
    table_end = 16
    play = 17
    sample = 18
    play_done = 19
    stop = 20
    rest = 21
    set_rest = 22
    reset_encoders = 23
    get_imu = 24
    imu_return = 25
    set_watchdog = 26
    ping = 27
    watchdog_fired = 28
    set_limits = 29
    get_limits = 30


COMMANDS: tuple[CommandSpec, ...] = (
    _command(Cmd.error, "iis", "BOARD",
             "a command was refused and not executed: its id (-1 if unknown), the error code and why"),
    _command(Cmd.hello, "", "HOST", "test the link; answered with hello_return"),
    _command(Cmd.hello_return, "", "BOARD", "reply to hello"),
    _command(Cmd.set_servo, "ii", "HOST", "servo id 0-9, angle 0-180 within the board's limits; no reply"),
    _command(Cmd.set_led, "ii", "HOST", "led id 0-2, value 0 or 1; no reply"),
    _command(Cmd.get_button, "i", "HOST", "button id 0-1; answered with button_return"),
    _command(Cmd.button_return, "i", "BOARD", "button state 0 or 1"),
    _command(Cmd.get_pot, "", "HOST", "answered with pot_return"),
    _command(Cmd.pot_return, "i", "BOARD", "potentiometer 0-255"),
    _command(Cmd.get_encoder, "i", "HOST", "encoder id 0 (left) or 1 (right); answered with encoder_return"),
    _command(Cmd.encoder_return, "i", "BOARD", "count since the last reset_encoders"),
    _command(Cmd.identify, "", "HOST", "answered with identify_return"),
    _command(Cmd.identify_return, "siiiis", "BOARD",
             "firmware name, protocol version, servos, max table cells, imu fitted 0/1, board id"),
    _command(Cmd.ack, "i*", "BOARD", "the id of the command carried out, then its results"),
    _command(Cmd.table_begin, "i*", "HOST", "steps, then the servo id of each column; answered with ack"),
    _command(Cmd.table_rows, "i*", "HOST", "first step, then whole rows of angles; answered with ack(next step)"),
    _command(Cmd.table_end, "i", "HOST",
             "CRC-16/CCITT-FALSE of all angles in row order; answered with ack(steps)"),
    _command(Cmd.play, "iii", "HOST",
             "cycles, step period us, sample every n steps; ack, then samples, then play_done"),
    _command(Cmd.sample, "iiiii", "BOARD",
             "t us since play start, step index, left count, right count, steps skipped so far"),
    _command(Cmd.play_done, "iiiiii", "BOARD",
             "t us, steps played, left count, right count, steps played late, steps skipped; then rest pose"),
    _command(Cmd.stop, "", "HOST", "stop playing and go to the rest pose; answered with ack"),
    _command(Cmd.rest, "", "HOST", "go to the rest pose (legs lifted); answered with ack"),
    _command(Cmd.set_rest, "ii", "HOST", "servo id, rest angle within the servo's limits; answered with ack"),
    _command(Cmd.reset_encoders, "", "HOST", "zero both encoder counts; answered with ack"),
    _command(Cmd.get_imu, "", "HOST", "answered with imu_return, or error when no IMU is fitted"),
    _command(Cmd.imu_return, "iiiiii", "BOARD", "accel x y z in mg, gyro x y z in 0.1 deg/s"),
    _command(Cmd.set_watchdog, "i", "HOST", "host-silence timeout in ms (100-60000); answered with ack"),
    _command(Cmd.ping, "", "HOST", "feeds the watchdog while a table plays; no reply"),
    _command(Cmd.watchdog_fired, "i", "BOARD",
             "the host was silent this many ms while servos were driven; now at rest"),
    _command(Cmd.set_limits, "iii", "HOST",
             "servo id, min and max angle inside the board's compiled limits and around its rest angle; "
             "answered with ack"),
    _command(Cmd.get_limits, "i", "HOST",
             "servo id; answered with ack(id, min, max, compiled min, compiled max)"),
)


@dataclass(frozen=True)
class ErrorSpec:
    """One entry of the error table: the code an ``error`` message carries, its name, whether it
    means bytes damaged on the line (``LINE``: a retry may pass) or a refusal (``REFUSED``), and
    the message the board sends with it."""

    code: int
    name: str
    kind: str
    message: str


def _error(error: Err, kind: str, message: str) -> ErrorSpec:
    return ErrorSpec(int(error), error.name, kind, message)


class Err(IntEnum):
    """Error codes by name, e.g. ``Err.rest_outside``."""

    too_long = 1
    not_printable = 2
    bad_fields = 3
    unknown_command = 4
    argument_count = 5
    not_integer = 6
    busy = 7
    watchdog_range = 8
    servo_id = 9
    outside_limits = 10
    led_id = 11
    led_value = 12
    button_id = 13
    encoder_id = 14
    no_imu = 15
    table_needs_servo = 16
    min_above_max = 17
    past_compiled = 18
    rest_outside = 19
    no_table = 20
    cycles_range = 21
    period_range = 22
    sample_range = 23
    columns_range = 24
    steps_range = 25
    table_too_large = 26
    servo_repeated = 27
    no_table_started = 28
    rows_out_of_order = 29
    partial_rows = 30
    too_many_rows = 31
    table_incomplete = 32
    crc_mismatch = 33


ERRORS: tuple[ErrorSpec, ...] = (
    _error(Err.too_long, "LINE", "message too long: at most 250 bytes before ;"),
    _error(Err.not_printable, "LINE", "malformed message: only printable text between separators"),
    _error(Err.bad_fields, "LINE", "malformed message: too many fields or a dangling /"),
    _error(Err.unknown_command, "LINE", "unknown command"),
    _error(Err.argument_count, "LINE", "wrong number of arguments"),
    _error(Err.not_integer, "LINE", "argument is not an integer"),
    _error(Err.busy, "REFUSED", "busy playing: send stop first"),
    _error(Err.watchdog_range, "REFUSED", "watchdog timeout must be 100-60000 ms"),
    _error(Err.servo_id, "REFUSED", "servo id must be 0-9"),
    _error(Err.outside_limits, "REFUSED", "angle outside the servo's limits"),
    _error(Err.led_id, "REFUSED", "led id must be 0-2"),
    _error(Err.led_value, "REFUSED", "led value must be 0 or 1"),
    _error(Err.button_id, "REFUSED", "button id must be 0-1"),
    _error(Err.encoder_id, "REFUSED", "encoder id must be 0 or 1"),
    _error(Err.no_imu, "REFUSED", "no IMU fitted"),
    _error(Err.table_needs_servo, "REFUSED", "table_begin needs steps and at least one servo id"),
    _error(Err.min_above_max, "REFUSED", "min angle above max angle"),
    _error(Err.past_compiled, "REFUSED", "limits outside the board's compiled limits"),
    _error(Err.rest_outside, "REFUSED", "rest angle outside the new limits: set_rest inside them first"),
    _error(Err.no_table, "REFUSED", "no table loaded: send table_begin, table_rows and table_end"),
    _error(Err.cycles_range, "REFUSED", "cycles must be 1-1000"),
    _error(Err.period_range, "REFUSED", "step period must be 1000-10000000 us"),
    _error(Err.sample_range, "REFUSED", "sample every must be 1-1000"),
    _error(Err.columns_range, "REFUSED", "columns must be 1-10 servo ids"),
    _error(Err.steps_range, "REFUSED", "steps must be 1-1000"),
    _error(Err.table_too_large, "REFUSED", "table too large: steps x servos must be at most 6000"),
    _error(Err.servo_repeated, "REFUSED", "servo id repeated"),
    _error(Err.no_table_started, "REFUSED", "no table started: send table_begin first"),
    _error(Err.rows_out_of_order, "LINE", "rows out of order: first step must equal the ack of the last rows"),
    _error(Err.partial_rows, "REFUSED", "rows must hold whole rows of angles"),
    _error(Err.too_many_rows, "REFUSED", "more rows than steps"),
    _error(Err.table_incomplete, "REFUSED", "table incomplete: rows missing"),
    _error(Err.crc_mismatch, "LINE", "table CRC mismatch"),
)

#: codes that mean the bytes were damaged on the way, not that the command was wrong
LINE_ERRORS = frozenset(e.code for e in ERRORS if e.kind == "LINE")


# ----------------------------------------------------------------------------- encoding


def escape(text: str) -> bytes:
    """A text field with ``,`` ``;`` and ``/`` escaped."""
    out = bytearray()
    for byte in text.encode("ascii"):
        if byte in (FIELD_SEPARATOR, COMMAND_SEPARATOR, ESCAPE):
            out.append(ESCAPE)
        out.append(byte)
    return bytes(out)


def encode(command: int, *args: int | str) -> bytes:
    """One message: ``cmd,arg,...;``. Raises ValueError if it would exceed the board's buffer."""
    fields = [str(int(command)).encode()]
    fields += [escape(a) if isinstance(a, str) else str(int(a)).encode() for a in args]
    body = b",".join(fields)
    if len(body) > MAX_MESSAGE:
        raise ValueError(f"message of {len(body)} bytes exceeds the board's {MAX_MESSAGE}-byte limit")
    return body + b";"


def encode_fields(fields: list[str]) -> bytes:
    """A message from its (text) fields, every field escaped."""
    return b",".join(escape(f) for f in fields) + b";"


# ----------------------------------------------------------------------------- decoding


@dataclass(frozen=True)
class Message:
    """One decoded message: the command id and its unescaped argument fields."""

    command: int
    args: tuple[str, ...]

    def integer(self, index: int) -> int:
        return int(self.args[index])

    def ints(self) -> list[int]:
        return [int(a) for a in self.args]

    @property
    def name(self) -> str:
        return COMMANDS[self.command].name if 0 <= self.command < len(COMMANDS) else f"#{self.command}"


class Decoder:
    """Bytes in, messages out: the same framing rules as the firmware's Framer.

    ``feed`` returns the complete messages' fields; over-long or malformed messages are counted in
    ``dropped`` and skipped whole, never split.
    """

    def __init__(self) -> None:
        self._raw = bytearray()
        self._escaped = False
        self._bad = False
        self.dropped = 0

    def feed(self, data: bytes) -> list[list[str]]:
        out = []
        for byte in data:
            fields = self._push(byte)
            if fields is not None:
                out.append(fields)
        return out

    def _push(self, byte: int) -> list[str] | None:
        if not self._raw and not self._bad and not self._escaped and byte in b" \r\n\t":
            return None
        if not self._escaped and byte == COMMAND_SEPARATOR:
            raw, bad = bytes(self._raw), self._bad
            self._raw.clear()
            self._bad = False
            if bad:
                self.dropped += 1
                return None
            return split(raw) if raw else None
        self._escaped = not self._escaped and byte == ESCAPE
        if not 0x20 <= byte <= 0x7E or len(self._raw) >= MAX_MESSAGE:
            self._bad = True
        if not self._bad:
            self._raw.append(byte)
        return None


def split(raw: bytes) -> list[str]:
    """The unescaped fields of one raw message (without its ``;``)."""
    fields, current, i = [], bytearray(), 0
    while i < len(raw):
        byte = raw[i]
        if byte == ESCAPE and i + 1 < len(raw):
            i += 1
            current.append(raw[i])
        elif byte == FIELD_SEPARATOR:
            fields.append(current.decode("ascii"))
            current = bytearray()
        else:
            current.append(byte)
        i += 1
    fields.append(current.decode("ascii"))
    return fields


def to_message(fields: list[str]) -> Message | None:
    """A message from decoded fields, or None when the command field is not a known id."""
    try:
        command = int(fields[0])
    except ValueError:
        return None
    if not 0 <= command < len(COMMANDS):
        return None
    return Message(command, tuple(fields[1:]))


# ----------------------------------------------------------------------------- tables


def table_crc(cells: np.ndarray) -> int:
    """CRC-16/CCITT-FALSE of the angles in row order, as the board computes it."""
    return binascii.crc_hqx(np.asarray(cells, dtype=np.uint8).tobytes(), 0xFFFF)


def table_chunks(cells: np.ndarray) -> list[bytes]:
    """``table_rows`` messages, each as many whole rows as fit the board's message buffer."""
    messages, step = [], 0
    while step < len(cells):
        rows = 1
        while step + rows < len(cells) and len(_rows_body(cells, step, rows + 1)) <= MAX_MESSAGE:
            rows += 1
        messages.append(encode(Cmd.table_rows, *_rows_values(cells, step, rows)))
        step += rows
    return messages


def _rows_values(cells: np.ndarray, first: int, rows: int) -> list[int]:
    return [first] + [int(v) for v in cells[first:first + rows].ravel()]


def _rows_body(cells: np.ndarray, first: int, rows: int) -> bytes:
    return b",".join(str(v).encode() for v in [int(Cmd.table_rows), *_rows_values(cells, first, rows)])
