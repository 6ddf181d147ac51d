"""
Read what can be read of an MCAP file: every intact record, around damaged or cut-off bytes.

An MCAP data section is a sequence of records (opcode, uint64 length,
content); messages live in chunks that carry a CRC, and after each chunk come
its message indexes (log time and offset of every message in the chunk).

The scanner walks the file's records by their lengths:

- an intact chunk (CRC good) is taken whole;
- a damaged chunk (CRC mismatch, or its compressed data do not decompress)
  is read record by record: every record that parses and validates is kept
  (what decompresses of a compressed chunk, up to the damage), and the walk
  inside the chunk resynchronises on the next valid record after damaged
  bytes.  A message record is valid when its channel is known, its log time
  lies in the chunk's time range and its payload deserializes as the
  channel's type to exactly its length;
- if a record's length itself is damaged (it points past the end or the
  record does not parse), the walk resynchronises on the next top-level
  record that parses (a chunk that passes its CRC, or a message index), and
  the bytes in between are scanned for message records as above;
- a file cut off by a crash ends in an unfinished record: what of it is
  there is scanned the same way.

What was lost is counted from the message indexes of the damaged chunks
(exact: the offsets that were not recovered) and, where the summary's
statistics survive, against the message count of the whole file.

Limit: MCAP has no per-message checksum, so a message whose payload alone was
overwritten, with its framing and type still consistent, cannot be told from
an intact one; its values may be wrong.  Such a message lies inside a chunk
the scanner reports as damaged.

Used by ``sdbm bag repair`` and, when rosbags refuses a file, by the bag reader.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
import struct

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, MessageIndex, Schema, Statistics
from mcap.stream_reader import breakup_chunk

MAGIC = b'\x89MCAP0\r\n'
_CHUNK_HEADER = struct.Struct('<QQQII')  # start, end, uncompressed size, crc, compression length
_MSG_HEADER = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time
_OPCODES = {int(o) for o in Opcode}


@dataclass
class Lost:
    """What one damaged region lost: message count (None: unknown) and log-time span [ns]."""

    where: str
    messages: int | None
    start_ns: int | None
    end_ns: int | None


@dataclass
class Salvage:
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    messages: list = field(default_factory=list)
    chunks_ok: int = 0
    chunks_skipped: int = 0  # damaged chunks (read record by record)
    skipped_bytes: int = 0  # bytes no record could be read from
    complete: bool = False  # the file ended with its footer
    #: message count of the whole file from its summary statistics (None: summary lost)
    expected: int | None = None
    lost: list = field(default_factory=list)  # [Lost]

    @property
    def damaged(self) -> bool:
        return bool(self.chunks_skipped or self.skipped_bytes or not self.complete or self.lost)

    def lost_messages(self) -> int | None:
        """Messages lost in all: from the statistics if they survive, else the indexes' count."""
        if self.expected is not None:
            return max(0, self.expected - len(self.messages))
        known = [x.messages for x in self.lost]
        if any(n is None for n in known):
            return None
        return sum(known)

    def lost_span_ns(self) -> tuple[int, int] | None:
        s = [x.start_ns for x in self.lost if x.start_ns is not None]
        e = [x.end_ns for x in self.lost if x.end_ns is not None]
        return (min(s), max(e)) if s and e else None

    def note(self, t0_ns: int | None = None) -> str:
        """Say in one line what was kept and lost (times in s from ``t0_ns``, else the epoch)."""
        parts = [f'{len(self.messages)} messages kept']
        if self.chunks_skipped:
            parts.append(f'{self.chunks_skipped} damaged chunk(s) read record by record')
        if self.skipped_bytes:
            parts.append(f'{self.skipped_bytes} unreadable bytes skipped')
        n = self.lost_messages()
        if n is None:
            parts.append('an unknown number of messages lost (no index or statistics survived)')
        elif n:
            parts.append(f'{n} messages lost')
        span = self.lost_span_ns()
        if span is not None and (n is None or n):
            base = 0 if t0_ns is None else t0_ns
            parts.append(f'lost between t = {(span[0] - base) * 1e-9:.3f} and '
                         f'{(span[1] - base) * 1e-9:.3f} s (receive time)')
        if not self.complete:
            parts.append('no intact footer (cut off or damaged)')
        return ', '.join(parts)


