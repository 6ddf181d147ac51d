"""``sdbm bag repair DIR``: rebuild a readable bag from what a crash left on disk.

Each ``.mcap`` file is read as a stream, record by record, up to the first
record that is cut off or damaged; schemas, channels and messages read up to
there are written to a new, complete file (summary, indexes, statistics),
the damaged original is kept as ``<file>.damaged``, and ``metadata.yaml`` is
written from the recovered contents (QoS and type hashes from the channel
metadata).
"""
from __future__ import annotations

import os
from pathlib import Path

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from .errors import BagError
from .writer import LIBRARY, write_metadata


def _salvage(path: Path):
    """(schemas, channels, messages, complete?) read from a possibly truncated MCAP file."""
    schemas, channels, messages = {}, {}, []
    complete = False
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    messages.append(rec)
            complete = True
        except (McapError, EOFError, ValueError, OSError, Exception):  # noqa: BLE001 - a cut-off file ends anywhere
            pass
    return schemas, channels, messages, complete


def repair(directory: str | os.PathLike) -> dict:
    """Repair the bag in ``directory``; returns a summary (files, messages recovered per topic)."""
    d = Path(directory)
    if not d.is_dir():
        raise BagError(f"{d}: not a directory")
    files = sorted(p for p in d.glob("*.mcap"))
    if not files:
        raise BagError(f"{d}: no .mcap file to repair")
    file_rows, topics, report = [], {}, {"files": []}
    for p in files:
        if p.stat().st_size < 8:
            report["files"].append({"file": p.name, "messages": 0, "note": "empty: nothing was flushed"})
            p.rename(p.with_name(p.name + ".damaged"))
            continue
        schemas, channels, messages, complete = _salvage(p)
        tmp = p.with_name(p.name + ".repaired")
        with open(tmp, "wb") as out:
            w = Writer(out, compression=CompressionType.NONE)
            w.start(profile="ros2", library=LIBRARY)
            sid = {s.id: w.register_schema(s.name, s.encoding, s.data) for s in schemas.values()}
            cid = {}
            for c in channels.values():
                if c.schema_id in sid:
                    cid[c.id] = w.register_channel(c.topic, c.message_encoding, sid[c.schema_id], c.metadata)
            kept = 0
            start, end = None, 0
            counts: dict[str, int] = {}
            for m in messages:
                if m.channel_id not in cid:
                    continue
                w.add_message(cid[m.channel_id], log_time=m.log_time, data=m.data, publish_time=m.publish_time,
                              sequence=m.sequence)
                kept += 1
                start = m.log_time if start is None else min(start, m.log_time)
                end = max(end, m.log_time)
                topic = channels[m.channel_id].topic
                counts[topic] = counts.get(topic, 0) + 1
            w.finish()
        p.rename(p.with_name(p.name + ".damaged"))
        tmp.rename(p)
        for c in channels.values():
            if c.schema_id in sid:
                t = topics.setdefault(c.topic, {"type": schemas[c.schema_id].name, "count": 0,
                                                "qos": yaml.safe_load(c.metadata.get("offered_qos_profiles", "[]")) or [],
                                                "hash": c.metadata.get("topic_type_hash", "")})
                t["count"] += counts.get(c.topic, 0)
        file_rows.append((p.name, start or 0, end, kept))
        report["files"].append({"file": p.name, "messages": kept, "complete": complete})
    if not file_rows:
        raise BagError(f"{d}: nothing could be recovered (every .mcap file was empty)")
    write_metadata(d, file_rows, [(n, t["type"], t["qos"], t["hash"], t["count"]) for n, t in topics.items()])
    report["topics"] = {n: t["count"] for n, t in topics.items()}
    report["messages"] = sum(r[3] for r in file_rows)
    return report
