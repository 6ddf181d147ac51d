"""``sdbm analyze poles`` and ``sdbm analyze design`` as a user runs them."""

import json
import subprocess

from conftest import REPO
import pytest


def run(cmd, *args):
    return subprocess.run([cmd, *args], capture_output=True, text=True, timeout=600)


def test_poles_json_and_plot(sdbm_cmd, tmp_path):
    out = tmp_path / 'poles.png'
    res = run(
        sdbm_cmd,
        'analyze',
        'poles',
        '--box',
        str(REPO / 'config/box_slippery.yaml'),
        '-o',
        str(out),
        '--json',
    )
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    lo, hi = d['pole_range_rad_s']
    assert 0 < lo < hi and hi == pytest.approx(
        9.81 / 0.1 * 0.15 * 1.1 * 0.85 * 0.95 * 2.718281828 ** (-0.95 * 0.1 * 0.8333), rel=1e-6
    )
    for row in d['table']:
        assert row['brute_sigma_max'] == pytest.approx(row['sigma_max'], rel=1e-3)
        assert row['brute_sigma_min'] == pytest.approx(row['sigma_min'], rel=1e-6)
    assert out.stat().st_size > 20000


def test_design_passes_on_shipped_config_with_json_and_plots(sdbm_cmd, tmp_path):
    res = run(sdbm_cmd, 'analyze', 'design', '--json', '--plot', str(tmp_path))
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    d = json.loads(res.stdout)
    assert d['passed'] and set(d['loops']) == {'wsp', 'wkp'}
    for kind, loop in d['loops'].items():
        w = loop['worst_case']
        assert w['stable'] and w['phase_margin_deg'] >= 30.0
        assert loop['steady_state']['fig6']['active']
    for name in ('bode_worst_case.png', 'nyquist_worst_case.png', 'closed_loop_poles.png'):
        assert (tmp_path / name).stat().st_size > 10000


def test_design_flags_the_unscheduled_counter_example(sdbm_cmd):
    res = run(
        sdbm_cmd,
        'analyze',
        'design',
        '--config',
        str(REPO / 'config/design_unscheduled.yaml'),
        '--no-nonlinear',
    )
    assert res.returncode == 1
    assert (
        'FAIL' in res.stdout
        and 'UNSTABLE at v =' in res.stdout
        and 'corner mu0=0.15' in res.stdout
    )


def test_suggest_prints_yaml_that_passes(sdbm_cmd, tmp_path):
    # the shipped design config on 6 speeds instead of 40 (the search's cost is per point;
    # the suggestion is checked below on the same points)
    coarse = tmp_path / 'coarse.yaml'
    coarse.write_text(
        (REPO / 'config/design.yaml').read_text()
        .replace('params: sdbm.yaml', f'params: {REPO / "config/sdbm.yaml"}')
        .replace('box: box_slippery.yaml', f'box: {REPO / "config/box_slippery.yaml"}')
        .replace('speed_points: 40', 'speed_points: 6')
    )
    assert 'speed_points: 6' in coarse.read_text()
    res = run(sdbm_cmd, 'analyze', 'design', '--config', str(coarse), '--suggest')
    assert res.returncode == 0, res.stdout + res.stderr
    # the long search says how far it is, on stderr (stdout stays the YAML)
    assert (
        'suggest WSP: 117/117 candidates checked' in res.stderr
        and 'suggest WKP: 0/117' not in res.stderr
    )
    import yaml

    data = yaml.safe_load(res.stdout)
    wsp = data['/**/controller']['ros__parameters']['wsp']
    assert wsp['T_V'] > wsp['T'] > 0
    params = tmp_path / 'p.yaml'
    params.write_text((REPO / 'config/sdbm.yaml').read_text())
    cfg = tmp_path / 'd.yaml'
    cfg.write_text(
        f'params: {params}\nbox: {REPO / "config/box_slippery.yaml"}\nloop_delay_samples: graph\n'
        'speed_points: 6\n'
        f'controller: {json.dumps(data["/**/controller"]["ros__parameters"])}\n'
    )
    res = run(sdbm_cmd, 'analyze', 'design', '--config', str(cfg), '--no-nonlinear')
    assert res.returncode == 0, res.stdout


def test_bad_box_file_is_a_clear_error(sdbm_cmd, tmp_path):
    bad = tmp_path / 'box.yaml'
    bad.write_text('mu0: [0.1, 0.15]\nA: [0.1]\n')
    res = run(sdbm_cmd, 'analyze', 'poles', '--box', str(bad))
    assert res.returncode == 2 and 'box.yaml' in res.stderr and 'Traceback' not in res.stderr
