"""
A crash-safe rosbag2 (version 9) MCAP writer.

Layout: a directory with ``metadata.yaml`` and ``<dir>_<i>.mcap`` files, as
rosbag2 writes them: the ``ros2`` profile, ``ros2msg`` schemas with the full
definition and every dependency (from rosbags' typestore), ``cdr`` message
encoding, channel metadata ``offered_qos_profiles`` and ``topic_type_hash``,
log time = receive time and publish time = the message's stamp (or send
time), a summary section with statistics and chunk indexes.

Crash safety: mcap's ``Writer.flush()`` closes the chunk in progress and
writes it out every ``flush_period`` seconds of wall time (default 0.5 s), so
a SIGKILL loses at most that much; :func:`sdbm_ros.bag.repair.repair` rebuilds
``metadata.yaml`` and a readable file from what is on disk.  A clean
``close()`` writes the summary and ``metadata.yaml`` (atomically).

Damage bounds: a chunk is also closed when it holds ``chunk_duration`` (1 s)
of the run's own time (the messages' header stamps, so a simulated-time run
at 50x real time still gets a chunk per simulated second, and their receive
times) or ``chunk_size`` bytes (256 KiB).  A damaged region or a crash then
costs about a second of the run; the salvage reader
(:mod:`sdbm_ros.bag.salvage`) keeps every intact record even of that chunk.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import os
from pathlib import Path
import time

from mcap.writer import CompressionType, Writer
import yaml

from .errors import BagError

try:
    from importlib.metadata import version as _version

    LIBRARY = f'sdbm_ros-{_version("sdbm_ros")}'
except Exception:  # noqa: BLE001 - not installed as a distribution
    LIBRARY = 'sdbm_ros'

_TYPESTORE = None


def typestore():
    """Return the rosbags typestore of ROS 2 Kilted (message definitions and RIHS01 hashes)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import get_typestore, Stores

        _TYPESTORE = get_typestore(Stores.ROS2_KILTED)
    return _TYPESTORE


def message_definition(msgtype: str) -> tuple[str, str]:
    """(full ros2msg definition with dependencies, RIHS01 hash) of a type."""
    ts = typestore()
    try:
        msgdef, _ = ts.generate_msgdef(msgtype, ros_version=2)
        return msgdef, ts.hash_rihs01(msgtype)
    except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds
        raise BagError(
            f'no message definition for type {msgtype!r} in the ROS 2 Kilted typestore: {exc}'
        ) from None


def has_header(msgdef: str) -> bool:
    """Return True if the first field is a std_msgs/Header (its stamp is the publish time)."""
    first = next(
        (
            ln.strip()
            for ln in msgdef.splitlines()
            if ln.strip() and not ln.strip().startswith('#')
        ),
        '',
    )
    return first.split()[:1] in (['std_msgs/Header'], ['std_msgs/msg/Header'], ['Header'])


def stamp_from_cdr(data: bytes) -> int | None:
    """header.stamp [ns] of a CDR message whose first field is a Header (little-endian CDR)."""
    if len(data) < 12 or data[1] not in (0x01, 0x03):  # CDR_LE / PL_CDR_LE
        return None
    sec = int.from_bytes(data[4:8], 'little', signed=True)
    nsec = int.from_bytes(data[8:12], 'little')
    return sec * 1_000_000_000 + nsec if sec >= 0 else None


@dataclass
class _Topic:
    name: str
    msgtype: str
    msgdef: str
    type_hash: str
    qos: list
    header: bool
    count: int = 0
    channel: int | None = None


@dataclass
class _File:
    path: Path
    start: int | None = None
    end: int = 0
    count: int = 0
    size: int = 0
    bytes: int = 0  # noqa: A003 - message bytes written (the file grows by chunks)


#: a chunk holds at most this much of the run [s] and this many bytes (see the module docstring)
CHUNK_DURATION_S = 1.0
CHUNK_SIZE = 256 * 1024


