"""
Reading a recorded run: any rosbag2 bag that follows the topic interface (docs/interface.md).

Uses rosbags' AnyReader, so bags written by rosbag2 itself or another
implementation of the interface are read the same way.  Every failure is a
:class:`BagError` that names the file, topic or type.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
import struct

import numpy as np
import yaml

from .errors import BagError
from .salvage import salvage
from ..core.interface import DOUBLES, PARAMETER_EVENT, PARAMETERS, StampedCodec, TOPICS

# relative topic -> (type, [(column, attribute path)]), from the one interface table
INTERFACE = {t.name: (t.type, [(f.column, f.path) for f in t.fields]) for t in TOPICS if t.decoded}
STATE = tuple(t.name for t in TOPICS if not t.periodic and t.decoded)
REQUIRED = tuple(t.name for t in TOPICS if t.required)


DIAG_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'


def _num(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def _get(msg, path: str):
    for part in path.split('.'):
        msg = getattr(msg, part)
    return msg


@dataclass
class TopicStats:
    name: str
    msgtype: str
    count: int
    log_times: np.ndarray  # ns, receive time
    stamps: np.ndarray | None = None  # ns, header.stamp (stamped types): the sample times


@dataclass
class Series:
    """One topic of one SDBM: sample time t [s] (stamp, or mapped log time) and columns."""

    t: np.ndarray
    cols: dict[str, np.ndarray]
    log_t: np.ndarray  # receive time [s]


@dataclass
class Health:
    """
    One node's /diagnostics over a run.

    Every report (receive time [s], level, message, values).
    """

    node: str
    reports: list = field(default_factory=list)

    @property
    def last(self) -> dict:
        return self.reports[-1][3] if self.reports else {}

    def episodes(self) -> list[dict]:
        """Intervals with a level above OK: start, end [s receive time], the first message."""
        out, cur = [], None
        for t, level, msg, _ in self.reports:
            if level > 0 and cur is None:
                cur = {'start_s': t, 'end_s': t, 'message': msg}
            elif level > 0:
                cur['end_s'] = t
            elif cur is not None:
                out.append(cur)
                cur = None
        if cur is not None:
            out.append(cur)
        return out


@dataclass
class SdbmRun:
    ns: str
    series: dict[str, Series] = field(default_factory=dict)
    health: dict[str, Health] = field(default_factory=dict)  # node name -> its /diagnostics
    #: node name -> its parameter snapshots [(time [s] from which they apply, {name: value})]
    params: dict[str, list] = field(default_factory=dict)

    def param_steps(self, node: str, name: str) -> list[tuple[float, object]]:
        """
        [(from time [s], value)] of one recorded parameter.

        A new entry only where it changed.
        """
        out = []
        for t, vals in self.params.get(node, []):
            if name in vals and (not out or vals[name] != out[-1][1]):
                out.append((t, vals[name]))
        return out

    def has(self, topic: str) -> bool:
        return topic in self.series and self.series[topic].t.size > 0


@dataclass
class BagData:
    path: Path
    metadata: dict
    topics: dict[str, TopicStats]
    runs: dict[str, SdbmRun]
    skipped: list[str] = field(default_factory=list)  # what a damaged file lost (read around)
    health: dict = field(
        default_factory=dict
    )  # node (fully qualified) -> Health, from /diagnostics


def read_metadata(directory: Path) -> dict:
    meta = directory / 'metadata.yaml'
    if not directory.is_dir():
        raise BagError(f'{directory}: no such bag directory')
    if not meta.exists():
        if not any(directory.glob('*.mcap')):
            raise BagError(f'{directory}: not a bag (no metadata.yaml and no .mcap file)')
        raise BagError(
            f'{directory}: no metadata.yaml (a crashed recording?): run `sdbm bag repair '
            f'{directory}`'
        )
    try:
        data = yaml.safe_load(meta.read_text())
        info = data['rosbag2_bagfile_information']
    except Exception as exc:  # noqa: BLE001
        raise BagError(f'{meta}: not a rosbag2 metadata file: {exc}') from None
    for rel in info.get('relative_file_paths', []):
        p = directory / rel
        if not p.exists():
            raise BagError(f'{directory}: metadata.yaml lists {rel}, which is missing')
    return info


_PARAM_FIELD = {
    1: 'bool_value',
    2: 'integer_value',
    3: 'double_value',
    4: 'string_value',
    5: 'byte_array_value',
    6: 'bool_array_value',
    7: 'integer_array_value',
    8: 'double_array_value',
    9: 'string_array_value',
}


def _param_value(v):
    """Return a rcl_interfaces/msg/ParameterValue as a Python value (None when not set)."""
    name = _PARAM_FIELD.get(int(v.type))
    if name is None:
        return None
    x = getattr(v, name)
    return x.tolist() if hasattr(x, 'tolist') else (list(x) if isinstance(x, (list, tuple)) else x)


def _consume(
    d: Path,
    conns,
    stream,
    deserialize,
    decode: bool,
    topics: dict,
    raw: dict,
    diag: dict,
    params: dict | None = None,
) -> None:
    """
    Messages (connection id, log time [ns], CDR) into topic statistics.

    Interface rows and health.
    """
    meta = {}
    for cid, topic, msgtype in conns:
        rel = next((r for r in INTERFACE if topic.endswith('/' + r)), None)
        if rel is not None and msgtype != INTERFACE[rel][0]:
            raise BagError(
                f'{d}: topic {topic} has type {msgtype}, the interface expects {INTERFACE[rel][0]}'
            )
        meta[cid] = (topic, msgtype, rel)
    from .writer import stamp_from_cdr

    times = defaultdict(list)
    stamps = defaultdict(list)
    # the interface's stamped topics (header and float64 fields) unpacked with the nodes' own
    # codec, not rosbags' generic deserializer: the same values (a test compares the two), a
    # third of `bag check`'s time on a fig6 bag before (1.1 of 2.7 s for 44 000 messages)
    fast = {}
    for cid, (_, msgtype, rel) in meta.items():
        if decode and rel is not None and msgtype in DOUBLES:
            codec = StampedCodec(msgtype)
            paths = [a for _, a in INTERFACE[rel][1]]
            if all(a in codec.paths for a in paths):
                fast[cid] = (codec.unpack_header, tuple(codec.index(a) for a in paths))
    stamped = {
        cid: msgtype.endswith('Stamped') or msgtype == DIAG_TYPE
        for cid, (_, msgtype, _) in meta.items()
    }
    for cid, ts, data in stream:
        topic, msgtype, rel = meta[cid]
        times[topic].append(ts)
        if stamped[cid]:
            st = stamp_from_cdr(data)
            if st is not None:
                stamps[topic].append(st)
        if msgtype == DIAG_TYPE:  # small and 1 Hz: read even without decode (bag info reports it)
            for st in deserialize(data, msgtype).status:
                who = st.name.split(':')[0]
                h = diag.setdefault(who, Health(who))
                h.reports.append(
                    (
                        ts * 1e-9,
                        int(st.level),
                        st.message,
                        {kv.key: _num(kv.value) for kv in st.values},
                    )
                )
            continue
        if (
            decode
            and params is not None
            and msgtype == PARAMETER_EVENT
            and topic.endswith('/' + PARAMETERS)
        ):
            msg = deserialize(data, msgtype)
            vals = {
                p.name: _param_value(p.value)
                for p in (*msg.new_parameters, *msg.changed_parameters)
            }
            params.setdefault(topic, []).append((msg.stamp.sec + msg.stamp.nanosec * 1e-9, vals))
            continue
        if cid in fast:
            unpack, idx = fast[cid]
            try:
                sec, nsec, dbl = unpack(data)
            except (ValueError, struct.error):
                pass  # not what the codec reads: the generic deserializer below says why
            else:
                raw[topic].append((ts * 1e-9, sec + nsec * 1e-9, *(dbl[i] for i in idx)))
                continue
        if decode and rel is not None:
            msg = deserialize(data, msgtype)
            st = (
                msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                if hasattr(msg, 'header')
                else None
            )
            raw[topic].append((ts * 1e-9, st, *(_get(msg, a) for _, a in INTERFACE[rel][1])))
    for topic, msgtype, _ in meta.values():
        if topic in topics:
            continue
        lt = np.asarray(times.get(topic, []), dtype=np.int64)
        st = np.asarray(stamps.get(topic, []), dtype=np.int64)
        topics[topic] = TopicStats(
            topic, msgtype, lt.size, lt, st if st.size == lt.size and st.size else None
        )


def read_bag(directory, *, decode: bool = True) -> BagData:
    """Read a bag; ``decode`` the interface topics into per-SDBM series."""
    d = Path(directory)
    info = read_metadata(d)
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores

    topics: dict[str, TopicStats] = {}
    raw: dict[str, list] = defaultdict(list)
    skipped: list[str] = []
    diag: dict[str, Health] = {}
    params: dict[str, list] = {}
    try:
        with AnyReader([d], default_typestore=get_typestore(Stores.ROS2_KILTED)) as reader:
            conns = [(c.id, c.topic, c.msgtype) for c in reader.connections]
            stream = ((c.id, ts, data) for c, ts, data in reader.messages())
            _consume(d, conns, stream, reader.deserialize, decode, topics, raw, diag, params)
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags' reader refuses damaged or truncated files
        # read around the damage, record by record, and say what was skipped
        topics.clear()
        raw.clear()
        diag.clear()
        params.clear()
        ts_ = get_typestore(Stores.ROS2_KILTED)
        conns, msgs = [], []
        for rel in info.get('relative_file_paths', []):
            sv = salvage(d / rel)
            if sv.damaged:
                t0 = info.get('starting_time', {}).get('nanoseconds_since_epoch')
                skipped.append(f'{rel}: {sv.note(t0)}')
            base = len(conns)
            ids = {}
            for cid, ch in sv.channels.items():
                sch = sv.schemas.get(ch.schema_id)
                if sch is None:
                    continue
                ids[cid] = base + len(ids)
                conns.append((ids[cid], ch.topic, sch.name))
            msgs += [
                (ids[m.channel_id], m.log_time, m.data) for m in sv.messages if m.channel_id in ids
            ]
        if not msgs:
            raise BagError(
                f'{d}: cannot read the bag: {exc} (if it was cut off by a crash, try '
                f'`sdbm bag repair {d}`)'
            ) from None
        msgs.sort(key=lambda r: r[1])
        _consume(d, conns, iter(msgs), ts_.deserialize_cdr, decode, topics, raw, diag, params)
    runs: dict[str, SdbmRun] = {}
    if decode:
        for topic, rows in raw.items():
            rel = next(r for r in INTERFACE if topic.endswith('/' + r))
            ns = topic[: -len(rel) - 1] or '/'
            run = runs.setdefault(ns, SdbmRun(ns))
            names = [n for n, _ in INTERFACE[rel][1]]
            log_t = np.array([r[0] for r in rows])
            if rel in STATE:  # unstamped state topics: receive time, the mode's mapped below
                run.series[rel] = Series(
                    t=log_t, cols={names[0]: np.array([r[2] for r in rows])}, log_t=log_t
                )
            else:
                arr = np.array([(r[1], *r[2:]) for r in rows], dtype=float)
                order = np.argsort(arr[:, 0], kind='stable')
                arr, lt = arr[order], log_t[order]
                _, uniq = np.unique(
                    arr[:, 0], return_index=True
                )  # a late subscriber's history may repeat samples
                arr, lt = arr[uniq], lt[uniq]
                run.series[rel] = Series(
                    t=arr[:, 0], cols={n: arr[:, j + 1] for j, n in enumerate(names)}, log_t=lt
                )
        for run in runs.values():
            _map_mode_time(run)
        for who, h in diag.items():
            ns, _, name = who.rpartition('/')
            if ns in runs:
                runs[ns].health[name] = h
        for topic, snaps in params.items():  # <ns>/<node>/parameters
            ns, _, node = topic[: -len(PARAMETERS) - 1].rpartition('/')
            if ns in runs:
                runs[ns].params[node] = sorted(snaps, key=lambda r: r[0])
            elif ns == '/vehicle':
                # a whole vehicle: its simulator and estimator serve every SDBM
                for run in runs.values():
                    run.params.setdefault(node, sorted(snaps, key=lambda r: r[0]))
        for who, h in diag.items():
            ns, _, name = who.rpartition('/')
            if ns == '/vehicle':
                for run in runs.values():
                    run.health.setdefault(name, h)
    return BagData(path=d, metadata=info, topics=topics, runs=runs, skipped=skipped, health=diag)


def _map_mode_time(run: SdbmRun) -> None:
    """
    Give the (unstamped) mode samples the controller's sample time.

    Since 0.10 the mode is also on ``controller/reference``, stamped (``mode_no``): its
    changes are the mode's samples, on the plant's timeline, so identical SDBMs change mode at
    identical times.  Older bags: the controller publishes its mode in the same tick as the
    stamped torque references, so their receive times map receive time -> sample time; in
    wall time this is nearly the identity, in sim time it recovers the simulated time.
    """
    ref = run.series.get('controller/reference')
    no = ref.cols.get('mode_no') if ref is not None else None
    if no is not None and no.size and np.all(no >= 1):
        from ..core.controller import MODES

        order = np.argsort(ref.t, kind='stable')
        t, k = ref.t[order], np.clip(np.rint(no[order]).astype(int) - 1, 0, len(MODES) - 1)
        at = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
        run.series['controller/mode'] = Series(
            t=t[at], cols={'mode': np.array([MODES[j] for j in k[at]])},
            log_t=ref.log_t[order][at],
        )
        return
    if 'controller/mode' not in run.series:
        return
    ref = next(
        (run.series[t] for t in ('brake/torque_ref', 'drive/torque_ref') if t in run.series), None
    )
    m = run.series['controller/mode']
    if ref is None or ref.t.size < 2:
        return
    order = np.argsort(ref.log_t)
    m.t = np.interp(m.log_t, ref.log_t[order], ref.t[order])


def missing_topics(run: SdbmRun) -> list[str]:
    return [t for t in REQUIRED if not run.has(t)]


def resample(run: SdbmRun, base: str = 'wheel/creep') -> dict[str, np.ndarray]:
    """
    Every column on the base topic's sample times.

    (zero-order hold of the latest earlier sample).
    """
    b = run.series[base]
    out = {'t': b.t}
    for topic, s in run.series.items():
        if s.t.size == 0:
            continue
        idx = np.clip(np.searchsorted(s.t, b.t, side='right') - 1, 0, s.t.size - 1)
        for name, col in s.cols.items():
            out[name] = col[idx]
    return out
