"""The launcher's stall watch, its load warning and its choice of scheduler."""

from types import SimpleNamespace

import pytest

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


def test_the_wall_time_load_warning_follows_what_was_measured(tmp_path):
    """A composed vehicle with its recorder inside fits; 8 SDBMs overload its one thread."""
    from sdbm_ros.tools.cli import build_parser
    from sdbm_ros.tools.launch import _check_args, build_commands, wall_time_load_warning

    def warn(*argv, cores=2, time=('--wall-time',)):
        args = build_parser().parse_args(['launch', *time, '--scenario', 'fig6', *argv])
        _check_args(args)
        build_commands(args, tmp_path)  # as the launcher: a vehicle's SDBMs come from its n
        return wall_time_load_warning(args, cores)

    # measured 2026-12-25: 0.44 cores for the 4-SDBM vehicle with its in-process recorder
    assert warn('--vehicle', '--composed', '--record', 'bag') is None
    assert warn('--vehicle', '--composed') is None
    # two cars: 8 x 0.12 on the one Python thread of the vehicle's process
    two = tmp_path / 'two_cars.yaml'
    two.write_text('/**/plant:\n  ros__parameters:\n    vehicle.n: 8\n    vehicle.M: 60000.0\n')
    w = warn('--vehicle', '--composed', '--sdbms', '8', '--params', str(two), '--record', 'bag')
    assert w and 'the one process of this vehicle needs about 1.0 cores' in w, w
    # a recorder process 0.1 per SDBM (measured 0.30 for four): 4 x 0.35 fits 0.75 x 2 cores,
    # 5 do not
    assert warn('--sdbms', '4', '--composed', '--record', 'bag') is None
    w = warn('--sdbms', '5', '--composed', '--record', 'bag')
    assert w and 'needs about 1.8 of 2 cores' in w and 'Use --composed' not in w
    w = warn('--sdbms', '3', '--record', 'bag')
    assert w and 'Use --composed, or --sim-time' in w
    assert warn('--sdbms', '8', '--composed', '--record', 'bag', cores=4) is None
    # simulated time computes every tick: never a warning
    assert warn('--sdbms', '8', time=()) is None


def test_a_wall_time_run_asks_for_real_time_priority_unless_it_would_starve_the_machine(
    tmp_path,
):
    """Issue #19 point 3: wall time on SCHED_FIFO 20 by default; never in simulated time."""
    from sdbm_ros.core.errors import ConfigError
    from sdbm_ros.tools.cli import build_parser
    from sdbm_ros.tools.launch import _rt_priority

    def prio(*argv, env=None, overloaded=False):
        args = build_parser().parse_args(['launch', '--scenario', 'fig6', *argv])
        env = {} if env is None else env
        note = _rt_priority(args, env, overloaded=overloaded)
        return env.get('SDBM_RT_PRIORITY'), note

    # this machine's tests run as root: the priority is granted, no note
    assert prio('--wall-time') == ('20', None)
    assert prio('--wall-time', '--rt-priority', '5') == ('5', None)
    assert prio('--wall-time', env={'SDBM_RT_PRIORITY': '7'}) == ('7', None)
    assert prio('--wall-time', '--rt-priority', '0') == ('0', None)
    # an overloaded run: not by default (its FIFO threads would leave the rest 5 %)...
    got, note = prio('--wall-time', overloaded=True)
    assert got is None and 'default scheduler' in note
    # ... but on request, warned of
    got, note = prio('--wall-time', '--rt-priority', '20', overloaded=True)
    assert got == '20' and 'about 5 %' in note
    # simulated time drops even an inherited one
    assert prio(env={'SDBM_RT_PRIORITY': '20'}) == (None, None)
    for argv, env, what in (
        (('--rt-priority', '20'), None, 'goes with --wall-time'),
        (('--wall-time', '--rt-priority', '100'), None, 'between 0 and 99'),
        (('--wall-time',), {'SDBM_RT_PRIORITY': 'high'}, "SDBM_RT_PRIORITY='high'"),
    ):
        with pytest.raises(ConfigError, match=what):
            prio(*argv, env=env)


def test_a_summary_without_a_status_says_what_was_heard_not_that_it_never_started():
    """CI, loaded: the launcher heard nothing from a run that ran, and said 'never started'."""
    from sdbm_ros.tools.launch import _summary

    args = SimpleNamespace(sdbms=2, record='run_bag')
    info = {'/sdbm2/plant': {'ticks': '800', 'v': '3.0'}}
    out = '\n'.join(_summary(args, {}, info, None, 'interrupted'))
    assert 'never started' not in out
    assert '/sdbm1: the launcher heard nothing from it (the bag has what was recorded)' in out
    assert '/sdbm2: reports heard, no status from it (the bag has what was recorded)' in out
    assert 'plant ticks 800' in out
    plain = '\n'.join(_summary(SimpleNamespace(sdbms=1, record=None), {}, {}, None, None))
    assert '/sdbm1: the launcher heard nothing from it, scenario t = - s' in plain
    done = '\n'.join(_summary(args, {1: 'finished', 2: 'running'}, info, None, 'interrupted'))
    assert '/sdbm1: finished' in done and '/sdbm2: interrupted at scenario t = - s' in done
