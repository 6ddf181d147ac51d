"""``sdbm sweep --n``: the Monte Carlo, in this process and on a dask LocalCluster (loopback)."""

import json
import subprocess

from graph_helpers import BIN, env_for
import pytest
from sdbm_ros.tools.montecarlo import read_table

SDBM = str(BIN / 'sdbm')

# short cases (stops from 5-7 m/s, starts of 2 s) over the whole rail box, half of them driving
BOX = """mu0: [0.03, 0.3]
A: [0.1, 0.7]
B: [0.15, 1.2]
v0: [5.0, 7.0]
brake_demand: [2000.0, 8000.0]
drive_demand: [2000.0, 6000.0]
driving_share: 0.5
drive_duration: 2.0
"""


def _sweep(tmp_path, name, *extra, timeout=300, box_text=BOX):
    box = tmp_path / 'box.yaml'
    box.write_text(box_text)
    out = tmp_path / name
    r = subprocess.run([SDBM, 'sweep', '--box', str(box), '--out', str(out), *extra],
                       capture_output=True, text=True, timeout=timeout,
                       env=env_for(17, tmp_path))
    return r, out


@pytest.mark.long
def test_a_local_cluster_gives_the_same_table_case_for_case_as_one_process(tmp_path):
    one, out1 = _sweep(tmp_path, 'one', '--n', '6', '--seed', '7', '--format', 'csv')
    assert one.returncode in (0, 1), one.stderr
    dask, out2 = _sweep(tmp_path, 'dask', '--n', '6', '--seed', '7', '--workers', '2',
                        '--chunk', '2')
    assert dask.returncode == one.returncode, dask.stderr
    assert 'a dask LocalCluster of 2 workers on loopback' in dask.stdout
    assert 'the batch engine, compiled (numba)' in one.stdout  # one-SDBM cases: the engine
    a, b = read_table(out1), read_table(out2)
    assert [r['case'] for r in a] == list(range(6))
    assert a == b  # csv and parquet, one process and two workers: the same rows
    assert {r['kind'] for r in a} == {'braking', 'driving'}
    # the progress bar with an ETA went to stderr, the result to stdout
    assert 'ETA' in dask.stderr and 'ETA' not in dask.stdout
    s1 = json.loads((out1 / 'summary.json').read_text())
    s2 = json.loads((out2 / 'summary.json').read_text())
    assert s1['verdicts'] == s2['verdicts'] and s1['worst'] == s2['worst']
    w = s1['worst']['utilisation']
    assert w['parameters']['kind'] == 'braking' and 0.5 < w['value'] <= 1.01
    assert (out1 / 'montecarlo.png').stat().st_size > 10_000
    # case k is drawn from (seed, k): the first cases of a shorter run are the same cases
    few, out3 = _sweep(tmp_path, 'few', '--n', '2', '--seed', '7', '--format', 'csv')
    assert read_table(out3) == a[:2]
    other, out4 = _sweep(tmp_path, 'other', '--n', '2', '--seed', '8', '--format', 'csv')
    assert read_table(out4)[0]['mu0'] != a[0]['mu0']


@pytest.mark.parametrize('args, words', [
    (['--n', '0'], '--n'),
    (['--n', '3', '--workers', '2', '--scheduler', 'tcp://127.0.0.1:1'], '--scheduler'),
    (['--n', '3', '--box', 'BAD'], 'mu0'),
])
def test_bad_monte_carlo_input_is_one_line_and_exit_2(tmp_path, args, words):
    if '--box' in args:
        bad = tmp_path / 'bad.yaml'
        bad.write_text('mu0: [0.3, 0.1]\n')
        args = [a if a != 'BAD' else str(bad) for a in args]
    r = subprocess.run([SDBM, 'sweep', *args, '--out', str(tmp_path / 'o')],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and words in r.stderr, r.stderr
    assert 'Traceback' not in r.stderr


@pytest.mark.long
def test_replay_of_a_case_through_the_graph_agrees_with_the_monte_carlo(tmp_path, domain_id):
    # stops on low adhesion: slide protection acts
    r, out = _sweep(tmp_path, 'mc', '--n', '2', '--seed', '3', '--format', 'csv',
                    box_text=BOX.replace('driving_share: 0.5', 'driving_share: 0.0').replace(
                        'mu0: [0.03, 0.3]', 'mu0: [0.04, 0.08]'))
    assert r.returncode in (0, 1), r.stderr
    rows = read_table(out)
    k = 1
    assert rows[k]['kind'] == 'braking' and rows[k]['slide_p95_error'] is not None
    env = env_for(domain_id, tmp_path)
    bag = tmp_path / 'replay'
    rep = subprocess.run([SDBM, 'sweep', 'replay', str(out), '--case', str(k), '--record',
                          str(bag)], capture_output=True, text=True, timeout=240, env=env)
    assert rep.returncode == 0, rep.stdout[-2000:] + rep.stderr[-2000:]
    assert 'agree' in rep.stdout and 'bag check: PASSED' in rep.stdout, rep.stdout
    chk = subprocess.run([SDBM, 'bag', 'check', str(bag), '--json'], capture_output=True,
                         text=True, timeout=120, env=env)
    s = json.loads(chk.stdout)['sdbms'][0]
    assert abs(s['stopping']['distance_m'] - rows[k]['stop_m']) < 0.05
    assert abs(s['stopping']['ideal_distance_m'] - rows[k]['ideal_m']) < 1e-6
    # bad input: a folder that is no result, a case that is not in it
    for args, words in ((['replay', str(tmp_path), '--case', '0', '--record', str(tmp_path / 'x')],
                         'summary.json'),
                        (['replay', str(out), '--case', '99', '--record', str(tmp_path / 'y')],
                         'no case 99')):
        r = subprocess.run([SDBM, 'sweep', *args], capture_output=True, text=True, timeout=60,
                           env=env)
        assert r.returncode == 2 and words in r.stderr and len(r.stderr.splitlines()) == 1, (
            r.stderr)
