"""
Speed measurements of sdbm_ros (printed, never asserted). Run: make bench.

* integrator: plant steps per second at 200 Hz and 1 kHz (fig6 braking to a stop)
* offline closed loop: simulated seconds per wall second (fig6)
* design check: seconds for the shipped config
* bag writer: messages per second
* batch engine (issue #18): lane-ticks per second against the scalar loop in the same run, and
  10 000 fig6 stops on a dask LocalCluster of 2 workers (``--batch-only`` runs this part alone)
* the node graph's figures (CPU per node included): bench/graph.py
"""

from __future__ import annotations

import os
from pathlib import Path
import tempfile
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '61')
os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='sdbm_bench_log_'))


def bench_integrator():
    from sdbm_ros.core.creep import NAMED_SETS
    from sdbm_ros.core.vehicle import integrate, VehicleParams, VehicleState

    vp, cp = VehicleParams(), NAMED_SETS['fig6']
    for rate in (200.0, 1000.0):
        x, h, n = VehicleState.rolling(20.0, vp), None, 0
        t0 = time.perf_counter()
        while x.v > 0 and n < 100000:
            x, info = integrate(x, 0.0, 3000.0, 1.0 / rate, vp, cp, h0=h)
            h = info.h_next
            n += 1
        el = time.perf_counter() - t0
        print(
            f'integrator at {rate:g} Hz: {n / el:,.0f} steps/s ({el / n * 1e6:.1f} us per node '
            'step)'
        )


def bench_closed_loop():
    from sdbm_ros.core.closed_loop import simulate_scenario
    from sdbm_ros.core.config import config_path
    from sdbm_ros.core.design import load_design_config
    from sdbm_ros.core.scenario import load_scenario

    _, setup, _ = load_design_config(config_path('design.yaml'))
    t0 = time.perf_counter()
    tr = simulate_scenario(setup, load_scenario('fig6'))
    el = time.perf_counter() - t0
    print(
        f'offline closed loop fig6: {tr.t[-1]:.1f} s simulated in {el:.2f} s '
        f'({tr.t[-1] / el:.0f}x real time)'
    )
    from sdbm_ros.core.design import verify_loop

    spec, _, _ = load_design_config(config_path('design.yaml'))
    t0 = time.perf_counter()
    verify_loop('wsp', spec)
    verify_loop('wkp', spec)
    print(
        f'design check, both loops, {spec.n_v} speeds x 33 box points: '
        f'{time.perf_counter() - t0:.2f} s'
    )


def bench_writer():
    from sdbm_ros.bag.writer import BagWriter, typestore

    ts = typestore()
    W = ts.types['geometry_msgs/msg/WrenchStamped']
    data = ts.serialize_cdr(
        W(
            header=ts.types['std_msgs/msg/Header'](
                stamp=ts.types['builtin_interfaces/msg/Time'](sec=1, nanosec=2), frame_id='wheel'
            ),
            wrench=ts.types['geometry_msgs/msg/Wrench'](
                force=ts.types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
                torque=ts.types['geometry_msgs/msg/Vector3'](x=0.0, y=1.0, z=0.0),
            ),
        ),
        'geometry_msgs/msg/WrenchStamped',
    )
    with tempfile.TemporaryDirectory() as d:
        w = BagWriter(Path(d) / 'b')
        w.add_topic('/t', 'geometry_msgs/msg/WrenchStamped')
        n = 200000
        t0 = time.perf_counter()
        for i in range(n):
            w.write('/t', data, i)
        w.close()
        print(f'bag writer: {n / (time.perf_counter() - t0):,.0f} msg/s')


def _fig6_chunk(n):
    """Run ``n`` fig6 stops on the batch engine (a dask task); return (lane-ticks, s in lanes)."""
    from sdbm_ros.core import batch
    from sdbm_ros.core.config import config_path
    from sdbm_ros.core.scenario import load_scenario
    from sdbm_ros.tools.vehicle_study import _setup

    setup = _setup([config_path('sdbm.yaml')])[0]
    batch.simulate_lanes(setup, [load_scenario('fig6')] * n)
    return batch.LAST['lane_ticks'], batch.LAST['run_s']


def bench_batch(total: int = 10_000, chunk: int = 500):
    from sdbm_ros.core import batch
    from sdbm_ros.core.closed_loop import simulate_scenario
    from sdbm_ros.core.config import config_path
    from sdbm_ros.core.scenario import load_scenario
    from sdbm_ros.tools.vehicle_study import _setup

    setup = _setup([config_path('sdbm.yaml')])[0]
    sc = load_scenario('fig6')
    scalar = 0.0
    for _ in range(2):  # the second run: warm
        t0 = time.perf_counter()
        tr = simulate_scenario(setup, sc)
        scalar = max(scalar, len(tr.t) / (time.perf_counter() - t0))
    t0 = time.perf_counter()
    batch.simulate_lanes(setup, [sc])
    first = time.perf_counter() - t0
    # 10 000 lanes in one process, in batches of 1000 (a batch's records: 1000 x 4400 rows x 15
    # columns, 0.5 GB; 10 000 at once would be 5 GB); the first batch pays for its fresh record
    # pages and is reported apart
    lanes, batches = 1000, 10
    batch.simulate_lanes(setup, [sc] * lanes)
    first_batch = batch.LAST['lane_ticks'] / batch.LAST['run_s']
    ticks = run_s = wall = 0.0
    for _ in range(batches):
        t0 = time.perf_counter()
        batch.simulate_lanes(setup, [sc] * lanes)
        wall += time.perf_counter() - t0
        ticks += batch.LAST['lane_ticks']
        run_s += batch.LAST['run_s']
    eng, tot = ticks / run_s, ticks / wall
    print(f'batch engine ({"numba" if batch.available() else "Python, no numba"}), fig6, '
          f'{lanes * batches} lanes in one process ({batches} batches of {lanes}): '
          f'{eng:,.0f} lane-ticks/s in the lanes, {tot:,.0f} with the traces (the batch '
          f'before them: {first_batch:,.0f}; target 2e6 per core); the scalar loop: '
          f'{scalar:,.0f} ticks/s ({eng / scalar:.0f}x); first call {first:.1f} s (compile or '
          'disk cache)')
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                      dashboard_address=None, silence_logs=40) as cluster, Client(cluster) as c:
        c.run(_fig6_chunk, 1)  # each worker loads the compiled code first
        t0 = time.perf_counter()
        res = c.gather([c.submit(_fig6_chunk, chunk, pure=False)
                        for _ in range(total // chunk)])
        wall = time.perf_counter() - t0
    ticks = sum(r[0] for r in res)
    print(f'batch engine: {total} fig6 stops ({ticks:,} lane-ticks) on a LocalCluster of 2 '
          f'workers: {wall:.1f} s (target 30 s)')


if __name__ == '__main__':
    import sys

    if '--batch-only' not in sys.argv:
        bench_integrator()
        bench_closed_loop()
        bench_writer()
    bench_batch()
    print('the node graph: bench/graph.py (make bench runs it next)')
