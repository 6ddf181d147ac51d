"""
In-process delivery between the nodes of one process, as rclcpp's intra-process comms.

rclpy has no intra-process transport: two nodes of one composed process exchange
every sample through Fast DDS (publish to the shared-memory segment, a reader's
wake-up, a wait and a take), which is most of a composed graph's CPU
(``bench/cpu_profile.py``).  In a composed process (``sdbm_graph``,
``vehicle_graph``) the periodic inputs of the nodes are therefore served here:

* a node's ``emit`` publishes on DDS (the recorder, ``ros2 topic echo`` and any other
  process see every sample, unchanged; a topic an in-process recorder takes from here goes
  out only while a DDS reader is matched), and also queues the same raw CDR bytes for
  every subscriber of that topic in the process;
* the executor hands the queued samples to the subscribers' callbacks between its
  waits (never from inside a publish: the chain plant -> controller -> actuators
  -> plant would otherwise recurse), in the order they were sent;
* a subscriber creates its DDS subscription only when the topic has a publisher
  outside the process (or none inside): a standard tool can still feed a
  composed node (found within a second), and the in-process delivery to that
  subscriber stops once its DDS reader brings one of the samples the bus sent it, so no
  sample is missed in the hand-over and none arrives twice after it (those of the
  hand-over come twice, and the node takes a stamp once).

The public interface (topics, types, QoS of the publishers) is unchanged.
"""

from __future__ import annotations

from collections import Counter, defaultdict, deque
import time
from typing import Callable


#: how often a publisher's count of DDS readers is looked at [ns]: a reader that appears gets
#: the samples of the periodic topics within this time (measured here: 1.7 us a look, 3.7 us a
#: publish without a reader, more with the DDS threads busy)
READERS_CHECK_NS = 200_000_000

#: a subscriber handed over to DDS takes its samples from the bus too until its DDS reader brings
#: one of the last this many the bus sent it (200 ms at 200 Hz): the reader's samples are then
#: the process's publishers' own
HANDOVER_KEEP = 40


class _Entry:
    __slots__ = ('node', 'topic', 'cb', 'make_dds', 'dds', 'sub', 'recent')

    def __init__(self, node, topic: str, cb: Callable[[bytes], None], make_dds: Callable):
        self.node, self.topic, self.cb, self.make_dds, self.dds = node, topic, cb, make_dds, False
        self.sub = None  # the DDS subscription, once made (the hand-over lasts until dds)
        #: the latest samples the bus delivered during the hand-over (raw CDR)
        self.recent: deque = deque(maxlen=HANDOVER_KEEP)

    def on_dds(self, data: bytes) -> None:
        """Take a sample from the DDS reader; one the bus also sent ends the hand-over."""
        if not self.dds and data in self.recent:
            self.dds = True
            self.recent.clear()
        self.cb(data)


