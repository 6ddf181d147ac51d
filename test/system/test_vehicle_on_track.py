"""Tier (c): a vehicle of SDBMs on a track, through the real graph, recorded, checked, plotted."""

import json
import subprocess

from graph_helpers import BIN, env_for, launch
import numpy as np

SCENARIO = """
name: drop_two_wheels
track: sudden_drop
wheel_positions: [0.0, 12.0]
initial: {v: 25.0}
demand:
  - {t: 0.0, torque: -4000.0, ramp: 0.5}
end: {standstill_hold: 1.0, max_duration: 80.0}
"""


def test_two_wheels_on_the_sudden_drop_track_through_the_graph(tmp_path, domain_id):
    """
    The trailing wheel meets the patch later; each is back in band within 1 s.

    The sim-time graph crosses the drop at the same sample as the offline loop; the plot draws the
    rail.
    """
    sc = tmp_path / 'drop.yaml'
    sc.write_text(SCENARIO)
    bag = tmp_path / 'bag'
    # real time: a recorder cannot follow --real-time-factor 0 without losses (sdbm launch --help)
    p = launch(
        ['--sdbms', '2', '--scenario', str(sc), '--composed', '--record', str(bag)],
        domain_id,
        tmp_path,
    )
    out, _ = p.communicate(timeout=300)
    assert p.returncode == 0, out
    env = env_for(domain_id, tmp_path)
    r = subprocess.run(
        [str(BIN / 'sdbm'), 'bag', 'check', str(bag), '--json'],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr
    rep = {s['namespace']: s for s in json.loads(r.stdout)['sdbms']}
    d1, d2 = (rep[ns]['track']['drops'][0] for ns in ('/sdbm1', '/sdbm2'))
    assert d2['t_s'] > d1['t_s'] + 0.5  # 12 m behind at about 19 m/s
    assert d1['recovery_s'] < 1.0 and d2['recovery_s'] < 1.0
    assert 'track sudden_drop' in rep['/sdbm1']['adhesion_utilisation']['rail_condition_from']
    # simulated time is exact: the graph's crossing is the offline loop's
    from sdbm_ros.core.closed_loop import simulate_scenario
    from sdbm_ros.core.config import config_path
    from sdbm_ros.core.design import load_design_config
    from sdbm_ros.core.scenario import load_scenario

    tr = simulate_scenario(load_design_config(config_path('design.yaml'))[1], load_scenario(sc), 2)
    assert d2['t_s'] == tr.t[int(np.argmax(tr.x >= 120.0))]
    r = subprocess.run(
        [str(BIN / 'sdbm'), 'bag', 'plot', str(bag), '-o', str(tmp_path / 'p.png')],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert r.returncode == 0 and (tmp_path / 'p_sdbm2.png').stat().st_size > 20000, r.stderr