@dataclass
class ChunkClock:
    """
    When to close an MCAP chunk: after ``duration`` seconds of receive time or of stamps.

    Stamps (header stamps, the run's own clock) and receive times are tracked apart, because in
    a simulated-time run they are on different time bases.
    """

    duration: float = CHUNK_DURATION_S
    _log0: int | None = None
    _stamp0: int | None = None

    def due(self, log_time: int, stamp: int | None) -> bool:
        """Return True if the chunk in progress must be closed before this message."""
        lim = self.duration * 1e9
        return (self._log0 is not None and abs(log_time - self._log0) >= lim) or (
            stamp is not None and self._stamp0 is not None and abs(stamp - self._stamp0) >= lim
        )

    def add(self, log_time: int, stamp: int | None) -> None:
        """Count a message into the chunk in progress."""
        if self._log0 is None:
            self._log0 = log_time
        if stamp is not None and self._stamp0 is None:
            self._stamp0 = stamp

    def reset(self) -> None:
        self._log0 = self._stamp0 = None


@dataclass
class BagWriter:
    """
    Write one rosbag2 directory.

    Parameters
    ----------
    directory : bag directory to create (must not exist, or be empty)
    compression : 'none', 'zstd' or 'lz4' (MCAP chunk compression)
    split_duration : start a new file after this many seconds of messages (0 = never)
    split_size : start a new file after this many bytes (0 = never)
    flush_period : write the chunk in progress to disk at least this often [s, wall time]
    chunk_duration : close a chunk after this much of the run [s] (stamps and receive times)
    chunk_size : close a chunk after this many bytes

    """

    directory: Path
    compression: str = 'none'
    split_duration: float = 0.0
    split_size: int = 0
    flush_period: float = 0.5
    chunk_duration: float = CHUNK_DURATION_S
    chunk_size: int = CHUNK_SIZE
    topics: dict = field(default_factory=dict)
    files: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self.directory = Path(self.directory)
        if self.directory.exists() and any(self.directory.iterdir()):
            raise BagError(f'{self.directory}: exists and is not empty; give a new bag directory')
        comp = {
            'none': CompressionType.NONE,
            'zstd': CompressionType.ZSTD,
            'lz4': CompressionType.LZ4,
        }
        if self.compression not in comp:
            raise BagError(f'compression must be one of {sorted(comp)}, got {self.compression!r}')
        self._ctype = comp[self.compression]
        self.directory.mkdir(parents=True, exist_ok=True)
        self._writer = None
        self._stream = None
        self._schemas: dict[str, int] = {}
        self._last_flush = time.monotonic()
        self._clock = ChunkClock(self.chunk_duration)
        self._open_file()

    # ------------------------------------------------------------------ files
    def _open_file(self) -> None:
        f = _File(self.directory / f'{self.directory.name}_{len(self.files)}.mcap')
        self.files.append(f)
        self._stream = open(f.path, 'wb')
        self._writer = Writer(self._stream, chunk_size=self.chunk_size, compression=self._ctype)
        self._clock = ChunkClock(self.chunk_duration)
        self._writer.start(profile='ros2', library=LIBRARY)
        self._schemas = {}
        for t in self.topics.values():
            self._register(t)

    def _finish_file(self) -> None:
        self._writer.finish()
        self._stream.close()
        self.files[-1].size = self.files[-1].path.stat().st_size

    def _register(self, t: _Topic) -> None:
        if t.msgtype not in self._schemas:
            self._schemas[t.msgtype] = self._writer.register_schema(
                t.msgtype, 'ros2msg', t.msgdef.encode()
            )
        t.channel = self._writer.register_channel(
            topic=t.name,
            message_encoding='cdr',
            schema_id=self._schemas[t.msgtype],
            metadata={
                'offered_qos_profiles': yaml.safe_dump(t.qos, sort_keys=False).strip(),
                'topic_type_hash': t.type_hash,
            },
        )

    # ----------------------------------------------------------------- topics
    def add_topic(
        self,
        name: str,
        msgtype: str,
        *,
        qos_profiles: list[dict] | None = None,
        type_hash: str | None = None,
    ) -> str:
        """Register a topic (idempotent); returns its name."""
        if name in self.topics:
            return name
        msgdef, h = message_definition(msgtype)
        t = _Topic(
            name=name,
            msgtype=msgtype,
            msgdef=msgdef,
            type_hash=type_hash or h,
            qos=list(qos_profiles or []),
            header=has_header(msgdef),
        )
        self.topics[name] = t
        self._register(t)
        return name

    def write(
        self, topic: str, data: bytes, log_time: int, publish_time: int | None = None
    ) -> None:
        """Write one serialized (CDR) message; times in ns since the epoch."""
        t = self.topics[topic]
        stamp = stamp_from_cdr(data) if t.header else None
        if publish_time is None:
            publish_time = (
                log_time if stamp is None else stamp
            )  # a stamp of 0 (tick 0 in sim time) is a stamp
        f = self.files[-1]
        if (
            self.split_duration > 0
            and f.start is not None
            and log_time - f.start >= self.split_duration * 1e9
            or self.split_size > 0
            and f.bytes >= self.split_size
        ):
            self._finish_file()
            self._open_file()
            f = self.files[-1]
        if self._clock.due(log_time, stamp):
            self.flush()
        self._clock.add(log_time, stamp)
        self._writer.add_message(
            channel_id=t.channel,
            log_time=log_time,
            data=bytes(data),
            publish_time=publish_time,
            sequence=t.count,
        )
        t.count += 1
        f.count += 1
        f.bytes += len(data) + 31  # + the message record's header
        f.start = log_time if f.start is None else min(f.start, log_time)
        f.end = max(f.end, log_time)
        now = time.monotonic()
        if now - self._last_flush >= self.flush_period:
            self.flush()

    def flush(self) -> None:
        """Put everything written so far on disk (ends the chunk in progress)."""
        self._writer.flush()
        self._clock.reset()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Finish the files and write metadata.yaml."""
        if self._writer is None:
            return
        self._finish_file()
        self._writer = None
        write_metadata(
            self.directory,
            [(f.path.name, f.start or 0, f.end, f.count) for f in self.files],
            [(t.name, t.msgtype, t.qos, t.type_hash, t.count) for t in self.topics.values()],
            compression=self.compression,
        )

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_metadata(directory: Path, files, topics, *, compression: str = 'none') -> Path:
    """
    metadata.yaml of rosbag2 version 9.

    files: [(relative path, start ns, end ns, message count)];
    topics: [(name, type, offered QoS list, type hash, message count)].
    """
    starts = [s for _, s, _, c in files if c]
    ends = [e for _, _, e, c in files if c]
    start = min(starts) if starts else 0
    end = max(ends) if ends else 0
    info = {
        'version': 9,
        'storage_identifier': 'mcap',
        'relative_file_paths': [p for p, *_ in files],
        'duration': {'nanoseconds': max(0, end - start)},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(c for *_, c in files),
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': n,
                    'type': ty,
                    'serialization_format': 'cdr',
                    'offered_qos_profiles': q,
                    'type_description_hash': h,
                },
                'message_count': c,
            }
            for n, ty, q, h, c in topics
        ],
        # MCAP chunk compression is inside the files (rosbag2's storage preset), not file/message
        # compression
        'compression_format': '',
        'compression_mode': '',
        'files': [
            {
                'path': p,
                'starting_time': {'nanoseconds_since_epoch': s},
                'duration': {'nanoseconds': max(0, e - s)},
                'message_count': c,
            }
            for p, s, e, c in files
        ],
        'custom_data': {'writer': LIBRARY, 'chunk_compression': compression},
        'ros_distro': 'kilted',
    }
    path = Path(directory) / 'metadata.yaml'
    tmp = path.with_suffix('.yaml.tmp')
    tmp.write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False))
    os.replace(tmp, path)
    return path
