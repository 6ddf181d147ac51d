"""
The batch engine: many SDBM runs at once, one run per lane, compiled with numba.

A lane is one SDBM's closed loop as :func:`sdbm_ros.core.closed_loop.simulate_scenario` runs
it (the plant with its true speed, the actuators, the controller with its modes, the release
supervision and the adaptive references, the scenario's demand and end).  The engine does not
copy the loop: it compiles the core's own functions (:func:`~sdbm_ros.core.closed_loop.run_lane`
and everything it calls: :func:`~sdbm_ros.core.controller.controller_step`,
:func:`~sdbm_ros.core.vehicle.advance_wheel`, ...) with numba and calls them lane after lane
in machine code, so one lane reproduces the scalar loop to round-off (``test_batch``) and a
change to the controller reaches the nodes, the offline loops and the engine alike.  The
parameters (frozen dataclasses, validated where they are built) enter the compiled code as
named tuples with the same field names (:func:`twin`).

Without numba (a ROS install that lacks it) the same functions run as Python, slowly:
``available()`` says which.  The compiled code is cached on disk, in a folder named after a
hash of the core's sources (numba's own cache checks only the top function's file, not what
it calls), under ``$SDBM_NUMBA_CACHE`` or ``~/.cache/sdbm_ros``.

Not in the engine yet: the whole vehicle with sensors and the estimator
(:func:`~sdbm_ros.core.closed_loop.simulate_vehicle`) runs on the scalar loop.
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib
import os
from pathlib import Path
import sys
import threading
import time

import numpy as np

from . import actuators, adhesion, closed_loop, controller, creep, scenario, track, vehicle
from .closed_loop import LANE_COLUMNS, lane_inputs, run_lane, SdbmSetup, Trace, trace_of
from .controller import ControllerState

#: the functions a lane runs, compiled together (each module's kernels)
KERNELS = (
    creep.creep_force_partials,
    vehicle.creepage, vehicle.wheel_kinematics, vehicle._wheel, vehicle._rhs_wheel,
    vehicle.advance_wheel,
    actuators.clip_reference, actuators.lag_step,
    adhesion.seek_reference, adhesion.seek_step, adhesion.force_estimate,
    controller.loop_gain, controller.loop_filter, controller.lead_tustin, controller.filter_tustin,
    controller.loop_step,
    controller.measurement_bounds, controller.measurements_plausible,
    controller.demand_plausible,
    controller.controller_step,
    scenario.demand_from_table, scenario.scenario_finished,
    track.creep_at_rows,
    closed_loop.run_lane,
)

#: LLVM's fast-math flags for the compiled lanes: fused multiply-adds, reciprocals and library
#: functions as fast as LLVM likes, the sign of zero not kept.  Not ``nnan``/``ninf``: the
#: controller's nan means unset and its checks test for it (they would be compiled away), and
#: not ``reassoc`` (sums in another order).  Measured (bench/run_all.py, fig6, 10 000 lanes,
#: runs with and without in turn): 15-21 % more lane-ticks per second; one lane still equals
#: the scalar loop to 1e-12 (test_batch).  This package's choice
FASTMATH = frozenset({'contract', 'arcp', 'afn', 'nsz'})
#: properties the compiled code reads as fields
_PROPERTIES = {'ControllerParams': ('Ts',), 'VehicleParams': ('I_C', 'creep_torque_gain'),
               'LoopParams': ('scheduled',)}
#: fields that stay integers
_INTEGERS = ('n', 'max_substeps', 'loop_delay')

#: the last batch: lanes, lane-ticks run, seconds in the lanes' loop (bench/run_all.py)
LAST: dict = {}
_types: dict = {}
_lock = threading.Lock()
_compiled = None


def _twin_type(cls):
    """
    Return the named tuple standing for dataclass ``cls``.

    It is a module attribute, so that the compiled code's disk cache finds the same type in
    the next process.
    """
    nt = _types.get(cls)
    if nt is None:
        # text fields stay out (a compiled string is reference-counted at every copy): the
        # kernels read the flags derived from them (LoopParams.scheduled)
        names = [f.name for f in dataclasses.fields(cls) if f.type not in ('str', str)]
        names += list(_PROPERTIES.get(cls.__name__, ()))
        name = cls.__name__ + 'K'
        nt = _types[cls] = collections.namedtuple(name, names, module=__name__)
        globals()[name] = nt
    return nt


def twin(obj):
    """Return a frozen dataclass (nested ones too) as a named tuple with the same fields."""
    if not dataclasses.is_dataclass(obj):
        return obj
    nt = _twin_type(type(obj))
    vals = []
    for n in nt._fields:
        v = getattr(obj, n)
        if dataclasses.is_dataclass(v):
            v = twin(v)
        elif isinstance(v, int) and not isinstance(v, bool) and n not in _INTEGERS:
            v = float(v)
        elif isinstance(v, float) and n in _INTEGERS:
            v = int(v)
        vals.append(v)
    return nt(*vals)


for _cls in (vehicle.VehicleParams, vehicle.Tolerances, actuators.ActuatorParams,
             controller.LoopParams, adhesion.SeekParams, controller.ControllerParams, SdbmSetup):
    _twin_type(_cls)


def _source_hash() -> str:
    h = hashlib.sha256()
    for f in sorted(Path(__file__).parent.glob('*.py')):
        h.update(f.read_bytes())
    h.update(sys.version.encode())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Return the folder of the compiled code's cache."""
    base = os.environ.get('SDBM_NUMBA_CACHE') or os.path.join(
        os.environ.get('XDG_CACHE_HOME') or os.path.expanduser('~/.cache'), 'sdbm_ros')
    return Path(base) / f'numba-{_source_hash()}'