class IntraBus:
    """The in-process subscribers and publishers of one process, and the samples queued."""

    def __init__(self) -> None:
        self.enabled = False
        self.queue: deque = deque()  # (callback, raw CDR) in the order sent
        self._subs: dict[str, list[_Entry]] = defaultdict(list)
        self._pub_topic: dict[int, str] = {}
        self._local_pubs: Counter = Counter()
        #: topics whose local publishers send every sample through ``deliver`` (``emit``)
        self.emitted: set[str] = set()
        #: topic -> the callbacks that see every sample sent on it here (an in-process recorder)
        self._taps: dict[str, list[Callable[[bytes], None]]] = {}
        self._readers: dict[int, tuple[int, bool]] = {}  # id(pub) -> (next look [ns], any)
        #: counts the DDS readers made for subscribers here: an executor that sees it change
        #: waits on its nodes' new entities at once
        self.generation = 0

    def add_publisher(self, pub, emitted: bool = False) -> None:
        """Register a publisher of a node in this process (``emitted``: it sends via deliver)."""
        t = pub.topic_name
        self._pub_topic[id(pub)] = t
        self._local_pubs[t] += 1
        if emitted:
            self.emitted.add(t)

    def dds_readers(self, pub) -> bool:
        """
        Return whether ``pub`` must publish on DDS.

        Yes when its topic is not taken by an in-process recorder, or when it has a DDS reader
        (the count is looked at every READERS_CHECK_NS). Only a topic the process records
        itself may skip DDS: elsewhere a reader that matches between two looks (a recorder
        process at the start) would miss samples it used to get from the publisher's
        transient-local history.
        """
        if self._pub_topic.get(id(pub)) not in self._taps:
            return True
        now = time.monotonic_ns()
        k = id(pub)
        due, has = self._readers.get(k, (0, True))
        if now >= due:
            has = pub.get_subscription_count() > 0
            self._readers[k] = (now + READERS_CHECK_NS, has)
        return has

    def local_publishers(self, topic: str) -> int:
        """Count the publishers of ``topic`` (resolved) of this process's nodes."""
        return self._local_pubs[topic]

    def tap(self, topic: str, cb: Callable[[bytes], None] | None) -> None:
        """
        Hand every sample a local publisher sends on ``topic`` to ``cb`` too, as it is sent.

        The recorder of a composed process takes its samples so, not through DDS (no
        DDS reader in another process, no wake-up and take per sample); ``None`` removes it.
        """
        if cb is None:
            self._taps.pop(topic, None)
        else:
            self._taps.setdefault(topic, []).append(cb)

    def subscribe(self, node, topic: str, cb: Callable[[bytes], None], make_dds: Callable) -> None:
        """
        Register a subscriber.

        ``make_dds(callback)`` creates its DDS subscription when needed and returns it.
        """
        self._subs[topic].append(_Entry(node, topic, cb, make_dds))

    def local_subscribers(self, topic: str) -> int:
        """Count the subscribers of ``topic`` (resolved) served here: no graph query sees them."""
        return sum(1 for e in self._subs.get(topic, ()) if e.sub is None)

    def deliver(self, pub, data: bytes) -> None:
        """Queue a sample a local publisher has just published for its local subscribers."""
        t = self._pub_topic.get(id(pub))
        if t is None:
            return
        for e in self._subs.get(t, ()):
            if not e.dds:
                self.queue.append((e.cb, data))
                if e.sub is not None:
                    e.recent.append(data)  # the hand-over to DDS
        taps = self._taps.get(t)
        if taps:
            for cb in taps:
                cb(data)

    def drain(self, budget_ns: int = 2_000_000) -> None:
        """
        Run the callbacks of the queued samples, and of those they queue, for up to ``budget_ns``.

        A wait on the DDS wait set costs more than a callback here (even with a zero timeout),
        so the executor goes back to DDS only when the queue is empty or the budget is spent
        (in a lockstep as fast as it goes the chain never stops by itself).
        """
        q = self.queue
        end = time.monotonic_ns() + budget_ns
        while q:
            for _ in range(len(q)):
                cb, data = q.popleft()
                cb(data)
            if time.monotonic_ns() > end:
                break

    def connect(self, node=None) -> None:
        """
        Give a DDS subscription to every subscriber (of ``node``) whose topic needs one.

        A topic needs one when it has no publisher in this process, or more publishers on the
        graph than in this process (a publisher elsewhere).  The bus goes on delivering to it
        until the new reader brings a sample the bus sent it (:meth:`_Entry.on_dds`): until the
        executor waits on the new reader (its next look at the nodes' entities, up to 50 ms
        later until 0.15.3), and while a publisher whose topic an in-process recorder takes
        has yet to see the reader (READERS_CHECK_NS), nothing comes through DDS.  Until 0.15.3
        the bus stopped at once: twice in clean-clone CI runs (2026-12-24, 2026-12-25) the
        controller of a composed process missed its inputs for its 50 ms watchdog as an outside
        publisher appeared, faulted for 8 ms, and the chain stopped every node behind it.
        """
        for entries in self._subs.values():
            for e in entries:
                if e.sub is not None or (node is not None and e.node is not node):
                    continue
                local = self._local_pubs[e.topic]
                if local == 0 or e.node.count_publishers(e.topic) > local:
                    e.sub = e.make_dds(e.cb if local == 0 else e.on_dds)
                    e.dds = local == 0  # nothing here to hand over from
                    self.generation += 1  # an executor takes the new reader at once
                    e.node.get_logger().info(
                        f'{e.topic}: a publisher outside this process; taking it from DDS'
                        if local
                        else f'{e.topic}: no publisher in this process; taking it from DDS'
                    )


#: the process's bus (enabled by :func:`sdbm_ros.nodes.base.run` for composed processes)
BUS = IntraBus()
