"""
Read what can be read of an MCAP file: every intact record, around damaged or cut-off ones.

An MCAP data section is a sequence of records (opcode, uint64 length,
content); messages live in chunks that carry a CRC.  The scanner walks the
records by their lengths; a chunk whose CRC or decompression fails is
skipped and counted, and the walk goes on after it.  If a length itself is
damaged (it points past the end, or the record does not parse), the scanner
resynchronises on the next chunk that parses and passes its CRC.  A file cut
off by a crash simply ends.  Used by ``sdbm bag repair`` and, when rosbags
refuses a file, by the bag reader.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
import struct

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import breakup_chunk

MAGIC = b'\x89MCAP0\r\n'


@dataclass
class Salvage:
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    messages: list = field(default_factory=list)
    chunks_ok: int = 0
    chunks_skipped: int = 0
    skipped_bytes: int = 0
    complete: bool = False  # the file ended with its footer

    def note(self) -> str:
        parts = [f'{len(self.messages)} messages from {self.chunks_ok} intact chunk(s)']
        if self.chunks_skipped:
            parts.append(f'{self.chunks_skipped} damaged chunk(s) skipped')
        if self.skipped_bytes:
            parts.append(f'{self.skipped_bytes} unreadable bytes skipped')
        if not self.complete:
            parts.append('file cut off (no footer)')
        return ', '.join(parts)


def _parse_chunk(content: bytes):
    chunk = Chunk.read(ReadDataStream(BytesIO(content)))
    return breakup_chunk(chunk, validate_crc=True)


def _take(records, out: Salvage) -> None:
    for r in records:
        if isinstance(r, Schema):
            out.schemas[r.id] = r
        elif isinstance(r, Channel):
            out.channels[r.id] = r
        elif isinstance(r, Message):
            out.messages.append(r)


def _resync(buf: bytes, start: int) -> int | None:
    """Position of the next chunk record after ``start`` that parses and passes its CRC."""
    pos = start
    while True:
        pos = buf.find(bytes([Opcode.CHUNK]), pos)
        if pos < 0 or pos + 9 > len(buf):
            return None
        (length,) = struct.unpack_from('<Q', buf, pos + 1)
        if 0 < length <= len(buf) - pos - 9:
            try:
                _parse_chunk(buf[pos + 9:pos + 9 + length])
                return pos
            except Exception:  # noqa: BLE001
                pass
        pos += 1


def salvage(path: str | Path) -> Salvage:
    buf = Path(path).read_bytes()
    out = Salvage()
    if not buf.startswith(MAGIC):
        nxt = _resync(buf, 0)
        if nxt is None:
            return out
        out.skipped_bytes += nxt
        pos = nxt
    else:
        pos = len(MAGIC)
    while pos + 9 <= len(buf):
        op = buf[pos]
        (length,) = struct.unpack_from('<Q', buf, pos + 1)
        end = pos + 9 + length
        content = buf[pos + 9:end]
        ok = end <= len(buf)
        if ok:
            try:
                if op == Opcode.CHUNK:
                    try:
                        _take(_parse_chunk(content), out)
                        out.chunks_ok += 1
                    # a damaged chunk: skip it, its length is sane
                    except Exception:  # noqa: BLE001
                        out.chunks_skipped += 1
                elif op == Opcode.SCHEMA:
                    _take([Schema.read(ReadDataStream(BytesIO(content)))], out)
                elif op == Opcode.CHANNEL:
                    _take([Channel.read(ReadDataStream(BytesIO(content)))], out)
                elif op == Opcode.MESSAGE:
                    _take([Message.read(ReadDataStream(BytesIO(content)), length)], out)
                elif op == Opcode.FOOTER:
                    out.complete = True
                    break
                elif op not in set(Opcode):
                    ok = False
            except Exception:  # noqa: BLE001
                ok = False
        if ok:
            pos = end
            continue
        nxt = _resync(buf, pos + 1)
        if nxt is None:
            if end <= len(buf):
                out.skipped_bytes += len(buf) - pos
            break  # cut off: the rest is an unfinished record
        out.skipped_bytes += nxt - pos
        out.chunks_skipped += 1
        pos = nxt
    return out
