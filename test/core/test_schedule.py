"""Tier (a): the scheduling and input rules of the graph (sdbm_ros.core.schedule), without ROS."""

import math

import pytest
from sdbm_ros.core.schedule import (
    InputSlot,
    loop_delay_from_latency,
    LOOP_DELAY_SAMPLES,
    PeriodicSchedule,
    TimingStats,
)

S = 1_000_000_000


def test_rejected_samples_never_replace_a_good_one_and_later_good_ones_are_always_taken():
    slot = InputSlot('demand', [(-5e4, 5e4)], max_skew_ns=S // 2)
    now = 1000 * S
    assert slot.offer(now, (-4000.0,), rx_ns=1, now_ns=now) is None
    assert (
        slot.offer(now + 10**6 * S, (0.0,), rx_ns=2, now_ns=now) == 'stamp'
    )  # stamped 1e6 s ahead
    assert slot.offer(now, (math.nan,), rx_ns=3, now_ns=now) == 'non-finite'
    assert slot.offer(now, (-math.inf,), rx_ns=3, now_ns=now) == 'non-finite'
    assert slot.offer(now, (-1e9,), rx_ns=3, now_ns=now) == 'implausible'
    assert slot.latest == (-4000.0,) and slot.latest_rx_ns == 1
    assert slot.rejected == {
        'non-finite': 2, 'implausible': 1, 'stamp': 1, 'malformed': 0, 'duplicate': 0
    }
    # a sender whose clock steps back (within the skew) is still heard: no "newest stamp wins"
    assert slot.offer(now - S // 4, (-3000.0,), rx_ns=4, now_ns=now) is None
    assert slot.latest == (-3000.0,)


def test_the_lockstep_sees_a_rejected_sample_as_present_but_invalid():
    slot = InputSlot('v', [(-1e3, 1e3)])
    slot.offer(5 * 10**6, (math.nan,), rx_ns=0)
    assert slot.has(5 * 10**6) and slot.at(5 * 10**6) is None  # the tick can run (as a fault)
    slot.offer(10 * 10**6, (1.0,), rx_ns=0)
    assert slot.at(10 * 10**6) == (1.0,)


def test_watchdog_age():
    slot = InputSlot('ref', [(-1e9, 1e9)])
    assert not slot.fresh(10, 5)  # never received
    slot.offer(0, (1.0,), rx_ns=100)
    assert slot.fresh(150, 50) and not slot.fresh(151, 50)


def test_periodic_schedule_counts_skipped_slots_and_lateness():
    sch = PeriodicSchedule(t0_ns=1000, period_ns=100)
    assert sch.due(1000) == (0, 0, 0)
    assert sch.due(1050) is None  # slot 0 already served
    assert sch.due(1130) == (1, 0, 30)
    assert sch.due(1420) == (4, 2, 20)  # slots 2 and 3 skipped


def test_timing_stats():
    st = TimingStats(period_ns=5_000_000)
    for lat in (0, 1_000_000, 2_400_000, 2_600_000):
        st.tick(lat, 10_000)
    st.tick(0, 10_000, skipped=2)
    w = st.window()
    assert w['ticks'] == 5 and w['late_ticks'] == 1 and w['missed_ticks'] == 2
    assert w['on_time'] == pytest.approx(1 - 3 / 7)


def test_loop_delay_is_one_sample_while_the_answer_is_back_within_a_period():
    P = 5_000_000
    assert LOOP_DELAY_SAMPLES == 1
    assert loop_delay_from_latency(0.9e6, P) == 1 and loop_delay_from_latency(P, P) == 1
    assert loop_delay_from_latency(P + 1, P) == 2
    with pytest.raises(ValueError):
        loop_delay_from_latency(float('nan'), P)


def test_junk_beside_a_valid_stream_never_displaces_or_invalidates_it():
    """Issue #21: rejected samples of any stamp, before or after the good one, in any number."""
    slot = InputSlot('creep', [(-1.0, 1.0), (-1e3, 1e3)], keep=64)
    P = 5_000_000
    for k in range(200):
        t = k * P
        slot.offer(t, (math.nan, 0.0), rx_ns=t)  # junk of the same stamp before the good one
        assert slot.offer(t, (0.1, 0.2), rx_ns=t) is None
        slot.offer(t, (5.0, 0.0), rx_ns=t)  # and after it
        for j in range(10):  # and a flood of junk at other stamps
            slot.offer(t + j + 1, (math.inf, 0.0), rx_ns=t)
        assert slot.at(t) == (0.1, 0.2) and slot.has(t)
        assert slot.latest == (0.1, 0.2)
    # the last 64 good samples are all still there: the junk took none of their places
    assert all(slot.at(k * P) == (0.1, 0.2) for k in range(200 - 64, 200))
    # a repeated good sample: the first stays, counted as a duplicate
    assert slot.offer(199 * P, (0.3, 0.3), rx_ns=0) == 'duplicate'
    assert slot.at(199 * P) == (0.1, 0.2)
