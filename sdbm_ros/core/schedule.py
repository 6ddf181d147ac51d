"""
When a node computes and which inputs it uses: plain Python, no ROS.

The graph is an event-driven chain with one clock, the plant's:

    plant tick k (t_k)  --y_k-->  controller  --refs_k-->  brake, drive  --torques_k-->  plant
                        --y_k-->  driver      --demand_k-->  controller

* The plant is the only node with a timer at the rate (wall time), or the
  clock master of the lockstep (simulated time).  At tick k it publishes its
  sample y_k, stamped t_k, then integrates [t_k, t_k+1] with the torques that
  answered y_(k-1) (stamped t_(k-1)): the torques are latched at the tick, as
  a sampled-data plant or a HIL simulator does.
* The driver answers y_k with demand_k (stamped t_k).  The controller
  computes tick k once it has y_k (vehicle/velocity and wheel/creep stamped
  t_k); in simulated time it also waits for demand_k; in wall time it takes
  the newest demand.  The actuators answer refs_k with torques_k.
* So the torque computed from sample k acts from t_(k+1) on: a loop delay of
  exactly one sample (:data:`LOOP_DELAY_SAMPLES`), provided the answer is
  back within one period.  ``bench/`` measures that latency (p50, p99);
  :func:`loop_delay_from_latency` turns a measured latency into samples, and
  the design check uses this constant (config/design.yaml: ``loop_delay: graph``).

Inputs are validated here (:class:`InputSlot`): non-finite, implausible
(outside bounds from the parameters) and badly stamped samples are rejected
and counted, never stored, so a rejected sample never replaces a good one
and a later good sample is always taken (no "newest stamp wins" rule: a
sender whose clock steps back is still heard).  Watchdogs are the slots'
ages against deadlines that the node's parameters give.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
import math

#: samples between the plant's sample and the tick from which the torque answering it acts
LOOP_DELAY_SAMPLES = 1


def loop_delay_from_latency(latency_ns: float, period_ns: float) -> int:
    """
    Loop delay [samples] of the chain when the answer to a sample takes ``latency_ns``.

    The plant latches the torques at its tick: an answer that is back within
    one period acts one sample after the sample it answers; each further
    period the answer takes adds a sample.
    """
    if not latency_ns >= 0.0:
        raise ValueError(f'latency must be >= 0 ns, got {latency_ns}')
    return max(LOOP_DELAY_SAMPLES, int(math.ceil(latency_ns / period_ns)))


REASONS = ('non-finite', 'implausible', 'stamp', 'malformed', 'duplicate')

#: after a stop signal a node process has this long [s] to finish; then the kernel ends it with
#: SIGALRM (``nodes.base.arm_shutdown_watchdog``). ``sdbm launch`` waits 4 s and reports such an
#: end as a warning: the node's outputs were flushed and its bag closed before the middleware
#: clean-up that did not return.
SHUTDOWN_GRACE_S = 3


class InputSlot:
    """
    One input topic of a node: the newest accepted sample, and samples by stamp for the lockstep.

    ``bounds`` is one (lo, hi) pair per value; a value outside is
    "implausible".  ``max_skew_ns`` bounds |stamp - now| when the node knows
    its time (wall time); samples outside are rejected as "stamp".
    """

    def __init__(
        self,
        name: str,
        bounds: tuple[tuple[float, float], ...],
        *,
        max_skew_ns: int | None = None,
        keep: int = 64,
    ):
        self.name = name
        self.bounds = bounds
        self.max_skew_ns = max_skew_ns
        # accepted samples by stamp, and apart from them the stamps of rejected ones: a rejected
        # sample never displaces or overwrites an accepted one (a sender of junk beside the
        # plant must not invalidate the plant's stream), and a good sample of a stamp whose bad
        # one came first still counts
        self._by_stamp: OrderedDict[int, tuple] = OrderedDict()
        self._bad: OrderedDict[int, None] = OrderedDict()
        self._keep = keep
        self.latest: tuple | None = None
        self.latest_stamp: int | None = None
        self.latest_rx_ns: int | None = (
            None  # monotonic receive time of the newest accepted sample
        )
        self.accepted = 0
        self.rejected = dict.fromkeys(REASONS, 0)
        self.last_reject: str | None = None

    def offer(
        self, stamp_ns: int, values: tuple, rx_ns: int, now_ns: int | None = None
    ) -> str | None:
        """
        Take a sample, or reject it; returns the reason of a rejection (None when taken).

        A second sample of a stamp that already has an accepted one is rejected as
        ``duplicate`` (the first stays).
        """
        reason = None
        for x, (lo, hi) in zip(values, self.bounds):
            if not math.isfinite(x):
                reason = 'non-finite'
                break
            if not lo <= x <= hi:
                reason = 'implausible'
                break
        if (
            reason is None
            and now_ns is not None
            and self.max_skew_ns is not None
            and abs(stamp_ns - now_ns) > self.max_skew_ns
        ):
            reason = 'stamp'
        if reason is None and stamp_ns in self._by_stamp:
            reason = 'duplicate'
        if reason is not None:
            self.reject(reason)
            if reason not in ('stamp', 'duplicate') and stamp_ns not in self._by_stamp:
                # the lockstep must not wait for ever on a tick whose sample came but was bad:
                # the stamp is known and its value is "rejected" (at() gives None)
                self._bad[stamp_ns] = None
                if len(self._bad) > self._keep:
                    self._bad.popitem(last=False)
            return reason
        self._by_stamp[stamp_ns] = values
        self._bad.pop(stamp_ns, None)
        if len(self._by_stamp) > self._keep:
            self._by_stamp.popitem(last=False)
        # the newest arrival, not the newest stamp: a sender whose clock steps back (within the
        # skew) is still heard
        self.latest, self.latest_stamp, self.latest_rx_ns = values, stamp_ns, rx_ns
        self.accepted += 1
        return None

    def reject(self, reason: str) -> None:
        """Count a rejected sample and remember why."""
        self.rejected[reason] += 1
        self.last_reject = reason

    def at(self, stamp_ns: int) -> tuple | None:
        """
        Return the sample stamped ``stamp_ns``.

        None if it was rejected or never came (see :meth:`has`).
        """
        return self._by_stamp.get(stamp_ns)

    def has(self, stamp_ns: int) -> bool:
        """Return True if the sample stamped ``stamp_ns`` came (accepted or rejected)."""
        return stamp_ns in self._by_stamp or stamp_ns in self._bad

    def age_ns(self, rx_now_ns: int) -> int | None:
        """Time since the newest accepted sample arrived (None: never)."""
        return None if self.latest_rx_ns is None else rx_now_ns - self.latest_rx_ns

    def fresh(self, rx_now_ns: int, timeout_ns: int) -> bool:
        """Return True if an accepted sample arrived within ``limit_ns`` of ``now_ns``."""
        a = self.age_ns(rx_now_ns)
        return a is not None and a <= timeout_ns

    @property
    def n_rejected(self) -> int:
        """Return how many samples were rejected so far."""
        return sum(self.rejected.values())


def _pct(a: list[float], q: float) -> float:
    if not a:
        return float('nan')
    s = sorted(a)
    return s[min(len(s) - 1, int(round(q / 100.0 * (len(s) - 1))))]


@dataclass
class TimingStats:
    """
    Timing health of a node: ticks, late and missed ticks, callback time, latency.

    ``late``: a tick that ran more than half a period after its schedule;
    ``missed``: schedule slots that got no tick at all (the node skipped them).
    Windows of samples are kept for percentiles and cleared by :meth:`window`.
    """

    period_ns: int
    ticks: int = 0
    late: int = 0
    missed: int = 0
    _cb: list = field(default_factory=list)
    _lat: list = field(default_factory=list)
    _lateness: list = field(default_factory=list)
    max_cb_ns: int = 0
    max_latency_ns: int = 0

    def tick(self, lateness_ns: int, cb_ns: int, skipped: int = 0) -> None:
        """Count one tick: its lateness [ns], callback time [ns] and skipped slots."""
        self.ticks += 1
        self.missed += skipped
        if lateness_ns > self.period_ns // 2:
            self.late += 1
        self._lateness.append(lateness_ns)
        self._cb.append(cb_ns)
        self.max_cb_ns = max(self.max_cb_ns, cb_ns)

    def latency(self, ns: int) -> None:
        """Record one loop latency [ns]."""
        self._lat.append(ns)
        self.max_latency_ns = max(self.max_latency_ns, ns)

    def window(self) -> dict:
        """Figures of the samples since the last call (and the totals), then start a new window."""
        out = {
            'ticks': self.ticks,
            'late_ticks': self.late,
            'missed_ticks': self.missed,
            'on_time': 1.0 - (self.late + self.missed) / max(1, self.ticks + self.missed),
            'callback_p50_us': _pct(self._cb, 50) / 1e3,
            'callback_p99_us': _pct(self._cb, 99) / 1e3,
            'callback_max_us': self.max_cb_ns / 1e3,
            'lateness_p99_us': _pct(self._lateness, 99) / 1e3,
            'latency_p50_us': _pct(self._lat, 50) / 1e3,
            'latency_p99_us': _pct(self._lat, 99) / 1e3,
            'latency_max_us': self.max_latency_ns / 1e3,
        }
        self._cb, self._lat, self._lateness = [], [], []
        return out


class PeriodicSchedule:
    """
    The plant's wall-time schedule: slot k at t0 + k period.

    :meth:`due` maps the time a timer callback really ran to the newest slot
    that is due, the slots skipped before it and the lateness of the slot.
    """

    def __init__(self, t0_ns: int, period_ns: int):
        self.t0_ns = t0_ns
        self.period_ns = period_ns
        self.k = -1  # last slot served

    def due(self, now_ns: int) -> tuple[int, int, int] | None:
        """
        (slot k, skipped slots, lateness [ns]) for a callback at ``now_ns``.

        None if no new slot is due.
        """
        k = (now_ns - self.t0_ns) // self.period_ns
        if k <= self.k:
            return None
        skipped = k - self.k - 1
        self.k = k
        return k, skipped, now_ns - (self.t0_ns + k * self.period_ns)

    def slot_ns(self, k: int) -> int:
        """Return the scheduled time [ns] of slot k."""
        return self.t0_ns + k * self.period_ns
