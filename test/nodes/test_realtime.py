"""
A wall-time node process's real-time scheduling (nodes/realtime.py, issue #19 point 3).

No ROS here: the module sets the scheduler of the process's threads. Each case runs in a
process of its own, so a thread of the test runner never runs at a real-time priority. This
machine's tests run as root (SCHED_FIFO is granted); `setpriv` takes the right away for the
refused case.
"""

import os
import subprocess
import sys

import pytest

from sdbm_ros.core.errors import ConfigError
from sdbm_ros.nodes import realtime


def _py(code: str, *prefix: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*prefix, sys.executable, '-c', code], capture_output=True, text=True, timeout=timeout
    )


def test_the_priority_comes_from_the_environment_and_junk_is_named():
    assert realtime.requested({}) == 0
    assert realtime.requested({'SDBM_RT_PRIORITY': ' 20 '}) == 20
    assert realtime.requested({'SDBM_RT_PRIORITY': '0'}) == 0
    for junk in ('high', '100', '-1', '2.5'):
        with pytest.raises(ConfigError, match=f"SDBM_RT_PRIORITY='{junk}' \\(environment\\)"):
            realtime.requested({'SDBM_RT_PRIORITY': junk})


def test_every_thread_of_the_process_goes_on_sched_fifo_and_back():
    code = """
import os, threading, time
from sdbm_ros.nodes import realtime
stop = threading.Event()
t = threading.Thread(target=stop.wait)  # a thread that exists before, as the middleware's do
t.start()
def policy():
    return sorted({(os.sched_getscheduler(i), os.sched_getparam(i).sched_priority)
                   for i in (int(x) for x in os.listdir('/proc/self/task'))})
print(realtime.enter(20), policy())
realtime.leave()
print(policy())
stop.set()
"""
    r = _py(code)
    assert r.returncode == 0, r.stderr
    got, back = r.stdout.strip().splitlines()
    assert got == f'SCHED_FIFO 20 [({os.SCHED_FIFO}, 20)]'
    assert back == f'[({os.SCHED_OTHER}, 0)]'
    assert r.stderr == ''


def test_a_real_time_thread_that_never_blocks_goes_back_to_the_default_scheduler():
    """The safety net: RLIMIT_RTTIME's SIGXCPU after 0.5 s of CPU without a blocking call."""
    code = """
import os, time
from sdbm_ros.nodes import realtime
realtime.enter(5)
print(os.sched_getscheduler(0))
t = time.monotonic()
while time.monotonic() - t < 1.0:  # no system call: a runaway loop
    pass
print(os.sched_getscheduler(0), realtime.STATE)
"""
    r = _py(code)
    assert r.returncode == 0, r.stderr
    first, after = r.stdout.strip().splitlines()
    assert int(first) == os.SCHED_FIFO
    assert after == (f'{os.SCHED_OTHER} default (left SCHED_FIFO 5: a thread ran 500 ms without '
                     'blocking)')
    assert r.stderr.strip().splitlines() == [
        'warning: a real-time thread of this process ran 500 ms without blocking: the process '
        'is back on the default scheduler'
    ]


def test_a_refused_priority_is_said_once_and_the_process_runs_on():
    code = """
import os
from sdbm_ros.nodes import realtime
print(realtime.enter(20)); print(os.sched_getscheduler(0))
"""
    r = _py(code, 'setpriv', '--inh-caps=-sys_nice', '--bounding-set=-sys_nice')
    assert r.returncode == 0, r.stderr
    state, pol = r.stdout.strip().splitlines()
    assert state == 'default (SCHED_FIFO 20 refused: Operation not permitted)'
    assert int(pol) == os.SCHED_OTHER
    assert r.stderr.strip().splitlines() == [
        'warning: SDBM_RT_PRIORITY=20: real-time priority refused (Operation not permitted); '
        'the process runs on the default scheduler, and its ticks can come late while other '
        'programs run'
    ]