@dataclass
class _Region:
    """Bytes of records to scan one by one (a damaged chunk, a cut-off tail, or garbage)."""

    where: str
    data: bytes  # uncompressed records
    t_range: tuple[int, int] | None  # the chunk's message time range, if its header survived
    indexes: list = field(default_factory=list)  # [(channel id, log time)] from message indexes
    kept: Counter = field(default_factory=Counter)  # (channel id, log time) of the kept messages
    index_set: set = field(default_factory=set)


def _parse_chunk(content: bytes):
    chunk = Chunk.read(ReadDataStream(BytesIO(content)))
    return breakup_chunk(chunk, validate_crc=True)


def _partial_decompress(comp: str, data: bytes) -> bytes:
    """Whatever decompresses of ``data`` before the first damaged byte."""
    out = bytearray()
    try:
        if comp == 'zstd':
            import zstandard

            obj = zstandard.ZstdDecompressor().decompressobj()
            for i in range(0, len(data), 512):
                out += obj.decompress(data[i:i + 512])
        elif comp == 'lz4':
            import lz4.frame

            obj = lz4.frame.LZ4FrameDecompressor()
            for i in range(0, len(data), 512):
                out += obj.decompress(data[i:i + 512])
    except Exception:  # noqa: BLE001 - the damage: keep what came before it
        pass
    return bytes(out)


def _chunk_region(where: str, content: bytes) -> _Region:
    """Return the records of a damaged or cut-off chunk, as far as its header allows."""
    if len(content) < _CHUNK_HEADER.size:
        return _Region(where, content, None)
    start, end, usize, _crc, clen = _CHUNK_HEADER.unpack_from(content, 0)
    head = _CHUNK_HEADER.size
    comp = None
    if clen <= 16 and head + clen + 8 <= len(content):
        try:
            comp = content[head:head + clen].decode('ascii')
        except UnicodeDecodeError:
            comp = None
    if comp not in ('', 'zstd', 'lz4'):
        return _Region(where, content, None)  # the header is damaged: scan it all
    data = content[head + clen + 8:]
    t_range = (start, end) if start <= end else None
    if comp:
        data = _partial_decompress(comp, data)
    return _Region(where, data, t_range)