def available() -> bool:
    """Return True if numba can be imported (else the lanes run as Python)."""
    if os.environ.get('SDBM_NO_NUMBA'):
        return False
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def _lanes_py(setups, cst0, starts, trans, rows, r_off, dt_, dq, dr, d_off, v0s, ns, ends,
              offsets, rec, rec_off, out_k, out_clock):
    """Run every lane (the driver the engine compiles; a Python loop without numba)."""
    for j in range(len(v0s)):
        rail = (starts[r_off[j]:r_off[j + 1]], trans[r_off[j]:r_off[j + 1]],
                rows[r_off[j]:r_off[j + 1]])
        dem = (dt_[d_off[j]:d_off[j + 1]], dq[d_off[j]:d_off[j + 1]], dr[d_off[j]:d_off[j + 1]])
        k, st = run_lane(setups[j], cst0, rail, dem, v0s[j], ns[j],
                         (ends[j, 0], ends[j, 1], ends[j, 2]), offsets[j],
                         rec[rec_off[j]:rec_off[j + 1]])
        out_k[j] = k
        out_clock[j] = st.check_clock


def _compile():
    """Compile the kernels (once per process; from the disk cache when it is there)."""
    global _compiled
    with _lock:
        if _compiled is not None:
            return _compiled
        import numba
        from numba.extending import register_jitable

        for f in KERNELS:
            if not getattr(f, '_sdbm_jitable', False):
                register_jitable(f)
                f._sdbm_jitable = True
        # numba's cache folder for this dispatcher only (it reads the setting when the cache
        # is set up): one named after the sources, never a stale one
        d = cache_dir()
        d.mkdir(parents=True, exist_ok=True)
        before = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = str(d)
        try:
            _compiled = numba.njit(cache=True, nogil=True, fastmath=set(FASTMATH))(_lanes_py)
        finally:
            numba.config.CACHE_DIR = before
        return _compiled


_buf = threading.local()


def _buffer(rows: int) -> np.ndarray:
    """
    Return a record buffer of ``rows`` rows, reused from batch to batch in this thread.

    Fresh pages cost a page fault each on the first write, a good part of the lanes' time in a
    worker that runs chunk after chunk; the buffer keeps the largest batch's size.
    """
    b = getattr(_buf, 'rec', None)
    if b is None or b.shape[0] < rows:
        b = _buf.rec = np.empty((max(rows, 1), len(LANE_COLUMNS)))
    return b[:rows]


