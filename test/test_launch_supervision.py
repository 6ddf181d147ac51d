"""The launcher's stall watch: a simulated clock that stops while every node reports."""

from types import SimpleNamespace

from sdbm_ros.tools.launch import _stalled_clock


def _run(ticks, sdbm2_t, stall_after=15.0):
    args = SimpleNamespace(vehicle=False)
    status = {1: 'running', 2: 'running'}
    clocks = {}
    said = None
    for k in range(ticks):  # one diagnostics report a second
        info = {'/sdbm1/plant': {'t': str(0.5 * k)}, '/sdbm2/plant': {'t': sdbm2_t(k)}}
        said = _stalled_clock(args, status, info, clocks, float(k), stall_after) or said
    return said


def test_a_clock_that_stops_while_running_is_named_after_the_timeout():
    said = _run(20, lambda k: '0.01')
    assert said and '/sdbm2' in said and 't = 0.010 s' in said and 'stopping' in said
    assert _run(15, lambda k: '0.01') is None  # not before 15 s


def test_a_moving_clock_or_a_finished_run_is_no_stall():
    assert _run(40, lambda k: str(0.01 * k)) is None
    args = SimpleNamespace(vehicle=False)
    clocks = {}
    for k in range(40):
        assert _stalled_clock(
            args, {1: 'finished'}, {'/sdbm1/plant': {'t': '3.0'}}, clocks, float(k), 15.0
        ) is None
