"""A tolerant walk over an MCAP file's records: past damage, not stopped by it.

The official streaming reader stops at the first record it cannot parse, so one flipped bit in
a metadata record or a chunk would hide every trial after it. This walk reads the top-level
records one by one (opcode, length, body) with the ``mcap`` package's own record parsers; a
record that does not parse, or a chunk whose CRC does not match, is reported as damage and the
walk carries on at the next offset where a valid chunk or metadata record starts. A file cut
off in the middle of a record (a crash while writing) ends the walk there.
"""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from io import BytesIO
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

MAGIC = b"\x89MCAP0\r\n"
#: the records the walk parses; the rest (indexes, summary) are skipped by their length
_PARSERS: dict[int, Any] = {Opcode.HEADER: Header, Opcode.FOOTER: Footer, Opcode.SCHEMA: Schema,
                            Opcode.CHANNEL: Channel, Opcode.CHUNK: Chunk, Opcode.METADATA: Metadata,
                            Opcode.DATA_END: DataEnd}
#: where the walk looks for a fresh start after damage
_RESYNC = (Opcode.CHUNK, Opcode.METADATA)


@dataclass
class Damage:
    """Bytes the walk could not read: where, how many and why."""

    offset: int
    length: int
    why: str


@dataclass
class Scanned:
    """One readable top-level record (a chunk's records, already checked, in ``inner``)."""

    offset: int
    record: Any
    inner: list[Any]


class NotMcap(ValueError):
    """The file does not start with the MCAP magic."""


def walk(data: bytes) -> Iterator[Scanned | Damage]:
    """Every readable record of ``data`` and every stretch of damage, in file order."""
    if not data.startswith(MAGIC):
        raise NotMcap("the file does not start with the MCAP magic bytes")
    pos = len(MAGIC)
    while pos < len(data):
        parsed = _parse(data, pos)
        if isinstance(parsed, tuple):
            scanned, pos = parsed
            yield scanned
            if isinstance(scanned.record, Footer):
                return
            continue
        restart = _next_start(data, pos + 1)
        if restart is None:
            if parsed != "cut":
                yield Damage(pos, len(data) - pos, parsed)
            return  # a cut-off end is the writer's last, unfinished record: not damage
        yield Damage(pos, restart - pos, parsed)
        pos = restart


def _parse(data: bytes, pos: int) -> tuple[Scanned, int] | str:
    """The record at ``pos`` and where the next starts, or why it cannot be read ('cut': the file ends in it)."""
    if pos + 9 > len(data):
        return "cut"
    opcode = data[pos]
    (length,) = struct.unpack_from("<Q", data, pos + 1)
    end = pos + 9 + length
    if end > len(data):
        return "cut" if opcode in _PARSERS or opcode == Opcode.MESSAGE_INDEX else "a record length past the end"
    parser = _PARSERS.get(opcode)
    if parser is None:
        return (Scanned(pos, None, []), end) if _known(opcode) else f"unknown record type 0x{opcode:02x}"
    try:
        stream = ReadDataStream(BytesIO(data[pos + 9:end]))
        record = parser.read(stream)
        inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else []
    except Exception as exc:  # a damaged record fails in many ways: its reason is reported
        return f"{_name(opcode)} unreadable ({type(exc).__name__}: {exc})"
    if stream.count != length and not isinstance(record, Chunk):
        return f"{_name(opcode)} shorter than its length says"
    return Scanned(pos, record, inner), end


def _next_start(data: bytes, pos: int) -> int | None:
    """The next offset at or after ``pos`` where a chunk (its CRC checked) or a metadata record
    carrying a matching ``crc32`` parses whole: random bytes pass neither test."""
    while True:
        candidates = [i for i in (data.find(bytes([op]), pos) for op in _RESYNC) if i >= 0]
        if not candidates:
            return None
        pos = min(candidates)
        parsed = _parse(data, pos)
        if isinstance(parsed, tuple) and _trustworthy(parsed[0].record):
            return pos
        pos += 1


def _trustworthy(record: Any) -> bool:
    if isinstance(record, Chunk):
        return record.uncompressed_crc != 0  # breakup_chunk checked it
    return isinstance(record, Metadata) and metadata_intact(dict(record.metadata)) is True


def metadata_intact(data: dict[str, str]) -> bool | None:
    """Whether a metadata record's ``crc32`` matches its entries (None: it carries none, format 1)."""
    if "crc32" not in data:
        return None
    return data["crc32"] == metadata_crc(data)


def metadata_crc(data: dict[str, str]) -> str:
    """The ``crc32`` entry of a metadata record: of its other entries, sorted, as JSON."""
    body = json.dumps({k: v for k, v in data.items() if k != "crc32"}, sort_keys=True)
    return f"{zlib.crc32(body.encode()):08x}"


def _known(opcode: int) -> bool:
    return opcode in set(int(o) for o in Opcode)


def _name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"record 0x{opcode:02x}"


def messages(scanned: Scanned) -> list[Message]:
    return [r for r in scanned.inner if isinstance(r, Message)]
