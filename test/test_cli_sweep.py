"""`sdbm sweep`: the offline closed loop over rail conditions, each run checked as a bag."""

import json
import subprocess


def test_sweep_over_sets_checks_every_run(sdbm_cmd, tmp_path):
    r = subprocess.run(
        [sdbm_cmd, 'sweep', '--set', 'fig6', '--set', 'fig7', '--out', str(tmp_path), '--json'],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    runs = {x['condition']: x for x in json.loads(r.stdout)['runs']}
    assert set(runs) == {'fig6', 'fig7'}
    # the adhesion-seeking references: near the creep-force peak (s < 0.1, |v_s| < 1 m/s), most of
    # the adhesion used
    assert runs['fig6']['slide_mean_s'] < 0.1 and -1.0 < runs['fig6']['skid_mean_v_s'] < 0.0
    assert runs['fig6']['adhesion_utilisation'] > 0.9
    assert runs['fig6']['lockups'] == 0 and (tmp_path / 'fig6' / 'metadata.yaml').exists()
    # the kept bags are ordinary bags for the other tools
    r = subprocess.run(
        [sdbm_cmd, 'bag', 'check', str(tmp_path / 'fig7')],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout


def test_sweep_fails_when_a_criterion_fails(sdbm_cmd, tmp_path):
    c = tmp_path / 'c.yaml'
    c.write_text('max_stopping_distance_m: 5.0\n')
    r = subprocess.run(
        [sdbm_cmd, 'sweep', '--set', 'fig6', '--criteria', str(c)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 1 and 'FAIL: stopping distance' in r.stdout
