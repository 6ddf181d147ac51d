"""`sdbm acceptance`: the WSP acceptance programme, judged and written up."""

import json
import subprocess


def test_one_programme_entry_is_judged_and_reported(sdbm_cmd, tmp_path):
    """A rail that carries a tenth of the demand: no lock-up, no lockout, most of the adhesion."""
    out = tmp_path / 'acc'
    r = subprocess.run(
        [sdbm_cmd, 'acceptance', '--out', str(out), '--only', 'tenth_of_demand_100'],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode in (0, 1), r.stderr
    res = json.loads((out / 'acceptance.json').read_text())
    (run,) = res['runs']
    assert run['run'] == 'tenth_of_demand_100' and run['lockups'] == 0
    assert run['release_lockouts'] == 0 and run['utilisation'] > 0.9
    assert r.returncode == (0 if run['passed'] else 1) and res['passed'] == run['passed']
    report = (out / 'report.md').read_text()
    assert '| tenth_of_demand_100 |' in report and '![tenth_of_demand_100]' in report
    assert (out / 'tenth_of_demand_100.png').stat().st_size > 30000
    assert (out / 'tracks' / 'tenth_of_demand_100.yaml').exists()  # the rail, to run again


def test_bad_input_is_one_line_exit_2(sdbm_cmd, tmp_path):
    for args, what in ((['--only', 'no_such_run'], 'no_such_run'),
                       (['--params', str(tmp_path / 'missing.yaml')], 'missing.yaml')):
        r = subprocess.run([sdbm_cmd, 'acceptance', '--out', str(tmp_path / 'o'), *args],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and what in r.stderr and r.stderr.count('\n') == 1, r.stderr
