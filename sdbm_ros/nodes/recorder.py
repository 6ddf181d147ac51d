"""
``recorder``: record the graph's topics into a rosbag2 MCAP bag, generically.

Discovers topics and their types every ``discovery_period`` seconds (so
topics that appear later are picked up), subscribes with raw CDR (no
per-topic code) and the publishers' QoS, and writes what arrives through
:class:`sdbm_ros.bag.writer.BagWriter` (log time = receive time, publish
time = the message's stamp; for unstamped types the receive time: the
callbacks take the message only, not its MessageInfo).  The recorder takes
what has arrived every 10 ms in one go (``BATCH_PERIOD``: it needs no low
latency, and a wait costs more than a take), so a receive time is the time
of that take, at most 10 ms after the arrival; in simulated time the log time
is the stamp (``log_time: stamp``).
``topics`` (exact names) and ``regex`` restrict what is recorded.
SIGINT/SIGTERM close the bag: nothing that arrived is lost; a SIGKILL loses
at most ``flush_period`` seconds (``sdbm bag repair``).
"""

from __future__ import annotations

import collections
import importlib
import re
import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .base import descriptor, floats_from_integers, refuse_unknown_overrides, run, STATE_QOS
from .intra import BUS
from ..bag.errors import BagError
from ..bag.writer import BagWriter
from ..core.param_specs import NODE_PARAMS

_NS = 1_000_000_000


