"""
Real-time scheduling of a node process that runs against the wall clock (issue #19).

A wall-time plant ticks at 200 Hz from its process's main thread. Under the default scheduler
(``SCHED_OTHER``) a tick whose thread wakes while both cores of this machine run other programs
waits for a time slice. Measured on this 2-core machine (2026-12-25, fig7, one composed SDBM with
the recorder, an ``sdbm param get``, ``param set``, ``bag info`` and ``topic list`` alongside):
ticks 2.5-4.7 ms late, and 4 of 5 runs failed ``bag check``'s 99.9 % of ticks on time
(0.9976-0.9996). With every thread of the node processes on ``SCHED_FIFO`` at priority 20, 5 of
5 passed (0.9993-1.0). It is what ros2_control's controller manager does for its loop (parameter
``thread_priority``, 50, ``SCHED_FIFO``, a warning where the system refuses it).

``SDBM_RT_PRIORITY`` (1-99; unset or 0: the default scheduler) asks for it. A process whose
nodes need no low latency (the recorder) takes one below (``nodes.base.run``): four composed
SDBMs with the recorder at the same priority passed the check in 1 of 3 runs, one below in 5 of
5. ``sdbm launch --wall-time`` sets :data:`DEFAULT_PRIORITY` for its processes unless
``--rt-priority`` says otherwise. Simulated time never uses it: a lockstep run at full speed
keeps both cores busy, and at a real-time priority it would take them from everything else on
the machine.

Where the system refuses (no root, no ``CAP_SYS_NICE``, no ``rtprio`` limit: ``ulimit -r``,
``/etc/security/limits.conf``) the process runs on as before and says so once on stderr; its
``/diagnostics`` carry ``scheduling``, which ``sdbm bag check`` prints beside the plant's ticks.

The safety net: a real-time thread that never blocks takes its core from every other program.
Before it asks, the process sets ``RLIMIT_RTTIME`` (:data:`RTTIME_SOFT_US` of CPU without a
blocking call: ``SIGXCPU``, on which it goes back to the default scheduler and says so;
:data:`RTTIME_HARD_US`: the kernel kills it). A node's thread blocks in every period (it waits
for its timer or its next sample), and a process goes back to the default scheduler before its
shutdown (the recorder closes its bag then).
"""

from __future__ import annotations

import os
import resource
import signal
import sys
from typing import MutableMapping

from ..core.errors import ConfigError

ENV = 'SDBM_RT_PRIORITY'
#: the priority ``sdbm launch --wall-time`` asks for (on SCHED_FIFO's 1-99: a low one, below the
#: kernel's own real-time threads)
DEFAULT_PRIORITY = 20
#: CPU a real-time thread may use without blocking [us]: SIGXCPU (back to the default scheduler)
RTTIME_SOFT_US = 500_000
#: ... and the kernel's SIGKILL [us]
RTTIME_HARD_US = 2_000_000

#: what this process runs on, for its /diagnostics ('default': SDBM_RT_PRIORITY unset or 0)
STATE = 'default'


def requested(environ: MutableMapping[str, str] | None = None) -> int:
    """Return the priority ``SDBM_RT_PRIORITY`` asks for (0: none); ConfigError if it is junk."""
    env = os.environ if environ is None else environ
    raw = env.get(ENV, '').strip()
    if not raw:
        return 0
    try:
        prio = int(raw)
    except ValueError:
        prio = -1
    if not 0 <= prio <= 99:
        raise ConfigError(
            f'{ENV}={raw!r} (environment): give an integer 0-99 (SCHED_FIFO priority; 0: none)'
        )
    return prio


def _threads() -> list[int]:
    try:
        return [int(t) for t in os.listdir('/proc/self/task')]
    except OSError:
        return [0]  # no /proc: this thread only


def refusal(priority: int) -> str | None:
    """
    Why this process may not use SCHED_FIFO at ``priority``, or None if it may.

    Tried on this thread and undone at once (``sdbm launch`` asks before it starts the nodes).
    """
    if not hasattr(os, 'sched_setscheduler'):
        return 'not supported on this system'
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        return exc.strerror or str(exc)
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return None


def enter(priority: int) -> str:
    """
    Put every thread of this process on SCHED_FIFO at ``priority`` (0: leave them).

    Return what it runs on (:data:`STATE`). A refusal is said once on stderr, never raised.
    """
    global STATE
    if priority <= 0:
        STATE = 'default'
        return STATE
    why = refusal(priority)
    if why is None:
        try:
            # the safety net first; a lower hard limit that is already set stays
            soft, hard = resource.getrlimit(resource.RLIMIT_RTTIME)
            new_hard = RTTIME_HARD_US if hard == resource.RLIM_INFINITY else min(hard,
                                                                                 RTTIME_HARD_US)
            resource.setrlimit(resource.RLIMIT_RTTIME, (min(RTTIME_SOFT_US, new_hard), new_hard))
            signal.signal(signal.SIGXCPU, _on_xcpu)
        except (ValueError, OSError, AttributeError) as exc:
            why = f'no CPU limit for real-time threads ({exc})'
    if why is None:
        param = os.sched_param(priority)
        for tid in _threads():
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            except ProcessLookupError:
                continue  # a thread that ended meanwhile
            except OSError as exc:
                why = exc.strerror or str(exc)
                leave()
                break
    if why is None:
        STATE = f'SCHED_FIFO {priority}'
    else:
        STATE = f'default (SCHED_FIFO {priority} refused: {why})'
        print(
            f'warning: {ENV}={priority}: real-time priority refused ({why}); the process runs '
            'on the default scheduler, and its ticks can come late while other programs run',
            file=sys.stderr, flush=True,
        )
    return STATE


def leave() -> None:
    """Put every thread of this process back on the default scheduler (errors ignored)."""
    if not hasattr(os, 'sched_setscheduler'):
        return
    for tid in _threads():
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass


def _on_xcpu(_signum, _frame) -> None:
    global STATE
    leave()
    STATE = f'default (left {STATE}: a thread ran {RTTIME_SOFT_US // 1000} ms without blocking)'
    print(
        f'warning: a real-time thread of this process ran {RTTIME_SOFT_US // 1000} ms without '
        'blocking: the process is back on the default scheduler',
        file=sys.stderr, flush=True,
    )