class _Scanner:
    def __init__(self, out: Salvage):
        self.out = out

    def _typestore(self):
        from .writer import typestore

        return typestore()

    def valid_message(self, m: Message, region: _Region) -> bool:
        ch = self.out.channels.get(m.channel_id)
        if ch is None:
            return False
        if region.index_set:  # the chunk's message indexes list every message it held
            if (m.channel_id, m.log_time) not in region.index_set:
                return False
        elif region.t_range is not None:
            lo, hi = region.t_range
            if not lo <= m.log_time <= hi:
                return False
        if ch.message_encoding != 'cdr':
            return True
        sch = self.out.schemas.get(ch.schema_id)
        if sch is None:
            return False
        ts = self._typestore()
        if sch.name not in ts.types:
            return True  # a type we cannot check: its framing passed
        try:
            ts.deserialize_cdr(m.data, sch.name)
        except Exception:  # noqa: BLE001 - rosbags raises several kinds
            return False
        return True

    def _record_at(self, data: bytes, pos: int, region: _Region):
        """(record, end) if a valid schema, channel or message record starts at ``pos``."""
        if pos + 9 > len(data):
            return None
        op = data[pos]
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        end = pos + 9 + length
        if end > len(data):
            return None
        content = data[pos + 9:end]
        try:
            if op == Opcode.MESSAGE:
                if length < _MSG_HEADER.size:
                    return None
                m = Message.read(ReadDataStream(BytesIO(content)), length)
                return (m, end) if self.valid_message(m, region) else None
            if op == Opcode.CHANNEL:
                c = Channel.read(ReadDataStream(BytesIO(content)))
                return (c, end) if c.topic and c.message_encoding else None
            if op == Opcode.SCHEMA:
                s = Schema.read(ReadDataStream(BytesIO(content)))
                return (s, end) if s.name and s.encoding else None
        except Exception:  # noqa: BLE001 - random bytes
            return None
        return None

    def scan(self, region: _Region) -> int:
        """Keep every valid record of the region; returns the bytes no record was read from."""
        data, pos, lost_bytes = region.data, 0, 0
        region.index_set = set(region.indexes)
        while pos < len(data):
            hit = self._record_at(data, pos, region)
            if hit is not None:
                rec, end = hit
                take([rec], self.out)
                if isinstance(rec, Message):
                    region.kept[(rec.channel_id, rec.log_time)] += 1
                pos = end
                continue
            # resynchronise: the next position where a valid record starts
            nxt = pos + 1
            while nxt < len(data):
                ops = (Opcode.MESSAGE, Opcode.CHANNEL, Opcode.SCHEMA)
                cands = [data.find(bytes([o]), nxt) for o in ops]
                cands = [c for c in cands if c >= 0]
                if not cands:
                    nxt = len(data)
                    break
                nxt = min(cands)
                if self._record_at(data, nxt, region) is not None:
                    break
                nxt += 1
            lost_bytes += nxt - pos
            pos = nxt
        return lost_bytes

    def account(self, region: _Region) -> None:
        if region.indexes:  # exact: the indexed messages that were not recovered
            missing = list((Counter(region.indexes) - region.kept).elements())
            ts = [t for _, t in missing]
            self.out.lost.append(
                Lost(region.where, len(ts), min(ts) if ts else None, max(ts) if ts else None)
            )
        elif region.t_range is not None or region.kept:
            # a chunk without its indexes (cut off): from its last kept message to the end of its
            # time range (its header), or the kept messages' span
            kept = [t for _, t in region.kept]
            lo, hi = region.t_range if region.t_range else (None, None)
            if kept:
                lo = max(kept)
                hi = hi if hi is not None else lo
            self.out.lost.append(Lost(region.where, None, lo, hi))
        # else: bytes outside any chunk that held no message (the summary, a footer)


def take(records, out: Salvage) -> None:
    for r in records:
        if isinstance(r, Schema):
            out.schemas[r.id] = r
        elif isinstance(r, Channel):
            out.channels[r.id] = r
        elif isinstance(r, Message):
            out.messages.append(r)


def _top_record_ok(buf: bytes, pos: int) -> bool:
    """Return True if a record that proves itself starts at ``pos`` (a good chunk, an index)."""
    if pos + 9 > len(buf):
        return False
    op = buf[pos]
    (length,) = struct.unpack_from('<Q', buf, pos + 1)
    if not 0 < length <= len(buf) - pos - 9:
        return False
    content = buf[pos + 9:pos + 9 + length]
    try:
        if op == Opcode.CHUNK:
            c = Chunk.read(ReadDataStream(BytesIO(content)))
            # a run of zeros parses as an empty chunk without a CRC: a chunk must hold records
            if not c.data or c.compression not in ('', 'zstd', 'lz4') or (
                not c.compression and c.uncompressed_size != len(c.data)
            ):
                return False
            return bool(breakup_chunk(c, validate_crc=True))
        if op == Opcode.MESSAGE_INDEX:
            mi = MessageIndex.read(ReadDataStream(BytesIO(content)))
            if not (mi.records and 6 + 16 * len(mi.records) == length):
                return False
            # bytes inside a chunk can look like an index: it must be followed by a record that
            # proves itself too (another index, a good chunk) or by the end of the data section
            nxt = pos + 9 + length
            if nxt + 9 > len(buf):
                return False
            if buf[nxt] in (Opcode.DATA_END, Opcode.FOOTER):
                return True
            return buf[nxt] in (Opcode.MESSAGE_INDEX, Opcode.CHUNK) and _top_record_ok(buf, nxt)
    except Exception:  # noqa: BLE001
        return False
    return False