def qos_dict(q) -> dict:
    """rosbag2 v9 metadata form of an rclpy QoSProfile."""

    def dur(d):
        ns = d.nanoseconds
        if ns >= 2**63 - 1:
            return {'sec': 2147483647, 'nsec': 4294967295}  # rosbag2's "infinite"
        return {'sec': ns // _NS, 'nsec': ns % _NS}

    return {
        'history': q.history.name.lower(),
        'depth': q.depth,
        'reliability': q.reliability.name.lower(),
        'durability': q.durability.name.lower(),
        'deadline': dur(q.deadline),
        'lifespan': dur(q.lifespan),
        'liveliness': q.liveliness.name.lower(),
        'liveliness_lease_duration': dur(q.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': q.avoid_ros_namespace_conventions,
    }


class RecorderNode(Node):
    #: the executor waits at most this often and takes every sample that came meanwhile [s]
    #: (the bag needs no low latency; the subscriptions keep 1000 samples)
    BATCH_PERIOD = 0.01
    #: at SIGINT/SIGTERM, what is queued or still arriving is taken before the bag closes
    #: (nodes/executor.LeanExecutor.drain; the nodes' final reports come just before)
    DRAIN_AT_SHUTDOWN = True

    def __init__(self, **kw):
        super().__init__('recorder', **kw)
        floats_from_integers(self, NODE_PARAMS['recorder'])
        for sp in NODE_PARAMS['recorder']:
            if sp.type is list:
                self.declare_parameter(
                    sp.name, [''], ParameterDescriptor(description=sp.doc(), read_only=True)
                )
            else:
                self.declare_parameter(sp.name, sp.default, descriptor(sp))
        v = {sp.name: self.get_parameter(sp.name).value for sp in NODE_PARAMS['recorder']}
        refuse_unknown_overrides([self])  # before the bag is opened: a typo leaves no file
        if not v['output']:
            raise BagError("recorder: parameter 'output' (bag directory) is required")
        self.only = {t for t in (v['topics'] or []) if t}
        try:
            self.regex = re.compile(v['regex']) if v['regex'] else None
        except re.error as exc:
            raise BagError(
                f"recorder: parameter 'regex' is not a regular expression: {exc}"
            ) from None
        self.writer = BagWriter(
            v['output'],
            compression=v['compression'],
            split_duration=v['split_duration'],
            split_size=int(v['split_size_mib'] * 1024 * 1024),
            flush_period=v['flush_period'],
        )
        self.subs = {}
        self.log_time = v['log_time']
        self._latest: dict[str, int] = {}  # namespace -> latest stamp seen (log_time: stamp)
        self.skipped = set()
        self.received = 0
        self.lost = 0  # samples from the bus that could not be written (_tap)
        self.tapped = 0  # topics taken from the nodes beside it (a composed process, intra.py)
        self._was_tapped: set[str] = set()
        self.resent = 0  # lockstep re-sends not recorded twice
        # what it records, announced (transient local): a simulated-time plant starts its clock
        # once every topic of its SDBM is in here, whatever its own view of the graph shows
        from std_msgs.msg import String

        self._String = String
        self.pub_subscribed = self.create_publisher(String, '~/subscribed', STATE_QOS)
        self.own = {self.pub_subscribed.topic_name}
        self.create_timer(v['discovery_period'], self._discover)
        self.create_timer(
            v['flush_period'], self.writer.flush
        )  # the disk write happens here, not per message
        self._discover()
        self.get_logger().info(f'recording to {v["output"]}')

    def _wanted(self, topic: str) -> bool:
        if self.only and topic not in self.only:
            return False
        if self.regex is not None and not self.regex.search(topic):
            return False
        return True

    def _discover(self) -> None:
        n = len(self.subs)
        self._discover_topics()
        if len(self.subs) != n:
            self.pub_subscribed.publish(self._String(data='\n'.join(sorted(self.subs))))

    def _discover_topics(self) -> None:
        if BUS.enabled:
            # a topic taken from the bus that got a publisher outside this process: from DDS
            # now (it hears every publisher; the tap stops, so nothing is recorded twice)
            for topic in [t for t, sub in self.subs.items() if sub is None]:
                if self.count_publishers(topic) > BUS.local_publishers(topic):
                    BUS.tap(topic, None)
                    del self.subs[topic]
                    self._was_tapped.add(topic)
                    self.tapped -= 1  # its channel stays (add_topic is idempotent)
        for topic, types in self.get_topic_names_and_types():
            if (
                topic in self.subs
                or topic in self.skipped
                or topic in self.own
                or not self._wanted(topic)
            ):
                continue
            msgtype = types[0]
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far; come back when someone publishes
            try:
                pkg, _, name = msgtype.split('/')
                cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
                self.writer.add_topic(
                    topic,
                    msgtype,
                    qos_profiles=[qos_dict(i.qos_profile) for i in infos],
                    type_hash=_hash_str(infos[0]),
                )
            except (ImportError, AttributeError, ValueError, BagError) as exc:
                self.get_logger().warning(f'not recording {topic} ({msgtype}): {exc}')
                self.skipped.add(topic)
                continue
            local = BUS.local_publishers(topic) if BUS.enabled and topic in BUS.emitted else 0
            if local and len(infos) < local:
                continue  # the graph does not show them all yet: come back
            if local and len(infos) == local:
                # every publisher is a node beside it: each sample as it is sent, no DDS
                BUS.tap(topic, self._tap(topic))
                self.subs[topic] = None
                self.tapped += 1
                continue
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            # (a topic that was taken from the bus until now: not the publishers' history again)
            latched = topic not in self._was_tapped and all(
                i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos
            )
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=1000,
                reliability=ReliabilityPolicy.RELIABLE
                if reliable
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL
                if latched
                else DurabilityPolicy.VOLATILE,
            )
            self.subs[topic] = self.create_subscription(
                cls, topic, self._callback(topic), qos, raw=True
            )

    def _tap(self, topic: str):
        """
        Return the callback of a topic taken from the bus: it runs inside the publisher's emit.

        A write that fails (a full disk) must not stop the node that published: the recorder
        says it once, counts what it could not write, and the protection runs on.
        """
        cb = self._callback(topic)

        def tap(data):
            try:
                cb(data)
            except Exception as exc:  # noqa: BLE001 - the publishing node must go on
                self.lost += 1
                if self.lost == 1:
                    self.get_logger().error(
                        f'cannot write {topic} to the bag ({type(exc).__name__}: {exc}); '
                        'the graph runs on, what follows is not recorded'
                    )

        return tap

    def _callback(self, topic: str):
        writer = self.writer
        clock = self.get_clock()
        if self.log_time == 'stamp':
            from ..bag.writer import stamp_from_cdr

            # the bag's timeline is the nodes' clock: a stamped message at its stamp, an unstamped
            # one
            # at the latest stamp seen in its namespace (topics outside one: the latest of all)
            parts = topic.strip('/').split('/')
            ns = parts[0] if len(parts) > 1 else ''
            latest = self._latest
            stamped = self.writer.topics[topic].header

            # the lockstep's re-sends (a node that has not moved for 0.3 s sends its last samples
            # again, base.SdbmNode._lockstep_resend) are the same bytes: recorded once
            recent = collections.deque(maxlen=8)

            def cb(data):
                if stamped:
                    b = data
                    if b in recent:
                        self.resent += 1
                        return
                    recent.append(b)
                st = stamp_from_cdr(data) if stamped else None
                if st is not None and (ns or topic != '/diagnostics'):
                    if st > latest.get(ns, -1):
                        latest[ns] = st
                    if st > latest.get('', -1):
                        latest[''] = st
                    t = st
                else:
                    t = latest.get(ns, latest.get('', 0))
                writer.write(topic, data, t)
                self.received += 1

            return cb

        # one-argument callback (the executor passes the message only): unstamped types get
        # publish time = receive time; stamped ones get their stamp
        if not self.get_parameter('use_sim_time').value:
            now = time.time_ns  # the node's clock is the system clock: the same reading, cheaper

            def cb(data):
                writer.write(topic, data, now())
                self.received += 1

            return cb

        def cb(data):
            writer.write(topic, data, clock.now().nanoseconds)
            self.received += 1

        return cb

    def on_shutdown(self) -> None:
        self.writer.close()
        self.get_logger().info(
            f'bag closed: {self.received} messages on {len(self.subs)} topics'
            + (f' ({self.tapped} from the nodes of this process)' if self.tapped else '')
            + (f'; {self.lost} could not be written' if self.lost else '')
        )


def _hash_str(info) -> str | None:
    h = getattr(info, 'topic_type_hash', None)
    if h is None:
        return None
    if isinstance(h, str):
        return h
    try:  # a TypeHash structure: version + 32 bytes
        return f'RIHS{int(h.version):02d}_' + bytes(h.value).hex()
    except Exception:  # noqa: BLE001
        return str(h)


def main(args=None):
    raise SystemExit(run(lambda: RecorderNode(), args))


if __name__ == '__main__':
    main()
