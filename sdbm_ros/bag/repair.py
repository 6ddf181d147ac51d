"""
``sdbm bag repair DIR``: rebuild a readable bag from what a crash or a damaged disk left.

Each ``.mcap`` file is scanned record by record (:mod:`.salvage`): every
intact chunk is kept, damaged chunks are skipped and counted, a cut-off end
is dropped.  The recovered schemas, channels and messages are written to a
new, complete file (summary, indexes, statistics) and ``metadata.yaml`` is
written from the recovered contents (QoS and type hashes from the channel
metadata).  The original is kept as ``<file>.damaged`` and never
overwritten: a second repair reads from it again.
"""

from __future__ import annotations

import os
from pathlib import Path

from mcap.writer import CompressionType, Writer
import yaml

from .errors import BagError
from .salvage import salvage
from .writer import CHUNK_SIZE, ChunkClock, LIBRARY, write_metadata


def repair(directory: str | os.PathLike) -> dict:
    """Repair the bag in ``directory``; returns a summary (files, messages recovered per topic)."""
    d = Path(directory)
    if not d.is_dir():
        raise BagError(f'{d}: not a directory')
    files = sorted(
        set(d.glob('*.mcap'))
        | {p.with_name(p.name[: -len('.damaged')]) for p in d.glob('*.mcap.damaged')}
    )
    if not files:
        raise BagError(f'{d}: no .mcap file to repair')
    file_rows, topics, report = [], {}, {'files': []}
    for p in files:
        original = p.with_name(p.name + '.damaged')
        if not original.exists():
            p.rename(original)  # keep the original as it was; it is never overwritten
        if original.stat().st_size < 8:
            report['files'].append(
                {'file': p.name, 'messages': 0, 'note': 'empty: nothing was flushed'}
            )
            continue
        sv = salvage(original)
        schemas, channels, messages, complete = sv.schemas, sv.channels, sv.messages, sv.complete
        tmp = p.with_name(p.name + '.repaired')
        with open(tmp, 'wb') as out:
            w = Writer(out, chunk_size=CHUNK_SIZE, compression=CompressionType.NONE)
            clock = ChunkClock()  # chunks bounded as the recorder bounds them
            w.start(profile='ros2', library=LIBRARY)
            sid = {s.id: w.register_schema(s.name, s.encoding, s.data) for s in schemas.values()}
            cid = {}
            for c in channels.values():
                if c.schema_id in sid:
                    cid[c.id] = w.register_channel(
                        c.topic, c.message_encoding, sid[c.schema_id], c.metadata
                    )
            kept = 0
            start, end = None, 0
            counts: dict[str, int] = {}
            for m in messages:
                if m.channel_id not in cid:
                    continue
                stamp = m.publish_time if m.publish_time != m.log_time else None
                if clock.due(m.log_time, stamp):
                    w.flush()
                    clock.reset()
                clock.add(m.log_time, stamp)
                w.add_message(
                    cid[m.channel_id],
                    log_time=m.log_time,
                    data=m.data,
                    publish_time=m.publish_time,
                    sequence=m.sequence,
                )
                kept += 1
                start = m.log_time if start is None else min(start, m.log_time)
                end = max(end, m.log_time)
                topic = channels[m.channel_id].topic
                counts[topic] = counts.get(topic, 0) + 1
            w.finish()
        tmp.replace(p)
        for c in channels.values():
            if c.schema_id in sid:
                t = topics.setdefault(
                    c.topic,
                    {
                        'type': schemas[c.schema_id].name,
                        'count': 0,
                        'qos': yaml.safe_load(c.metadata.get('offered_qos_profiles', '[]')) or [],
                        'hash': c.metadata.get('topic_type_hash', ''),
                    },
                )
                t['count'] += counts.get(c.topic, 0)
        file_rows.append((p.name, start or 0, end, kept))
        report['files'].append(
            {
                'file': p.name,
                'messages': kept,
                'complete': complete,
                'chunks_kept': sv.chunks_ok,
                'chunks_skipped': sv.chunks_skipped,
                'note': sv.note(start),
                'lost': sv.lost_messages(),
            }
        )
    if not file_rows:
        raise BagError(f'{d}: nothing could be recovered (every .mcap file was empty)')
    write_metadata(
        d, file_rows, [(n, t['type'], t['qos'], t['hash'], t['count']) for n, t in topics.items()]
    )
    report['topics'] = {n: t['count'] for n, t in topics.items()}
    report['messages'] = sum(r[3] for r in file_rows)
    return report
