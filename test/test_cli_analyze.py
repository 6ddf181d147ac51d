"""The ``sdbm`` command as a user runs it: help on every level, analysis outputs, errors."""

import json
import subprocess

import pytest


def run(cmd, *args, check=True):
    res = subprocess.run([cmd, *args], capture_output=True, text=True, timeout=300)
    if check:
        assert res.returncode == 0, res.stderr
    return res


@pytest.mark.parametrize(
    'level',
    [
        [],
        ['analyze'],
        ['analyze', 'creep-curve'],
        ['analyze', 'phase-portrait'],
        ['analyze', 'poles'],
        ['analyze', 'design'],
        ['launch'],
        ['param'],
        ['param', 'set'],
        ['param', 'list'],
        ['bag'],
        ['bag', 'check'],
        ['bag', 'repair'],
        ['bag', 'plot'],
        ['bag', 'export'],
        ['bag', 'info'],
        ['sweep'],
        ['demo'],
    ],
)
def test_help_on_every_level(sdbm_cmd, level):
    res = run(sdbm_cmd, *level, '--help')
    assert 'usage: sdbm' in res.stdout


def test_creep_curve_png_and_json(sdbm_cmd, tmp_path):
    wet = tmp_path / 'wet.yaml'
    wet.write_text('mu0: 0.08\nA: 0.5\nB: 0.7\n')
    out = tmp_path / 'c.png'
    res = run(
        sdbm_cmd,
        'analyze',
        'creep-curve',
        '--set',
        'dry',
        '--set',
        str(wet),
        '-o',
        str(out),
        '--json',
    )
    data = json.loads(res.stdout)
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    names = {p['set'] for p in data['peaks']}
    assert names == {'dry', 'wet'}
    dry = [p for p in data['peaks'] if p['set'] == 'dry' and p['branch'] == 'braking'][0]
    assert 0.3 < dry['f_peak'] < 0.5  # mu0 = 0.5, falling with v_s


def test_phase_portrait_table_and_json(sdbm_cmd, tmp_path):
    out = tmp_path / 'p.png'
    res = run(
        sdbm_cmd,
        'analyze',
        'phase-portrait',
        '--brake',
        '2500',
        '4000',
        '--drive',
        '2000',
        '-o',
        str(out),
        '--json',
    )
    runs = {(r['mode'], r['torque_Nm']): r for r in json.loads(res.stdout)['runs']}
    assert runs[('braking', 2500.0)]['outcome'] == 'stable'
    assert runs[('braking', 4000.0)]['outcome'] == 'unstable'
    assert runs[('braking', 4000.0)]['end'] == 'wheel_locked'
    assert runs[('driving', 2000.0)]['outcome'] == 'stable'
    assert out.stat().st_size > 10000
    text = run(
        sdbm_cmd, 'analyze', 'phase-portrait', '--brake', '3500', '--drive', '-o', str(out)
    ).stdout
    assert 'unstable' in text and '3500' in text


def test_bad_input_is_a_clear_error_not_a_traceback(sdbm_cmd, tmp_path):
    res = run(
        sdbm_cmd,
        'analyze',
        'creep-curve',
        '--set',
        'icy',
        '-o',
        str(tmp_path / 'x.png'),
        check=False,
    )
    assert res.returncode == 2 and 'icy' in res.stderr and 'Traceback' not in res.stderr
    bad = tmp_path / 'bad.yaml'
    bad.write_text('mu0: -1\nA: 0.5\nB: 0.7\n')
    res = run(sdbm_cmd, 'analyze', 'phase-portrait', '--set', str(bad), check=False)
    assert res.returncode == 2 and 'mu0' in res.stderr and 'bad.yaml' in res.stderr
    res = run(sdbm_cmd, 'analyze', 'phase-portrait', '--brake', '-5', check=False)
    assert res.returncode == 2 and '--brake: must be a finite number > 0 N m' in res.stderr