def _resync(buf: bytes, start: int) -> int | None:
    """Position of the next chunk (good CRC) or message index after ``start``."""
    pos = start
    while True:
        cands = [buf.find(bytes([o]), pos) for o in (Opcode.CHUNK, Opcode.MESSAGE_INDEX)]
        cands = [c for c in cands if c >= 0]
        if not cands:
            return None
        pos = min(cands)
        if _top_record_ok(buf, pos):
            return pos
        pos += 1


def salvage(path: str | Path) -> Salvage:
    """Every record of an MCAP file that can be read; see the module's docstring."""
    buf = Path(path).read_bytes()
    out = Salvage()
    regions: list[_Region] = []
    last: _Region | None = None  # the damaged chunk the next message indexes belong to
    if not buf.startswith(MAGIC):
        nxt = _resync(buf, 0)
        if nxt is None:
            regions.append(_Region('start of file', buf, None))
            pos = len(buf)
        else:
            regions.append(_Region('start of file', buf[:nxt], None))
            pos = nxt
    else:
        pos = len(MAGIC)
    while pos + 9 <= len(buf):
        op = buf[pos]
        (length,) = struct.unpack_from('<Q', buf, pos + 1)
        end = pos + 9 + length
        content = buf[pos + 9:end]
        where = f'bytes {pos}-{min(end, len(buf))}'
        if end > len(buf):  # cut off (or a damaged length): scan what is there
            nxt = _resync(buf, pos + 1)
            if nxt is None:
                tail = buf[pos + 9:] if op == Opcode.CHUNK else buf[pos:]
                regions.append(
                    _chunk_region(where, tail) if op == Opcode.CHUNK
                    else _Region(where, tail, None)
                )
                pos = len(buf)
                break
            last = _Region(f'bytes {pos}-{nxt}', buf[pos:nxt], None)
            regions.append(last)
            pos = nxt
            continue
        ok = True
        try:
            if op == Opcode.CHUNK:
                try:
                    take(_parse_chunk(content), out)
                    out.chunks_ok += 1
                    last = None
                except Exception:  # noqa: BLE001 - a damaged chunk with a sane length
                    out.chunks_skipped += 1
                    last = _chunk_region(f'chunk at byte {pos}', content)
                    regions.append(last)
            elif op == Opcode.MESSAGE_INDEX:
                mi = MessageIndex.read(ReadDataStream(BytesIO(content)))
                if last is not None:
                    last.indexes += [(mi.channel_id, t) for t, _ in mi.records]
            elif op == Opcode.SCHEMA:
                take([Schema.read(ReadDataStream(BytesIO(content)))], out)
            elif op == Opcode.CHANNEL:
                take([Channel.read(ReadDataStream(BytesIO(content)))], out)
            elif op == Opcode.MESSAGE:
                take([Message.read(ReadDataStream(BytesIO(content)), length)], out)
            elif op == Opcode.STATISTICS:
                out.expected = Statistics.read(ReadDataStream(BytesIO(content))).message_count
            elif op == Opcode.FOOTER:
                out.complete = True
                break
            elif op not in _OPCODES:
                ok = False
        except Exception:  # noqa: BLE001
            ok = False
        if ok:
            pos = end
            continue
        nxt = _resync(buf, pos + 1)
        stop = len(buf) if nxt is None else nxt
        last = _Region(f'bytes {pos}-{stop}', buf[pos:stop], None)
        regions.append(last)
        pos = stop
    if not out.complete and pos < len(buf) and pos + 9 > len(buf) and buf[pos:] != b'':
        out.skipped_bytes += len(buf) - pos  # a few bytes of a record's header
    # the damaged regions, now that every surviving schema and channel is known
    sc = _Scanner(out)
    for r in regions:
        out.skipped_bytes += sc.scan(r)
        sc.account(r)
    out.messages.sort(key=lambda m: m.log_time)
    return out
