"""The command table and the codec agree between the firmware (C++) and the host (Python)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from gaitlab.plugins.robots.serial import protocol

from firmware_support import HEADER, load_vectors

ENTRY = re.compile(r'^\s*X\((\d+), (\w+), "([^"]*)", (HOST|BOARD), "([^"]*)"\)')
ERROR = re.compile(r'^\s*X\((\d+), (\w+), (LINE|REFUSED), "([^"]*)"\)')
CONSTANT = re.compile(r"static const (?:size_t|int|int32_t) k(\w+) = (\d+);")
CONSTANTS = {"MaxMessage": "MAX_MESSAGE", "ServoCount": "SERVO_COUNT", "MaxTableSteps": "MAX_TABLE_STEPS",
             "MaxTableCells": "MAX_TABLE_CELLS", "ProtocolVersion": "PROTOCOL_VERSION",
             "MinWatchdogMs": "MIN_WATCHDOG_MS", "MaxWatchdogMs": "MAX_WATCHDOG_MS"}


def header_commands() -> list[protocol.CommandSpec]:
    rows = [ENTRY.match(line) for line in HEADER.read_text().splitlines()]
    return [protocol.CommandSpec(int(m[1]), m[2], m[3], m[4], m[5]) for m in rows if m]


def test_python_command_table_is_the_firmware_header():
    from_header = header_commands()
    assert len(from_header) >= 29
    assert list(protocol.COMMANDS) == from_header


def test_python_error_table_is_the_firmware_header():
    rows = [ERROR.match(line) for line in HEADER.read_text().splitlines()]
    from_header = [protocol.ErrorSpec(int(m[1]), m[2], m[3], m[4]) for m in rows if m]
    assert len(from_header) >= 33
    assert list(protocol.ERRORS) == from_header


def test_the_host_reads_codes_not_message_text():
    from gaitlab.plugins.robots.serial.link import BoardRefused, garbled

    damaged = BoardRefused(protocol.Message(int(protocol.Cmd.error), ("15", "33", "anything at all")), "table_rows")
    refused = BoardRefused(protocol.Message(int(protocol.Cmd.error), ("29", "19", "malformed message")), "set_limits")
    assert garbled(damaged) and damaged.is_code(protocol.Err.crc_mismatch)
    assert not garbled(refused) and refused.is_code(protocol.Err.rest_outside)


def test_constants_match_the_header():
    text = HEADER.read_text()
    found = dict(CONSTANT.findall(text))
    for cpp, py in CONSTANTS.items():
        assert int(found[cpp]) == getattr(protocol, py), cpp
    assert f'kFirmwareName[] = "{protocol.FIRMWARE_NAME}"' in text


@pytest.mark.parametrize("row", load_vectors("codec"), ids=lambda r: r[0].decode("latin-1"))
def test_codec_vectors_decode_and_encode(row):
    wire, fields = row[0], [f.decode() for f in row[1:]]
    assert protocol.Decoder().feed(wire) == [fields]
    assert protocol.encode_fields(fields) == wire


def test_decoder_drops_over_long_and_malformed_messages_whole():
    decoder = protocol.Decoder()
    out = decoder.feed(b"9" * 300 + b"3,0,90;" + b"\x00x;" + b"1;")
    assert out == [["1"]]
    assert decoder.dropped == 2


def test_encode_refuses_what_the_board_would_refuse():
    with pytest.raises(ValueError, match="250-byte"):
        protocol.encode(protocol.Cmd.table_rows, *([100] * 70))


def test_table_chunks_fit_and_cover_a_full_table():
    cells = np.random.default_rng(0).integers(0, 181, size=(200, 6))
    chunks = protocol.table_chunks(cells)
    assert all(len(c) <= protocol.MAX_MESSAGE + 1 for c in chunks)
    values = [protocol.split(c[:-1]) for c in chunks]
    flat = [int(v) for fields in values for v in fields[2:]]
    assert flat == cells.ravel().tolist()
    assert [int(f[1]) for f in values][0] == 0


def test_crc_is_ccitt_false():
    assert protocol.table_crc(np.frombuffer(b"123456789", dtype=np.uint8)) == 0x29B1


def test_resync_forgets_a_half_read_message(sim):
    from gaitlab.plugins.robots.serial.link import Link

    link = Link(str(sim.link), 115200, 1.0)
    try:
        link.decoder.feed(b"1")  # the first byte of a reply, read just before a flush
        link.resync()
        link.command(protocol.Cmd.identify)
        assert link.expect(protocol.Cmd.identify_return, "identify").args[0] == "gaitlab-fw"
    finally:
        link.close()