def _packed(parts):
    """Concatenate per-lane arrays; return (flat, offsets)."""
    off = np.zeros(len(parts) + 1, dtype=np.int64)
    off[1:] = np.cumsum([len(p) for p in parts])
    return (np.concatenate(parts) if parts else np.zeros(0)), off


def simulate_lanes(setups, scenarios, *, index: int = 1, compiled: bool | None = None,
                   cst0: ControllerState | None = None) -> list[Trace]:
    """
    Run one SDBM of each scenario (lane j: ``setups[j]`` or the one setup, ``scenarios[j]``).

    Lane j equals ``simulate_scenario(setup_j, scenario_j, index)`` to round-off.  ``compiled``:
    None uses numba when it is there, False runs the Python functions, True insists on numba.
    Returns one :class:`~sdbm_ros.core.closed_loop.Trace` per lane.  Every lane's record is
    allocated for its longest run: the caller chunks large batches.
    """
    scenarios = list(scenarios)
    if isinstance(setups, SdbmSetup):
        setups = [setups] * len(scenarios)
    setups = list(setups)
    if len(setups) != len(scenarios):
        raise ValueError('simulate_lanes: one setup per scenario, or one for all')
    if not scenarios:
        return []
    rails, dems, ends, ns, v0s, offs = [], [], [], [], [], []
    for st, sc in zip(setups, scenarios):
        rail, table, end, n = lane_inputs(sc.creep, sc, duration=sc.max_duration,
                                          dt=st.controller.Ts, scenario=sc, track=sc.track)
        rails.append(rail)
        dems.append(table)
        ends.append(end)
        ns.append(n)
        v0s.append(float(sc.v0))
        offs.append(float(sc.wheel_position(index)))
    starts, r_off = _packed([r[0] for r in rails])
    trans, _ = _packed([r[1] for r in rails])
    rows = np.concatenate([r[2] for r in rails])
    dt_, d_off = _packed([d[0] for d in dems])
    dq, _ = _packed([d[1] for d in dems])
    dr, _ = _packed([d[2] for d in dems])
    ns_a = np.asarray(ns, dtype=np.int64)
    rec_off = np.zeros(len(ns) + 1, dtype=np.int64)
    rec_off[1:] = np.cumsum(ns_a + 1)
    rec = _buffer(int(rec_off[-1]))
    out_k = np.zeros(len(ns), dtype=np.int64)
    out_clock = np.zeros(len(ns))
    use = available() if compiled is None else compiled
    cst = ControllerState() if cst0 is None else cst0
    args = (np.asarray(starts, float), np.asarray(trans, float), rows, r_off, dt_, dq, dr, d_off,
            np.asarray(v0s), ns_a, np.asarray(ends, dtype=float), np.asarray(offs), rec, rec_off,
            out_k, out_clock)
    t0 = time.perf_counter()
    if use:
        import numba.typed

        fn = _compile()
        tw = numba.typed.List([twin(s) for s in setups])
        t0 = time.perf_counter()
        fn(tw, cst, *args)
    else:
        _lanes_py(setups, cst, *args)
    LAST.update(lanes=len(ns), lane_ticks=int(out_k.sum()), run_s=time.perf_counter() - t0,
                compiled=bool(use))
    return [trace_of(rec[rec_off[j]:rec_off[j + 1]], int(out_k[j])) for j in range(len(ns))]


def warm(setup: SdbmSetup) -> bool:
    """
    Compile the engine into its disk cache now, with one short lane; False without numba.

    The first compile takes about 12 s of one core; processes that start at once before the
    cache is written each compile for themselves (a clean machine's test suite: both pytest
    workers and the workers of a LocalCluster, measured 2026-12-21), so whoever starts many
    calls this first (``make test``).
    """
    if not available():
        return False
    sc = scenario.load_scenario('fig6')
    simulate_lanes([setup], [dataclasses.replace(sc, max_duration=0.05)], compiled=True)
    return True


__all__ = ['available', 'cache_dir', 'KERNELS', 'simulate_lanes', 'twin', 'warm']
