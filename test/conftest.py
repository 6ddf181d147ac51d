"""Test-wide settings: discovery on localhost only, a domain and log dir of our own."""

import os
from pathlib import Path
import sys
import tempfile

import pytest

from sdbm_ros.nodes.middleware import use_package_dds_profile

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# a domain of our own per test session, so parallel runs on one machine do not mix
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='sdbm_ros_log_'))
# the Fast DDS profile the package's processes start with (no type propagation), for the
# tests' own participants too
use_package_dds_profile()

#: a test that has not ended after this long [s] stops the whole run with every thread's
#: traceback (faulthandler's own thread: it works even when a DDS call holds the GIL), so a hung
#: middleware call in the test process cannot hold CI until its own time limit
TEST_HANG_LIMIT_S = 600

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _hang_limit():
    import faulthandler

    faulthandler.dump_traceback_later(TEST_HANG_LIMIT_S, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


BIN = Path(sys.executable).parent


@pytest.fixture
def sdbm_cmd():
    """Return the installed ``sdbm`` console script."""
    exe = BIN / 'sdbm'
    assert exe.exists(), f"{exe} missing: run the README's set-up (make test)"
    return str(exe)


#: the domains the tests use, 100-229; pytest-xdist's workers (`make test` runs the tests that
#: need no quiet machine on two) each take a part of their own, so two tests at once never share
#: a domain
_WORKER = os.environ.get('PYTEST_XDIST_WORKER', '')
_WORKERS = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1') or 1)
_SPAN = 130 // max(1, _WORKERS)
_FIRST = 100 + (int(_WORKER[2:]) if _WORKER.startswith('gw') else 0) * _SPAN
_next_domain = [int(os.environ['ROS_DOMAIN_ID']) % _SPAN]


@pytest.fixture
def domain_id():
    """Give a ROS domain of this test's own (graphs of different tests never see each other)."""
    _next_domain[0] = (_next_domain[0] + 7) % _SPAN  # 7 is prime to 130 and to 65
    return _FIRST + _next_domain[0]


def pytest_configure(config):
    """
    Compile the batch engine into its disk cache once, before any test or worker starts.

    On a clean machine every process that needs it before the cache is written compiles it
    for itself, about 12 s of a core each: both workers and a LocalCluster's, measured
    2026-12-21 (a clean clone's parallel part took 503 s against 313 s with the cache there).
    """
    if hasattr(config, 'workerinput'):
        return  # a pytest-xdist worker: the controller did it
    # matplotlib's font list too: built by the first process that imports it (a few seconds),
    # by each that starts before it is written
    import matplotlib.font_manager  # noqa: F401
    from sdbm_ros.core import batch
    from sdbm_ros.core.config import config_path
    from sdbm_ros.tools.vehicle_study import _setup

    batch.warm(_setup([config_path('sdbm.yaml')])[0])


def pytest_collection_modifyitems(config, items):
    """
    Mark every test of the wall-time modules; `make test` runs those alone, one at a time.

    And put the ``long`` tests first (stable otherwise): the two workers start on them, and the
    short ones fill in at the end, instead of a 50 s test starting when the rest is done (the
    same order in every process, as pytest-xdist requires).
    """
    for item in items:
        if item.module.__name__.rsplit('.', 1)[-1] in WALL_TIME_MODULES:
            item.add_marker(pytest.mark.walltime)
    items.sort(key=lambda it: it.get_closest_marker('long') is None)


#: modules whose every test runs the graph in wall time (or judges a rate, a stall, a hang):
#: their figures need the machine to themselves
WALL_TIME_MODULES = ('test_failsafe', 'test_across_hosts')


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    """Measure the CPU time a virtual machine's host stole while a wall-time test ran."""
    from graph_helpers import cpu_ticks, steal_share

    before = cpu_ticks() if item.get_closest_marker('walltime') else None
    yield
    after = cpu_ticks() if before else None
    share = steal_share(before, after)
    if share is not None:
        item.stash[_STEAL] = share


_STEAL = pytest.StashKey[float]()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """
    Say in a wall-time test's report how much CPU the host stole meanwhile.

    Its figures assume the machine's cores; on 2026-12-20 the host took 13-34 % of them while
    both were busy (``st`` in ``top``), and two wall-time tests failed in a clean-clone run.
    The share is reported with the failure, so that a reader can tell; it changes no verdict
    here (one test reads it for one bound of its own: the flood test's rate floor).
    """
    outcome = yield
    rep = outcome.get_result()
    share = item.stash.get(_STEAL, None)
    if call.when == 'call' and share is not None:
        rep.sections.append(
            ('host CPU steal', f'the host stole {100 * share:.1f} % of the CPU time while this '
             'test ran (`st` in top)')
        )
