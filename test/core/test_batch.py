"""
The batch engine (tier a): a lane is the scalar offline loop, to round-off.

The engine compiles the core's own step functions (``core/batch.py``); these tests hold it to
:func:`simulate_scenario` on every shipped scenario (also the tracks, each SDBM position) and
on random rails drawn from the Monte Carlo box, compiled and as Python.
"""

from dataclasses import replace

import numpy as np
import pytest
from sdbm_ros.core import batch
from sdbm_ros.core.closed_loop import simulate_scenario
from sdbm_ros.core.config import config_path
from sdbm_ros.core.montecarlo import Box, case, run_cases
from sdbm_ros.core.scenario import load_scenario, shipped_scenarios
from sdbm_ros.tools.vehicle_study import _setup

SETUP = _setup([config_path('sdbm.yaml')])[0]
COLUMNS = ('t', 'v', 'omega', 'v_s', 's', 'f_x', 'demand', 'T_D_ref', 'T_B_ref', 'T_D', 'T_B',
           'x', 's_ref', 'v_s_ref')


def _same(a, b, where):
    assert len(a.t) == len(b.t), f'{where}: {len(a.t)} samples against {len(b.t)}'
    for c in COLUMNS:
        np.testing.assert_allclose(getattr(a, c), getattr(b, c), rtol=1e-12, atol=1e-9,
                                   err_msg=f'{where}: {c}')
    assert (a.mode == b.mode).all(), where


def test_numba_is_installed_so_the_engine_is_compiled():
    # the package's 'sweep' extra installs it; without it the engine runs as Python (slowly)
    assert batch.available()


def test_every_shipped_scenario_as_a_lane_equals_the_scalar_loop():
    names = shipped_scenarios()
    assert len(names) >= 7
    scs = [load_scenario(n) for n in names]
    # the tracks' SDBMs sit at different positions; SDBM 3 is 15 m behind the front
    trs = batch.simulate_lanes(SETUP, scs, compiled=True)
    trs3 = batch.simulate_lanes(SETUP, scs, index=3, compiled=True)
    for sc, tr, tr3 in zip(scs, trs, trs3):
        _same(tr, simulate_scenario(SETUP, sc), sc.name)
        if sc.track is not None:
            ref3 = simulate_scenario(SETUP, sc, 3)
            _same(tr3, ref3, f'{sc.name}, SDBM 3')
            assert not np.array_equal(ref3.x, simulate_scenario(SETUP, sc).x)  # premise
    # the premise: braking and driving, protection in both senses, and the stops end early
    modes = set(np.concatenate([tr.mode for tr in trs]))
    assert {'slide_protection', 'skid_protection', 'low_speed'} <= modes


def test_random_rails_give_the_same_rows_on_the_engine_and_the_scalar_loop():
    from sdbm_ros.bag.check import Criteria

    box = Box.from_mapping({'v0': [5.0, 12.0], 'driving_share': 0.3, 'drive_duration': 3.0},
                           where='test box')
    cases = [case(box, 11, k) for k in range(12)]
    crit = Criteria()
    fast = run_cases(cases, box, SETUP, crit, engine='auto')
    slow = run_cases(cases, box, SETUP, crit, engine='scalar')
    assert [r['case'] for r in fast] == list(range(12))
    for a, b in zip(fast, slow):
        assert a.keys() == b.keys()
        for k in a:
            if isinstance(a[k], float):
                assert a[k] == pytest.approx(b[k], rel=1e-9, abs=1e-9), (a['case'], k)
            else:
                assert a[k] == b[k], (a['case'], k)
    assert {r['kind'] for r in fast} == {'braking', 'driving'}  # premise


def test_the_engine_as_python_is_the_same_functions():
    sc = load_scenario('fig7')
    slow = replace(SETUP, brake=replace(SETUP.brake, tau=0.1))
    py = batch.simulate_lanes([slow], [sc], compiled=False)[0]
    jit = batch.simulate_lanes([slow], [sc], compiled=True)[0]
    _same(py, jit, 'fig7, python against compiled')
    _same(py, simulate_scenario(slow, sc), 'fig7, python against the scalar loop')
    # the lane's own setup counts: the default brake is another run
    assert not np.array_equal(py.T_B, simulate_scenario(SETUP, sc).T_B)


def test_a_batch_refuses_mismatched_setups():
    with pytest.raises(ValueError, match='one setup per scenario'):
        batch.simulate_lanes([SETUP, SETUP], [load_scenario('fig6')])


def test_the_cache_folder_is_named_after_the_sources(tmp_path, monkeypatch):
    monkeypatch.setenv('SDBM_NUMBA_CACHE', str(tmp_path))
    d = batch.cache_dir()
    assert d.parent == tmp_path and d.name.startswith('numba-') and len(d.name) == 22
