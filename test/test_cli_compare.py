"""
`sdbm compare`: the paper's controller against the shipped one, measured.

(the README's table).
"""

import json
import subprocess


def test_compare_measures_both_controllers_on_a_scenario(sdbm_cmd):
    r = subprocess.run(
        [sdbm_cmd, 'compare', '--scenario', 'fig6', '--json'],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert 'compare [' in r.stderr  # progress on stderr, the result alone on stdout
    res = json.loads(r.stdout)
    # exit 1 when a run fails its check or a design check fails, and it says which
    failed = [
        s for c in res['configs'] for s, run in c['runs'].items() if not run['passed']
    ] + [k for c in res['configs'] for k, m in c['margins'].items() if not m['passed']]
    assert r.returncode == (1 if failed else 0), (r.returncode, failed, r.stderr[-2000:])
    assert ('failed:' in r.stderr) == bool(failed), r.stderr[-2000:]
    shipped, paper = res['configs']
    assert shipped['config'].endswith('design.yaml') and paper['config'].endswith(
        'design_paper.yaml'
    )
    assert (
        paper['margins']['wsp']['controller']['T_I'] == 0
        and paper['margins']['wsp']['controller']['schedule'] == 'none'
    )
    for c in (shipped, paper):
        assert c['margins']['wsp']['passed'] and c['margins']['wkp']['passed']
        run = c['runs']['fig6']
        assert run['lockups'] == 0 and run['stop_distance_m'] > 10
        assert run['skid_mean_error_mps'] is not None and run['slide_mean_error'] is not None
    # the lead alone leaves a steady-state error that integral action removes
    assert abs(paper['runs']['fig6']['slide_mean_error']) > 5 * abs(
        shipped['runs']['fig6']['slide_mean_error']
    )
    # the table without --json is the renderer's on the same result (a second run of the whole
    # comparison only to read its table cost 25 s of the suite)
    from sdbm_ros.tools.compare import markdown

    md = markdown(res)
    lines = md.strip().splitlines()
    assert lines[0].startswith('| figure | design | design_paper |')
    assert all(
        line.count('|') - line.count('\\|') == 4 for line in lines
    )  # no cell breaks the table
